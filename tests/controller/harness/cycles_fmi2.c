/* N full life cycles of a controller FMU instance through the FMI 2.0 API, for a leak check under
   valgrind (tests/controller/test_robustness_native.py): instantiate, set up, initialise (the FMU plans the
   throw), 60 samples with inputs, FMU state get/serialize/deserialize/set/free, three more FMU
   states that are never freed by the host (fmi2FreeInstance must free them), terminate, reset,
   an error path (a refused parameter and a failed exitInitializationMode), free. Linked statically
   with the model sources and fmi2Functions.c.
   Usage: cycles_fmi2 N        exit code 1 if any call that must succeed did not.
   With -DLEAK_ON_PURPOSE the last instance is not freed (to show that the check sees leaks). */
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"
#include "variables.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category, fmi2String message, ...) {
    (void)env; (void)name; (void)status; (void)category; (void)message;
}

static const fmi2CallbackFunctions callbacks = { logger, calloc, free, NULL, NULL };
static int failures;

#define MUST(call) do { if ((call) > fmi2Warning) { failures++; fprintf(stderr, "failed: %s\n", #call); } } while (0)
#define MUST_FAIL(call) do { if ((call) <= fmi2Warning) { failures++; fprintf(stderr, "did not fail: %s\n", #call); } } while (0)

int main(int argc, char **argv) {
    const long n = argc > 1 ? strtol(argv[1], NULL, 10) : 1000;
    const fmi2ValueReference vin[4] = { vr_theta1_m, vr_theta2_m, vr_omega1_m, vr_omega2_m };
    const fmi2ValueReference vout[2] = { vr_tau1, vr_tau2 }, vts = vr_Ts, vlen = vr_l1;
    for (long i = 0; i < n; i++) {
        fmi2Component c = fmi2Instantiate("cycle", fmi2CoSimulation, INSTANTIATION_TOKEN, NULL, &callbacks, fmi2False, (fmi2Boolean)(i & 1));
        if (!c) { fprintf(stderr, "instantiate failed\n"); return 1; }
        double u[4] = { 0.0, 0.0, 0.0, 0.0 }, tau[2];
        const double bad = -1.0, tiny = 0.01;
        MUST_FAIL(fmi2SetReal(c, &vts, 1, &bad));
        MUST(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        MUST(fmi2EnterInitializationMode(c));
        MUST(fmi2SetReal(c, &vlen, 1, &tiny));                   /* release point out of reach ... */
        MUST_FAIL(fmi2ExitInitializationMode(c));
        MUST(fmi2Reset(c));                                        /* ... so start over */
        MUST(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        MUST(fmi2EnterInitializationMode(c));
        MUST(fmi2ExitInitializationMode(c));
        fmi2FMUstate st = NULL, st2 = NULL, kept[3] = { NULL, NULL, NULL };
        for (int k = 0; k < 60; k++) {
            u[0] = 0.001 * k; u[1] = -0.0005 * k; u[2] = 0.1; u[3] = -0.05;
            MUST(fmi2SetReal(c, vin, 4, u));
            MUST(fmi2DoStep(c, 0.006 * k, 0.006, fmi2True));
            MUST(fmi2GetReal(c, vout, 2, tau));
            if (k == 30) MUST(fmi2GetFMUstate(c, &st));
            if (k % 20 == 10) MUST(fmi2GetFMUstate(c, &kept[k / 20])); /* left to FreeInstance */
        }
        size_t size = 0;
        MUST(fmi2SerializedFMUstateSize(c, st, &size));
        fmi2Byte *buf = (fmi2Byte *)malloc(size);
        if (!buf) return 1;
        MUST(fmi2SerializeFMUstate(c, st, buf, size));
        MUST(fmi2DeSerializeFMUstate(c, buf, size, &st2));
        MUST_FAIL(fmi2DeSerializeFMUstate(c, buf, size - 1, &st2));
        MUST(fmi2SetFMUstate(c, st2));
        MUST(fmi2DoStep(c, 0.006 * 31, 0.006, fmi2True));
        free(buf);
        MUST(fmi2FreeFMUstate(c, &st));
        MUST(fmi2FreeFMUstate(c, &st2));
        MUST(fmi2Terminate(c));
        MUST_FAIL(fmi2DoStep(c, 0.0, 0.006, fmi2True));          /* illegal call sequence */
#ifdef LEAK_ON_PURPOSE
        if (i == n - 1) continue; /* negative control of the test: valgrind must report this */
#endif
        fmi2FreeInstance(c);
    }
    printf("cycles=%ld failures=%d\n", n, failures);
    return failures ? 1 : 0;
}
