/* Life cycle, clock, FMU state and logging shared by the FMI 2.0 and FMI 3.0
 * adapters. See instance.h. */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"

#define MESSAGE_SIZE 512

static const char *const phase_names[] = {
    "Instantiated", "InitializationMode", "StepMode", "Terminated"
};

static void vlog(Instance *instance, Status status, const char *category,
                 const char *format, va_list args) {
    char message[MESSAGE_SIZE];
    if (instance == NULL || instance->log == NULL) return;
    vsnprintf(message, sizeof message, format, args);
    instance->log(instance, status, category, message);
}

void instance_log_error(Instance *instance, const char *format, ...) {
    va_list args;
    /* errors are always reported: the host has no other way to learn why */
    va_start(args, format);
    vlog(instance, STATUS_ERROR, "logStatusError", format, args);
    va_end(args);
}

Instance *instance_new(const char *name, bool logging_on, LogFunction log,
                       HostCallback host_logger, void *host_environment) {
    Instance *instance = (Instance *)calloc(1, sizeof(Instance));
    size_t length;
    if (instance == NULL) return NULL;
    if (name == NULL) name = "";
    length = strlen(name);
    instance->name = (char *)malloc(length + 1);
    if (instance->name == NULL) {
        free(instance);
        return NULL;
    }
    memcpy(instance->name, name, length + 1);
    instance->logging_on = logging_on;
    instance->log = log;
    instance->host_logger = host_logger;
    instance->host_environment = host_environment;
    instance_reset(instance);
    return instance;
}

void instance_free(Instance *instance) {
    if (instance == NULL) return;
    free(instance->name);
    free(instance);
}

bool instance_allowed(Instance *instance, const char *function, unsigned allowed_phases) {
    if (instance == NULL) return false;
    if (allowed_phases & (1u << instance->state.phase)) return true;
    instance_log_error(instance, "%s must not be called in %s", function,
                       phase_names[instance->state.phase]);
    return false;
}

Status instance_reset(Instance *instance) {
    instance->state.phase = PHASE_INSTANTIATED;
    instance->state.time = 0.0;
    instance->state.start_time = 0.0;
    model_set_defaults(&instance->state.model);
    return STATUS_OK;
}

Status instance_enter_initialization(Instance *instance, const char *function, double start_time) {
    if (!instance_allowed(instance, function, IN_INSTANTIATED)) return STATUS_ERROR;
    if (!isfinite(start_time)) {
        instance_log_error(instance, "%s: startTime = %g s is not finite", function, start_time);
        return STATUS_ERROR;
    }
    instance->state.start_time = start_time;
    instance->state.time = start_time;
    instance->state.phase = PHASE_INITIALIZATION;
    return STATUS_OK;
}

Status instance_exit_initialization(Instance *instance, const char *function) {
    if (!instance_allowed(instance, function, IN_INITIALIZATION)) return STATUS_ERROR;
    model_initialize(&instance->state.model);
    instance->state.time = instance->state.start_time;
    instance->state.phase = PHASE_STEP;
    return STATUS_OK;
}

Status instance_terminate(Instance *instance, const char *function) {
    if (!instance_allowed(instance, function, IN_STEP)) return STATUS_ERROR;
    instance->state.phase = PHASE_TERMINATED;
    return STATUS_OK;
}

Status instance_get_float64(Instance *instance, const char *function,
                            const unsigned vr[], size_t nvr, double values[]) {
    char message[MESSAGE_SIZE];
    size_t i;
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        instance_log_error(instance, "%s: NULL array for %u value references", function,
                           (unsigned)nvr);
        return STATUS_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] == vr_time) {
            values[i] = instance->state.time;
        } else if (model_get_float64(&instance->state.model, (ValueReference)vr[i], &values[i],
                                     message, sizeof message) != MODEL_OK) {
            instance_log_error(instance, "%s: %s", function, message);
            return STATUS_ERROR;
        }
    }
    return STATUS_OK;
}

Status instance_set_float64(Instance *instance, const char *function,
                            const unsigned vr[], size_t nvr, const double values[]) {
    char message[MESSAGE_SIZE];
    const bool locked = instance->state.phase >= PHASE_STEP;
    size_t i;
    if (!instance_allowed(instance, function, IN_INSTANTIATED | IN_INITIALIZATION | IN_STEP))
        return STATUS_ERROR;
    if (nvr > 0 && (vr == NULL || values == NULL)) {
        instance_log_error(instance, "%s: NULL array for %u value references", function,
                           (unsigned)nvr);
        return STATUS_ERROR;
    }
    for (i = 0; i < nvr; i++) {
        /* the first bad value stops the call; the values before it are kept */
        if (model_set_float64(&instance->state.model, (ValueReference)vr[i], values[i], locked,
                              message, sizeof message) != MODEL_OK) {
            instance_log_error(instance, "%s: %s", function, message);
            return STATUS_ERROR;
        }
    }
    return STATUS_OK;
}

