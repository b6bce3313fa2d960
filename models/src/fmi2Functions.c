/* FMI 2.0 Co-Simulation adapter: maps the fmi2 C API onto instance.c.
 *
 * Model-independent: everything model-specific comes from config.h and
 * model.c. Only Co-Simulation is offered; fmi2Instantiate refuses Model
 * Exchange. Memory is taken with malloc/free, hence
 * canNotUseMemoryManagementFunctions="true" in the model description.
 */
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"

/* Every call on an instance starts here; a NULL instance cannot even log. */
#define GET_INSTANCE                    \
    Instance *instance = (Instance *)c; \
    if (instance == NULL) return fmi2Error

static fmi2Status to_fmi2(Status status) {
    switch (status) {
    case STATUS_OK: return fmi2OK;
    case STATUS_WARNING: return fmi2Warning;
    default: return fmi2Error;
    }
}

/* The FMI 2.0 logger takes a printf format; our message is already formatted,
 * so every '%' is doubled to reach the host unchanged. */
static void log_fmi2(Instance *instance, Status status, const char *category, const char *message) {
    char escaped[1024];
    size_t i = 0, j = 0;
    fmi2CallbackLogger logger = (fmi2CallbackLogger)instance->host_logger;
    if (logger == NULL) return;
    while (message[i] != '\0' && j + 2 < sizeof escaped) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i++];
    }
    escaped[j] = '\0';
    logger((fmi2ComponentEnvironment)instance->host_environment, instance->name,
           to_fmi2(status), category, escaped);
}

/* ---- Inquire version numbers and set debug logging ---------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    GET_INSTANCE;
    (void)nCategories;
    (void)categories;
    instance->logging_on = loggingOn ? true : false;
    return fmi2OK;
}

/* ---- Creation and destruction ------------------------------------------- */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    fmi2CallbackLogger logger = functions != NULL ? functions->logger : NULL;
    fmi2ComponentEnvironment environment = functions != NULL ? functions->componentEnvironment : NULL;
    Instance *instance;
    (void)fmuResourceLocation;
    (void)visible;

    /* a temporary instance only to route the refusal through the same logger */
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        instance = instance_new(instanceName, false, log_fmi2, (HostCallback)logger, environment);
        if (fmuType != fmi2CoSimulation)
            instance_log_error(instance, "fmi2Instantiate: " MODEL_NAME
                               " supports Co-Simulation only (fmuType = %d)", (int)fmuType);
        else
            instance_log_error(instance, "fmi2Instantiate: GUID %s does not match this binary's %s",
                               fmuGUID ? fmuGUID : "(null)", INSTANTIATION_TOKEN);
        instance_free(instance);
        return NULL;
    }
    instance = instance_new(instanceName, loggingOn ? true : false, log_fmi2, (HostCallback)logger,
                            environment);
    return (fmi2Component)instance;
}

void fmi2FreeInstance(fmi2Component c) { instance_free((Instance *)c); }

