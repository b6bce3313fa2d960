/* LVCA: collision avoidance on the linear velocity only, for N_ROBOTS robots
 * (docs/method.md; paper eqs. 7-14).
 *
 * A zero-time block: the outputs are a function of the inputs and the
 * parameters at the same instant (direct feedthrough). Every robot's v_new is
 * computed from one snapshot of all the inputs by the same C kernel the
 * Python library uses, so the FMU and the library agree to the last bit; the
 * force is paper eq. 14, f = -k_v (v_ref - v_new).
 *
 * The parameter variant chooses the filter. 0, the default: the paper's
 * (lvca_kernel.c, lvca.lvca_filter); there is no state and doStep only marks
 * time. 1: the safe variant (lvca_safe.c, lvca.lvca_filter_safe, docs/method.md
 * "The safe variant"), from each robot's footprint_radius and braking model
 * (brake_*) and the step h; it keeps the hold's state (lvca.HoldState: where
 * a held robot settled), which the outputs read and each doStep advances: the
 * outputs at a communication point are those of the state at that point and
 * the current inputs, and doStep moves the state on as lvca_filter_safe does
 * once per step. doStep refuses a step longer than h, the time the bound lets
 * a command hold.
 *
 * Static obstacles (docs/method.md, "Static obstacles") are parameters: the
 * first n_circles circles and n_segments segments of the build's capacity
 * (config.h). Both variants apply them as lvca.lvca_filter and
 * lvca.lvca_filter_safe do: the paper's filter cuts for them after the
 * pairs (lvca_obstacles.c), and the safe pass keeps the footprints off them.
 *
 * The kernel runs lazily, on the first get after any input or parameter
 * changed, rather than in every setter: a master sets 5 N inputs one by one
 * and then reads the outputs once.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>

#include <string.h>

#include "lvca_kernel.h"
#include "lvca_obstacles.h"
#include "lvca_safe.h"
#include "model.h"

/* Start values: they must equal the start attributes in FMI2.xml and
 * FMI3.xml (the build generates both from these numbers' twins in
 * models/LVCA/description.py; a test reads them back through the FMUs). */
#define DEFAULT_TAU    5.0    /* s, the paper's */
#define DEFAULT_K_V    25.0   /* N.s/m, the paper's */
#define DEFAULT_RADIUS 0.5    /* m, the paper's */
#define DEFAULT_V_MAX  0.5    /* m/s */
#define DEFAULT_VARIANT 0.0   /* the paper's filter */
#define DEFAULT_H      0.01   /* s, the scenarios' default step */
#define DEFAULT_FOOTPRINT_RADIUS 0.3  /* m, the scenarios' default */
#define DEFAULT_BRAKE_LAG   0.0       /* s */
#define DEFAULT_BRAKE_DECEL INFINITY  /* m/s^2: no limit (the descriptions say DBL_MAX) */
#define DEFAULT_BRAKE_DELAY 0.0       /* s */
#define DEFAULT_BRAKE_CREEP 0.0       /* m/s */
/* an unused obstacle slot is still a valid obstacle, so that any slot a
 * count takes in is one the setters let through */
#define DEFAULT_CIRCLE_R    1.0       /* m */
#define DEFAULT_SEGMENT_BX  1.0       /* m: a = (0, 0), b = (1, 0) */

void model_set_defaults(ModelData *m) {
    int i;
    m->tau = DEFAULT_TAU;
    m->k_v = DEFAULT_K_V;
    m->variant = DEFAULT_VARIANT;
    m->h = DEFAULT_H;
    for (i = 0; i < N_ROBOTS; i++) {
        m->radius[i] = DEFAULT_RADIUS;
        m->v_max[i] = DEFAULT_V_MAX;
        m->footprint_radius[i] = DEFAULT_FOOTPRINT_RADIUS;
        m->brake_lag[i] = DEFAULT_BRAKE_LAG;
        m->brake_decel[i] = DEFAULT_BRAKE_DECEL;
        m->brake_delay[i] = DEFAULT_BRAKE_DELAY;
        m->brake_creep[i] = DEFAULT_BRAKE_CREEP;
        m->anchor[2 * i] = m->anchor[2 * i + 1] = 0.0;
        m->anchored[i] = 0;
        m->x[i] = 0.0;
        m->y[i] = 0.0;
        m->theta[i] = 0.0;
        m->v[i] = 0.0;
        m->v_ref[i] = 0.0;
        m->v_new[i] = 0.0;
        m->force[i] = 0.0;
        m->v_paper[i] = 0.0;
        m->next_anchor[2 * i] = m->next_anchor[2 * i + 1] = 0.0;
        m->next_anchored[i] = 0;
    }
    m->n_circles = m->n_segments = 0.0;
    memset(m->circles, 0, sizeof m->circles);
    memset(m->segments, 0, sizeof m->segments);
    for (i = 0; i < N_CIRCLES; i++) m->circles[CIRCLE_STRIDE * i + co_r] = DEFAULT_CIRCLE_R;
    for (i = 0; i < N_SEGMENTS; i++) m->segments[SEGMENT_STRIDE * i + so_bx] = DEFAULT_SEGMENT_BX;
    m->outputs_valid = 0;
}

