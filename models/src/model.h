/* What a model provides to the shared FMI adapters.
 *
 * A model folder holds config.h (MODEL_IDENTIFIER, INSTANTIATION_TOKEN, the
 * ValueReference enum and the ModelData struct) and model.c, which implements
 * the functions below. The functions know nothing of FMI: they work on plain
 * doubles and report problems as a message, so one model.c serves FMI 2.0 and
 * FMI 3.0 alike (see instance.c, fmi2Functions.c, fmi3Functions.c).
 */
#ifndef MODEL_H
#define MODEL_H

#include <stdbool.h>
#include <stddef.h>

#include "config.h"

typedef enum { MODEL_OK = 0, MODEL_ERROR = 1 } ModelStatus;

/* Put every parameter and input at its start value (the values in FMI2.xml and
 * FMI3.xml) and the state at its initial value. */
void model_set_defaults(ModelData *m);

/* Recompute the initial state from the parameters. Called when leaving
 * initialisation mode. */
void model_initialize(ModelData *m);

/* Read one variable. Fails only for an unknown value reference. */
ModelStatus model_get_float64(const ModelData *m, ValueReference vr, double *value,
                              char *message, size_t message_size);

/* Write one variable. Fails (leaving the model untouched) for an unknown value
 * reference, a variable that cannot be set, a non-finite or out-of-range value,
 * or a parameter while parameters_locked is true. */
ModelStatus model_set_float64(ModelData *m, ValueReference vr, double value,
                              bool parameters_locked, char *message, size_t message_size);

/* Advance the model by h seconds with the inputs held constant. Must not
 * allocate: it runs once per communication step. */
ModelStatus model_do_step(ModelData *m, double h, char *message, size_t message_size);

/* Name of a value reference, for log messages ("?" when unknown). */
const char *model_variable_name(ValueReference vr);

#endif /* MODEL_H */
