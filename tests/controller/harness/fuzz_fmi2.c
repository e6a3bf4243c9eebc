/* Random FMI 2.0 co-simulation API call sequences against the controller FMU, linked statically with
   the model sources and fmi2Functions.c (built by tests/controller/test_robustness_native.py with
   -fsanitize=address,undefined -fno-sanitize-recover=all).

   Usage: fuzz_fmi2 SEED NCALLS
   Up to four instances live at a time; every call picks an instance and a function at random, with
   arguments drawn from valid values, edge values (NaN, +-inf, DBL_MAX, denormals, wrong sizes, NULL)
   and stale-but-legal objects (FMU states of other instances, which are refused; instances freed
   with their states held). Checked after every call:
     - no crash and no sanitizer report (the sanitizers abort the process),
     - a status is one of fmi2OK .. fmi2Fatal, and every non-OK status came with a log message,
     - every message is non-empty, contains no '%', and has a declared category.
   Prints a summary line "calls=N ok=N warning=N discard=N error=N steps=N violations=N" and exits
   with 1 when there was a violation. Pointers that the standard makes the importer's duty (dangling
   instances, FMU states that were freed) are never passed. */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "variables.h"

#define N_SLOTS 4
#define N_STATES 4

typedef struct {
    fmi2Component c;
    fmi2FMUstate states[N_STATES];
    double t, Ts; /* the driver's guess of the FMU time and sample period, for plausible doStep calls */
    int phase;    /* the driver's guess of the state: 0 instantiated, 1 initialization, 2 stepping, 3 terminated */
} Slot;

static Slot slots[N_SLOTS];
static uint64_t rng;
static long n_messages, violations, n_calls, n_steps, by_status[5];
static const char *current = "";

static uint64_t next(void) { /* xorshift64* */
    rng ^= rng >> 12; rng ^= rng << 25; rng ^= rng >> 27;
    return rng * 2685821657736338717ull;
}
static unsigned pick(unsigned n) { return (unsigned)(next() % n); }
static int chance(unsigned percent) { return pick(100) < percent; }
static double uniform(double lo, double hi) { return lo + (hi - lo) * (double)(next() >> 11) / 9007199254740992.0; }

static void violation(const char *what) {
    violations++;
    if (violations <= 20) fprintf(stderr, "violation in call %ld (%s): %s\n", n_calls, current, what);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category, fmi2String message, ...) {
    (void)env; (void)name;
    static const char *cats[] = { "logEvents", "logStatusWarning", "logStatusError", "logAll" };
    int known = 0;
    n_messages++;
    for (int i = 0; i < 4; i++) if (category && strcmp(category, cats[i]) == 0) known = 1;
    if (!known) violation("undeclared log category");
    if (!message || !*message) violation("empty log message");
    else if (strchr(message, '%')) violation("unformatted '%' in log message");
    if ((int)status < fmi2OK || status > fmi2Fatal) violation("bad status in logger");
}

static const fmi2CallbackFunctions callbacks = { logger, calloc, free, NULL, NULL };
static const fmi2CallbackFunctions no_logger = { NULL, calloc, free, NULL, NULL };

static double any_real(void) {
    static const double edge[] = { 0.0, -0.0, 1.0, -1.0, 0.5, 2.0, 20.0, 0.1, 1e-300, 1e300, DBL_MAX, -DBL_MAX, DBL_MIN,
                                   4.9e-324, 0.3, -2.0, 0.265, 0.54, 0.05, 0.8, 1000.0 };
    switch (pick(6)) {
    case 0: return NAN;
    case 1: return chance(50) ? INFINITY : -INFINITY;
    case 2: case 3: return edge[pick(sizeof edge / sizeof edge[0])];
    default: return uniform(-10.0, 10.0);
    }
}

static double ts_value(void) {
    static const double v[] = { 0.006, 0.006, 0.006, 0.001, 0.012, 0.003, 0.0, -0.006, 1e-300, DBL_MAX, DBL_MIN };
    if (chance(5)) return NAN;
    return v[pick(sizeof v / sizeof v[0])];
}

static int any_int(void) {
    static const int edge[] = { 0, 1, 2, 3, -1, 4, 5, 10, 1000, 2000, 2147483647, -2147483647 - 1 };
    return chance(70) ? edge[pick(sizeof edge / sizeof edge[0])] : (int)pick(60) - 10;
}

static fmi2ValueReference any_vr(void) {
    switch (pick(10)) {
    case 0: return 0u;
    case 1: return 4294967295u;
    case 2: return VR_COUNT + pick(5);
    case 3: case 4: return vr_theta1_m + pick(4); /* inputs */
    default: return 1u + pick(VR_COUNT - 1);
    }
}