void model_initialize(ModelData *m) { m->outputs_valid = 0; }

static ModelStatus update_outputs(ModelData *m, char *message, size_t message_size);

static int safe_variant(const ModelData *m) { return m->variant == 1.0; }

ModelStatus model_do_step(ModelData *m, double h, char *message, size_t message_size) {
    /* the paper's filter has no state: the outputs at the next communication
     * point follow from the inputs set for it */
    if (!safe_variant(m)) return MODEL_OK;
    if (h > m->h * (1.0 + 1e-9)) {
        snprintf(message, message_size, "doStep of %g s is longer than the parameter h = %g s: the safe "
                 "variant's bound lets a command hold for h only; set h to the master's step", h, m->h);
        return MODEL_ERROR;
    }
    /* the state after this step is that of the outputs for the current inputs
     * (computed now if no one asked for them) */
    if (!m->outputs_valid && update_outputs(m, message, message_size) != MODEL_OK) return MODEL_ERROR;
    memcpy(m->anchor, m->next_anchor, sizeof m->anchor);
    memcpy(m->anchored, m->next_anchored, sizeof m->anchored);
    m->outputs_valid = 0;
    return MODEL_OK;
}

static const char *const global_names[ROBOT_BASE] = { "time", "tau", "k_v", "variant", "h" };
static const char *const field_names[ROBOT_STRIDE] = {
    "x", "y", "theta", "v", "v_ref", "radius", "v_max", "v_new", "force",
    "footprint_radius", "brake_lag", "brake_decel", "brake_delay", "brake_creep",
};
static const char *const circle_names[CIRCLE_STRIDE] = { "cx", "cy", "r" };
static const char *const segment_names[SEGMENT_STRIDE] = { "ax", "ay", "bx", "by" };

static int is_robot_vr(ValueReference vr) {
    return (unsigned)vr >= ROBOT_BASE && (unsigned)vr < OBSTACLE_BASE;
}

/* The global's name, or a robot's or an obstacle's field name ("v_new",
 * "cx"); see variable_label for the full "robot<i>.<field>". */
const char *model_variable_name(ValueReference vr) {
    unsigned u = (unsigned)vr;
    if (u < ROBOT_BASE) return global_names[vr];
    if (u < OBSTACLE_BASE) return field_names[(u - ROBOT_BASE) % ROBOT_STRIDE];
    if (vr == vr_n_circles) return "n_circles";
    if (vr == vr_n_segments) return "n_segments";
    if (u < SEGMENT_BASE) return circle_names[(u - CIRCLE_BASE) % CIRCLE_STRIDE];
    if (u < N_VARIABLES) return segment_names[(u - SEGMENT_BASE) % SEGMENT_STRIDE];
    return "?";
}

/* The variable's name as the model description spells it ("robot3.v_new",
 * "circle1.r", "segment2.bx"). */
static const char *variable_label(ValueReference vr, char *buffer, size_t size) {
    unsigned u = (unsigned)vr;
    if (is_robot_vr(vr))
        snprintf(buffer, size, "robot%u.%s", (u - ROBOT_BASE) / ROBOT_STRIDE + 1, model_variable_name(vr));
    else if (u >= CIRCLE_BASE && u < SEGMENT_BASE)
        snprintf(buffer, size, "circle%u.%s", (u - CIRCLE_BASE) / CIRCLE_STRIDE + 1, model_variable_name(vr));
    else if (u >= SEGMENT_BASE && u < N_VARIABLES)
        snprintf(buffer, size, "segment%u.%s", (u - SEGMENT_BASE) / SEGMENT_STRIDE + 1, model_variable_name(vr));
    else
        return model_variable_name(vr);
    return buffer;
}

/* Where an obstacle parameter lives (the counts included), or NULL. */
static double *obstacle_slot(ModelData *m, ValueReference vr) {
    unsigned u = (unsigned)vr;
    if (vr == vr_n_circles) return &m->n_circles;
    if (vr == vr_n_segments) return &m->n_segments;
    if (u >= CIRCLE_BASE && u < SEGMENT_BASE) return &m->circles[u - CIRCLE_BASE];
    if (u >= SEGMENT_BASE && u < N_VARIABLES) return &m->segments[u - SEGMENT_BASE];
    return NULL;
}

