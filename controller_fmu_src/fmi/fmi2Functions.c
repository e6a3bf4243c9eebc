/* FMI 2.0 co-simulation shell (as fmi2Functions.c of the Reference FMUs) over the model (model.h,
   model_step.h, the generated accessors of variables.h) and instance.c: the FMI 2 spelling of
   every function, its call-sequence mask and the logger callback. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "finite.h"
#include "fmi2Functions.h"
#include "instance.h"
#include "libm.h"
#include "model.h"
#include "model_step.h"
#include "variables.h"

#define ALL_STATES (Instantiated | InitializationMode | StepComplete | StepFailed | Terminated \
                    | ErrorState)
#define MASK_GET (InitializationMode | StepComplete | StepFailed | Terminated | ErrorState)
#define MASK_SET (Instantiated | InitializationMode | StepComplete)
#define MASK_STATE ALL_STATES

typedef struct {
    ModelInstance m; /* first member: an fmi2Component is a ModelInstance */
    fmi2CallbackFunctions cb;
} Fmi2Instance;

#define M ((ModelInstance *)c)
#define CHECK(f, mask)                          \
    do {                                        \
        if (!instance_allowed(M, #f, mask))     \
            return fmi2Error;                   \
    } while (0)
#define ARRAYS(f, vr, nvr, value)                                       \
    do {                                                                \
        if ((nvr) && (!(vr) || !(value)))                               \
            return unsupported(c, f " with NULL arrays", fmi2Error);    \
    } while (0)

static void shell_log(void *shell, Status status, const char *category, const char *message) {
    Fmi2Instance *inst = (Fmi2Instance *)shell;
    if (!inst->cb.logger)
        return;
    inst->cb.logger(inst->cb.componentEnvironment, inst->m.log.instanceName, (fmi2Status)status,
                    category, message);
}

static fmi2Status unsupported(fmi2Component c, const char *f, fmi2Status status) {
    instance_log(M, StatusError, LOG_ERROR, "%s is not supported by this FMU", f);
    return status;
}

const char *fmi2GetTypesPlatform(void) {
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void) {
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    CHECK(fmi2SetDebugLogging, ALL_STATES);
    return (fmi2Status)instance_set_debug_logging(M, loggingOn, nCategories, categories,
                                                  "fmi2SetDebugLogging");
}

static void early_error(const fmi2CallbackFunctions *f, fmi2String name, const char *message) {
    f->logger(f->componentEnvironment, name, fmi2Error, "logStatusError", message);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->logger)
        return NULL;
    if (!instance_name_ok(instanceName)) {
        early_error(functions, "?", "fmi2Instantiate: missing instance name (NULL, empty or "
                    "only white space)");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        early_error(functions, instanceName,
                    "fmi2Instantiate: only fmi2CoSimulation is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        early_error(functions, instanceName,
                    "fmi2Instantiate: wrong GUID (modelDescription.xml and binary do not match)");
        return NULL;
    }
    const char *why = libm_load();
    if (why) {
        char message[320];
        snprintf(message, sizeof message, "fmi2Instantiate: %s", why);
        early_error(functions, instanceName, message);
        return NULL;
    }
    ModelInstance *m;
    m = instance_new(sizeof(Fmi2Instance), instanceName, loggingOn, shell_log, NULL);
    if (!m)
        return NULL;
    Fmi2Instance *inst = (Fmi2Instance *)m;
    inst->cb = *functions;
    m->log.shell = inst;
    return (fmi2Component)inst;
}

void fmi2FreeInstance(fmi2Component c) {
    instance_free(M);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    CHECK(fmi2SetupExperiment, Instantiated);
    if (!num_is_finite(startTime)) {
        instance_log(M, StatusError, LOG_ERROR,
                     "fmi2SetupExperiment: startTime = %g s must be finite", startTime);
        return fmi2Error;
    }
    if (stopTimeDefined && !(num_is_finite(stopTime) && stopTime >= startTime)) {
        instance_log(M, StatusError, LOG_ERROR,
                     "fmi2SetupExperiment: stopTime = %.17g s must be finite and >= startTime = "
                     "%.17g s (or stopTimeDefined = fmi2False)", stopTime, startTime);
        return fmi2Error;
    }
    M->d.startTime = startTime;
    M->d.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(fmi2EnterInitializationMode, Instantiated);
    M->d.state = InitializationMode;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(fmi2ExitInitializationMode, InitializationMode);
    const Status s = model_exit_initialization(&M->d, &M->log);
    if (s <= StatusWarning)
        M->d.state = StepComplete; /* on error stay in initialization mode: fix and retry */
    return (fmi2Status)s;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK(fmi2Terminate, StepComplete | StepFailed | ErrorState);
    M->d.state = Terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK(fmi2Reset, ALL_STATES);
    model_set_defaults(&M->d);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    CHECK(fmi2GetReal, MASK_GET);
    ARRAYS("fmi2GetReal", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        if (var_get_real(&M->d, &M->log, vr[i], &value[i]) != StatusOK)
            return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    CHECK(fmi2GetInteger, MASK_GET);
    ARRAYS("fmi2GetInteger", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        if (var_get_integer(&M->d, &M->log, vr[i], &value[i]) != StatusOK)
            return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    CHECK(fmi2GetBoolean, MASK_GET);
    ARRAYS("fmi2GetBoolean", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        int b;
        if (var_get_boolean(&M->d, &M->log, vr[i], &b) != StatusOK)
            return fmi2Error;
        value[i] = b ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

static fmi2Status no_strings(fmi2Component c, const char *f, const fmi2ValueReference vr[],
                             size_t nvr) {
    if (nvr == 0)
        return fmi2OK;
    instance_log(M, StatusError, LOG_ERROR,
                 "%s: unknown String value reference %u (the FMU has no String variables)", f,
                 vr ? vr[0] : 0u);
    return fmi2Error;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)value;
    CHECK(fmi2GetString, MASK_GET);
    return no_strings(c, "fmi2GetString", vr, nvr);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    fmi2Status status = fmi2OK;
    CHECK(fmi2SetReal, MASK_SET);
    ARRAYS("fmi2SetReal", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        if (var_set_real(&M->d, &M->log, vr[i], value[i]) != StatusOK)
            status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    fmi2Status status = fmi2OK;
    CHECK(fmi2SetInteger, MASK_SET);
    ARRAYS("fmi2SetInteger", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        if (var_set_integer(&M->d, &M->log, vr[i], value[i]) != StatusOK)
            status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    fmi2Status status = fmi2OK;
    CHECK(fmi2SetBoolean, MASK_SET);
    ARRAYS("fmi2SetBoolean", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        if (var_set_boolean(&M->d, &M->log, vr[i], value[i]) != StatusOK)
            status = fmi2Error;
    }
    return status;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)value;
    CHECK(fmi2SetString, MASK_SET);
    return no_strings(c, "fmi2SetString", vr, nvr);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2GetFMUstate, MASK_STATE);
    if (!FMUstate)
        return unsupported(c, "fmi2GetFMUstate with FMUstate == NULL", fmi2Error);
    return (fmi2Status)instance_state_get(M, FMUstate, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK(fmi2SetFMUstate, MASK_STATE);
    return (fmi2Status)instance_state_set(M, FMUstate, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2FreeFMUstate, MASK_STATE);
    return (fmi2Status)instance_state_free(M, FMUstate, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    CHECK(fmi2SerializedFMUstateSize, MASK_STATE);
    if (!size)
        return unsupported(c, "fmi2SerializedFMUstateSize with size == NULL", fmi2Error);
    return (fmi2Status)instance_state_size_of(M, FMUstate, size, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    CHECK(fmi2SerializeFMUstate, MASK_STATE);
    return (fmi2Status)instance_state_serialize(M, FMUstate, (unsigned char *)serializedState,
                                                size, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    CHECK(fmi2DeSerializeFMUstate, MASK_STATE);
    return (fmi2Status)instance_state_deserialize(M, (const unsigned char *)serializedState,
                                                  size, FMUstate, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    CHECK(fmi2GetDirectionalDerivative, MASK_GET);
    return unsupported(c, "fmi2GetDirectionalDerivative (providesDirectionalDerivative=false)",
                       fmi2Error);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    CHECK(fmi2SetRealInputDerivatives, MASK_SET);
    return unsupported(c, "fmi2SetRealInputDerivatives (canInterpolateInputs=false, inputs are "
                       "sampled)", fmi2Error);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    CHECK(fmi2GetRealOutputDerivatives, MASK_GET);
    return unsupported(c, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder=0)", fmi2Error);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi2DoStep, StepComplete);
    return (fmi2Status)model_do_step(&M->d, &M->log, currentCommunicationPoint,
                                     communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK(fmi2CancelStep, StepComplete);
    return unsupported(c, "fmi2CancelStep (doStep never returns fmi2Pending)", fmi2Error);
}

/* The asynchronous status queries: doStep is synchronous, so there is nothing to ask. */
#define STATUS_QUERY(f, T)                                                          \
    fmi2Status f(fmi2Component c, const fmi2StatusKind s, T *value) {               \
        (void)s;                                                                    \
        (void)value;                                                                \
        CHECK(f, MASK_GET);                                                         \
        return unsupported(c, #f " (doStep is synchronous)", fmi2Discard);          \
    }

STATUS_QUERY(fmi2GetStatus, fmi2Status)
STATUS_QUERY(fmi2GetRealStatus, fmi2Real)
STATUS_QUERY(fmi2GetIntegerStatus, fmi2Integer)
STATUS_QUERY(fmi2GetBooleanStatus, fmi2Boolean)
STATUS_QUERY(fmi2GetStringStatus, fmi2String)

/* Model Exchange functions are not provided: the FMU is co-simulation only. */
