/* Kinematic unicycle with first-order lags on the forward speed and the yaw rate.
 *
 * A second plant with another interface and other dynamics than the Unicycle,
 * so that the orchestrator's port mapping meets a realistic foreign FMU:
 * inputs speed_cmd (km/h) and yaw_rate_cmd (deg/s); outputs pos_x, pos_y (m),
 * heading (deg), speed (km/h) and accel (m/s2); no yaw-rate output.
 *
 * Internally SI (m, s, rad). With v_c = sat(speed_cmd/3.6, +-v_limit) and
 * omega_c = yaw_rate_cmd*pi/180:
 *
 *   dx/dt     = v cos(theta)
 *   dy/dt     = v sin(theta)
 *   dtheta/dt = omega
 *   dv/dt     = clamp((v_c - v)/T_v, +-a_max)   (speed lag, acceleration limit)
 *   domega/dt = (omega_c - omega)/T_w            (yaw-rate lag)
 *
 * The robot starts at rest at (start_x, start_y) with heading start_heading.
 *
 * Integration: fixed-step classical RK4, n = ceil(h/h_int) equal sub-steps per
 * communication step of length h, inputs constant over the step.
 */
#include <math.h>
#include <stdio.h>

#include "model.h"

/* Unit conversions at the interface (strict C99 has no M_PI). */
#define PI 3.14159265358979323846
#define KMH_PER_MPS 3.6           /* (km/h) / (m/s) */
#define RAD_PER_DEG (PI / 180.0)
#define DEG_PER_RAD (180.0 / PI)

/* Parameter and input start values. They must equal the start attributes in
 * FMI2.xml and FMI3.xml (a test reads them back through the FMUs). */
void model_set_defaults(ModelData *m) {
    m->start_x = 0.0;
    m->start_y = 0.0;
    m->start_heading = 0.0;
    m->T_v = 0.3;
    m->T_w = 0.1;
    m->a_max = 0.5;
    m->v_limit = 1.0;
    m->h_int = 0.001;
    m->speed_cmd = 0.0;
    m->yaw_rate_cmd = 0.0;
    model_initialize(m);
}

static inline double clamp(double value, double limit) {
    return (value > limit) ? limit : ((value < -limit) ? -limit : value);
}

/* The SI targets of the two lags; they depend on an input and a parameter. */
static void update_targets(ModelData *m) {
    m->v_target = clamp(m->speed_cmd / KMH_PER_MPS, m->v_limit);
    m->omega_target = m->yaw_rate_cmd * RAD_PER_DEG;
}

void model_initialize(ModelData *m) {
    m->inv_T_v = 1.0 / m->T_v;
    m->inv_T_w = 1.0 / m->T_w;
    update_targets(m);
    m->s[S_X] = m->start_x;
    m->s[S_Y] = m->start_y;
    m->s[S_THETA] = m->start_heading * RAD_PER_DEG;
    m->s[S_V] = 0.0;        /* the robot starts at rest */
    m->s[S_OMEGA] = 0.0;
}

/* dv/dt (m/s2) at speed v: the lag, then the acceleration limit. */
static inline double acceleration(const ModelData *m, double v) {
    return clamp((m->v_target - v) * m->inv_T_v, m->a_max);
}

static inline void derivatives(const ModelData *m, const double *s, double *ds) {
    const double v = s[S_V];
    ds[S_X] = v * cos(s[S_THETA]);
    ds[S_Y] = v * sin(s[S_THETA]);
    ds[S_THETA] = s[S_OMEGA];
    ds[S_V] = acceleration(m, v);
    ds[S_OMEGA] = (m->omega_target - s[S_OMEGA]) * m->inv_T_w;
}

#include "rk4.h"

ModelStatus model_do_step(ModelData *m, double h, char *message, size_t message_size) {
    long bad;
    if (rk4_advance(m, h, m->h_int, &bad, message, message_size) != MODEL_OK) return MODEL_ERROR;
    if (bad >= 0) {
        snprintf(message, message_size,
                 "the state became non-finite (component %ld = %g); "
                 "check the parameters, e.g. h_int = %g s against T_v = %g s and T_w = %g s",
                 bad, m->s[bad], m->h_int, m->T_v, m->T_w);
        return MODEL_ERROR;
    }
    return MODEL_OK;
}

