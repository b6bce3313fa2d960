/* FMI 3.0 Co-Simulation adapter: maps the fmi3 C API onto instance.c.
 *
 * Model-independent: everything model-specific comes from config.h and
 * model.c. Only Co-Simulation is offered (no event mode, no intermediate
 * update); every other function of the standard is exported, as FMI 3.0
 * requires, and answers with fmi3Error and a message.
 */
#include <stdio.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"

/* Every call on an instance starts here; a NULL instance cannot even log. */
#define GET_INSTANCE                           \
    Instance *instance = (Instance *)instance_; \
    if (instance == NULL) return fmi3Error

static fmi3Status to_fmi3(Status status) {
    switch (status) {
    case STATUS_OK: return fmi3OK;
    case STATUS_WARNING: return fmi3Warning;
    default: return fmi3Error;
    }
}

static void log_fmi3(Instance *instance, Status status, const char *category, const char *message) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)instance->host_logger;
    if (logger == NULL) return;
    logger((fmi3InstanceEnvironment)instance->host_environment, to_fmi3(status), category, message);
}

static fmi3Status not_supported(fmi3Instance instance_, const char *function) {
    GET_INSTANCE;
    instance_log_error(instance, "%s is not supported by this Co-Simulation FMU", function);
    return fmi3Error;
}

/* ---- Inquire version numbers and set debug logging ---------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance_, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    GET_INSTANCE;
    (void)nCategories;
    (void)categories;
    instance->logging_on = loggingOn ? true : false;
    return fmi3OK;
}

/* ---- Creation and destruction ------------------------------------------- */

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   MODEL_NAME " supports Co-Simulation only; fmi3InstantiateModelExchange refused");
    (void)instanceName;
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
    Instance *instance;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;  /* we never return early, so allowing it changes nothing */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;

    instance = instance_new(instanceName, loggingOn ? true : false, log_fmi3, (HostCallback)logMessage,
                            instanceEnvironment);
    if (instance == NULL) return NULL;
    if (instantiationToken == NULL || strcmp(instantiationToken, INSTANTIATION_TOKEN) != 0) {
        instance_log_error(instance, "fmi3InstantiateCoSimulation: instantiationToken %s does not "
                           "match this binary's %s",
                           instantiationToken ? instantiationToken : "(null)", INSTANTIATION_TOKEN);
        instance_free(instance);
        return NULL;
    }
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        instance_log_error(instance, "fmi3InstantiateCoSimulation: event mode and intermediate "
                           "variables are not supported (hasEventMode=\"false\", "
                           "providesIntermediateUpdate=\"false\")");
        instance_free(instance);
        return NULL;
    }
    return (fmi3Instance)instance;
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
    if (logMessage != NULL)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   MODEL_NAME " supports Co-Simulation only; "
                   "fmi3InstantiateScheduledExecution refused");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance_) { instance_free((Instance *)instance_); }