/* One random value array of n (<= 4) entries, or NULL. */
static void fill_vrs(fmi2ValueReference vr[4], size_t n) { for (size_t i = 0; i < n; i++) vr[i] = any_vr(); }

/* Before freeing an instance: its states freed by the host or, as often, left to the instance
   (freeInstance frees them); either way the host forgets them. */
static void drop_states(Slot *s) {
    const int free_them = chance(50);
    for (int i = 0; i < N_STATES; i++) {
        if (s->states[i] && free_them) fmi2FreeFMUstate(s->c, &s->states[i]);
        s->states[i] = NULL;
    }
}

/* An FMU state of any live instance, or NULL; *owner gets its slot. Another instance's state is
   refused by every function but never harmed (each state belongs to the instance that made it). */
static fmi2FMUstate state_of_any(Slot **owner) {
    *owner = NULL;
    for (int tries = 0; tries < 4; tries++) {
        Slot *s = &slots[pick(N_SLOTS)];
        if (s->c) { fmi2FMUstate st = s->states[pick(N_STATES)]; if (st) { *owner = s; return st; } }
    }
    return NULL;
}

static fmi2FMUstate any_state(void) {
    Slot *owner;
    return state_of_any(&owner);
}

static void check(fmi2Status status, long before) {
    if ((int)status < fmi2OK || status > fmi2Fatal) { violation("status out of range"); return; }
    by_status[status]++;
    if (status != fmi2OK && n_messages == before) violation("non-OK status without a log message");
}

#define CALL(name, expr) do { current = name; long before_ = n_messages; fmi2Status st_ = (expr); check(st_, before_); } while (0)

static void instantiate(Slot *s) {
    static const char *names[] = { "ctl", "a", "", NULL };
    const char *name = chance(90) ? "ctl" : names[pick(4)];
    const fmi2Type type = chance(90) ? fmi2CoSimulation : fmi2ModelExchange;
    const char *guid = chance(90) ? INSTANTIATION_TOKEN : (chance(50) ? "{00000000-0000-0000-0000-000000000000}" : NULL);
    const fmi2CallbackFunctions *cb = chance(95) ? &callbacks : (chance(50) ? &no_logger : NULL);
    long before = n_messages;
    current = "fmi2Instantiate";
    s->c = fmi2Instantiate(name, type, guid, "file:///nonexistent", cb, fmi2False, chance(50));
    if (!s->c && cb == &callbacks && n_messages == before) violation("instantiate failed without a log message");
    if (s->c && (!name || !*name || type != fmi2CoSimulation || !guid || strcmp(guid, INSTANTIATION_TOKEN) || cb != &callbacks))
        violation("instantiate accepted bad arguments");
    s->t = 0.0; s->Ts = 0.006; s->phase = 0;
}

/* Half of the calls follow the protocol from the driver's guess of the state, so that long runs
   of steps happen between the random calls (which then hit every state). */
static unsigned protocol_op(const Slot *s) {
    switch (s->phase) {
    case 0: return chance(50) ? 2 : 3;
    case 1: return chance(60) ? 4 : 12;
    case 2: return chance(70) ? 99 : (chance(50) ? 12 : 8);
    default: return 7;
    }
}

