/* step_ops.c - the plants' FMI calls (as csrc/fastcall.c makes them, with FMUPlant's
 * scaled ports) and the blocks orchestrator._step runs in C, each in the order of operations
 * of its Python reference (see step.c). */
#include "step.h"

/* ------------------------------------------------------------------------ */
/* one step                                                                  */

/* every plant's outputs (fastcall.c lvca_read_all); the failing index or -1 */
long step_read_all(Chain *c, int *status)
{
    plant_t *p = c->plants;
    for (Py_ssize_t i = 0; i < c->n_plants; i++) {
        *c->current = (long)i;
        int s = p[i].fmi_version == 3
            ? ((get3_t)p[i].get)(p[i].instance, p[i].vr_out, p[i].n_out, p[i].out, p[i].n_out)
            : ((get2_t)p[i].get)(p[i].instance, p[i].vr_out, p[i].n_out, p[i].out);
        *c->current = -1;
        c->calls++;
        if (FAILED(s)) {
            *status = s;
            return (long)i;
        }
    }
    return -1;
}

/* set inputs and doStep of every plant (fastcall.c lvca_step_all) */
long step_step_all(Chain *c, double t, double h, int *status, int *phase)
{
    plant_t *p = c->plants;
    bool event, terminate, early;
    double last;
    for (Py_ssize_t i = 0; i < c->n_plants; i++) {
        int s;
        *c->current = (long)i;
        if (p[i].fmi_version == 3) {
            s = ((set3_t)p[i].set)(p[i].instance, p[i].vr_in, p[i].n_in, p[i].in, p[i].n_in);
            if (FAILED(s)) {
                *c->current = -1;
                *status = s;
                *phase = 0;
                return (long)i;
            }
            terminate = false;
            s = ((do3_t)p[i].do_step)(p[i].instance, t, h, true, &event, &terminate, &early, &last);
            if (!FAILED(s) && terminate)
                s = TERMINATE_REQUESTED;
        } else {
            s = ((set2_t)p[i].set)(p[i].instance, p[i].vr_in, p[i].n_in, p[i].in);
            if (FAILED(s)) {
                *c->current = -1;
                *status = s;
                *phase = 0;
                return (long)i;
            }
            s = ((do2_t)p[i].do_step)(p[i].instance, t, h, 1);
        }
        *c->current = -1;
        c->calls++;
        if (FAILED(s)) {
            *status = s;
            *phase = 1;
            return (long)i;
        }
    }
    return -1;
}

/* FMUPlant._scatter_outputs of every scaled plant; -1 with ValueError as math.remainder raises */
int step_scatter(Chain *c)
{
    for (Py_ssize_t j = 0; j < c->n_scaled; j++) {
        scaled_t *s = &c->scaled[j];
        double *d = c->data + s->row * c->width;
        for (int q = 0; q < s->n_out; q++)
            d[s->cols[q]] = s->scale[q] * s->out[q];
        if (!s->has_omega) {
            double theta = d[C_THETA];
            if (!s->have_prev) {
                d[C_OMEGA] = 0.0;
            } else {
                double x = theta - s->theta_prev;
                if (isinf(x)) {
                    s->theta_prev = theta;
                    PyErr_SetString(PyExc_ValueError, "math domain error");
                    return -1;
                }
                d[C_OMEGA] = (isnan(x) ? x : remainder(x, TAU)) / c->h;
            }
            s->theta_prev = theta;
            s->have_prev = 1;
        }
    }
    return 0;
}

void step_gather(Chain *c)
{
    for (Py_ssize_t j = 0; j < c->n_scaled; j++) {
        scaled_t *s = &c->scaled[j];
        const double *d = c->data + s->row * c->width;
        s->in[0] = d[C_V_NEW] / s->in_scale[0];
        s->in[1] = d[C_OMEGA_NEW] / s->in_scale[1];
    }
}