/* The obstacles in use; a segment shorter than lvca.obstacles.MIN_SEGMENT is
 * refused here, not by its setters: its ends are set one coordinate at a
 * time. */
#define MIN_SEGMENT 1e-9  /* m */
static ModelStatus used_obstacles(const ModelData *m, lvca_obstacles *ob, char *message, size_t message_size) {
    int s;
    ob->n_circles = (int)m->n_circles;
    ob->circles = m->circles;
    ob->n_segments = (int)m->n_segments;
    ob->segments = m->segments;
    for (s = 0; s < ob->n_segments; s++) {
        const double *e = m->segments + SEGMENT_STRIDE * s;
        if (hypot(e[so_bx] - e[so_ax], e[so_by] - e[so_ay]) < MIN_SEGMENT) {
            snprintf(message, message_size, "segment%d = (%g, %g)-(%g, %g) m is degenerate (its ends closer "
                     "than %g m): give it two distinct ends, or a circle instead", s + 1, e[so_ax], e[so_ay],
                     e[so_bx], e[so_by], MIN_SEGMENT);
            return MODEL_ERROR;
        }
    }
    return MODEL_OK;
}

/* Runs the kernel on the current inputs (and, in the safe variant, the hold
 * state: the state after the step goes to next_anchor and next_anchored). The
 * setters have already refused every value the kernels would reject, so only
 * memory can fail. The model data must stay plain bytes for the FMU state
 * functions, so the kernels' scratch is not kept there: up to 64 KiB (a few
 * hundred robots) it is one fixed-size buffer on the stack, the paper
 * kernel's workspace (lvca_workspace_init) and then the safe pass's scratch,
 * so that an evaluation allocates nothing; beyond, NULL lets the kernels
 * allocate it. */