static const char *const variable_names[N_VARIABLES] = {
    "time", "speed_cmd", "yaw_rate_cmd",
    "pos_x", "pos_y", "heading", "speed", "accel",
    "start_x", "start_y", "start_heading", "T_v", "T_w", "a_max", "v_limit", "h_int",
};

const char *model_variable_name(ValueReference vr) {
    return ((unsigned)vr < N_VARIABLES) ? variable_names[vr] : "?";
}

ModelStatus model_get_float64(const ModelData *m, ValueReference vr, double *value,
                              char *message, size_t message_size) {
    switch (vr) {
    case vr_speed_cmd:     *value = m->speed_cmd; break;
    case vr_yaw_rate_cmd:  *value = m->yaw_rate_cmd; break;
    case vr_pos_x:         *value = m->s[S_X]; break;
    case vr_pos_y:         *value = m->s[S_Y]; break;
    /* as an offset from start_heading, so that heading = start_heading exactly
     * at the start (deg -> rad -> deg need not round-trip) */
    case vr_heading:
        *value = m->start_heading + (m->s[S_THETA] - m->start_heading * RAD_PER_DEG) * DEG_PER_RAD;
        break;
    case vr_speed:         *value = m->s[S_V] * KMH_PER_MPS; break;
    /* follows from the current state and speed_cmd (direct feedthrough) */
    case vr_accel:         *value = acceleration(m, m->s[S_V]); break;
    case vr_start_x:       *value = m->start_x; break;
    case vr_start_y:       *value = m->start_y; break;
    case vr_start_heading: *value = m->start_heading; break;
    case vr_T_v:           *value = m->T_v; break;
    case vr_T_w:           *value = m->T_w; break;
    case vr_a_max:         *value = m->a_max; break;
    case vr_v_limit:       *value = m->v_limit; break;
    case vr_h_int:         *value = m->h_int; break;
    default:
        /* vr_time is answered by the instance layer, which owns the clock */
        snprintf(message, message_size, "unknown value reference %u", (unsigned)vr);
        return MODEL_ERROR;
    }
    return MODEL_OK;
}

#include "setters.h"

/* Where a parameter lives, and the smallest value it may take: the time
 * constants divide, a_max = 0 would freeze the robot, h_int sets a step size;
 * v_limit = 0 (a robot that may only turn) is allowed. */

static ParameterSlot parameter_slot(ModelData *m, ValueReference vr) {
    ParameterSlot p = { NULL, 0, 0 };
    switch (vr) {
    case vr_start_x:       p.slot = &m->start_x; break;
    case vr_start_y:       p.slot = &m->start_y; break;
    case vr_start_heading: p.slot = &m->start_heading; break;
    case vr_T_v:           p.slot = &m->T_v; p.must_be_positive = 1; break;
    case vr_T_w:           p.slot = &m->T_w; p.must_be_positive = 1; break;
    case vr_a_max:         p.slot = &m->a_max; p.must_be_positive = 1; break;
    case vr_v_limit:       p.slot = &m->v_limit; p.must_be_nonnegative = 1; break;
    case vr_h_int:         p.slot = &m->h_int; p.must_be_positive = 1; break;
    default: break;
    }
    return p;
}

ModelStatus model_set_float64(ModelData *m, ValueReference vr, double value,
                              bool parameters_locked, char *message, size_t message_size) {
    const char *name = model_variable_name(vr);

    if (setter_check_value(vr, name, value, message, message_size) != MODEL_OK) return MODEL_ERROR;
    if (vr == vr_speed_cmd || vr == vr_yaw_rate_cmd) {
        if (vr == vr_speed_cmd) m->speed_cmd = value;
        else m->yaw_rate_cmd = value;
        update_targets(m);
        return MODEL_OK;
    }

    if (setter_set_parameter(parameter_slot(m, vr), vr, name, value, parameters_locked,
                             message, message_size) != MODEL_OK)
        return MODEL_ERROR;
    /* keep the outputs (pos_x = start_x, ...) and derived constants valid during initialisation */
    model_initialize(m);
    return MODEL_OK;
}
