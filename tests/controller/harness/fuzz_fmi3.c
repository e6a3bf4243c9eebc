/* Random FMI 3.0 co-simulation API call sequences against the controller FMU, linked statically with
   the model sources and fmi3Functions.c; the FMI 3 counterpart of fuzz_fmi2.c (same checks, same
   output line). Besides the step-mode API it calls the functions this FMU has no use for (event
   mode, clocks, Model Exchange), which must refuse cleanly.
   Usage: fuzz_fmi3 SEED NCALLS */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "variables.h"

#define N_SLOTS 4
#define N_STATES 4

typedef struct {
    fmi3Instance c;
    fmi3FMUState states[N_STATES];
    double t, Ts;
    int phase; /* the driver's guess: 0 instantiated, 1 initialization, 2 step mode, 3 terminated/unknown */
} Slot;

static Slot slots[N_SLOTS];
static uint64_t rng;
static long n_messages, violations, n_calls, n_steps, by_status[5];
static const char *current = "";

static uint64_t next(void) { rng ^= rng >> 12; rng ^= rng << 25; rng ^= rng >> 27; return rng * 2685821657736338717ull; }
static unsigned pick(unsigned n) { return (unsigned)(next() % n); }
static int chance(unsigned percent) { return pick(100) < percent; }
static double uniform(double lo, double hi) { return lo + (hi - lo) * (double)(next() >> 11) / 9007199254740992.0; }

static void violation(const char *what) {
    violations++;
    if (violations <= 20) fprintf(stderr, "violation in call %ld (%s): %s\n", n_calls, current, what);
}

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    static const char *cats[] = { "logEvents", "logStatusWarning", "logStatusError", "logAll" };
    int known = 0;
    n_messages++;
    for (int i = 0; i < 4; i++) if (category && strcmp(category, cats[i]) == 0) known = 1;
    if (!known) violation("undeclared log category");
    if (!message || !*message) violation("empty log message");
    else if (strchr(message, '%')) violation("unformatted '%' in log message");
    if ((int)status < fmi3OK || status > fmi3Fatal) violation("bad status in logger");
}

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
    return chance(5) ? NAN : v[pick(sizeof v / sizeof v[0])];
}

static int32_t any_int(void) {
    static const int32_t edge[] = { 0, 1, 2, 3, -1, 4, 5, 10, 1000, 2000, 2147483647, -2147483647 - 1 };
    return chance(70) ? edge[pick(sizeof edge / sizeof edge[0])] : (int32_t)pick(60) - 10;
}

static fmi3ValueReference any_vr(void) {
    switch (pick(10)) {
    case 0: return 0u; /* time */
    case 1: return 4294967295u;
    case 2: return VR_COUNT + pick(5);
    case 3: case 4: return vr_theta1_m + pick(4);
    default: return 1u + pick(VR_COUNT - 1);
    }
}

/* Before freeing an instance: its states freed by the host or, as often, left to the instance
   (freeInstance frees them); either way the host forgets them. */
static void drop_states(Slot *s) {
    const int free_them = chance(50);
    for (int i = 0; i < N_STATES; i++) {
        if (s->states[i] && free_them) fmi3FreeFMUState(s->c, &s->states[i]);
        s->states[i] = NULL;
    }
}

/* An FMU state of any live instance, or NULL; *owner gets its slot. Another instance's state is
   refused by every function but never harmed (each state belongs to the instance that made it). */
static fmi3FMUState state_of_any(Slot **owner) {
    *owner = NULL;
    for (int tries = 0; tries < 4; tries++) {
        Slot *s = &slots[pick(N_SLOTS)];
        if (s->c) { fmi3FMUState st = s->states[pick(N_STATES)]; if (st) { *owner = s; return st; } }
    }
    return NULL;
}

static fmi3FMUState any_state(void) {
    Slot *owner;
    return state_of_any(&owner);
}

static void check(fmi3Status status, long before) {
    if ((int)status < fmi3OK || status > fmi3Fatal) { violation("status out of range"); return; }
    by_status[status]++;
    if (status != fmi3OK && n_messages == before) violation("non-OK status without a log message");
}

#define CALL(name, expr) do { current = name; long before_ = n_messages; fmi3Status st_ = (expr); check(st_, before_); } while (0)

