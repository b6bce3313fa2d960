/* FaultPlant: a kinematic unicycle with first-order lags on v and omega that
 * fails on purpose, for testing how the orchestrator copes with a bad FMU.
 *
 *   dx/dt = v cos(theta), dy/dt = v sin(theta), dtheta/dt = omega
 *   dv/dt = (v_ref - v)/T_v,  domega/dt = (omega_ref - omega)/T_w
 *
 * integrated by the shared RK4 (models/src/rk4.h) in ceil(h/h_int) sub-steps.
 * The robot starts at rest at (x0, y0) heading theta0.
 *
 * Faults, each a time in s measured by the model's own clock (the sum of the
 * step sizes since initialisation, compared with a tolerance of 1e-9 s); a
 * negative time (the default, -1) means never:
 *   nan_at       the outputs x, y, theta, v, omega read NaN from then on;
 *   error_at     the doStep that starts at or after it returns fmi2Error,
 *                with a log message;
 *   segfault_at  that doStep writes through a NULL pointer (SIGSEGV);
 *   abort_at     that doStep calls abort() (SIGABRT);
 *   hang_at      that doStep sleeps forever (a loop of sleep(1)).
 * Before a crash or a hang it writes one line to stderr naming the fault and
 * the time. The faults are armed only when x0 > arm_x0_above (default -1e300:
 * always), so that in a sweep only some episodes fail.
 * Refusals: setting refuse to anything but 0, or m to a value <= 0, is refused
 * by the setter with a logged message, as the Unicycle refuses m = -30.
 */
#define _POSIX_C_SOURCE 200112L  /* sleep() under -std=c99 */

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "model.h"

#define TIME_TOLERANCE 1e-9  /* s */

/* Must equal the start attributes in FMI2.xml (a test reads them back). */
void model_set_defaults(ModelData *m) {
    m->x0 = 0.0;
    m->y0 = 0.0;
    m->theta0 = 0.0;
    m->T_v = 0.1;
    m->T_w = 0.1;
    m->h_int = 0.001;
    m->m = 1.0;
    m->nan_at = -1.0;
    m->error_at = -1.0;
    m->segfault_at = -1.0;
    m->abort_at = -1.0;
    m->hang_at = -1.0;
    m->refuse = 0.0;
    m->arm_x0_above = -1e300;
    m->v_ref = 0.0;
    m->omega_ref = 0.0;
    model_initialize(m);
}

void model_initialize(ModelData *m) {
    m->inv_T_v = 1.0 / m->T_v;
    m->inv_T_w = 1.0 / m->T_w;
    m->s[S_X] = m->x0;
    m->s[S_Y] = m->y0;
    m->s[S_THETA] = m->theta0;
    m->s[S_V] = 0.0;
    m->s[S_OMEGA] = 0.0;
    m->t = 0.0;
}

/* Whether a fault set for time `at` (s) is due at the model time t (s). */
static int due(const ModelData *m, double at, double t) {
    return at >= 0.0 && m->x0 > m->arm_x0_above && t >= at - TIME_TOLERANCE;
}

static void announce(const char *fault, double at, double t) {
    fprintf(stderr, "FaultPlant: %s = %g s reached at t = %.9g s\n", fault, at, t);
    fflush(stderr);
}

static inline void derivatives(const ModelData *m, const double *s, double *ds) {
    ds[S_X] = s[S_V] * cos(s[S_THETA]);
    ds[S_Y] = s[S_V] * sin(s[S_THETA]);
    ds[S_THETA] = s[S_OMEGA];
    ds[S_V] = (m->v_ref - s[S_V]) * m->inv_T_v;
    ds[S_OMEGA] = (m->omega_ref - s[S_OMEGA]) * m->inv_T_w;
}

#include "rk4.h"

ModelStatus model_do_step(ModelData *m, double h, char *message, size_t message_size) {
    const double t = m->t;
    long bad;
    if (due(m, m->hang_at, t)) {
        announce("hang_at", m->hang_at, t);
        for (;;) sleep(1);
    }
    if (due(m, m->segfault_at, t)) {
        volatile int *volatile null = NULL;  /* volatile: the compiler may not drop the store */
        announce("segfault_at", m->segfault_at, t);
        *null = 1;
        raise(SIGSEGV);  /* only if page 0 were mapped */
    }
    if (due(m, m->abort_at, t)) {
        announce("abort_at", m->abort_at, t);
        abort();
    }
    if (due(m, m->error_at, t)) {
        snprintf(message, message_size,
                 "injected error: error_at = %g s reached (fault-injection FMU)", m->error_at);
        return MODEL_ERROR;
    }
    if (rk4_advance(m, h, m->h_int, &bad, message, message_size) != MODEL_OK) return MODEL_ERROR;
    if (bad >= 0) {
        snprintf(message, message_size, "the state became non-finite (component %ld = %g)",
                 bad, m->s[bad]);
        return MODEL_ERROR;
    }
    m->t = t + h;
    return MODEL_OK;
}