/* the LVCA block; 0, E_REDO (bad inputs: Python words them), or -1 with an exception */
int step_lvca(Chain *c, op_t *o)
{
    Py_ssize_t n = c->n, w = c->width;
    double *d = c->data;
    if (!o->enabled) {
        for (Py_ssize_t i = 0; i < n; i++, d += w) {
            d[C_V_FILTER] = d[C_V_REF];
            d[C_OMEGA_FILTER] = d[C_OMEGA_REF];
        }
        return 0;
    }
    double *x = c->scratch, *y = x + n, *theta = y + n, *v = theta + n, *v_ref = v + n, *v_paper = v_ref + n,
           *v_new = v_paper + n, *share = v_new + n, *bound = share + n;
    for (Py_ssize_t i = 0; i < n; i++, d += w) {
        d[C_OMEGA_FILTER] = d[C_OMEGA_REF];
        x[i] = d[C_X];
        y[i] = d[C_Y];
        theta[i] = d[C_THETA];
        v[i] = d[C_V];
        v_ref[i] = d[C_V_REF];
    }
    int rc = lvca_solve((int)n, x, y, theta, v, v_ref, o->radius, o->v_max, o->tau, 0.0, v_paper, NULL, c->ws);
    if (rc == LVCA_ERR_INPUT)
        return E_REDO;
    if (rc == LVCA_OK && o->with_ob)
        rc = lvca_obstacles_apply((int)n, x, y, theta, v_ref, o->radius, o->tau, &o->ob, v_paper, NULL);
    if (rc != LVCA_OK) {
        PyErr_NoMemory();
        return -1;
    }
    const double *out = v_paper;
    if (o->safe) {
        int index;
        if (lvca_find_bad_input((int)n, x, y, theta, v, v_ref, o->fp, (int)n, o->v_max, (int)n, 1.0, &index)
                != LVCA_FIELD_NONE
            || lvca_safe_find_bad_input((int)n, o->h, o->fp, o->lag, o->decel, o->delay, o->creep, &index)
                != LVCA_SAFE_FIELD_NONE)
            return E_REDO;
        rc = lvca_safe_solve((int)n, x, y, theta, v, v_ref, o->v_max, v_paper, o->h, o->fp, o->lag, o->decel,
                             o->delay, o->creep, o->with_ob ? &o->ob : NULL, o->anchor, o->anchored, v_new,
                             (int8_t *)c->mode, share, bound, c->safe_scratch, NULL);
        if (rc != LVCA_OK) {
            PyErr_NoMemory();
            return -1;
        }
        out = v_new;
    }
    d = c->data;
    for (Py_ssize_t i = 0; i < n; i++, d += w)
        d[C_V_FILTER] = out[i];
    return 0;
}

/* HapticBlock.step: the force, then HandleLayer.render, element by element in numpy's order */
void step_haptic(Chain *c, op_t *o)
{
    Py_ssize_t n = c->n, w = c->width;
    double neg_k_v = -o->k_v, *d = c->data;
    for (Py_ssize_t i = 0; i < n; i++, d += w)
        d[C_FORCE] = neg_k_v * (d[C_V_REF] - d[C_V_FILTER]);
    if (!o->layer)
        return;
    double h = o->h;
    d = c->data;
    for (Py_ssize_t i = 0; i < n; i++, d += w) {
        double requested = d[C_FORCE], v_ref = d[C_V_REF];
        double speed = (v_ref - o->last[i]) / (o->gain[i] * h);
        o->last[i] = v_ref;
        double lo = -o->f_max[i], hi = o->f_max[i], felt = requested;
        /* np.clip: NaN stays NaN */
        if (felt < lo)
            felt = lo;
        if (felt > hi)
            felt = hi;
        if (o->tdpa[i]) {
            double work = felt * speed * h;
            if (work > o->energy[i]) {
                double motion = speed * h;
                felt = motion != 0.0 ? o->energy[i] / motion : 0.0;
                o->dissipated[i] += work - o->energy[i];
                work = o->energy[i];
            }
            o->energy[i] -= work;
        }
        double force = o->acts[i] ? felt : requested;
        d[C_FORCE] = force;
        if (o->mine[i]) {
            d[o->c_req] = requested;
            d[o->c_felt] = force;
            d[o->c_e] = o->energy[i];
            d[o->c_diss] = o->dissipated[i];
        }
    }
}