/* ---- Initialisation, termination, reset --------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    GET_INSTANCE;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!instance_allowed(instance, "fmi2SetupExperiment", IN_INSTANTIATED)) return fmi2Error;
    /* FMI 2.0 gives the start time here; entering initialisation keeps it */
    instance->state.start_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GET_INSTANCE;
    return to_fmi2(instance_enter_initialization(instance, "fmi2EnterInitializationMode",
                                                 instance->state.start_time));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    GET_INSTANCE;
    return to_fmi2(instance_exit_initialization(instance, "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GET_INSTANCE;
    return to_fmi2(instance_terminate(instance, "fmi2Terminate"));
}

fmi2Status fmi2Reset(fmi2Component c) {
    GET_INSTANCE;
    return to_fmi2(instance_reset(instance));
}

/* ---- Getting and setting variables -------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    GET_INSTANCE;
    return to_fmi2(instance_get_float64(instance, "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    GET_INSTANCE;
    return to_fmi2(instance_set_float64(instance, "fmi2SetReal", vr, nvr, value));
}

/* The model has Real variables only. */
static fmi2Status no_variables(Instance *instance, const char *function, size_t nvr) {
    if (nvr == 0) return fmi2OK;
    instance_log_error(instance, "%s: " MODEL_NAME " has no variables of this type", function);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    GET_INSTANCE;
    (void)vr;
    (void)value;
    return no_variables(instance, "fmi2GetInteger", nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    GET_INSTANCE;
    (void)vr;
    (void)value;
    return no_variables(instance, "fmi2GetBoolean", nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    GET_INSTANCE;
    (void)vr;
    (void)value;
    return no_variables(instance, "fmi2GetString", nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    GET_INSTANCE;
    (void)vr;
    (void)value;
    return no_variables(instance, "fmi2SetInteger", nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    GET_INSTANCE;
    (void)vr;
    (void)value;
    return no_variables(instance, "fmi2SetBoolean", nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    GET_INSTANCE;
    (void)vr;
    (void)value;
    return no_variables(instance, "fmi2SetString", nvr);
}

/* ---- FMU state ------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    GET_INSTANCE;
    return to_fmi2(instance_get_state(instance, "fmi2GetFMUstate", (void **)FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    GET_INSTANCE;
    return to_fmi2(instance_set_state(instance, "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    GET_INSTANCE;
    return to_fmi2(instance_free_state(instance, "fmi2FreeFMUstate", (void **)FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    GET_INSTANCE;
    (void)FMUstate;
    if (size == NULL) return fmi2Error;
    *size = instance_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    GET_INSTANCE;
    return to_fmi2(instance_serialize(instance, "fmi2SerializeFMUstate", FMUstate,
                                      (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    GET_INSTANCE;
    return to_fmi2(instance_deserialize(instance, "fmi2DeSerializeFMUstate",
                                        (const unsigned char *)serializedState, size,
                                        (void **)FMUstate));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    GET_INSTANCE;
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    instance_log_error(instance, "fmi2GetDirectionalDerivative is not supported "
                       "(providesDirectionalDerivative=\"false\")");
    return fmi2Error;
}

/* ---- Co-Simulation -------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    GET_INSTANCE;
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0) return fmi2OK;
    instance_log_error(instance, "fmi2SetRealInputDerivatives is not supported: "
                       "inputs are held constant over a step (canInterpolateInputs=\"false\")");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    GET_INSTANCE;
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0) return fmi2OK;
    instance_log_error(instance, "fmi2GetRealOutputDerivatives is not supported "
                       "(maxOutputDerivativeOrder=\"0\")");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    GET_INSTANCE;
    (void)noSetFMUStatePriorToCurrentPoint;
    return to_fmi2(instance_do_step(instance, "fmi2DoStep", currentCommunicationPoint,
                                    communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    GET_INSTANCE;
    /* doStep is synchronous, so there is never a step to cancel */
    instance_log_error(instance, "fmi2CancelStep: no asynchronous step is running");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    GET_INSTANCE;
    if (s != fmi2DoStepStatus || value == NULL) {
        instance_log_error(instance, "fmi2GetStatus: status kind %d is not provided", (int)s);
        return fmi2Discard;
    }
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    GET_INSTANCE;
    if (s != fmi2LastSuccessfulTime || value == NULL) {
        instance_log_error(instance, "fmi2GetRealStatus: status kind %d is not provided", (int)s);
        return fmi2Discard;
    }
    *value = instance->state.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    GET_INSTANCE;
    (void)value;
    instance_log_error(instance, "fmi2GetIntegerStatus: status kind %d is not provided", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    GET_INSTANCE;
    if (s != fmi2Terminated || value == NULL) {
        instance_log_error(instance, "fmi2GetBooleanStatus: status kind %d is not provided", (int)s);
        return fmi2Discard;
    }
    *value = fmi2False;  /* the model never asks to stop the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    GET_INSTANCE;
    (void)value;
    instance_log_error(instance, "fmi2GetStringStatus: status kind %d is not provided", (int)s);
    return fmi2Discard;
}
