/* Fixed-step RK4 over a model's whole state, shared by the models.
 *
 * model.c includes this after defining
 *     static inline void derivatives(const ModelData *m, const double *s, double *ds);
 * for its state m->s of N_STATES doubles. Being a header, each model's
 * derivatives stay inlined into the sub-step loop, which is the whole cost of
 * a doStep.
 */
#ifndef RK4_H
#define RK4_H

#include <math.h>
#include <stdio.h>

/* The largest number of sub-steps one doStep may take; beyond it a step would
 * stall the host for minutes, which is a master's mistake worth reporting. */
#define RK4_MAX_SUBSTEPS 100000000.0

static void rk4_step(ModelData *m, double dt) {
    double k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], tmp[N_STATES];
    double *s = m->s;
    const double half = 0.5 * dt;
    const double sixth = dt / 6.0;
    int i;

    derivatives(m, s, k1);
    for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + half * k1[i];
    derivatives(m, tmp, k2);
    for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + half * k2[i];
    derivatives(m, tmp, k3);
    for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + dt * k3[i];
    derivatives(m, tmp, k4);
    for (i = 0; i < N_STATES; i++) s[i] += sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
}

/* Advances m->s by h (s) in ceil(h/h_int) equal RK4 sub-steps. Fails, with a
 * message, when that would take more than RK4_MAX_SUBSTEPS. On success,
 * *non_finite is the first state component that became NaN or inf, or -1:
 * the model explains that in its own terms. */
static ModelStatus rk4_advance(ModelData *m, double h, double h_int, long *non_finite,
                               char *message, size_t message_size) {
    /* h/h_int is often a whole number that floating point lands just above
     * (0.01/0.001 = 10.000000000000002); the 1e-9 keeps that at 10 sub-steps. */
    const double ratio = ceil(h / h_int - 1e-9);
    if (!(ratio <= RK4_MAX_SUBSTEPS)) {
        snprintf(message, message_size,
                 "communication step %g s needs more than %.0f RK4 sub-steps of h_int = %g s",
                 h, RK4_MAX_SUBSTEPS, h_int);
        return MODEL_ERROR;
    }
    const long n = ratio < 1.0 ? 1 : (long)ratio;
    const double dt = h / (double)n;
    long k;

    for (k = 0; k < n; k++) rk4_step(m, dt);

    *non_finite = -1;
    for (k = 0; k < N_STATES; k++) {
        if (!isfinite(m->s[k])) {
            *non_finite = k;
            break;
        }
    }
    return MODEL_OK;
}

#endif /* RK4_H */
