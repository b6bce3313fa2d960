/* LVCA: collision avoidance on the linear velocity only, for N_ROBOTS robots
 * (docs/method.md; paper eqs. 7-14).
 *
 * A zero-time block: the outputs are a pure function of the inputs and the
 * parameters at the same instant (direct feedthrough), there is no state, and
 * doStep only marks time. Every robot's v_new is computed from one snapshot
 * of all the inputs by the same C kernel the Python library uses
 * (lvca_kernel.c), so the FMU and lvca.lvca_filter agree to the last bit;
 * the force is paper eq. 14, f = -k_v (v_ref - v_new).
 *
 * The kernel runs lazily, on the first get after any input or parameter
 * changed, rather than in every setter: a master sets 5 N inputs one by one
 * and then reads the outputs once.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>

#include "lvca_kernel.h"
#include "model.h"

/* Start values: they must equal the start attributes in FMI2.xml and
 * FMI3.xml (the build generates both from these numbers' twins in
 * models/LVCA/description.py; a test reads them back through the FMUs). */
#define DEFAULT_TAU    5.0    /* s, the paper's */
#define DEFAULT_K_V    25.0   /* N.s/m, the paper's */
#define DEFAULT_RADIUS 0.5    /* m, the paper's */
#define DEFAULT_V_MAX  0.5    /* m/s */

void model_set_defaults(ModelData *m) {
    int i;
    m->tau = DEFAULT_TAU;
    m->k_v = DEFAULT_K_V;
    for (i = 0; i < N_ROBOTS; i++) {
        m->radius[i] = DEFAULT_RADIUS;
        m->v_max[i] = DEFAULT_V_MAX;
        m->x[i] = 0.0;
        m->y[i] = 0.0;
        m->theta[i] = 0.0;
        m->v[i] = 0.0;
        m->v_ref[i] = 0.0;
        m->v_new[i] = 0.0;
        m->force[i] = 0.0;
    }
    m->outputs_valid = 0;
}

void model_initialize(ModelData *m) { m->outputs_valid = 0; }

ModelStatus model_do_step(ModelData *m, double h, char *message, size_t message_size) {
    /* no state: the outputs at the next communication point follow from the
     * inputs set for it */
    (void)m;
    (void)h;
    (void)message;
    (void)message_size;
    return MODEL_OK;
}

static const char *const global_names[ROBOT_BASE] = { "time", "tau", "k_v" };
static const char *const field_names[ROBOT_STRIDE] = {
    "x", "y", "theta", "v", "v_ref", "radius", "v_max", "v_new", "force",
};

/* The global's name, or a robot variable's field name ("v_new"); see
 * variable_label for the full "robot<i>.<field>". */
const char *model_variable_name(ValueReference vr) {
    if ((unsigned)vr < ROBOT_BASE) return global_names[vr];
    if ((unsigned)vr < N_VARIABLES) return field_names[((unsigned)vr - ROBOT_BASE) % ROBOT_STRIDE];
    return "?";
}

/* The variable's name as the model description spells it ("robot3.v_new"). */
static const char *variable_label(ValueReference vr, char *buffer, size_t size) {
    if ((unsigned)vr < ROBOT_BASE || (unsigned)vr >= N_VARIABLES) return model_variable_name(vr);
    snprintf(buffer, size, "robot%u.%s", ((unsigned)vr - ROBOT_BASE) / ROBOT_STRIDE + 1,
             model_variable_name(vr));
    return buffer;
}

/* Runs the kernel on the current inputs. The setters have already refused
 * every value the kernel would reject, so only memory can fail. The model
 * data must stay plain bytes for the FMU state functions, so the kernel's
 * scratch is not kept there: up to 64 KiB (a few hundred robots) it is a
 * fixed-size workspace on the stack (lvca_workspace_init), so that an
 * evaluation allocates nothing; beyond, NULL lets the kernel allocate it. */
#if LVCA_WORKSPACE_BYTES(N_ROBOTS) <= 65536
#define SCRATCH_DOUBLES (LVCA_WORKSPACE_BYTES(N_ROBOTS) / 8 + 1)
#endif
static ModelStatus update_outputs(ModelData *m, char *message, size_t message_size) {
    int bad_index = 0, bad_field, status;
    lvca_workspace *workspace = NULL;
#ifdef SCRATCH_DOUBLES
    double scratch[SCRATCH_DOUBLES];
    workspace = lvca_workspace_init(scratch, sizeof scratch, N_ROBOTS);
#endif
    status = lvca_solve(N_ROBOTS, m->x, m->y, m->theta, m->v, m->v_ref, m->radius, m->v_max,
                        m->tau, m->k_v, m->v_new, m->force, workspace);
    if (status == LVCA_ERR_INPUT) {
        bad_field = lvca_find_bad_input(N_ROBOTS, m->x, m->y, m->theta, m->v, m->v_ref, m->radius,
                                        N_ROBOTS, m->v_max, N_ROBOTS, m->tau, &bad_index);
        snprintf(message, message_size, "the LVCA kernel refused its input (field %d, robot%d; "
                 "tau = %g s)", bad_field, bad_index + 1, m->tau);
        return MODEL_ERROR;
    }
    if (status != LVCA_OK) {
        snprintf(message, message_size, "the LVCA kernel failed with status %d (out of memory "
                 "for %d robots?)", status, N_ROBOTS);
        return MODEL_ERROR;
    }
    m->outputs_valid = 1;
    return MODEL_OK;
}

