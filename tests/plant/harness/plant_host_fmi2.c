/* A plain C host of an FMI 2.0 co-simulation FMU, as a C tool (fmusim, the FMU Compliance Checker,
   a libcosim or Ecos C program) loads one: dlopen(RTLD_NOW | RTLD_LOCAL) of the FMU's binary, then
   fmi2Instantiate, fmi2SetupExperiment, fmi2EnterInitializationMode, the parameters,
   fmi2ExitInitializationMode, a loop of fmi2SetReal/SetBoolean + fmi2DoStep + fmi2GetReal/GetInteger,
   fmi2Terminate, fmi2FreeInstance. No Python in the process, nothing linked but libc and libdl.
   tests/plant/test_plant_fmu_c_host.py runs it on ThrowingArm.fmu.

   Usage: plant_host_fmi2 KEY=VALUE...
     dir=PATH        the unzipped FMU (binaries/linux64/<id>.so, resources/)
     id=NAME         its model identifier
     guid=TEXT       its guid
     step=H          communication step size (s)
     real_in=VR,...  value references set with fmi2SetReal before each step (read from stdin)
     bool_in=VR,...  value references set with fmi2SetBoolean before each step (stdin, 0 or 1)
     real_out=VR,... value references read with fmi2GetReal after each step
     int_out=VR,...  value references read with fmi2GetInteger after each step
     real=VR:VALUE   a Real parameter set in initialization mode (repeatable)
     int=VR:VALUE    an Integer parameter likewise
   stdin: one line per step with the real_in values, then the bool_in values.
   stdout: "step K T out..." per step (%.17g), "status CALL S" for every call that did not return
   fmi2OK, and "done" at the end; stderr: the FMU's log, "log STATUS CATEGORY: MESSAGE".
   Exit code: 0 all calls fmi2OK, 2 usage, 3 the binary does not load, 4 fmi2Instantiate returned
   NULL, 5 a call returned a status other than fmi2OK (it stops there, frees the instance). */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAX_VR 64

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)name;
    char text[8192];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    fprintf(stderr, "log %d %s: %s\n", (int)status, category ? category : "", text);
    fflush(stderr);
}

static size_t parse_vrs(const char *list, fmi2ValueReference *out) {
    size_t n = 0;
    const char *p = list;
    while (p && *p && n < MAX_VR) {
        char *end;
        out[n++] = (fmi2ValueReference)strtoul(p, &end, 10);
        p = (*end == ',') ? end + 1 : NULL;
    }
    return n;
}

static void *need(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(3);
    }
    return f;
}

