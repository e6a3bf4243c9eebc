/* FMI 2.0 co-simulation shell over model.c: call-sequence checks, callbacks, FMU state. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"
#include "variables.h"

#define ALL_STATES (Instantiated | InitializationMode | StepComplete | StepFailed | Terminated | ErrorState)
#define MASK_GET (InitializationMode | StepComplete | StepFailed | Terminated | ErrorState)
#define MASK_SET (Instantiated | InitializationMode | StepComplete)
#define MASK_STATE (Instantiated | InitializationMode | StepComplete | StepFailed | Terminated | ErrorState)

typedef struct {
    ModelInstance m;
    fmi2CallbackFunctions cb;
} Fmi2Instance;

static void shell_log(void *shell, Status status, const char *category, const char *message) {
    Fmi2Instance *inst = (Fmi2Instance *)shell;
    if (inst->cb.logger) inst->cb.logger(inst->cb.componentEnvironment, inst->m.instanceName, (fmi2Status)status, category, message);
}

static int allowed(fmi2Component c, const char *f, int mask) {
    ModelInstance *comp = (ModelInstance *)c;
    if (!comp) return 0;
    if (!(comp->d.state & mask)) {
        model_log(comp, StatusError, LOG_ERROR, "%s: Illegal call sequence (not allowed in the current state)", f);
        return 0;
    }
    return 1;
}

#define CHECK(f, mask) do { if (!allowed(c, #f, mask)) return fmi2Error; } while (0)
#define M ((ModelInstance *)c)

static fmi2Status unsupported(fmi2Component c, const char *f, fmi2Status status) {
    model_log(M, StatusError, LOG_ERROR, "%s is not supported by this FMU", f);
    return status;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    CHECK(fmi2SetDebugLogging, ALL_STATES);
    if (nCategories == 0) {
        for (int i = 0; i < LOG_N_CATEGORIES; i++) M->logCategories[i] = loggingOn ? 1 : 0;
        return fmi2OK;
    }
    if (!categories) return unsupported(c, "fmi2SetDebugLogging with categories == NULL", fmi2Error);
    fmi2Status status = fmi2OK;
    for (size_t k = 0; k < nCategories; k++) {
        int found = 0;
        for (int i = 0; i < LOG_N_CATEGORIES; i++)
            if (categories[k] && strcmp(categories[k], log_category_names[i]) == 0) { M->logCategories[i] = loggingOn ? 1 : 0; found = 1; }
        if (!found) {
            model_log_returned(M, StatusWarning, LOG_WARNING, "fmi2SetDebugLogging: unknown log category '%s'", categories[k] ? categories[k] : "(null)");
            status = fmi2Warning;
        }
    }
    return status;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID, fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation; (void)visible;
    if (!functions || !functions->logger) return NULL;
    if (!instanceName || !*instanceName) {
        functions->logger(functions->componentEnvironment, "?", fmi2Error, "logStatusError", "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", "fmi2Instantiate: only fmi2CoSimulation is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", "fmi2Instantiate: wrong GUID (modelDescription.xml and binary do not match)");
        return NULL;
    }
    Fmi2Instance *inst = (Fmi2Instance *)calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->m.instanceName = (char *)malloc(strlen(instanceName) + 1);
    if (!inst->m.instanceName) { free(inst); return NULL; }
    strcpy(inst->m.instanceName, instanceName);
    inst->cb = *functions;
    inst->m.shell = inst;
    inst->m.logMessage = shell_log;
    for (int i = 0; i < LOG_N_CATEGORIES; i++) inst->m.logCategories[i] = loggingOn ? 1 : 0;
    model_set_defaults(&inst->m.d);
    return (fmi2Component)inst; /* ModelInstance is the first member */
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    free(M->instanceName);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    CHECK(fmi2SetupExperiment, Instantiated);
    if (!isfinite(startTime)) {
        model_log(M, StatusError, LOG_ERROR, "fmi2SetupExperiment: startTime must be finite");
        return fmi2Error;
    }
    M->d.startTime = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK(fmi2EnterInitializationMode, Instantiated);
    M->d.state = InitializationMode;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK(fmi2ExitInitializationMode, InitializationMode);
    const Status s = model_exit_initialization(M);
    if (s <= StatusWarning) M->d.state = StepComplete; /* on error stay in initialization mode: fix parameters and retry */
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

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    CHECK(fmi2GetReal, MASK_GET);
    if (nvr && (!vr || !value)) return unsupported(c, "fmi2GetReal with NULL arrays", fmi2Error);
    for (size_t i = 0; i < nvr; i++) if (var_get_real(M, vr[i], &value[i]) != StatusOK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    CHECK(fmi2GetInteger, MASK_GET);
    if (nvr && (!vr || !value)) return unsupported(c, "fmi2GetInteger with NULL arrays", fmi2Error);
    for (size_t i = 0; i < nvr; i++) if (var_get_integer(M, vr[i], &value[i]) != StatusOK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    CHECK(fmi2GetBoolean, MASK_GET);
    if (nvr && (!vr || !value)) return unsupported(c, "fmi2GetBoolean with NULL arrays", fmi2Error);
    for (size_t i = 0; i < nvr; i++) {
        int b;
        if (var_get_boolean(M, vr[i], &b) != StatusOK) return fmi2Error;
        value[i] = b ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)value;
    CHECK(fmi2GetString, MASK_GET);
    if (nvr > 0) {
        model_log(M, StatusError, LOG_ERROR, "fmi2GetString: unknown String value reference %u (the FMU has no String variables)", vr ? vr[0] : 0u);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    CHECK(fmi2SetReal, MASK_SET);
    if (nvr && (!vr || !value)) return unsupported(c, "fmi2SetReal with NULL arrays", fmi2Error);
    fmi2Status status = fmi2OK;
    for (size_t i = 0; i < nvr; i++) if (var_set_real(M, vr[i], value[i]) != StatusOK) status = fmi2Error;
    return status;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    CHECK(fmi2SetInteger, MASK_SET);
    if (nvr && (!vr || !value)) return unsupported(c, "fmi2SetInteger with NULL arrays", fmi2Error);
    fmi2Status status = fmi2OK;
    for (size_t i = 0; i < nvr; i++) if (var_set_integer(M, vr[i], value[i]) != StatusOK) status = fmi2Error;
    return status;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    CHECK(fmi2SetBoolean, MASK_SET);
    if (nvr && (!vr || !value)) return unsupported(c, "fmi2SetBoolean with NULL arrays", fmi2Error);
    fmi2Status status = fmi2OK;
    for (size_t i = 0; i < nvr; i++) if (var_set_boolean(M, vr[i], value[i]) != StatusOK) status = fmi2Error;
    return status;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)value;
    CHECK(fmi2SetString, MASK_SET);
    if (nvr > 0) {
        model_log(M, StatusError, LOG_ERROR, "fmi2SetString: unknown String value reference %u (the FMU has no String variables)", vr ? vr[0] : 0u);
        return fmi2Error;
    }
    return fmi2OK;
}

/* FMU state: model.c's tagged copy of the model data (model_state_*). */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2GetFMUstate, MASK_STATE);
    if (!FMUstate) return unsupported(c, "fmi2GetFMUstate with FMUstate == NULL", fmi2Error);
    return (fmi2Status)model_state_get(M, FMUstate, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    CHECK(fmi2SetFMUstate, MASK_STATE);
    return (fmi2Status)model_state_set(M, FMUstate, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK(fmi2FreeFMUstate, MASK_STATE);
    model_state_free(FMUstate);
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    CHECK(fmi2SerializedFMUstateSize, MASK_STATE);
    if (!size) return unsupported(c, "fmi2SerializedFMUstateSize with size == NULL", fmi2Error);
    *size = model_state_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    CHECK(fmi2SerializeFMUstate, MASK_STATE);
    return (fmi2Status)model_state_serialize(M, FMUstate, (unsigned char *)serializedState, size, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate) {
    CHECK(fmi2DeSerializeFMUstate, MASK_STATE);
    return (fmi2Status)model_state_deserialize(M, (const unsigned char *)serializedState, size, FMUstate, "fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    CHECK(fmi2GetDirectionalDerivative, MASK_GET);
    return unsupported(c, "fmi2GetDirectionalDerivative (providesDirectionalDerivative=false)", fmi2Error);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK(fmi2SetRealInputDerivatives, MASK_SET);
    return unsupported(c, "fmi2SetRealInputDerivatives (canInterpolateInputs=false, inputs are sampled)", fmi2Error);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    CHECK(fmi2GetRealOutputDerivatives, MASK_GET);
    return unsupported(c, "fmi2GetRealOutputDerivatives (maxOutputDerivativeOrder=0)", fmi2Error);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi2DoStep, StepComplete);
    return (fmi2Status)model_do_step(M, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    CHECK(fmi2CancelStep, StepComplete);
    return unsupported(c, "fmi2CancelStep (doStep never returns fmi2Pending)", fmi2Error);
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    CHECK(fmi2GetStatus, MASK_GET);
    return unsupported(c, "fmi2GetStatus (doStep is synchronous)", fmi2Discard);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s; (void)value;
    CHECK(fmi2GetRealStatus, MASK_GET);
    return unsupported(c, "fmi2GetRealStatus (doStep is synchronous)", fmi2Discard);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    CHECK(fmi2GetIntegerStatus, MASK_GET);
    return unsupported(c, "fmi2GetIntegerStatus (doStep is synchronous)", fmi2Discard);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s; (void)value;
    CHECK(fmi2GetBooleanStatus, MASK_GET);
    return unsupported(c, "fmi2GetBooleanStatus (doStep is synchronous)", fmi2Discard);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    CHECK(fmi2GetStringStatus, MASK_GET);
    return unsupported(c, "fmi2GetStringStatus (doStep is synchronous)", fmi2Discard);
}

/* Model Exchange functions are not provided: the FMU is co-simulation only. */
