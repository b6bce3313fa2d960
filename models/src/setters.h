/* The checks every model applies when a host sets a variable, shared by the
 * models. model.c includes this after config.h; each model keeps its own
 * parameter table (parameter_slot) and its own input handling.
 */
#ifndef SETTERS_H
#define SETTERS_H

#include <math.h>
#include <stdio.h>

/* Where a parameter lives, and the smallest value it may take. */
typedef struct { double *slot; int must_be_positive; int must_be_nonnegative; } ParameterSlot;

/* Refuses an unknown value reference or a non-finite value: a NaN would
 * silently poison every later output. */
static ModelStatus setter_check_value(ValueReference vr, const char *name, double value,
                                      char *message, size_t message_size) {
    if ((unsigned)vr >= N_VARIABLES) {
        snprintf(message, message_size, "unknown value reference %u", (unsigned)vr);
        return MODEL_ERROR;
    }
    if (!isfinite(value)) {
        snprintf(message, message_size,
                 "%s = %g is not a finite number; the value was not set", name, value);
        return MODEL_ERROR;
    }
    return MODEL_OK;
}

/* Stores a parameter value, or refuses it (leaving the model untouched): not
 * a parameter, fixed parameters locked after initialisation, or out of range. */
static ModelStatus setter_set_parameter(ParameterSlot p, ValueReference vr, const char *name, double value,
                                        bool parameters_locked, char *message, size_t message_size) {
    if (p.slot == NULL) {
        snprintf(message, message_size,
                 "%s (value reference %u) is not an input or a parameter and cannot be set",
                 name, (unsigned)vr);
        return MODEL_ERROR;
    }
    if (parameters_locked) {
        snprintf(message, message_size,
                 "%s is a fixed parameter and cannot be set after initialisation "
                 "(value %g refused); set it before ExitInitializationMode or reset the FMU",
                 name, value);
        return MODEL_ERROR;
    }
    if (p.must_be_positive && !(value > 0.0)) {
        snprintf(message, message_size, "%s = %g is out of range: it must be > 0", name, value);
        return MODEL_ERROR;
    }
    if (p.must_be_nonnegative && !(value >= 0.0)) {
        snprintf(message, message_size, "%s = %g is out of range: it must be >= 0", name, value);
        return MODEL_ERROR;
    }
    *p.slot = value;
    return MODEL_OK;
}

#endif /* SETTERS_H */
