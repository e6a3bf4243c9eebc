/* FMI 3.0 co-simulation shell over the model and instance.c: the same model as fmi2Functions.c,
   unprefixed fmi3* symbols. Step mode only (no event mode, no clocks, no Model Exchange or
   Scheduled Execution); every fmi3 function exists, the ones without meaning here refuse. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "finite.h"
#include "fmi3Functions.h"
#include "instance.h"
#include "libm.h"
#include "model.h"
#include "model_step.h"
#include "variables.h"

/* StepComplete is FMI 3's Step Mode */
#define ALL_STATES (Instantiated | InitializationMode | StepComplete | StepFailed | Terminated \
                    | ErrorState)
#define MASK_GET (InitializationMode | StepComplete | StepFailed | Terminated | ErrorState)
#define MASK_SET (Instantiated | InitializationMode | StepComplete)
#define MASK_STATE ALL_STATES

/* FMI 3 needs an independent variable: "time" has value reference 0, which the table leaves
   free */
#define VR_TIME 0u

typedef struct {
    ModelInstance m; /* first member: an fmi3Instance is a ModelInstance */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logMessage;
} Fmi3Instance;

#define M ((ModelInstance *)instance)
#define CHECK(f, mask)                          \
    do {                                        \
        if (!instance_allowed(M, #f, mask))     \
            return fmi3Error;                   \
    } while (0)
#define ARRAYS(f, vr, nvr, values, nValues)                            \
    do {                                                               \
        if (!arrays_ok(instance, f, vr, nvr, values, nValues))         \
            return fmi3Error;                                          \
    } while (0)
/* No structural parameters, clocks or events: these are never in an allowed state. */
#define NEVER(f)          \
    do {                  \
        CHECK(f, 0);      \
        return fmi3Error; \
    } while (0)

static void shell_log(void *shell, Status status, const char *category, const char *message) {
    Fmi3Instance *inst = (Fmi3Instance *)shell;
    if (inst->logMessage)
        inst->logMessage(inst->env, (fmi3Status)status, category, message);
}

static fmi3Status unsupported(fmi3Instance instance, const char *f) {
    instance_log(M, StatusError, LOG_ERROR, "%s is not supported by this FMU", f);
    return fmi3Error;
}

/* nValues must cover the scalars requested (all variables are scalars) */
static int arrays_ok(fmi3Instance instance, const char *f, const void *vr, size_t nvr,
                     const void *values, size_t nValues) {
    if (nvr == 0)
        return 1;
    if (!vr || !values) {
        instance_log(M, StatusError, LOG_ERROR, "%s: NULL arrays", f);
        return 0;
    }
    if (nValues < nvr) {
        instance_log(M, StatusError, LOG_ERROR,
                     "%s: nValues = %lu is less than nValueReferences = %lu (all variables are "
                     "scalars)", f, (unsigned long)nValues, (unsigned long)nvr);
        return 0;
    }
    return 1;
}

const char *fmi3GetVersion(void) {
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    CHECK(fmi3SetDebugLogging, ALL_STATES);
    return (fmi3Status)instance_set_debug_logging(M, loggingOn, nCategories, categories,
                                                  "fmi3SetDebugLogging");
}

static void early_error(fmi3LogMessageCallback logMessage, fmi3InstanceEnvironment env,
                        const char *message) {
    if (logMessage)
        logMessage(env, fmi3Error, "logStatusError", message);
}

/* The reason an instantiation is refused, or NULL. */
static const char *refusal(fmi3String instanceName, fmi3String token, fmi3Boolean eventModeUsed,
                           size_t nRequiredIntermediateVariables) {
    if (!instance_name_ok(instanceName))
        return "fmi3InstantiateCoSimulation: missing instance name (NULL, empty or only white "
               "space)";
    if (!token || strcmp(token, INSTANTIATION_TOKEN_FMI3) != 0)
        return "fmi3InstantiateCoSimulation: wrong instantiationToken (modelDescription.xml and "
               "binary do not match)";
    if (eventModeUsed)
        return "fmi3InstantiateCoSimulation: eventModeUsed = true, but the FMU has no event mode "
               "(hasEventMode=false)";
    if (nRequiredIntermediateVariables > 0)
        return "fmi3InstantiateCoSimulation: the FMU provides no intermediate variables";
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    const char *why = refusal(instanceName, instantiationToken, eventModeUsed,
                              nRequiredIntermediateVariables);
    if (why) {
        early_error(logMessage, instanceEnvironment, why);
        return NULL;
    }
    if ((why = libm_load()) != NULL) {
        char message[320];
        snprintf(message, sizeof message, "fmi3InstantiateCoSimulation: %s", why);
        early_error(logMessage, instanceEnvironment, message);
        return NULL;
    }
    ModelInstance *m;
    m = instance_new(sizeof(Fmi3Instance), instanceName, loggingOn, shell_log, NULL);
    if (!m)
        return NULL;
    Fmi3Instance *inst = (Fmi3Instance *)m;
    inst->env = instanceEnvironment;
    inst->logMessage = logMessage;
    m->log.shell = inst;
    return (fmi3Instance)inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    early_error(logMessage, instanceEnvironment,
                "fmi3InstantiateModelExchange: the FMU supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    early_error(logMessage, instanceEnvironment,
                "fmi3InstantiateScheduledExecution: the FMU supports co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    instance_free(M);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    CHECK(fmi3EnterInitializationMode, Instantiated);
    /* |startTime| <= 1e9 s: the sample grid startTime + k Ts keeps its precision */
    if (!num_is_finite(startTime) || fabs(startTime) > 1e9) {
        instance_log(M, StatusError, LOG_ERROR,
                     "fmi3EnterInitializationMode: startTime = %.17g s is invalid; "
                     "allowed: a finite time in [-1e9, 1e9] s", startTime);
        return fmi3Error;
    }
    if (stopTimeDefined && (!num_is_finite(stopTime) || stopTime < startTime)) {
        instance_log(M, StatusError, LOG_ERROR,
                     "fmi3EnterInitializationMode: stopTime = %.17g s is invalid; allowed: "
                     "a finite time >= startTime = %.17g s (or stopTimeDefined = false)",
                     stopTime, startTime);
        return fmi3Error;
    }
    M->d.startTime = startTime;
    M->d.time = startTime;
    M->d.state = InitializationMode;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    CHECK(fmi3ExitInitializationMode, InitializationMode);
    const Status s = model_exit_initialization(&M->d, &M->log);
    if (s <= StatusWarning)
        M->d.state = StepComplete; /* on error stay in initialization mode: fix and retry */
    return (fmi3Status)s;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    NEVER(fmi3EnterEventMode);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    CHECK(fmi3Terminate, StepComplete | StepFailed | ErrorState);
    M->d.state = Terminated;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    CHECK(fmi3Reset, ALL_STATES);
    model_set_defaults(&M->d);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    CHECK(fmi3GetFloat64, MASK_GET);
    ARRAYS("fmi3GetFloat64", vr, nvr, values, nValues);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME)
            values[i] = model_time(&M->d);
        else if (var_get_real(&M->d, &M->log, vr[i], &values[i]) != StatusOK)
            return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    CHECK(fmi3GetInt32, MASK_GET);
    ARRAYS("fmi3GetInt32", vr, nvr, values, nValues);
    for (size_t i = 0; i < nvr; i++) {
        int v;
        if (var_get_integer(&M->d, &M->log, vr[i], &v) != StatusOK)
            return fmi3Error;
        values[i] = (fmi3Int32)v;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues) {
    CHECK(fmi3GetBoolean, MASK_GET);
    ARRAYS("fmi3GetBoolean", vr, nvr, values, nValues);
    for (size_t i = 0; i < nvr; i++) {
        int b;
        if (var_get_boolean(&M->d, &M->log, vr[i], &b) != StatusOK)
            return fmi3Error;
        values[i] = b ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    fmi3Status status = fmi3OK;
    CHECK(fmi3SetFloat64, MASK_SET);
    ARRAYS("fmi3SetFloat64", vr, nvr, values, nValues);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME) {
            instance_log(M, StatusError, LOG_ERROR, "Variable time (value reference 0) is the "
                         "independent variable and cannot be set");
            status = fmi3Error;
        } else if (var_set_real(&M->d, &M->log, vr[i], values[i]) != StatusOK) {
            status = fmi3Error;
        }
    }
    return status;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    fmi3Status status = fmi3OK;
    CHECK(fmi3SetInt32, MASK_SET);
    ARRAYS("fmi3SetInt32", vr, nvr, values, nValues);
    for (size_t i = 0; i < nvr; i++) {
        if (var_set_integer(&M->d, &M->log, vr[i], (int)values[i]) != StatusOK)
            status = fmi3Error;
    }
    return status;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    fmi3Status status = fmi3OK;
    CHECK(fmi3SetBoolean, MASK_SET);
    ARRAYS("fmi3SetBoolean", vr, nvr, values, nValues);
    for (size_t i = 0; i < nvr; i++) {
        if (var_set_boolean(&M->d, &M->log, vr[i], values[i] ? 1 : 0) != StatusOK)
            status = fmi3Error;
    }
    return status;
}

/* Types the FMU has no variables of: any value reference is unknown. */
static fmi3Status no_such_type(fmi3Instance instance, const char *f, const char *type,
                               const fmi3ValueReference vr[], size_t nvr) {
    if (nvr == 0)
        return fmi3OK;
    instance_log(M, StatusError, LOG_ERROR,
                 "%s: unknown %s value reference %u (the FMU has no %s variables)", f, type,
                 vr ? vr[0] : 0u, type);
    return fmi3Error;
}

#define NO_TYPE_GET(T, CT)                                                                   \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,  \
                          CT values[], size_t nValues) {                                     \
        (void)values;                                                                        \
        (void)nValues;                                                                       \
        CHECK(fmi3Get##T, MASK_GET);                                                         \
        return no_such_type(instance, "fmi3Get" #T, #T, vr, nvr);                            \
    }
#define NO_TYPE_SET(T, CT)                                                                   \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,  \
                          const CT values[], size_t nValues) {                               \
        (void)values;                                                                        \
        (void)nValues;                                                                       \
        CHECK(fmi3Set##T, MASK_SET);                                                         \
        return no_such_type(instance, "fmi3Set" #T, #T, vr, nvr);                            \
    }

NO_TYPE_GET(Float32, fmi3Float32)
NO_TYPE_SET(Float32, fmi3Float32)
NO_TYPE_GET(Int8, fmi3Int8)
NO_TYPE_SET(Int8, fmi3Int8)
NO_TYPE_GET(UInt8, fmi3UInt8)
NO_TYPE_SET(UInt8, fmi3UInt8)
NO_TYPE_GET(Int16, fmi3Int16)
NO_TYPE_SET(Int16, fmi3Int16)
NO_TYPE_GET(UInt16, fmi3UInt16)
NO_TYPE_SET(UInt16, fmi3UInt16)
NO_TYPE_GET(UInt32, fmi3UInt32)
NO_TYPE_SET(UInt32, fmi3UInt32)
NO_TYPE_GET(Int64, fmi3Int64)
NO_TYPE_SET(Int64, fmi3Int64)
NO_TYPE_GET(UInt64, fmi3UInt64)
NO_TYPE_SET(UInt64, fmi3UInt64)
NO_TYPE_GET(String, fmi3String)
NO_TYPE_SET(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK(fmi3GetBinary, MASK_GET);
    return no_such_type(instance, "fmi3GetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    CHECK(fmi3SetBinary, MASK_SET);
    return no_such_type(instance, "fmi3SetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[]) {
    (void)values;
    CHECK(fmi3GetClock, MASK_GET);
    return no_such_type(instance, "fmi3GetClock", "Clock", vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)values;
    CHECK(fmi3SetClock, MASK_SET);
    return no_such_type(instance, "fmi3SetClock", "Clock", vr, nvr);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    CHECK(fmi3GetNumberOfVariableDependencies, ALL_STATES);
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies (see ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    CHECK(fmi3GetVariableDependencies, ALL_STATES);
    return unsupported(instance, "fmi3GetVariableDependencies (see ModelStructure)");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(fmi3GetFMUState, MASK_STATE);
    if (!FMUState)
        return unsupported(instance, "fmi3GetFMUState with FMUState == NULL");
    return (fmi3Status)instance_state_get(M, FMUState, "fmi3GetFMUState");
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    CHECK(fmi3SetFMUState, MASK_STATE);
    return (fmi3Status)instance_state_set(M, FMUState, "fmi3SetFMUState");
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    CHECK(fmi3FreeFMUState, MASK_STATE);
    return (fmi3Status)instance_state_free(M, FMUState, "fmi3FreeFMUState");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    CHECK(fmi3SerializedFMUStateSize, MASK_STATE);
    if (!size)
        return unsupported(instance, "fmi3SerializedFMUStateSize with size == NULL");
    return (fmi3Status)instance_state_size_of(M, FMUState, size, "fmi3SerializedFMUStateSize");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    CHECK(fmi3SerializeFMUState, MASK_STATE);
    return (fmi3Status)instance_state_serialize(M, FMUState, serializedState, size,
                                                "fmi3SerializeFMUState");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    CHECK(fmi3DeserializeFMUState, MASK_STATE);
    return (fmi3Status)instance_state_deserialize(M, serializedState, size, FMUState,
                                                  "fmi3DeserializeFMUState");
}

/* Derivatives: providesDirectionalDerivatives = providesAdjointDerivatives = false. */
#define NO_DERIVATIVE(f, why)                                                                   \
    fmi3Status f(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, \
                 const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],  \
                 size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {               \
        (void)unknowns;                                                                       \
        (void)nUnknowns;                                                                      \
        (void)knowns;                                                                         \
        (void)nKnowns;                                                                        \
        (void)seed;                                                                           \
        (void)nSeed;                                                                          \
        (void)sensitivity;                                                                    \
        (void)nSensitivity;                                                                   \
        CHECK(f, MASK_GET);                                                                   \
        return unsupported(instance, #f " (" why "=false)");                                  \
    }

NO_DERIVATIVE(fmi3GetDirectionalDerivative, "providesDirectionalDerivatives")
NO_DERIVATIVE(fmi3GetAdjointDerivative, "providesAdjointDerivatives")

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    NEVER(fmi3EnterConfigurationMode);
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    NEVER(fmi3ExitConfigurationMode);
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)intervals;
    (void)qualifiers;
    NEVER(fmi3GetIntervalDecimal);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    NEVER(fmi3GetIntervalFraction);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr;
    (void)nvr;
    (void)shifts;
    NEVER(fmi3GetShiftDecimal);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    NEVER(fmi3GetShiftFraction);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[]) {
    (void)vr;
    (void)nvr;
    (void)intervals;
    NEVER(fmi3SetIntervalDecimal);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    NEVER(fmi3SetIntervalFraction);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr;
    (void)nvr;
    (void)shifts;
    NEVER(fmi3SetShiftDecimal);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    NEVER(fmi3SetShiftFraction);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    NEVER(fmi3EvaluateDiscreteStates);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    NEVER(fmi3UpdateDiscreteStates);
}

/* Model Exchange functions: instances are co-simulation only, so never allowed. */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    NEVER(fmi3EnterContinuousTimeMode);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    NEVER(fmi3CompletedIntegratorStep);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    NEVER(fmi3SetTime);
}

#define NEVER_ARRAY(f, T)                                      \
    fmi3Status f(fmi3Instance instance, T x[], size_t nx) {    \
        (void)x;                                               \
        (void)nx;                                              \
        NEVER(f);                                              \
    }

NEVER_ARRAY(fmi3SetContinuousStates, const fmi3Float64)
NEVER_ARRAY(fmi3GetContinuousStateDerivatives, fmi3Float64)
NEVER_ARRAY(fmi3GetEventIndicators, fmi3Float64)
NEVER_ARRAY(fmi3GetContinuousStates, fmi3Float64)
NEVER_ARRAY(fmi3GetNominalsOfContinuousStates, fmi3Float64)

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nz) {
    (void)nz;
    NEVER(fmi3GetNumberOfEventIndicators);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nx) {
    (void)nx;
    NEVER(fmi3GetNumberOfContinuousStates);
}

/* only from event mode, which this FMU has not */
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    NEVER(fmi3EnterStepMode);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr;
    (void)nvr;
    (void)orders;
    (void)values;
    (void)nValues;
    CHECK(fmi3GetOutputDerivatives, MASK_GET);
    return unsupported(instance, "fmi3GetOutputDerivatives (maxOutputDerivativeOrder=0)");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(fmi3DoStep, StepComplete);
    const Status s = model_do_step(&M->d, &M->log, currentCommunicationPoint,
                                   communicationStepSize);
    if (eventHandlingNeeded)
        *eventHandlingNeeded = fmi3False;
    if (terminateSimulation)
        *terminateSimulation = fmi3False;
    if (earlyReturn)
        *earlyReturn = fmi3False;
    if (lastSuccessfulTime)
        *lastSuccessfulTime = model_time(&M->d);
    return (fmi3Status)s;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    NEVER(fmi3ActivateModelPartition);
}