static const char *const variable_names[N_VARIABLES] = {
    "time", "v_ref", "omega_ref", "x", "y", "theta", "v", "omega",
    "x0", "y0", "theta0", "T_v", "T_w", "h_int", "m",
    "nan_at", "error_at", "segfault_at", "abort_at", "hang_at", "refuse", "arm_x0_above",
};

const char *model_variable_name(ValueReference vr) {
    return ((unsigned)vr < N_VARIABLES) ? variable_names[vr] : "?";
}

static double *parameter(ModelData *m, ValueReference vr) {
    switch (vr) {
    case vr_x0:          return &m->x0;
    case vr_y0:          return &m->y0;
    case vr_theta0:      return &m->theta0;
    case vr_T_v:         return &m->T_v;
    case vr_T_w:         return &m->T_w;
    case vr_h_int:       return &m->h_int;
    case vr_m:           return &m->m;
    case vr_nan_at:      return &m->nan_at;
    case vr_error_at:    return &m->error_at;
    case vr_segfault_at: return &m->segfault_at;
    case vr_abort_at:    return &m->abort_at;
    case vr_hang_at:     return &m->hang_at;
    case vr_refuse:      return &m->refuse;
    case vr_arm_x0_above: return &m->arm_x0_above;
    default:             return NULL;
    }
}

ModelStatus model_get_float64(const ModelData *m, ValueReference vr, double *value,
                              char *message, size_t message_size) {
    const int poisoned = due(m, m->nan_at, m->t);
    double *p;
    switch (vr) {
    case vr_v_ref:     *value = m->v_ref; return MODEL_OK;
    case vr_omega_ref: *value = m->omega_ref; return MODEL_OK;
    case vr_x:         *value = poisoned ? NAN : m->s[S_X]; return MODEL_OK;
    case vr_y:         *value = poisoned ? NAN : m->s[S_Y]; return MODEL_OK;
    case vr_theta:     *value = poisoned ? NAN : m->s[S_THETA]; return MODEL_OK;
    case vr_v:         *value = poisoned ? NAN : m->s[S_V]; return MODEL_OK;
    case vr_omega:     *value = poisoned ? NAN : m->s[S_OMEGA]; return MODEL_OK;
    default: break;
    }
    p = parameter((ModelData *)m, vr);  /* read only */
    if (p == NULL) {
        /* vr_time is answered by the instance layer, which owns the clock */
        snprintf(message, message_size, "unknown value reference %u", (unsigned)vr);
        return MODEL_ERROR;
    }
    *value = *p;
    return MODEL_OK;
}

#include "setters.h"

ModelStatus model_set_float64(ModelData *m, ValueReference vr, double value,
                              bool parameters_locked, char *message, size_t message_size) {
    const char *name = model_variable_name(vr);
    ParameterSlot slot = { NULL, 0, 0 };

    if (setter_check_value(vr, name, value, message, message_size) != MODEL_OK) return MODEL_ERROR;
    if (vr == vr_v_ref) { m->v_ref = value; return MODEL_OK; }
    if (vr == vr_omega_ref) { m->omega_ref = value; return MODEL_OK; }
    if (vr == vr_refuse && value != 0.0 && !parameters_locked) {
        snprintf(message, message_size,
                 "refuse = %g is out of range: it must be 0 (the fault-injection FMU "
                 "refuses it on purpose)", value);
        return MODEL_ERROR;
    }
    slot.slot = parameter(m, vr);
    /* the time constants divide, h_int sets a step size, m must be > 0 like the Unicycle's */
    slot.must_be_positive = vr == vr_T_v || vr == vr_T_w || vr == vr_h_int || vr == vr_m;
    if (setter_set_parameter(slot, vr, name, value, parameters_locked, message, message_size) != MODEL_OK)
        return MODEL_ERROR;
    model_initialize(m);  /* keep the outputs (x = x0, ...) valid during initialisation */
    return MODEL_OK;
}