ModelStatus model_get_float64(const ModelData *m, ValueReference vr, double *value,
                              char *message, size_t message_size) {
    unsigned robot, field;

    if (vr == vr_tau) { *value = m->tau; return MODEL_OK; }
    if (vr == vr_k_v) { *value = m->k_v; return MODEL_OK; }
    if ((unsigned)vr < ROBOT_BASE || (unsigned)vr >= N_VARIABLES) {
        /* vr_time is answered by the instance layer, which owns the clock */
        snprintf(message, message_size, "unknown value reference %u", (unsigned)vr);
        return MODEL_ERROR;
    }
    robot = ((unsigned)vr - ROBOT_BASE) / ROBOT_STRIDE;
    field = ((unsigned)vr - ROBOT_BASE) % ROBOT_STRIDE;
    if ((field == ro_v_new || field == ro_force) && !m->outputs_valid) {
        /* The outputs are a cache of a pure function of the other members;
         * the instance is never a const object, so refreshing it here is
         * sound and keeps model.h's read-only getter for the other models. */
        if (update_outputs((ModelData *)m, message, message_size) != MODEL_OK) return MODEL_ERROR;
    }
    switch (field) {
    case ro_x:      *value = m->x[robot]; break;
    case ro_y:      *value = m->y[robot]; break;
    case ro_theta:  *value = m->theta[robot]; break;
    case ro_v:      *value = m->v[robot]; break;
    case ro_v_ref:  *value = m->v_ref[robot]; break;
    case ro_radius: *value = m->radius[robot]; break;
    case ro_v_max:  *value = m->v_max[robot]; break;
    case ro_v_new:  *value = m->v_new[robot]; break;
    default:        *value = m->force[robot]; break;
    }
    return MODEL_OK;
}

#include "setters.h"

static ParameterSlot parameter_slot(ModelData *m, ValueReference vr) {
    ParameterSlot p = { NULL, 0, 0 };
    unsigned robot, field;
    if (vr == vr_tau) { p.slot = &m->tau; p.must_be_positive = 1; return p; }
    if (vr == vr_k_v) { p.slot = &m->k_v; return p; }
    if ((unsigned)vr < ROBOT_BASE || (unsigned)vr >= N_VARIABLES) return p;
    robot = ((unsigned)vr - ROBOT_BASE) / ROBOT_STRIDE;
    field = ((unsigned)vr - ROBOT_BASE) % ROBOT_STRIDE;
    if (field == ro_radius) { p.slot = &m->radius[robot]; p.must_be_positive = 1; }
    if (field == ro_v_max) { p.slot = &m->v_max[robot]; p.must_be_nonnegative = 1; }
    return p;
}

/* Where an input lives, or NULL. */
static double *input_slot(ModelData *m, ValueReference vr) {
    unsigned robot, field;
    if ((unsigned)vr < ROBOT_BASE || (unsigned)vr >= N_VARIABLES) return NULL;
    robot = ((unsigned)vr - ROBOT_BASE) / ROBOT_STRIDE;
    field = ((unsigned)vr - ROBOT_BASE) % ROBOT_STRIDE;
    switch (field) {
    case ro_x:     return &m->x[robot];
    case ro_y:     return &m->y[robot];
    case ro_theta: return &m->theta[robot];
    case ro_v:     return &m->v[robot];
    case ro_v_ref: return &m->v_ref[robot];
    default:       return NULL;
    }
}

ModelStatus model_set_float64(ModelData *m, ValueReference vr, double value,
                              bool parameters_locked, char *message, size_t message_size) {
    char label[32];
    const char *name = variable_label(vr, label, sizeof label);
    double *input;

    /* tau = +inf is the horizon of VO^inf (docs/method.md), not an error. A
     * host may set IEEE infinity, or DBL_MAX where a file or a tool cannot hold
     * inf (XML start values, SSP parameter values, libcosim's parser): both
     * mean +inf, and the getter then answers inf. */
    if (vr == vr_tau && (value == INFINITY || value == DBL_MAX)) value = INFINITY;
    else if (setter_check_value(vr, name, value, message, message_size) != MODEL_OK)
        return MODEL_ERROR;
    input = input_slot(m, vr);
    if (input != NULL) {
        *input = value;
    } else if (setter_set_parameter(parameter_slot(m, vr), vr, name, value, parameters_locked,
                                    message, message_size) != MODEL_OK) {
        return MODEL_ERROR;
    }
    m->outputs_valid = 0;
    return MODEL_OK;
}
