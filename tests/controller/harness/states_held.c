/* FMU states an instance hands out and the host never frees: fmi2FreeInstance / fmi3FreeInstance
   frees them (run under AddressSanitizer's leak check and valgrind by
   tests/controller/test_robustness_native.py). Compiled with -DFMI_VERSION=2 (with
   fmi2Functions.c) or -DFMI_VERSION=3 (with fmi3Functions.c) and the model sources.

   Usage: states_held N      per cycle (3 cycles): two instances; instance a initialised and
   stepped, N states got from it (every third freed again, one serialized and deserialized into a
   new state and over an old one); every use of a's state through instance b refused with a
   message (set, free, overwrite, size, serialize), a's state still valid in a after that; b filled
   up to INSTANCE_MAX_STATES, the next get refused naming the limit, one freed, one more got; both
   instances freed with all their states held.
   stdout: "cycles=3 held=H cross_refused=C limit=L failures=F"; exit code 1 if F > 0.
   With -DLEAK_ON_PURPOSE the instances of the last cycle are not freed (the leak check must see
   it). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"
#include "variables.h"

#if FMI_VERSION == 3
#include "fmi3Functions.h"
typedef fmi3Instance Inst;
typedef fmi3FMUState State;
#define OK fmi3OK
#else
#include "fmi2Functions.h"
typedef fmi2Component Inst;
typedef fmi2FMUstate State;
#define OK fmi2OK
#endif

static int failures;
static long messages;
static char last[512];

static void failed(const char *what) {
    failures++;
    fprintf(stderr, "failed: %s\n", what);
}

#define MUST(call)                  \
    do {                            \
        if ((int)(call) != OK)      \
            failed(#call);          \
    } while (0)

/* The call must fail with a log message that contains `words`. */
#define REFUSED(call, words)                                              \
    do {                                                                  \
        const long before_ = messages;                                    \
        if ((int)(call) == OK || messages == before_ || !strstr(last, words)) \
            failed(#call);                                                \
    } while (0)

#if FMI_VERSION == 3
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    (void)status;
    (void)category;
    messages++;
    snprintf(last, sizeof last, "%s", message);
}

static Inst make(const char *name) {
    return fmi3InstantiateCoSimulation(name, INSTANTIATION_TOKEN_FMI3, NULL, fmi3False, fmi3False,
                                       fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
}
static int init(Inst c) {
    return fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK &&
           fmi3ExitInitializationMode(c) <= fmi3Warning;
}
static int step(Inst c, double t) {
    return fmi3DoStep(c, t, 0.006, fmi3True, NULL, NULL, NULL, NULL);
}
#define GET fmi3GetFMUState
#define SET fmi3SetFMUState
#define FREE fmi3FreeFMUState
#define SIZE fmi3SerializedFMUStateSize
#define SERIALIZE fmi3SerializeFMUState
#define DESERIALIZE fmi3DeserializeFMUState
#define FREE_INSTANCE fmi3FreeInstance
#else
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    messages++;
    snprintf(last, sizeof last, "%s", message);
}

static const fmi2CallbackFunctions callbacks = { logger, calloc, free, NULL, NULL };

static Inst make(const char *name) {
    return fmi2Instantiate(name, fmi2CoSimulation, INSTANTIATION_TOKEN, NULL, &callbacks, fmi2False,
                           fmi2False);
}
static int init(Inst c) {
    return fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK &&
           fmi2EnterInitializationMode(c) == fmi2OK && fmi2ExitInitializationMode(c) <= fmi2Warning;
}
static int step(Inst c, double t) {
    return fmi2DoStep(c, t, 0.006, fmi2True);
}
#define GET fmi2GetFMUstate
#define SET fmi2SetFMUstate
#define FREE fmi2FreeFMUstate
#define SIZE fmi2SerializedFMUstateSize
#define SERIALIZE fmi2SerializeFMUstate
#define DESERIALIZE fmi2DeSerializeFMUstate
#define FREE_INSTANCE fmi2FreeInstance
#endif