int main(int argc, char **argv) {
    const char *dir = NULL, *id = NULL, *guid = "";
    double step = 0.006;
    long n_steps = 0;
    fmi2ValueReference rin[MAX_VR], bin[MAX_VR], rout[MAX_VR], iout[MAX_VR];
    size_t nrin = 0, nbin = 0, nrout = 0, niout = 0;
    fmi2ValueReference rpar[MAX_VR], ipar[MAX_VR];
    fmi2Real rpar_v[MAX_VR];
    fmi2Integer ipar_v[MAX_VR];
    size_t nrpar = 0, nipar = 0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (!strncmp(a, "dir=", 4)) dir = a + 4;
        else if (!strncmp(a, "id=", 3)) id = a + 3;
        else if (!strncmp(a, "guid=", 5)) guid = a + 5;
        else if (!strncmp(a, "step=", 5)) step = strtod(a + 5, NULL);
        else if (!strncmp(a, "n=", 2)) n_steps = strtol(a + 2, NULL, 10);
        else if (!strncmp(a, "real_in=", 8)) nrin = parse_vrs(a + 8, rin);
        else if (!strncmp(a, "bool_in=", 8)) nbin = parse_vrs(a + 8, bin);
        else if (!strncmp(a, "real_out=", 9)) nrout = parse_vrs(a + 9, rout);
        else if (!strncmp(a, "int_out=", 8)) niout = parse_vrs(a + 8, iout);
        else if (!strncmp(a, "real=", 5) && nrpar < MAX_VR) {
            char *end;
            rpar[nrpar] = (fmi2ValueReference)strtoul(a + 5, &end, 10);
            rpar_v[nrpar++] = strtod(end + 1, NULL);
        } else if (!strncmp(a, "int=", 4) && nipar < MAX_VR) {
            char *end;
            ipar[nipar] = (fmi2ValueReference)strtoul(a + 4, &end, 10);
            ipar_v[nipar++] = (fmi2Integer)strtol(end + 1, NULL, 10);
        } else {
            fprintf(stderr, "unknown argument %s\n", a);
            return 2;
        }
    }
    if (!dir || !id) {
        fprintf(stderr, "usage: plant_host_fmi2 dir=PATH id=NAME guid=TEXT step=H n=N ...\n");
        return 2;
    }
    char lib_path[4096], resources[4200];
    snprintf(lib_path, sizeof lib_path, "%s/binaries/linux64/%s.so", dir, id);
    snprintf(resources, sizeof resources, "file://%s/resources", dir);
    void *lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 3;
    }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)need(lib, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)need(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)need(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *exit_init = (fmi2ExitInitializationModeTYPE *)need(lib, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = (fmi2SetRealTYPE *)need(lib, "fmi2SetReal");
    fmi2SetIntegerTYPE *set_int = (fmi2SetIntegerTYPE *)need(lib, "fmi2SetInteger");
    fmi2SetBooleanTYPE *set_bool = (fmi2SetBooleanTYPE *)need(lib, "fmi2SetBoolean");
    fmi2GetRealTYPE *get_real = (fmi2GetRealTYPE *)need(lib, "fmi2GetReal");
    fmi2GetIntegerTYPE *get_int = (fmi2GetIntegerTYPE *)need(lib, "fmi2GetInteger");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)need(lib, "fmi2DoStep");
    fmi2TerminateTYPE *terminate = (fmi2TerminateTYPE *)need(lib, "fmi2Terminate");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)need(lib, "fmi2FreeInstance");
    fmi2GetVersionTYPE *get_version = (fmi2GetVersionTYPE *)need(lib, "fmi2GetVersion");
    printf("version %s\n", get_version());

    const fmi2CallbackFunctions callbacks = { logger, calloc, free, NULL, NULL };
    fmi2Component c = instantiate("host", fmi2CoSimulation, guid, resources, &callbacks, fmi2False, fmi2False);
    if (!c) {
        printf("status fmi2Instantiate NULL\n");
        return 4;
    }
    fmi2Status s;
#define CALL(name, expr) do { s = (expr); if (s != fmi2OK) { printf("status %s %d\n", name, (int)s); goto fail; } } while (0)
    CALL("fmi2SetupExperiment", setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CALL("fmi2EnterInitializationMode", enter(c));
    if (nrpar) CALL("fmi2SetReal", set_real(c, rpar, nrpar, rpar_v));
    if (nipar) CALL("fmi2SetInteger", set_int(c, ipar, nipar, ipar_v));
    CALL("fmi2ExitInitializationMode", exit_init(c));
    for (long k = 0; k < n_steps; k++) {
        fmi2Real rv[MAX_VR], out[MAX_VR];
        fmi2Boolean bv[MAX_VR];
        fmi2Integer io[MAX_VR];
        for (size_t i = 0; i < nrin; i++)
            if (scanf("%lf", &rv[i]) != 1) { fprintf(stderr, "stdin ended at step %ld\n", k); goto fail; }
        for (size_t i = 0; i < nbin; i++) {
            int b;
            if (scanf("%d", &b) != 1) { fprintf(stderr, "stdin ended at step %ld\n", k); goto fail; }
            bv[i] = b ? fmi2True : fmi2False;
        }
        if (nrin) CALL("fmi2SetReal", set_real(c, rin, nrin, rv));
        if (nbin) CALL("fmi2SetBoolean", set_bool(c, bin, nbin, bv));
        CALL("fmi2DoStep", do_step(c, k * step, step, fmi2True));
        if (nrout) CALL("fmi2GetReal", get_real(c, rout, nrout, out));
        if (niout) CALL("fmi2GetInteger", get_int(c, iout, niout, io));
        printf("step %ld %.17g", k, (k + 1) * step);
        for (size_t i = 0; i < nrout; i++) printf(" %.17g", out[i]);
        for (size_t i = 0; i < niout; i++) printf(" %d", (int)io[i]);
        printf("\n");
    }
    CALL("fmi2Terminate", terminate(c));
    free_instance(c);
    printf("done\n");
    return 0;
fail:
    free_instance(c);
    fflush(stdout);
    return 5;
}
