/* A minimal C host of the controller FMU's binary, as the FMU Compliance Checker or any plain C
   importer loads it: dlopen(RTLD_NOW | RTLD_LOCAL) in a process that is linked with the C
   library only (no libm: built without -lm and using no maths function), so every symbol the
   binary needs must come from the libraries it names itself (readelf -d: NEEDED).
   tests/system/test_other_tools_source_build.py builds and runs it.

   Usage: dlopen_host LIBRARY FMI_VERSION TOKEN VR_TAU1 VR_TAU2 STEPS
   stdout, one line each:
     libm_before=0|1      libm.so.6 was already loaded before the dlopen (RTLD_NOLOAD probe)
     dlopen_error MESSAGE (and exit code 3) when the binary cannot be loaded
     libm_after=0|1       libm.so.6 is loaded after it (brought in by the binary's NEEDED)
     libm_end=0|1         libm.so.6 is loaded after the FMI calls (a binary not linked with
                          libm loads it at instantiation: maths/libm.h)
     mxcsr_changed=0|1    loading it changed the SSE control word (x86: flush-to-zero and
                          denormals-are-zero set by a crtfastmath.o constructor); -1 elsewhere
     ok steps=N tau1=T1 tau2=T2 (%.17g) after instantiate, initialize, N doSteps of 6 ms
                          with zero inputs, getReal/getFloat64 of the torques, free
   exit code 0, or 1 (usage), 2 (a missing FMI function), 3 (dlopen), 4 (an FMI call failed). */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#if defined(__x86_64__) || defined(__i386__)
#include <xmmintrin.h>
#define HAVE_MXCSR 1
#else
#define HAVE_MXCSR 0
#endif

static void *lib;

static void *sym(const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        printf("missing %s\n", name);
        exit(2);
    }
    return f;
}

#define FAIL(what)                       \
    do {                                 \
        printf("failed %s\n", what);     \
        return 4;                        \
    } while (0)

static void logger2(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                 fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)name;
    fprintf(stderr, "[%d] %s: %s\n", (int)status, category, message);
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                 fmi3String message) {
    (void)env;
    fprintf(stderr, "[%d] %s: %s\n", (int)status, category, message);
}

static int run2(const char *token, const fmi2ValueReference vr[2], long steps, double tau[2]) {
    const fmi2CallbackFunctions cb = { logger2, calloc, free, NULL, NULL };
    fmi2InstantiateTYPE *inst = (fmi2InstantiateTYPE *)sym("fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)sym("fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)sym("fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_ =
        (fmi2ExitInitializationModeTYPE *)sym("fmi2ExitInitializationMode");
    fmi2DoStepTYPE *step = (fmi2DoStepTYPE *)sym("fmi2DoStep");
    fmi2GetRealTYPE *get = (fmi2GetRealTYPE *)sym("fmi2GetReal");
    fmi2FreeInstanceTYPE *release = (fmi2FreeInstanceTYPE *)sym("fmi2FreeInstance");
    fmi2Component c = inst("host", fmi2CoSimulation, token, NULL, &cb, fmi2False, fmi2False);
    if (!c)
        FAIL("fmi2Instantiate");
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK || enter(c) != fmi2OK ||
        exit_(c) > fmi2Warning)
        FAIL("initialization");
    for (long k = 0; k < steps; k++) {
        if (step(c, 0.006 * (double)k, 0.006, fmi2True) != fmi2OK)
            FAIL("fmi2DoStep");
    }
    if (get(c, vr, 2, tau) != fmi2OK)
        FAIL("fmi2GetReal");
    release(c);
    return 0;
}

static int run3(const char *token, const fmi3ValueReference vr[2], long steps, double tau[2]) {
    fmi3InstantiateCoSimulationTYPE *inst =
        (fmi3InstantiateCoSimulationTYPE *)sym("fmi3InstantiateCoSimulation");
    fmi3EnterInitializationModeTYPE *enter =
        (fmi3EnterInitializationModeTYPE *)sym("fmi3EnterInitializationMode");
    fmi3ExitInitializationModeTYPE *exit_ =
        (fmi3ExitInitializationModeTYPE *)sym("fmi3ExitInitializationMode");
    fmi3DoStepTYPE *step = (fmi3DoStepTYPE *)sym("fmi3DoStep");
    fmi3GetFloat64TYPE *get = (fmi3GetFloat64TYPE *)sym("fmi3GetFloat64");
    fmi3FreeInstanceTYPE *release = (fmi3FreeInstanceTYPE *)sym("fmi3FreeInstance");
    fmi3Instance c = inst("host", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0,
                          NULL, logger3, NULL);
    if (!c)
        FAIL("fmi3InstantiateCoSimulation");
    if (enter(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK || exit_(c) > fmi3Warning)
        FAIL("initialization");
    for (long k = 0; k < steps; k++) {
        fmi3Boolean event, terminate, early;
        fmi3Float64 last;
        if (step(c, 0.006 * (double)k, 0.006, fmi3True, &event, &terminate, &early, &last) !=
            fmi3OK)
            FAIL("fmi3DoStep");
    }
    if (get(c, vr, 2, tau, 2) != fmi3OK)
        FAIL("fmi3GetFloat64");
    release(c);
    return 0;
}

static unsigned int control_word(void) {
#if HAVE_MXCSR
    return _mm_getcsr();
#else
    return 0u;
#endif
}

int main(int argc, char **argv) {
    if (argc != 7) {
        fprintf(stderr, "usage: dlopen_host LIBRARY FMI_VERSION TOKEN VR_TAU1 VR_TAU2 STEPS\n");
        return 1;
    }
    const int version = atoi(argv[2]);
    const unsigned int vr[2] = { (unsigned int)strtoul(argv[4], NULL, 10),
                                 (unsigned int)strtoul(argv[5], NULL, 10) };
    const long steps = strtol(argv[6], NULL, 10);
    printf("libm_before=%d\n", dlopen("libm.so.6", RTLD_NOW | RTLD_NOLOAD) != NULL);
    const unsigned int csr = control_word();
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        printf("dlopen_error %s\n", dlerror());
        return 3;
    }
    printf("libm_after=%d\n", dlopen("libm.so.6", RTLD_NOW | RTLD_NOLOAD) != NULL);
    printf("mxcsr_changed=%d\n", HAVE_MXCSR ? control_word() != csr : -1);
    double tau[2] = { 0.0, 0.0 };
    const int rc = version == 3 ? run3(argv[3], vr, steps, tau) : run2(argv[3], vr, steps, tau);
    printf("libm_end=%d\n", dlopen("libm.so.6", RTLD_NOW | RTLD_NOLOAD) != NULL);
    if (rc == 0)
        printf("ok steps=%ld tau1=%.17g tau2=%.17g\n", steps, tau[0], tau[1]);
    return rc;
}