void step_delay(Chain *c, op_t *o, long long k)
{
    Py_ssize_t n = c->n, w = c->width;
    double *d = c->data;
    if (o->m == 0) {
        for (Py_ssize_t i = 0; i < n; i++, d += w) {
            d[C_V_NEW] = d[C_V_FILTER];
            d[C_OMEGA_NEW] = d[C_OMEGA_FILTER];
        }
        return;
    }
    long long size = o->m + 1;
    double *slot = o->ring + (k % size) * n * 2;
    for (Py_ssize_t i = 0; i < n; i++, d += w) {
        slot[2 * i] = d[C_V_FILTER];
        slot[2 * i + 1] = d[C_OMEGA_FILTER];
    }
    d = c->data;
    if (k >= o->m) {
        const double *src = o->ring + ((k - o->m) % size) * n * 2;
        for (Py_ssize_t i = 0; i < n; i++, d += w) {
            d[C_V_NEW] = src[2 * i];
            d[C_OMEGA_NEW] = src[2 * i + 1];
        }
    } else {
        for (Py_ssize_t i = 0; i < n; i++, d += w) {
            d[C_V_NEW] = 0.0;
            d[C_OMEGA_NEW] = 0.0;
        }
    }
}

int step_finite_outputs(Chain *c)
{
    const double *d = c->data;
    int ok = 1;
    for (Py_ssize_t i = 0; ok && i < c->n; i++, d += c->width)
        for (int j = 0; j < N_OUTPUTS; j++)
            ok &= isfinite(d[j]) != 0;
    return ok;
}

/* scripted._evaluate: the components' sum at t (s), in its order of operations */
static double evaluate(double offset, const component_t *comp, Py_ssize_t n, double t, double tol)
{
    double total = offset;
    for (Py_ssize_t j = 0; j < n; j++) {
        const component_t *q = &comp[j];
        if (t < q->start - tol)
            continue;
        if (q->kind == 0) {
            total += q->value;
        } else if (q->kind == 1) {
            double x = (t - q->start) * q->e0;
            x = x > 0.0 ? x : 0.0;  /* max(0.0, x), min(1.0, x) as Python picks */
            x = x < 1.0 ? x : 1.0;
            total += q->value * x;
        } else {
            total += q->value * sin(q->e0 * (t - q->start) + q->e1);
        }
    }
    return total;
}

/* RecordedSource.step: the row at t (s), held or interpolated, as it picks it */
static void recorded(const scripted_t *s, double t, double tol, double *v, double *w)
{
    const double *times = s->times;
    double key = t + tol;
    Py_ssize_t lo = 0, hi = s->n;
    while (lo < hi) {  /* bisect.bisect_right */
        Py_ssize_t mid = (lo + hi) / 2;
        if (key < times[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    Py_ssize_t i = lo - 1;
    if (i < 0) {
        *v = s->rv[0];
        *w = s->rw[0];
        return;
    }
    double t0 = times[i];
    if (!s->linear || i == s->n - 1 || t - t0 <= tol) {
        *v = s->rv[i];
        *w = s->rw[i];
        return;
    }
    double f = (t - t0) / (times[i + 1] - t0), v0 = s->rv[i], w0 = s->rw[i];
    *v = v0 + (s->rv[i + 1] - v0) * f;
    *w = w0 + (s->rw[i + 1] - w0) * f;
}

/* ScriptedSource.step and RecordedSource.step of their rows up to row last (SourcesBlock._call): their commands
 * into the bus; the row of the first non-finite one (its commands in bad_v, bad_w, not
 * written), or -1 */
Py_ssize_t step_scripted(Chain *c, op_t *o, double t, Py_ssize_t last)
{
    double a = fabs(t), tol = 1e-9 * (a > 1.0 ? a : 1.0);
    for (Py_ssize_t j = 0; j < o->n_scripted; j++) {
        const scripted_t *s = &o->scripted[j];
        if (s->row > last)
            break;
        double v, w;
        if (s->recorded) {
            recorded(s, t, tol, &v, &w);
        } else {
            v = evaluate(s->v_offset, s->v, s->n_v, t, tol);
            if (v > s->v_max)
                v = s->v_max;
            else if (v < -s->v_max)
                v = -s->v_max;
            w = evaluate(s->w_offset, s->w, s->n_w, t, tol);
        }
        if (!(isfinite(v) && isfinite(w))) {
            c->bad_v = v;
            c->bad_w = w;
            return s->row;
        }
        double *d = c->data + s->row * c->width;
        d[C_V_REF] = v;
        d[C_OMEGA_REF] = w;
    }
    return -1;
}