Status instance_do_step(Instance *instance, const char *function,
                        double communication_point, double step_size) {
    char message[MESSAGE_SIZE];
    const double now = instance->state.time;
    double tolerance;

    if (instance->state.phase != PHASE_STEP) {
        instance_allowed(instance, function, IN_STEP);
        return STATUS_ERROR;
    }
    if (!(step_size > 0.0) || !isfinite(step_size)) {
        instance_log_error(instance, "%s: communicationStepSize = %g s must be a finite number > 0",
                           function, step_size);
        return STATUS_ERROR;
    }
    /* A master that computes t_k = t0 + k*h differs from our t_(k-1) + h by a
     * few ulps only; anything larger is a skipped or repeated step. */
    tolerance = 1e-9 * step_size + 16.0 * DBL_EPSILON * fabs(now);
    if (!(fabs(communication_point - now) <= tolerance)) {
        instance_log_error(instance,
                           "%s: currentCommunicationPoint = %.17g s does not match the FMU's time "
                           "%.17g s (difference %g s, tolerance %g s); step on from the FMU's "
                           "time, or restore an FMU state saved at that time",
                           function, communication_point, now, communication_point - now,
                           tolerance);
        return STATUS_ERROR;
    }
    if (model_do_step(&instance->state.model, step_size, message, sizeof message) != MODEL_OK) {
        instance_log_error(instance, "%s: at t = %.17g s: %s", function, now, message);
        return STATUS_ERROR;
    }
    /* take the master's clock, so that no drift accumulates between the two */
    instance->state.time = communication_point + step_size;
    return STATUS_OK;
}

Status instance_get_state(Instance *instance, const char *function, void **state) {
    if (state == NULL) {
        instance_log_error(instance, "%s: FMUstate pointer is NULL", function);
        return STATUS_ERROR;
    }
    if (*state == NULL) {
        *state = malloc(sizeof(InstanceState));
        if (*state == NULL) {
            instance_log_error(instance, "%s: out of memory for an FMU state of %u bytes",
                               function, (unsigned)sizeof(InstanceState));
            return STATUS_ERROR;
        }
    }
    /* an existing state is overwritten in place, as FMI allows */
    memcpy(*state, &instance->state, sizeof(InstanceState));
    return STATUS_OK;
}

Status instance_set_state(Instance *instance, const char *function, const void *state) {
    if (state == NULL) {
        instance_log_error(instance, "%s: FMUstate is NULL", function);
        return STATUS_ERROR;
    }
    memcpy(&instance->state, state, sizeof(InstanceState));
    return STATUS_OK;
}

Status instance_free_state(Instance *instance, const char *function, void **state) {
    (void)instance;
    (void)function;
    if (state == NULL) return STATUS_OK;
    free(*state);
    *state = NULL;
    return STATUS_OK;
}

/* Serialised form: a fixed header that identifies the model and the layout,
 * then the InstanceState bytes (native byte order: states move between
 * instances of the same binary, not across platforms). */
#define STATE_MAGIC "FMUSTATE"
#define STATE_FORMAT 1u

typedef struct {
    char magic[8];
    uint32_t format;
    uint32_t size;         /* sizeof(InstanceState) */
    char token[40];        /* the instantiation token */
} StateHeader;

size_t instance_serialized_size(void) {
    return sizeof(StateHeader) + sizeof(InstanceState);
}

static void make_header(StateHeader *header) {
    memset(header, 0, sizeof *header);
    memcpy(header->magic, STATE_MAGIC, 8);
    header->format = STATE_FORMAT;
    header->size = (uint32_t)sizeof(InstanceState);
    strncpy(header->token, INSTANTIATION_TOKEN, sizeof header->token - 1);
}

Status instance_serialize(Instance *instance, const char *function, const void *state,
                          unsigned char *buffer, size_t size) {
    StateHeader header;
    if (state == NULL || buffer == NULL) {
        instance_log_error(instance, "%s: FMUstate or buffer is NULL", function);
        return STATUS_ERROR;
    }
    if (size < instance_serialized_size()) {
        instance_log_error(instance, "%s: buffer of %u bytes is smaller than the %u bytes needed",
                           function, (unsigned)size, (unsigned)instance_serialized_size());
        return STATUS_ERROR;
    }
    make_header(&header);
    memcpy(buffer, &header, sizeof header);
    memcpy(buffer + sizeof header, state, sizeof(InstanceState));
    return STATUS_OK;
}

Status instance_deserialize(Instance *instance, const char *function,
                            const unsigned char *buffer, size_t size, void **state) {
    StateHeader expected, found;
    InstanceState checked, *copy;
    if (buffer == NULL || state == NULL) {
        instance_log_error(instance, "%s: buffer or FMUstate pointer is NULL", function);
        return STATUS_ERROR;
    }
    if (size != instance_serialized_size()) {
        instance_log_error(instance, "%s: serialised state has %u bytes, expected %u", function,
                           (unsigned)size, (unsigned)instance_serialized_size());
        return STATUS_ERROR;
    }
    make_header(&expected);
    memcpy(&found, buffer, sizeof found);
    if (memcmp(&expected, &found, sizeof expected) != 0) {
        instance_log_error(instance,
                           "%s: serialised state does not come from this model or build "
                           "(header mismatch; expected model token %s)",
                           function, INSTANTIATION_TOKEN);
        return STATUS_ERROR;
    }
    /* check before touching *state; a non-NULL *state is reused, as fmpy and
     * the Reference FMUs do, otherwise a new one is allocated */
    memcpy(&checked, buffer + sizeof found, sizeof checked);
    if ((unsigned)checked.phase > PHASE_TERMINATED) {
        instance_log_error(instance, "%s: serialised state has an invalid phase %d", function,
                           (int)checked.phase);
        return STATUS_ERROR;
    }
    copy = (InstanceState *)(*state != NULL ? *state : malloc(sizeof(InstanceState)));
    if (copy == NULL) {
        instance_log_error(instance, "%s: out of memory", function);
        return STATUS_ERROR;
    }
    memcpy(copy, &checked, sizeof checked);
    *state = copy;
    return STATUS_OK;
}