/* ---- Initialisation, termination, reset --------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance_, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    GET_INSTANCE;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    return to_fmi3(instance_enter_initialization(instance, "fmi3EnterInitializationMode",
                                                 startTime));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance_) {
    GET_INSTANCE;
    /* without event mode the FMU goes straight to Step Mode */
    return to_fmi3(instance_exit_initialization(instance, "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance_) {
    return not_supported(instance_, "fmi3EnterEventMode");
}

fmi3Status fmi3Terminate(fmi3Instance instance_) {
    GET_INSTANCE;
    return to_fmi3(instance_terminate(instance, "fmi3Terminate"));
}

fmi3Status fmi3Reset(fmi3Instance instance_) {
    GET_INSTANCE;
    return to_fmi3(instance_reset(instance));
}

/* ---- Getting and setting variables -------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    GET_INSTANCE;
    if (nValues != nValueReferences) {
        instance_log_error(instance, "fmi3GetFloat64: nValues = %u differs from "
                           "nValueReferences = %u (all variables are scalars)",
                           (unsigned)nValues, (unsigned)nValueReferences);
        return fmi3Error;
    }
    return to_fmi3(instance_get_float64(instance, "fmi3GetFloat64", valueReferences,
                                        nValueReferences, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    GET_INSTANCE;
    if (nValues != nValueReferences) {
        instance_log_error(instance, "fmi3SetFloat64: nValues = %u differs from "
                           "nValueReferences = %u (all variables are scalars)",
                           (unsigned)nValues, (unsigned)nValueReferences);
        return fmi3Error;
    }
    return to_fmi3(instance_set_float64(instance, "fmi3SetFloat64", valueReferences,
                                        nValueReferences, values));
}

/* The model has Float64 variables only: any other type is an empty set. */
static fmi3Status no_variables(fmi3Instance instance_, const char *function, size_t nvr) {
    GET_INSTANCE;
    if (nvr == 0) return fmi3OK;
    instance_log_error(instance, "%s: " MODEL_NAME " has no variables of this type", function);
    return fmi3Error;
}

#define NO_GETTER(function, type)                                                         \
    fmi3Status function(fmi3Instance instance_, const fmi3ValueReference valueReferences[], \
                        size_t nValueReferences, type values[], size_t nValues) {           \
        (void)valueReferences;                                                             \
        (void)values;                                                                      \
        (void)nValues;                                                                     \
        return no_variables(instance_, #function, nValueReferences);                      \
    }

#define NO_SETTER(function, type)                                                         \
    fmi3Status function(fmi3Instance instance_, const fmi3ValueReference valueReferences[], \
                        size_t nValueReferences, const type values[], size_t nValues) {     \
        (void)valueReferences;                                                             \
        (void)values;                                                                      \
        (void)nValues;                                                                     \
        return no_variables(instance_, #function, nValueReferences);                      \
    }

NO_GETTER(fmi3GetFloat32, fmi3Float32)
NO_GETTER(fmi3GetInt8, fmi3Int8)
NO_GETTER(fmi3GetUInt8, fmi3UInt8)
NO_GETTER(fmi3GetInt16, fmi3Int16)
NO_GETTER(fmi3GetUInt16, fmi3UInt16)
NO_GETTER(fmi3GetInt32, fmi3Int32)
NO_GETTER(fmi3GetUInt32, fmi3UInt32)
NO_GETTER(fmi3GetInt64, fmi3Int64)
NO_GETTER(fmi3GetUInt64, fmi3UInt64)
NO_GETTER(fmi3GetBoolean, fmi3Boolean)
NO_GETTER(fmi3GetString, fmi3String)

NO_SETTER(fmi3SetFloat32, fmi3Float32)
NO_SETTER(fmi3SetInt8, fmi3Int8)
NO_SETTER(fmi3SetUInt8, fmi3UInt8)
NO_SETTER(fmi3SetInt16, fmi3Int16)
NO_SETTER(fmi3SetUInt16, fmi3UInt16)
NO_SETTER(fmi3SetInt32, fmi3Int32)
NO_SETTER(fmi3SetUInt32, fmi3UInt32)
NO_SETTER(fmi3SetInt64, fmi3Int64)
NO_SETTER(fmi3SetUInt64, fmi3UInt64)
NO_SETTER(fmi3SetBoolean, fmi3Boolean)
NO_SETTER(fmi3SetString, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance_, "fmi3GetBinary", nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance_, "fmi3SetBinary", nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    return no_variables(instance_, "fmi3GetClock", nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    return no_variables(instance_, "fmi3SetClock", nValueReferences);
}

/* ---- Variable dependencies --------------------------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance_,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return not_supported(instance_, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance_, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return not_supported(instance_, "fmi3GetVariableDependencies");
}

/* ---- FMU state ------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance_, fmi3FMUState *FMUState) {
    GET_INSTANCE;
    return to_fmi3(instance_get_state(instance, "fmi3GetFMUState", (void **)FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance_, fmi3FMUState FMUState) {
    GET_INSTANCE;
    return to_fmi3(instance_set_state(instance, "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance_, fmi3FMUState *FMUState) {
    GET_INSTANCE;
    return to_fmi3(instance_free_state(instance, "fmi3FreeFMUState", (void **)FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance_, fmi3FMUState FMUState, size_t *size) {
    GET_INSTANCE;
    (void)FMUState;
    if (size == NULL) {
        instance_log_error(instance, "fmi3SerializedFMUStateSize: size pointer is NULL");
        return fmi3Error;
    }
    *size = instance_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance_, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    GET_INSTANCE;
    return to_fmi3(instance_serialize(instance, "fmi3SerializeFMUState", FMUState,
                                      (unsigned char *)serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance_, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    GET_INSTANCE;
    return to_fmi3(instance_deserialize(instance, "fmi3DeserializeFMUState",
                                        (const unsigned char *)serializedState, size,
                                        (void **)FMUState));
}

/* ---- Derivatives, configuration, clocks: not provided -------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance_, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return not_supported(instance_, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance_, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return not_supported(instance_, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance_) {
    return not_supported(instance_, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance_) {
    return not_supported(instance_, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return not_supported(instance_, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance_,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return not_supported(instance_, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return not_supported(instance_, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return not_supported(instance_, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return not_supported(instance_, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance_,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return not_supported(instance_, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return not_supported(instance_, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance_, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return not_supported(instance_, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance_) {
    return not_supported(instance_, "fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance_, fmi3Boolean *discreteStatesNeedUpdate,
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
    return not_supported(instance_, "fmi3UpdateDiscreteStates");
}

/* ---- Model Exchange: not provided ---------------------------------------- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance_) {
    return not_supported(instance_, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance_,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return not_supported(instance_, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance_, fmi3Float64 time) {
    (void)time;
    return not_supported(instance_, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance_, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates;
    (void)nContinuousStates;
    return not_supported(instance_, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance_, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives;
    (void)nContinuousStates;
    return not_supported(instance_, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance_, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators;
    (void)nEventIndicators;
    return not_supported(instance_, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance_, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates;
    (void)nContinuousStates;
    return not_supported(instance_, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance_, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals;
    (void)nContinuousStates;
    return not_supported(instance_, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance_, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return not_supported(instance_, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance_, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return not_supported(instance_, "fmi3GetNumberOfContinuousStates");
}

/* ---- Co-Simulation -------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance_) {
    /* only reachable from event mode, which this FMU does not have */
    return not_supported(instance_, "fmi3EnterStepMode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance_,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return not_supported(instance_, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance_, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi3Status status;
    GET_INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    status = to_fmi3(instance_do_step(instance, "fmi3DoStep", currentCommunicationPoint,
                                      communicationStepSize));
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation != NULL) *terminateSimulation = fmi3False;
    if (earlyReturn != NULL) *earlyReturn = fmi3False;
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = instance->state.time;
    return status;
}

/* ---- Scheduled Execution: not provided ----------------------------------- */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance_, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return not_supported(instance_, "fmi3ActivateModelPartition");
}