static void one_call(void) {
    Slot *s = &slots[pick(N_SLOTS)];
    if (!s->c) { instantiate(s); n_calls++; return; }
    fmi2Component c = s->c;
    fmi2ValueReference vr[4];
    double r[4];
    fmi2Integer iv[4];
    fmi2Boolean bv[4];
    fmi2String sv[4] = { NULL, "x", NULL, "" };
    const size_t n = pick(5);
    const int null_arrays = chance(3);
    fill_vrs(vr, n);
    n_calls++;
    const int follow = chance(50);
    const unsigned op = follow ? protocol_op(s) : pick(27);
    switch (op) {
    case 0:
        if (chance(20)) { current = "fmi2FreeInstance"; drop_states(s); fmi2FreeInstance(c); s->c = NULL; }
        break;
    case 1: {
        static const char *cats[] = { "logEvents", "logStatusWarning", "logStatusError", "logAll", "bogus", NULL };
        const char *list[3] = { cats[pick(6)], cats[pick(6)], cats[pick(6)] };
        const size_t nc = pick(4);
        CALL("fmi2SetDebugLogging", fmi2SetDebugLogging(c, chance(50), nc, chance(95) ? list : NULL));
        break;
    }
    case 2: {
        const double t0 = chance(80) ? 0.0 : (chance(50) ? 1.5 : any_real());
        long before = n_messages;
        current = "fmi2SetupExperiment";
        fmi2Status st = fmi2SetupExperiment(c, chance(50), any_real(), t0, chance(50), any_real());
        check(st, before);
        if (st == fmi2OK) s->t = t0;
        break;
    }
    case 3: {
        long before = n_messages;
        current = "fmi2EnterInitializationMode";
        fmi2Status st = fmi2EnterInitializationMode(c);
        check(st, before);
        if (st == fmi2OK) s->phase = 1;
        break;
    }
    case 4: case 5: {
        long before = n_messages;
        current = "fmi2ExitInitializationMode";
        fmi2Status st = fmi2ExitInitializationMode(c);
        check(st, before);
        if (st <= fmi2Warning) s->phase = 2;
        else if (follow && chance(30)) s->phase = 3; /* infeasible parameters: start over */
        break;
    }
    case 6: {
        long before = n_messages;
        current = "fmi2Terminate";
        fmi2Status st = fmi2Terminate(c);
        check(st, before);
        if (st == fmi2OK) s->phase = 3;
        break;
    }
    case 7:
        if (follow || chance(30)) {
            long before = n_messages;
            current = "fmi2Reset";
            fmi2Status st = fmi2Reset(c);
            check(st, before);
            if (st == fmi2OK) { s->t = 0.0; s->Ts = 0.006; s->phase = 0; }
        }
        break;
    case 8: {
        if (follow) { vr[0] = vr_tau1; vr[1] = vr_tau2; }
        const size_t m = follow ? 2 : n;
        long before = n_messages;
        current = "fmi2GetReal";
        fmi2Status st = fmi2GetReal(c, null_arrays ? NULL : vr, m, null_arrays ? NULL : r);
        check(st, before);
        for (size_t i = 0; i < m && st == fmi2OK && !null_arrays; i++)
            if ((vr[i] == vr_tau1 || vr[i] == vr_tau2) && !isfinite(r[i])) violation("non-finite torque output");
        break;
    }
    case 9: CALL("fmi2GetInteger", fmi2GetInteger(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : iv)); break;
    case 10: CALL("fmi2GetBoolean", fmi2GetBoolean(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : bv)); break;
    case 11: CALL("fmi2GetString", fmi2GetString(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : sv)); break;
    case 12: case 13: case 14: {
        if (follow && s->phase == 2)
            for (size_t i = 0; i < n; i++) { vr[i] = vr_theta1_m + pick(4); r[i] = chance(90) ? uniform(-2.0, 2.0) : any_real(); }
        for (size_t i = 0; i < n && !(follow && s->phase == 2); i++) r[i] = vr[i] == vr_Ts ? ts_value() : any_real();
        long before = n_messages;
        current = "fmi2SetReal";
        fmi2Status st = fmi2SetReal(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : r);
        check(st, before);
        for (size_t i = 0; i < n && !null_arrays; i++) if (vr[i] == vr_Ts && st == fmi2OK) s->Ts = r[i];
        break;
    }
    case 15:
        for (size_t i = 0; i < n; i++) iv[i] = any_int();
        CALL("fmi2SetInteger", fmi2SetInteger(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : iv));
        break;
    case 16:
        for (size_t i = 0; i < n; i++) bv[i] = chance(50);
        CALL("fmi2SetBoolean", fmi2SetBoolean(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : bv));
        break;
    case 17: CALL("fmi2SetString", fmi2SetString(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : sv)); break;
    case 18: {
        const int i = (int)pick(N_STATES);
        CALL("fmi2GetFMUstate", fmi2GetFMUstate(c, chance(97) ? &s->states[i] : NULL));
        break;
    }
    case 19: {
        fmi2FMUstate st = any_state();
        long before = n_messages;
        current = "fmi2SetFMUstate";
        fmi2Status status = fmi2SetFMUstate(c, st);
        check(status, before);
        if (status == fmi2OK) { s->t = NAN; s->phase = 3; } /* unknown now: start over with a reset */
        break;
    }
    case 20: {
        const int i = (int)pick(N_STATES);
        Slot *owner;
        fmi2FMUstate other = state_of_any(&owner);
        if (chance(20) && owner && owner != s) {
            long before = n_messages;
            current = "fmi2FreeFMUstate";
            fmi2Status st = fmi2FreeFMUstate(c, &other);
            check(st, before);
            if (st == fmi2OK || !other) violation("freed another instance's FMU state");
            break;
        }
        CALL("fmi2FreeFMUstate", fmi2FreeFMUstate(c, chance(97) ? &s->states[i] : NULL));
        break;
    }
    case 21: {
        fmi2FMUstate st = s->states[pick(N_STATES)];
        size_t size = 0;
        CALL("fmi2SerializedFMUstateSize", fmi2SerializedFMUstateSize(c, st, chance(97) ? &size : NULL));
        if (!size) break;
        const size_t cap = size + 16;
        fmi2Byte *buf = (fmi2Byte *)calloc(1, cap);
        if (!buf) break;
        const size_t use = chance(80) ? size : (chance(50) ? size - 1 - pick((unsigned)size - 1) : cap);
        CALL("fmi2SerializeFMUstate", fmi2SerializeFMUstate(c, st, chance(97) ? buf : NULL, use));
        if (chance(20)) buf[pick(8)] ^= (fmi2Byte)(1u << pick(8)); /* corrupt the header */
        if (chance(30)) buf[8 + pick((unsigned)size - 8)] ^= (fmi2Byte)(1u << pick(8)); /* a field */
        const int i = (int)pick(N_STATES);
        const size_t dsize = chance(85) ? size : (size_t)pick((unsigned)cap + 1);
        CALL("fmi2DeSerializeFMUstate", fmi2DeSerializeFMUstate(c, chance(97) ? buf : NULL, dsize, chance(97) ? &s->states[i] : NULL));
        free(buf);
        break;
    }
    case 22: CALL("fmi2GetDirectionalDerivative", fmi2GetDirectionalDerivative(c, vr, n, vr, n, r, r)); break;
    case 23:
        for (size_t i = 0; i < n; i++) iv[i] = any_int();
        if (chance(50)) CALL("fmi2SetRealInputDerivatives", fmi2SetRealInputDerivatives(c, vr, n, iv, r));
        else CALL("fmi2GetRealOutputDerivatives", fmi2GetRealOutputDerivatives(c, vr, n, iv, r));
        break;
    case 24: {
        fmi2Status v;
        fmi2Real rv;
        fmi2Integer ii;
        fmi2Boolean bb;
        fmi2String ss;
        const fmi2StatusKind kind = (fmi2StatusKind)pick(4);
        switch (pick(6)) {
        case 0: CALL("fmi2GetStatus", fmi2GetStatus(c, kind, &v)); break;
        case 1: CALL("fmi2GetRealStatus", fmi2GetRealStatus(c, kind, &rv)); break;
        case 2: CALL("fmi2GetIntegerStatus", fmi2GetIntegerStatus(c, kind, &ii)); break;
        case 3: CALL("fmi2GetBooleanStatus", fmi2GetBooleanStatus(c, kind, &bb)); break;
        case 4: CALL("fmi2GetStringStatus", fmi2GetStringStatus(c, kind, &ss)); break;
        default: CALL("fmi2CancelStep", fmi2CancelStep(c)); break;
        }
        break;
    }
    default: { /* doStep, mostly plausible: the driver's time and 1..3 samples of its Ts guess */
        double t = s->t, h = s->Ts * (double)(1 + pick(3));
        if (chance(15)) t = chance(50) ? any_real() : t + 0.006;
        if (chance(15)) h = chance(50) ? any_real() : h * 1.5;
        if (!(h <= 0.05) || !(s->Ts >= 0.001)) h = chance(50) ? 0.006 : -1.0; /* keep each step short */
        long before = n_messages;
        current = "fmi2DoStep";
        fmi2Status st = fmi2DoStep(c, t, h, chance(50));
        check(st, before);
        if (st == fmi2OK) { s->t = t + h; n_steps++; }
        break;
    }
    }
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: %s SEED NCALLS\n", argv[0]); return 2; }
    rng = strtoull(argv[1], NULL, 10) * 0x9E3779B97F4A7C15ull + 1u;
    const long ncalls = strtol(argv[2], NULL, 10);
    while (n_calls < ncalls) one_call();
    for (int i = 0; i < N_SLOTS; i++)
        if (slots[i].c) { drop_states(&slots[i]); fmi2FreeInstance(slots[i].c); slots[i].c = NULL; }
    printf("calls=%ld ok=%ld warning=%ld discard=%ld error=%ld steps=%ld messages=%ld violations=%ld\n", n_calls,
           by_status[0], by_status[1], by_status[2], by_status[3], n_steps, n_messages, violations);
    return violations ? 1 : 0;
}