#define PAPER_BYTES LVCA_WORKSPACE_BYTES(N_ROBOTS)
#define SAFE_BYTES LVCA_SAFE_SCRATCH_BYTES(N_ROBOTS)
#if PAPER_BYTES <= 65536 && SAFE_BYTES <= 65536
#define SCRATCH_DOUBLES ((PAPER_BYTES > SAFE_BYTES ? PAPER_BYTES : SAFE_BYTES) / 8 + 1)
#endif
static ModelStatus update_outputs(ModelData *m, char *message, size_t message_size) {
    int bad_index = 0, bad_field, status, i, safe = safe_variant(m);
    lvca_workspace *workspace = NULL;
    void *safe_scratch = NULL;
    lvca_obstacles ob;
    if (used_obstacles(m, &ob, message, message_size) != MODEL_OK) return MODEL_ERROR;
#ifdef SCRATCH_DOUBLES
    double scratch[SCRATCH_DOUBLES];
    workspace = lvca_workspace_init(scratch, sizeof scratch, N_ROBOTS);
    safe_scratch = scratch;
#endif
    status = lvca_solve(N_ROBOTS, m->x, m->y, m->theta, m->v, m->v_ref, m->radius, m->v_max,
                        m->tau, m->k_v, safe ? m->v_paper : m->v_new, safe ? NULL : m->force,
                        workspace);
    if (status == LVCA_ERR_INPUT) {
        bad_field = lvca_find_bad_input(N_ROBOTS, m->x, m->y, m->theta, m->v, m->v_ref, m->radius,
                                        N_ROBOTS, m->v_max, N_ROBOTS, m->tau, &bad_index);
        snprintf(message, message_size, "the LVCA kernel refused its input (field %d, robot%d; "
                 "tau = %g s)", bad_field, bad_index + 1, m->tau);
        return MODEL_ERROR;
    }
    if (status == LVCA_OK && ob.n_circles + ob.n_segments > 0) {
        /* after the pairs, as lvca.lvca_filter; the force follows the cut */
        status = lvca_obstacles_apply(N_ROBOTS, m->x, m->y, m->theta, m->v_ref, m->radius, m->tau, &ob,
                                      safe ? m->v_paper : m->v_new, NULL);
        if (status == LVCA_OK && !safe)
            for (i = 0; i < N_ROBOTS; i++) m->force[i] = -m->k_v * (m->v_ref[i] - m->v_new[i]);  /* eq. 14 */
    }
    if (status == LVCA_OK && safe) {
        memcpy(m->next_anchor, m->anchor, sizeof m->anchor);
        memcpy(m->next_anchored, m->anchored, sizeof m->anchored);
        status = lvca_safe_solve(N_ROBOTS, m->x, m->y, m->theta, m->v, m->v_ref, m->v_max, m->v_paper, m->h,
                                 m->footprint_radius, m->brake_lag, m->brake_decel, m->brake_delay,
                                 m->brake_creep, ob.n_circles + ob.n_segments > 0 ? &ob : NULL, m->next_anchor, m->next_anchored, m->v_new, NULL,
                                 NULL, NULL, safe_scratch, NULL);
        for (i = 0; i < N_ROBOTS; i++) m->force[i] = -m->k_v * (m->v_ref[i] - m->v_new[i]);  /* eq. 14 */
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
    if (vr == vr_variant) { *value = m->variant; return MODEL_OK; }
    if (vr == vr_h) { *value = m->h; return MODEL_OK; }
    if (obstacle_slot((ModelData *)m, vr) != NULL) { *value = *obstacle_slot((ModelData *)m, vr); return MODEL_OK; }
    if (!is_robot_vr(vr)) {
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
    case ro_force:  *value = m->force[robot]; break;
    case ro_footprint_radius: *value = m->footprint_radius[robot]; break;
    case ro_brake_lag:   *value = m->brake_lag[robot]; break;
    case ro_brake_decel: *value = m->brake_decel[robot]; break;
    case ro_brake_delay: *value = m->brake_delay[robot]; break;
    default:             *value = m->brake_creep[robot]; break;
    }
    return MODEL_OK;
}

#include "setters.h"

static ParameterSlot parameter_slot(ModelData *m, ValueReference vr) {
    ParameterSlot p = { NULL, 0, 0 };
    unsigned robot, field;
    if (vr == vr_tau) { p.slot = &m->tau; p.must_be_positive = 1; return p; }
    if (vr == vr_k_v) { p.slot = &m->k_v; return p; }
    if (vr == vr_variant) { p.slot = &m->variant; return p; }  /* 0 or 1: model_set_float64 */
    if (vr == vr_h) { p.slot = &m->h; p.must_be_positive = 1; return p; }
    if (vr == vr_n_circles || vr == vr_n_segments) { p.slot = obstacle_slot(m, vr); p.must_be_nonnegative = 1; return p; }
    if (obstacle_slot(m, vr) != NULL) {
        p.slot = obstacle_slot(m, vr);
        p.must_be_positive = (unsigned)vr < SEGMENT_BASE && ((unsigned)vr - CIRCLE_BASE) % CIRCLE_STRIDE == co_r;
        return p;
    }
    if (!is_robot_vr(vr)) return p;
    robot = ((unsigned)vr - ROBOT_BASE) / ROBOT_STRIDE;
    field = ((unsigned)vr - ROBOT_BASE) % ROBOT_STRIDE;
    switch (field) {
    case ro_radius: p.slot = &m->radius[robot]; p.must_be_positive = 1; break;
    case ro_v_max: p.slot = &m->v_max[robot]; p.must_be_nonnegative = 1; break;
    case ro_footprint_radius: p.slot = &m->footprint_radius[robot]; p.must_be_positive = 1; break;
    case ro_brake_lag: p.slot = &m->brake_lag[robot]; p.must_be_nonnegative = 1; break;
    case ro_brake_decel: p.slot = &m->brake_decel[robot]; p.must_be_positive = 1; break;
    case ro_brake_delay: p.slot = &m->brake_delay[robot]; p.must_be_nonnegative = 1; break;
    case ro_brake_creep: p.slot = &m->brake_creep[robot]; p.must_be_nonnegative = 1; break;
    default: break;
    }
    return p;
}

/* Whether vr is robot field `field` of some robot. */
static int is_field(ValueReference vr, unsigned field) {
    return is_robot_vr(vr) && ((unsigned)vr - ROBOT_BASE) % ROBOT_STRIDE == field;
}

/* Where an input lives, or NULL. */
static double *input_slot(ModelData *m, ValueReference vr) {
    unsigned robot, field;
    if (!is_robot_vr(vr)) return NULL;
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
    if ((vr == vr_tau || is_field(vr, ro_brake_decel)) && (value == INFINITY || value == DBL_MAX))
        value = INFINITY;  /* brake_decel = inf: no deceleration limit, likewise */
    else if (setter_check_value(vr, name, value, message, message_size) != MODEL_OK)
        return MODEL_ERROR;
    if (vr == vr_variant && value != 0.0 && value != 1.0) {
        snprintf(message, message_size, "variant = %g: must be 0 (the paper's filter) or 1 (the safe "
                 "variant); the value was not set", value);
        return MODEL_ERROR;
    }
    if ((vr == vr_n_circles && !(value >= 0.0 && value <= N_CIRCLES && value == floor(value)))
        || (vr == vr_n_segments && !(value >= 0.0 && value <= N_SEGMENTS && value == floor(value)))) {
        snprintf(message, message_size, "%s = %g: must be a whole number from 0 to %d, this build's capacity; "
                 "build an LVCA FMU with room for more (python -m models.build --lvca-circles C "
                 "--lvca-segments S); the value was not set", name, value,
                 vr == vr_n_circles ? N_CIRCLES : N_SEGMENTS);
        return MODEL_ERROR;
    }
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
