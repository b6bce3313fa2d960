/* The FMI-version-independent part of an FMU instance: the life cycle, the
 * clock, the FMU state (get/set/serialise) and error logging. fmi2Functions.c
 * and fmi3Functions.c translate their C API onto these functions, so the two
 * FMUs share one behaviour.
 */
#ifndef INSTANCE_H
#define INSTANCE_H

#include <stdbool.h>
#include <stddef.h>

#include "model.h"

typedef enum {
    PHASE_INSTANTIATED = 0,
    PHASE_INITIALIZATION,
    PHASE_STEP,
    PHASE_TERMINATED
} Phase;

typedef enum { STATUS_OK = 0, STATUS_WARNING, STATUS_ERROR } Status;

/* Everything that get/set FMU state saves and restores. Plain data, no
 * pointers, so a copy or a byte-wise serialisation is a complete snapshot. */
typedef struct {
    Phase phase;
    double time;        /* s, the FMU's own clock: the end of the last doStep */
    double start_time;  /* s */
    ModelData model;
} InstanceState;

typedef struct Instance Instance;

/* Any function pointer: the host's logger, whose type depends on the FMI
 * version. (C allows casts between function pointer types, not to void *.) */
typedef void (*HostCallback)(void);

/* Delivers a formatted message to the host's logger. */
typedef void (*LogFunction)(Instance *instance, Status status, const char *category,
                            const char *message);

struct Instance {
    InstanceState state;
    char *name;
    bool logging_on;
    LogFunction log;
    HostCallback host_logger;  /* the host's callback, called by log */
    void *host_environment;  /* passed back to the host's callback */
};

Instance *instance_new(const char *name, bool logging_on, LogFunction log,
                       HostCallback host_logger, void *host_environment);
void instance_free(Instance *instance);

/* Logs an error, whatever the logging switch: the host has no other way to
 * learn why a call failed. */
void instance_log_error(Instance *instance, const char *format, ...);

/* The call is allowed in the current phase when its bit (1 << phase) is set in
 * allowed_phases; otherwise logs why and returns false. */
bool instance_allowed(Instance *instance, const char *function, unsigned allowed_phases);
#define IN_INSTANTIATED   (1u << PHASE_INSTANTIATED)
#define IN_INITIALIZATION (1u << PHASE_INITIALIZATION)
#define IN_STEP           (1u << PHASE_STEP)
#define IN_TERMINATED     (1u << PHASE_TERMINATED)
#define IN_ANY            (IN_INSTANTIATED | IN_INITIALIZATION | IN_STEP | IN_TERMINATED)

Status instance_reset(Instance *instance);
Status instance_enter_initialization(Instance *instance, const char *function, double start_time);
Status instance_exit_initialization(Instance *instance, const char *function);
Status instance_terminate(Instance *instance, const char *function);

Status instance_get_float64(Instance *instance, const char *function,
                            const unsigned vr[], size_t nvr, double values[]);
Status instance_set_float64(Instance *instance, const char *function,
                            const unsigned vr[], size_t nvr, const double values[]);

Status instance_do_step(Instance *instance, const char *function,
                        double communication_point, double step_size);

/* FMU state: an opaque heap copy of InstanceState. */
Status instance_get_state(Instance *instance, const char *function, void **state);
Status instance_set_state(Instance *instance, const char *function, const void *state);
Status instance_free_state(Instance *instance, const char *function, void **state);
size_t instance_serialized_size(void);
Status instance_serialize(Instance *instance, const char *function, const void *state,
                          unsigned char *buffer, size_t size);
Status instance_deserialize(Instance *instance, const char *function,
                            const unsigned char *buffer, size_t size, void **state);

#endif /* INSTANCE_H */