#define MAX_N 512

static State states[MAX_N];
static State full[INSTANCE_MAX_STATES + 1];
static long held, cross_refused, limit;

/* Instance a: n states, some freed again, one through serialization; returns the one kept for
   the checks through b. */
static State fill(Inst a, long n) {
    for (long i = 0; i < n; i++) {
        states[i] = NULL;
        MUST(GET(a, &states[i]));
        MUST(step(a, 0.006 * (double)(10 + i)));
    }
    size_t size = 0;
    MUST(SIZE(a, states[0], &size));
    unsigned char *buf = (unsigned char *)malloc(size ? size : 1);
    if (!buf)
        exit(1);
    MUST(SERIALIZE(a, states[0], (void *)buf, size));
    State copy = NULL;
    MUST(DESERIALIZE(a, (const void *)buf, size, &copy));       /* a new one, held */
    MUST(DESERIALIZE(a, (const void *)buf, size, &states[1]));  /* over an old one */
    free(buf);
    for (long i = 2; i < n; i += 3)
        MUST(FREE(a, &states[i]));
    for (long i = 0; i < n; i++)
        held += states[i] != NULL;
    return copy;
}

/* Every use of a's state through b is refused; a's state is unharmed. */
static void cross(Inst a, Inst b, State s) {
    const char *words = "not an FMU state of this instance";
    State alias = s;
    size_t size = 0;
    unsigned char buf[64];
    REFUSED(SET(b, s), words);
    REFUSED(FREE(b, &alias), words);
    if (alias != s)
        failed("a refused free cleared the host's pointer");
    REFUSED(GET(b, &alias), words);
    REFUSED(SIZE(b, s, &size), words);
    REFUSED(SERIALIZE(b, s, (void *)buf, sizeof buf), words);
    cross_refused += 5;
    MUST(SET(a, s));
}

/* b up to the limit; the next state is refused naming it; after one free there is room again. */
static void up_to_the_limit(Inst b) {
    long n = 0;
    while (n <= INSTANCE_MAX_STATES) {
        full[n] = NULL;
        const long before = messages;
        if ((int)GET(b, &full[n]) != OK) {
            if (messages == before || !strstr(last, "the most it keeps"))
                failed("the refused state at the limit has no message naming it");
            break;
        }
        n++;
    }
    if (n != INSTANCE_MAX_STATES)
        failed("the instance did not hold exactly INSTANCE_MAX_STATES states");
    limit = n;
    MUST(FREE(b, &full[0]));
    MUST(GET(b, &full[0]));
}

int main(int argc, char **argv) {
    const long n = argc > 1 ? strtol(argv[1], NULL, 10) : 64;
    if (n < 3 || n > MAX_N) {
        fprintf(stderr, "usage: states_held N (3 .. %d)\n", MAX_N);
        return 2;
    }
    for (int cycle = 0; cycle < 3; cycle++) {
        Inst a = make("a"), b = make("b");
        if (!a || !b || !init(a)) {
            fprintf(stderr, "instantiation or initialization failed\n");
            return 1;
        }
        for (int k = 0; k < 10; k++)
            MUST(step(a, 0.006 * k));
        State kept = fill(a, n);
        cross(a, b, kept);
        up_to_the_limit(b);
#ifdef LEAK_ON_PURPOSE
        if (cycle == 2)
            a = b = NULL; /* negative control of the test: the leak check must report them */
#endif
        FREE_INSTANCE(a); /* with about 2n/3 states held */
        FREE_INSTANCE(b); /* with INSTANCE_MAX_STATES held */
        /* the host forgets its pointers (as a host that drops them would): a state the instance
           did not free is then unreachable, and the leak check reports it */
        memset(states, 0, sizeof states);
        memset(full, 0, sizeof full);
    }
    printf("cycles=3 held=%ld cross_refused=%ld limit=%ld failures=%d\n", held, cross_refused,
           limit, failures);
    return failures ? 1 : 0;
}