static void instantiate(Slot *s) {
    static const char *names[] = { "ctl", "a", "", NULL };
    const char *name = chance(90) ? "ctl" : names[pick(4)];
    const char *token = chance(90) ? INSTANTIATION_TOKEN_FMI3 : (chance(50) ? INSTANTIATION_TOKEN : NULL);
    const int with_logger = chance(95), event_mode = chance(3);
    const fmi3ValueReference req[1] = { vr_tau1 };
    const size_t n_req = chance(3) ? 1 : 0;
    long before = n_messages;
    current = "fmi3Instantiate*";
    if (chance(3)) {
        fmi3Instance me = chance(50) ? fmi3InstantiateModelExchange(name, token, NULL, fmi3False, fmi3False, NULL, log_message)
                                     : fmi3InstantiateScheduledExecution(name, token, NULL, fmi3False, fmi3False, NULL, log_message, NULL, NULL, NULL);
        if (me) violation("Model Exchange / Scheduled Execution instance created");
        if (n_messages == before) violation("refused instantiation without a log message");
        return;
    }
    s->c = fmi3InstantiateCoSimulation(name, token, NULL, fmi3False, chance(50), event_mode, chance(50), req, n_req, NULL,
                                       with_logger ? log_message : NULL, NULL);
    const int valid = name && *name && token && strcmp(token, INSTANTIATION_TOKEN_FMI3) == 0 && !event_mode && !n_req;
    if (!s->c && with_logger && n_messages == before) violation("instantiate failed without a log message");
    if (s->c && !valid) violation("instantiate accepted bad arguments");
    if (s->c && !with_logger) { fmi3FreeInstance(s->c); s->c = NULL; } /* keep only instances whose statuses can be checked */
    s->t = 0.0; s->Ts = 0.006; s->phase = 0;
}

static unsigned protocol_op(const Slot *s) {
    switch (s->phase) {
    case 0: return chance(60) ? 2 : 12;
    case 1: return chance(60) ? 4 : 12;
    case 2: return chance(70) ? 99 : (chance(50) ? 12 : 8);
    default: return 7;
    }
}

static void one_call(void) {
    Slot *s = &slots[pick(N_SLOTS)];
    if (!s->c) { instantiate(s); n_calls++; return; }
    fmi3Instance c = s->c;
    fmi3ValueReference vr[4];
    double r[4];
    int32_t iv[4];
    fmi3Boolean bv[4];
    const size_t n = pick(5);
    const int null_arrays = chance(3);
    const size_t nv = chance(90) ? n : (size_t)pick(5); /* nValues, sometimes wrong */
    for (size_t i = 0; i < n; i++) vr[i] = any_vr();
    n_calls++;
    const int follow = chance(50);
    const unsigned op = follow ? protocol_op(s) : pick(24);
    switch (op) {
    case 0:
        if (chance(20)) { current = "fmi3FreeInstance"; drop_states(s); fmi3FreeInstance(c); s->c = NULL; }
        break;
    case 1: {
        static const char *cats[] = { "logEvents", "logStatusWarning", "logStatusError", "logAll", "bogus", NULL };
        const char *list[3] = { cats[pick(6)], cats[pick(6)], cats[pick(6)] };
        CALL("fmi3SetDebugLogging", fmi3SetDebugLogging(c, chance(50), pick(4), chance(95) ? list : NULL));
        break;
    }
    case 2: {
        const double t0 = chance(80) ? 0.0 : (chance(50) ? 1.5 : any_real());
        long before = n_messages;
        current = "fmi3EnterInitializationMode";
        fmi3Status st = fmi3EnterInitializationMode(c, chance(50), any_real(), t0, chance(50), any_real());
        check(st, before);
        if (st == fmi3OK) { s->t = t0; s->phase = 1; }
        break;
    }
    case 3: case 4: {
        long before = n_messages;
        current = "fmi3ExitInitializationMode";
        fmi3Status st = fmi3ExitInitializationMode(c);
        check(st, before);
        if (st <= fmi3Warning) s->phase = 2;
        else if (follow && chance(30)) s->phase = 3;
        break;
    }
    case 5: {
        long before = n_messages;
        current = "fmi3Terminate";
        fmi3Status st = fmi3Terminate(c);
        check(st, before);
        if (st == fmi3OK) s->phase = 3;
        break;
    }
    case 6: /* functions that are never allowed in this FMU */
        switch (pick(8)) {
        case 0: CALL("fmi3EnterEventMode", fmi3EnterEventMode(c)); break;
        case 1: CALL("fmi3EnterStepMode", fmi3EnterStepMode(c)); break;
        case 2: CALL("fmi3EnterConfigurationMode", fmi3EnterConfigurationMode(c)); break;
        case 3: CALL("fmi3EvaluateDiscreteStates", fmi3EvaluateDiscreteStates(c)); break;
        case 4: CALL("fmi3SetTime", fmi3SetTime(c, any_real())); break;
        case 5: { size_t k; CALL("fmi3GetNumberOfContinuousStates", fmi3GetNumberOfContinuousStates(c, &k)); break; }
        case 6: CALL("fmi3ActivateModelPartition", fmi3ActivateModelPartition(c, any_vr(), any_real())); break;
        default: {
            fmi3Boolean a, b, d, e, f;
            double t;
            CALL("fmi3UpdateDiscreteStates", fmi3UpdateDiscreteStates(c, &a, &b, &d, &e, &f, &t));
            break;
        }
        }
        break;
    case 7:
        if (follow || chance(30)) {
            long before = n_messages;
            current = "fmi3Reset";
            fmi3Status st = fmi3Reset(c);
            check(st, before);
            if (st == fmi3OK) { s->t = 0.0; s->Ts = 0.006; s->phase = 0; }
        }
        break;
    case 8: {
        if (follow) { vr[0] = vr_tau1; vr[1] = vr_tau2; }
        const size_t m = follow ? 2 : n, mv = follow ? 2 : nv;
        long before = n_messages;
        current = "fmi3GetFloat64";
        fmi3Status st = fmi3GetFloat64(c, null_arrays ? NULL : vr, m, null_arrays ? NULL : r, mv);
        check(st, before);
        for (size_t i = 0; i < m && st == fmi3OK && !null_arrays; i++)
            if ((vr[i] == vr_tau1 || vr[i] == vr_tau2) && !isfinite(r[i])) violation("non-finite torque output");
        break;
    }
    case 9: CALL("fmi3GetInt32", fmi3GetInt32(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : iv, nv)); break;
    case 10: CALL("fmi3GetBoolean", fmi3GetBoolean(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : bv, nv)); break;
    case 11: {
        fmi3String sv[4];
        fmi3UInt64 u64[4];
        switch (pick(3)) {
        case 0: CALL("fmi3GetString", fmi3GetString(c, vr, n, sv, nv)); break;
        case 1: CALL("fmi3GetUInt64", fmi3GetUInt64(c, vr, n, u64, nv)); break;
        default: CALL("fmi3SetFloat32", fmi3SetFloat32(c, vr, n, (const fmi3Float32 *)r, nv)); break;
        }
        break;
    }
    case 12: case 13: case 14: {
        if (follow && s->phase == 2)
            for (size_t i = 0; i < n; i++) { vr[i] = vr_theta1_m + pick(4); r[i] = chance(90) ? uniform(-2.0, 2.0) : any_real(); }
        else
            for (size_t i = 0; i < n; i++) r[i] = vr[i] == vr_Ts ? ts_value() : any_real();
        long before = n_messages;
        current = "fmi3SetFloat64";
        fmi3Status st = fmi3SetFloat64(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : r, follow ? n : nv);
        check(st, before);
        for (size_t i = 0; i < n && !null_arrays; i++) if (vr[i] == vr_Ts && st == fmi3OK) s->Ts = r[i];
        break;
    }
    case 15:
        for (size_t i = 0; i < n; i++) iv[i] = any_int();
        CALL("fmi3SetInt32", fmi3SetInt32(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : iv, nv));
        break;
    case 16:
        for (size_t i = 0; i < n; i++) bv[i] = chance(50);
        CALL("fmi3SetBoolean", fmi3SetBoolean(c, null_arrays ? NULL : vr, n, null_arrays ? NULL : bv, nv));
        break;
    case 17: {
        const int i = (int)pick(N_STATES);
        CALL("fmi3GetFMUState", fmi3GetFMUState(c, chance(97) ? &s->states[i] : NULL));
        break;
    }
    case 18: {
        long before = n_messages;
        current = "fmi3SetFMUState";
        fmi3Status st = fmi3SetFMUState(c, any_state());
        check(st, before);
        if (st == fmi3OK) { s->t = NAN; s->phase = 3; }
        break;
    }
    case 19: {
        const int i = (int)pick(N_STATES);
        Slot *owner;
        fmi3FMUState other = state_of_any(&owner);
        if (chance(20) && owner && owner != s) {
            long before = n_messages;
            current = "fmi3FreeFMUState";
            fmi3Status st = fmi3FreeFMUState(c, &other);
            check(st, before);
            if (st == fmi3OK || !other) violation("freed another instance's FMU state");
            break;
        }
        CALL("fmi3FreeFMUState", fmi3FreeFMUState(c, chance(97) ? &s->states[i] : NULL));
        break;
    }
    case 20: {
        fmi3FMUState st = s->states[pick(N_STATES)];
        size_t size = 0;
        CALL("fmi3SerializedFMUStateSize", fmi3SerializedFMUStateSize(c, st, chance(97) ? &size : NULL));
        if (!size) break;
        const size_t cap = size + 16;
        fmi3Byte *buf = (fmi3Byte *)calloc(1, cap);
        if (!buf) break;
        const size_t use = chance(80) ? size : (chance(50) ? size - 1 - pick((unsigned)size - 1) : cap);
        CALL("fmi3SerializeFMUState", fmi3SerializeFMUState(c, st, chance(97) ? buf : NULL, use));
        if (chance(20)) buf[pick(8)] ^= (fmi3Byte)(1u << pick(8));
        if (chance(30)) buf[8 + pick((unsigned)size - 8)] ^= (fmi3Byte)(1u << pick(8)); /* a field */
        const int i = (int)pick(N_STATES);
        const size_t dsize = chance(85) ? size : (size_t)pick((unsigned)cap + 1);
        CALL("fmi3DeserializeFMUState", fmi3DeserializeFMUState(c, chance(97) ? buf : NULL, dsize, chance(97) ? &s->states[i] : NULL));
        free(buf);
        break;
    }
    case 21: {
        size_t nd;
        if (chance(50)) CALL("fmi3GetDirectionalDerivative", fmi3GetDirectionalDerivative(c, vr, n, vr, n, r, n, r, n));
        else CALL("fmi3GetNumberOfVariableDependencies", fmi3GetNumberOfVariableDependencies(c, any_vr(), &nd));
        break;
    }
    case 22:
        for (size_t i = 0; i < n; i++) iv[i] = any_int();
        CALL("fmi3GetOutputDerivatives", fmi3GetOutputDerivatives(c, vr, n, iv, r, nv));
        break;
    default: {
        double t = s->t, h = s->Ts * (double)(1 + pick(3));
        if (chance(15)) t = chance(50) ? any_real() : t + 0.006;
        if (chance(15)) h = chance(50) ? any_real() : h * 1.5;
        if (!(h <= 0.05) || !(s->Ts >= 0.001)) h = chance(50) ? 0.006 : -1.0;
        fmi3Boolean ev = 1, term = 1, early = 1;
        double last = NAN;
        long before = n_messages;
        current = "fmi3DoStep";
        fmi3Status st = fmi3DoStep(c, t, h, chance(50), &ev, &term, &early, &last);
        check(st, before);
        if (st == fmi3OK) {
            if (ev || term || early) violation("doStep reported an event, termination or early return");
            if (!(fabs(last - (t + h)) <= 1e-9 * fmax(1.0, fabs(t + h)))) violation("lastSuccessfulTime is not t + h");
            s->t = t + h;
            n_steps++;
        }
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
        if (slots[i].c) { drop_states(&slots[i]); fmi3FreeInstance(slots[i].c); slots[i].c = NULL; }
    printf("calls=%ld ok=%ld warning=%ld discard=%ld error=%ld steps=%ld messages=%ld violations=%ld\n", n_calls,
           by_status[0], by_status[1], by_status[2], by_status[3], n_steps, n_messages, violations);
    return violations ? 1 : 0;
}
