/* orchestrator._step: a whole communication step of the master in one C call
 * (orchestrator/chain.py builds it; orchestrator/master.py is the readable
 * reference, and the tests compare the rows of the two with ==).
 *
 * A Chain holds, in schedule order, the zero-time blocks of a run and its
 * plant fleet, each as the C description its Python unit gave at start:
 *
 *   python   any other zero-time unit: its step(k, t), called back;
 *   sources  the operator sources when each robot's is a C human-operator
 *            model, a scripted or a recorded source (units.SourcesBlock): zero
 *            commands before k_start, then Fleet.step(k) of
 *            orchestrator._operators, called directly, ScriptedSource.step's
 *            sums of components and RecordedSource.step's rows;
 *   lvca     the LVCA block (avoidance/lvca.py): the paper filter
 *            (lvca_solve, then lvca_obstacles_apply) and the safe variant's
 *            pass (lvca_safe_solve, on the block's own HoldState arrays), or
 *            the pass-through of method "none";
 *   haptic   the HapticBlock, f = -k_v (v_ref - v_filter), with the device
 *            layer (haptics/layer.py, HandleLayer.render) when it has one;
 *   delay    the DelayBlock's ring (delays.py), in the block's own array;
 *
 * and the plants: the FMI function pointers of fastcall.FMUFleet's records
 * (the same calls, in the same order, as csrc/fastcall.c), with the scaled
 * ports of FMUPlant._gather_inputs / _scatter_outputs.
 *
 * Chain.run(k0, k1, n_steps, t0, h, buffer, row) steps k0 ... k1 - 1: read
 * the plants (unless the last advance read them), test their outputs, the
 * blocks, the row (a copy into the recorder's buffer at row k - k0, or
 * row(data) when buffer is 0), then the plants' advance when k < n_steps.
 * It returns 0, or an error code with the chain's fields (k, op, index,
 * status, phase) saying where, for chain.py to raise the error the Python
 * master raises; a Python exception (from a callback) propagates with op set.
 *
 * Same build rules as the kernel (setup.py KERNEL_CFLAGS: no FMA contraction,
 * no fast-math), so the blocks round as their Python and numpy references do.
 */
#include "step.h"

#include <structmember.h>

static void free_op(op_t *o)
{
    Py_XDECREF(o->call);
    Py_XDECREF(o->cself);
    PyMem_Free(o->radius);
    PyMem_Free(o->v_max);
    PyMem_Free(o->fp);
    PyMem_Free(o->lag);
    PyMem_Free(o->decel);
    PyMem_Free(o->delay);
    PyMem_Free(o->creep);
    PyMem_Free(o->circles);
    PyMem_Free(o->segments);
    PyMem_Free(o->f_max);
    PyMem_Free(o->gain);
    PyMem_Free(o->tdpa);
    PyMem_Free(o->acts);
    PyMem_Free(o->mine);
    PyMem_Free(o->fleet_rows);
    PyMem_Free(o->scripted);
    PyMem_Free(o->components);
}

/* the chain holds its units' step methods: the cycle collector sees them */
static int Chain_traverse(Chain *c, visitproc visit, void *arg)
{
    Py_VISIT(c->data_obj);
    for (Py_ssize_t i = 0; i < c->n_ops; i++) {
        Py_VISIT(c->ops[i].call);
        Py_VISIT(c->ops[i].cself);
    }
    return 0;
}

static int Chain_clear(Chain *c)
{
    for (Py_ssize_t i = 0; i < c->n_ops; i++) {
        Py_CLEAR(c->ops[i].call);
        Py_CLEAR(c->ops[i].cself);
    }
    return 0;  /* data_obj stays: the chain points into it until it is freed */
}

static void Chain_dealloc(Chain *c)
{
    PyObject_GC_UnTrack(c);
    for (Py_ssize_t i = 0; i < c->n_ops; i++)
        free_op(&c->ops[i]);
    PyMem_Free(c->ops);
    PyMem_Free(c->scaled);
    PyMem_Free(c->scratch);
    PyMem_Free(c->safe_scratch);
    PyMem_Free(c->mode);
    lvca_workspace_free(c->ws);
    Py_XDECREF(c->data_obj);
    Py_TYPE(c)->tp_free((PyObject *)c);
}

static int Chain_init(Chain *c, PyObject *args, PyObject *kwds)
{
    static char *names[] = {"data", "address", "n", "width", NULL};
    PyObject *data;
    Py_ssize_t address;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "Onnn", names, &data, &address, &c->n, &c->width))
        return -1;
    if (c->data_obj) {
        PyErr_SetString(PyExc_RuntimeError, "Chain is already initialised");
        return -1;
    }
    if (c->n < 0 || c->n > INT_MAX / 128 || c->width <= C_OMEGA_NEW) {
        PyErr_Format(PyExc_ValueError, "Chain: %zd robots by %zd columns is not a bus", c->n, c->width);
        return -1;
    }
    Py_INCREF(data);
    c->data_obj = data;
    c->data = (double *)address;
    Py_ssize_t m = c->n < 1 ? 1 : c->n;
    c->scratch = PyMem_Calloc((size_t)m * 9, sizeof(double));
    c->mode = PyMem_Calloc((size_t)m, 1);
    c->ws = lvca_workspace_new();
    if (!c->scratch || !c->mode || !c->ws) {
        PyErr_NoMemory();
        return -1;
    }
    c->op = -1;
    return 0;
}

/* a new op at the end; NULL with MemoryError */
static op_t *new_op(Chain *c, int kind)
{
    op_t *ops = PyMem_Realloc(c->ops, (size_t)(c->n_ops + 1) * sizeof(op_t));
    if (!ops) {
        PyErr_NoMemory();
        return NULL;
    }
    c->ops = ops;
    op_t *o = &ops[c->n_ops++];
    memset(o, 0, sizeof *o);
    o->kind = kind;
    return o;
}

/* n doubles at address into a new owned array (NULL address: NULL) */
static int copy_doubles(Py_ssize_t address, Py_ssize_t n, double **out)
{
    *out = NULL;
    if (!address)
        return 0;
    *out = PyMem_Malloc((size_t)(n < 1 ? 1 : n) * sizeof(double));
    if (!*out) {
        PyErr_NoMemory();
        return -1;
    }
    memcpy(*out, (const double *)address, (size_t)n * sizeof(double));
    return 0;
}

static int copy_bytes(Py_ssize_t address, Py_ssize_t n, unsigned char **out)
{
    *out = PyMem_Malloc((size_t)(n < 1 ? 1 : n));
    if (!*out) {
        PyErr_NoMemory();
        return -1;
    }
    memcpy(*out, (const unsigned char *)address, (size_t)n);
    return 0;
}

static PyObject *Chain_add_python(Chain *c, PyObject *step)
{
    op_t *o = new_op(c, OP_PYTHON);
    if (!o)
        return NULL;
    Py_INCREF(step);
    o->call = step;
    c->any_python = 1;
    Py_RETURN_NONE;
}

/* components: a list of (kind, start, value, e0, e1); into comp, *n of them */
static int parse_components(PyObject *list, component_t *comp, Py_ssize_t *n)
{
    if (!PyList_Check(list)) {
        PyErr_SetString(PyExc_TypeError, "add_sources: components must be a list");
        return -1;
    }
    *n = PyList_GET_SIZE(list);
    for (Py_ssize_t j = 0; j < *n; j++)
        if (!PyArg_ParseTuple(PyList_GET_ITEM(list, j), "idddd", &comp[j].kind, &comp[j].start, &comp[j].value,
                              &comp[j].e0, &comp[j].e1))
            return -1;
    return 0;
}

/* add_sources(k_start, fleet_step or None, fleet_rows, others): others is a list, in row order,
 * of (0, row, v_offset, v_components, w_offset, w_components, v_max) for a scripted source and
 * (1, row, times, v_ref, omega_ref, n, linear) (addresses of n doubles) for a recorded one */
static PyObject *Chain_add_sources(Chain *c, PyObject *args)
{
    long long k_start;
    PyObject *step, *rows, *scripted;
    if (!PyArg_ParseTuple(args, "LOO!O!", &k_start, &step, &PyList_Type, &rows, &PyList_Type, &scripted))
        return NULL;
    op_t *o = new_op(c, OP_SOURCES);
    if (!o)
        return NULL;
    o->k_start = k_start;
    if (step != Py_None) {
        Py_INCREF(step);
        o->call = step;
        /* Fleet.step is METH_O: its C function, without the call machinery */
        if (PyCFunction_Check(step) && (PyCFunction_GET_FLAGS(step) & ~METH_COEXIST) == METH_O
            && PyCFunction_GET_SELF(step)) {
            o->cfunc = PyCFunction_GET_FUNCTION(step);
            o->cself = PyCFunction_GET_SELF(step);
            Py_INCREF(o->cself);
        }
    }
    Py_ssize_t nr = PyList_GET_SIZE(rows), ns = PyList_GET_SIZE(scripted), total = 0;
    o->fleet_rows = PyMem_Calloc((size_t)(nr < 1 ? 1 : nr), sizeof(Py_ssize_t));
    o->scripted = PyMem_Calloc((size_t)(ns < 1 ? 1 : ns), sizeof(scripted_t));
    if (!o->fleet_rows || !o->scripted)
        return PyErr_NoMemory();
    for (Py_ssize_t j = 0; j < nr; j++)
        if ((o->fleet_rows[j] = PyLong_AsSsize_t(PyList_GET_ITEM(rows, j))) == -1 && PyErr_Occurred())
            return NULL;
    for (Py_ssize_t j = 0; j < ns; j++) {
        PyObject *item = PyList_GET_ITEM(scripted, j), *vc, *wc;
        scripted_t *s = &o->scripted[j];
        int kind;
        Py_ssize_t times, rv, rw;
        if (!PyTuple_Check(item) || PyTuple_GET_SIZE(item) < 1) {
            PyErr_SetString(PyExc_TypeError, "add_sources: each source is a tuple");
            return NULL;
        }
        kind = (int)PyLong_AsLong(PyTuple_GET_ITEM(item, 0));
        if (kind == 0) {
            if (!PyArg_ParseTuple(item, "indO!dO!d", &kind, &s->row, &s->v_offset, &PyList_Type, &vc, &s->w_offset,
                                  &PyList_Type, &wc, &s->v_max))
                return NULL;
            total += PyList_GET_SIZE(vc) + PyList_GET_SIZE(wc);
        } else {
            if (!PyArg_ParseTuple(item, "innnnnp", &kind, &s->row, &times, &rv, &rw, &s->n, &s->linear))
                return NULL;
            if (s->n < 1) {
                PyErr_SetString(PyExc_ValueError, "add_sources: a recorded source without rows");
                return NULL;
            }
            s->recorded = 1;
            s->times = (const double *)times;
            s->rv = (const double *)rv;
            s->rw = (const double *)rw;
        }
        if (s->row < 0 || s->row >= c->n) {
            PyErr_SetString(PyExc_IndexError, "add_sources: a source's row outside the bus");
            return NULL;
        }
    }
    o->components = PyMem_Calloc((size_t)(total < 1 ? 1 : total), sizeof(component_t));
    if (!o->components)
        return PyErr_NoMemory();
    component_t *next = o->components;
    for (Py_ssize_t j = 0; j < ns; j++) {
        scripted_t *s = &o->scripted[j];
        PyObject *item = PyList_GET_ITEM(scripted, j);
        if (s->recorded)
            continue;
        s->v = next;
        if (parse_components(PyTuple_GET_ITEM(item, 3), s->v, &s->n_v) < 0)
            return NULL;
        s->w = next += s->n_v;
        if (parse_components(PyTuple_GET_ITEM(item, 5), s->w, &s->n_w) < 0)
            return NULL;
        next += s->n_w;
    }
    o->n_scripted = ns;
    Py_RETURN_NONE;
}

static PyObject *Chain_add_lvca(Chain *c, PyObject *args)
{
    int enabled, safe;
    double tau, h;
    Py_ssize_t radius, v_max, circles, n_circles, segments, n_segments, fp, lag, decel, delay, creep, anchor,
        anchored;
    if (!PyArg_ParseTuple(args, "ppddnnnnnnnnnnnnn", &enabled, &safe, &tau, &h, &radius, &v_max, &circles,
                          &n_circles, &segments, &n_segments, &fp, &lag, &decel, &delay, &creep, &anchor,
                          &anchored))
        return NULL;
    op_t *o = new_op(c, OP_LVCA);
    if (!o)
        return NULL;
    Py_ssize_t n = c->n;
    o->enabled = enabled;
    o->safe = safe;
    o->tau = tau;
    o->h = h;
    if (copy_doubles(radius, n, &o->radius) < 0 || copy_doubles(v_max, n, &o->v_max) < 0
        || copy_doubles(circles, 3 * n_circles, &o->circles) < 0
        || copy_doubles(segments, 4 * n_segments, &o->segments) < 0 || copy_doubles(fp, n, &o->fp) < 0
        || copy_doubles(lag, n, &o->lag) < 0 || copy_doubles(decel, n, &o->decel) < 0
        || copy_doubles(delay, n, &o->delay) < 0 || copy_doubles(creep, n, &o->creep) < 0)
        return NULL;
    o->with_ob = n_circles + n_segments > 0;
    o->ob.n_circles = (int)n_circles;
    o->ob.circles = o->circles;
    o->ob.n_segments = (int)n_segments;
    o->ob.segments = o->segments;
    o->anchor = (double *)anchor;
    o->anchored = (unsigned char *)anchored;
    if (safe && !c->safe_scratch) {
        c->safe_scratch = PyMem_Malloc(lvca_safe_scratch_size((int)n));
        if (!c->safe_scratch)
            return PyErr_NoMemory();
    }
    Py_RETURN_NONE;
}

static PyObject *Chain_add_haptic(Chain *c, PyObject *args)
{
    double k_v, h;
    int layer;
    Py_ssize_t f_max, gain, tdpa, acts, mine, energy, dissipated, last, c_req, c_felt, c_e, c_diss;
    if (!PyArg_ParseTuple(args, "dpdnnnnnnnnnnnn", &k_v, &layer, &h, &f_max, &gain, &tdpa, &acts, &mine,
                          &energy, &dissipated, &last, &c_req, &c_felt, &c_e, &c_diss))
        return NULL;
    op_t *o = new_op(c, OP_HAPTIC);
    if (!o)
        return NULL;
    o->k_v = k_v;
    o->layer = layer;
    o->h = h;
    if (layer) {
        Py_ssize_t cols[4] = {c_req, c_felt, c_e, c_diss};
        for (int j = 0; j < 4; j++)
            if (cols[j] < 0 || cols[j] >= c->width) {
                PyErr_Format(PyExc_IndexError, "column %zd is outside the bus's %zd columns", cols[j], c->width);
                return NULL;
            }
        if (copy_doubles(f_max, c->n, &o->f_max) < 0 || copy_doubles(gain, c->n, &o->gain) < 0
            || copy_bytes(tdpa, c->n, &o->tdpa) < 0 || copy_bytes(acts, c->n, &o->acts) < 0
            || copy_bytes(mine, c->n, &o->mine) < 0)
            return NULL;
        o->energy = (double *)energy;
        o->dissipated = (double *)dissipated;
        o->last = (double *)last;
        o->c_req = c_req;
        o->c_felt = c_felt;
        o->c_e = c_e;
        o->c_diss = c_diss;
    }
    Py_RETURN_NONE;
}

static PyObject *Chain_add_delay(Chain *c, PyObject *args)
{
    long long m;
    Py_ssize_t ring;
    if (!PyArg_ParseTuple(args, "Ln", &m, &ring))
        return NULL;
    if (m < 0) {
        PyErr_SetString(PyExc_ValueError, "delay: m must be >= 0 steps");
        return NULL;
    }
    op_t *o = new_op(c, OP_DELAY);
    if (!o)
        return NULL;
    o->m = m;
    o->ring = (double *)ring;
    Py_RETURN_NONE;
}

/* add_plants(records, n, current, scaled): scaled is a list of
 * (plant, row, out_cols, out_scales, in_scales, has_omega, out, in) */
static PyObject *Chain_add_plants(Chain *c, PyObject *args)
{
    Py_ssize_t records, n, current;
    PyObject *scaled;
    if (!PyArg_ParseTuple(args, "nnnO!", &records, &n, &current, &PyList_Type, &scaled))
        return NULL;
    if (c->plants) {
        PyErr_SetString(PyExc_RuntimeError, "Chain: one plant fleet only");
        return NULL;
    }
    c->plants = (plant_t *)records;
    c->n_plants = n;
    c->current = (volatile long *)current;
    Py_ssize_t ns = PyList_GET_SIZE(scaled);
    c->scaled = PyMem_Calloc((size_t)(ns < 1 ? 1 : ns), sizeof(scaled_t));
    if (!c->scaled)
        return PyErr_NoMemory();
    c->n_scaled = ns;
    for (Py_ssize_t j = 0; j < ns; j++) {
        scaled_t *s = &c->scaled[j];
        PyObject *cols, *scales;
        Py_ssize_t out, in;
        if (!PyArg_ParseTuple(PyList_GET_ITEM(scaled, j), "nnO!O!(dd)pnn", &s->plant, &s->row, &PyTuple_Type,
                              &cols, &PyTuple_Type, &scales, &s->in_scale[0], &s->in_scale[1], &s->has_omega,
                              &out, &in))
            return NULL;
        s->n_out = (int)PyTuple_GET_SIZE(cols);
        if (s->n_out > N_OUTPUTS || PyTuple_GET_SIZE(scales) != s->n_out || s->row < 0 || s->row >= c->n) {
            PyErr_SetString(PyExc_ValueError, "add_plants: bad scaled port description");
            return NULL;
        }
        for (int q = 0; q < s->n_out; q++) {
            s->cols[q] = (int)PyLong_AsLong(PyTuple_GET_ITEM(cols, q));
            s->scale[q] = PyFloat_AsDouble(PyTuple_GET_ITEM(scales, q));
            if (PyErr_Occurred())
                return NULL;
        }
        s->out = (double *)out;
        s->in = (double *)in;
    }
    Py_RETURN_NONE;
}

/* SourcesBlock.step from k_start on: the fleet, then the scripted sources up to the fleet's
 * first bad row; 0, E_SOURCES (index, bad_v, bad_w set) or -1 */
static int sources(Chain *c, op_t *o, long long k, double t, PyObject **k_obj)
{
    Py_ssize_t last = c->n;  /* the first row whose commands are not finite, if any */
    if (o->call) {
        if (!*k_obj && !(*k_obj = PyLong_FromLongLong(k)))
            return -1;
        PyObject *r = o->cfunc ? o->cfunc(o->cself, *k_obj) : PyObject_CallOneArg(o->call, *k_obj);
        if (!r)
            return -1;
        Py_ssize_t bad = PyLong_AsSsize_t(r);
        Py_DECREF(r);
        if (bad == -1 && PyErr_Occurred())
            return -1;
        if (bad >= 0) {
            last = o->fleet_rows[bad];
            const double *d = c->data + last * c->width;
            c->bad_v = d[C_V_REF];
            c->bad_w = d[C_OMEGA_REF];
        }
    }
    Py_ssize_t row = step_scripted(c, o, t, last);
    if (row >= 0) {
        c->index = row;
        return E_SOURCES;
    }
    if (last < c->n) {
        c->index = last;
        return E_SOURCES;
    }
    return 0;
}

/* the zero-time blocks of step k in schedule order: 0, an error code (c->op set) or -1 */
static int blocks(Chain *c, long long k, double t)
{
    PyObject *k_obj = NULL, *t_obj = NULL;
    int rc = 0;
    for (Py_ssize_t j = 0; j < c->n_ops && rc == 0; j++) {
        op_t *o = &c->ops[j];
        c->op = j;
        switch (o->kind) {
        case OP_PYTHON: {
            if ((!k_obj && !(k_obj = PyLong_FromLongLong(k))) || (!t_obj && !(t_obj = PyFloat_FromDouble(t)))) {
                rc = -1;
                break;
            }
            PyObject *argv[2] = {k_obj, t_obj};
            PyObject *r = PyObject_Vectorcall(o->call, argv, 2, NULL);
            if (!r)
                rc = -1;
            Py_XDECREF(r);
            break;
        }
        case OP_SOURCES:
            if (k < o->k_start) {
                double *d = c->data;
                for (Py_ssize_t i = 0; i < c->n; i++, d += c->width)
                    d[C_V_REF] = d[C_OMEGA_REF] = 0.0;
                break;
            }
            rc = sources(c, o, k, t, &k_obj);
            break;
        case OP_LVCA:
            rc = step_lvca(c, o);
            break;
        case OP_HAPTIC:
            step_haptic(c, o);
            break;
        case OP_DELAY:
            step_delay(c, o, k);
            break;
        }
    }
    Py_XDECREF(k_obj);
    Py_XDECREF(t_obj);
    if (rc == 0)
        c->op = -1;
    return rc;
}

PyDoc_STRVAR(run_doc,
"run(k0, k1, n_steps, t0, h, buffer, row[, filled, base]) -> int\n\n"
"Steps k0 ... k1 - 1 (see the module docstring): 0, or an error code with the\n"
"chain's k, op, index, status and phase. buffer: the address of the recorder's\n"
"block (k1 - k0 rows of n * width float64), or 0 to call row(data) instead.\n"
"filled: the address of an int64 that gets base + the rows written, after each\n"
"row (0: none). rows says how many rows this call recorded.");

static PyObject *Chain_run(Chain *c, PyObject *args)
{
    long long k0, k1, n_steps;
    double t0, h;
    Py_ssize_t buffer, filled_address = 0;
    long long filled_base = 0;
    PyObject *row;
    if (!PyArg_ParseTuple(args, "LLLddnO|nL", &k0, &k1, &n_steps, &t0, &h, &buffer, &row, &filled_address,
                          &filled_base))
        return NULL;
    volatile int64_t *filled = (volatile int64_t *)filled_address;
    if (!c->data_obj) {
        PyErr_SetString(PyExc_RuntimeError, "Chain is not initialised");
        return NULL;
    }
    size_t size = (size_t)(c->n * c->width);
    double *buf = (double *)buffer;
    c->rows = 0;
    c->op = -1;
    c->h = h;
    for (long long k = k0; k < k1; k++) {
        c->k = k;
        double t = t0 + (double)k * h;
        int status = 0, phase = 0;
        long i;
        if (c->fresh) {
            c->fresh = 0;
        } else if (c->n_plants) {
            c->phase = 0;
            /* FMU calls without the GIL, as ctypes makes them: the watchdog's thread runs meanwhile */
            Py_BEGIN_ALLOW_THREADS
            i = step_read_all(c, &status);
            Py_END_ALLOW_THREADS
            if (i >= 0) {
                c->index = i;
                c->status = status;
                return PyLong_FromLong(E_READ);
            }
            c->op = -2;  /* a failure of the plants' unit */
            if (step_scatter(c) < 0)
                return NULL;
            c->op = -1;
        }
        if (!step_finite_outputs(c))
            return PyLong_FromLong(E_NON_FINITE);
        int rc = blocks(c, k, t);
        if (rc < 0)
            return NULL;
        if (rc > 0)
            return PyLong_FromLong(rc);
        if (buf) {
            memcpy(buf + (size_t)(k - k0) * size, c->data, size * sizeof(double));
            /* the recorder's count of complete rows, for a flush from another thread (which
             * runs only while this one has let the GIL go: after the row is written) */
            if (filled)
                *filled = filled_base + (k - k0 + 1);
        } else {
            PyObject *r = PyObject_CallOneArg(row, c->data_obj);
            if (!r)
                return NULL;
            Py_DECREF(r);
        }
        c->rows = k - k0 + 1;
        if (k < n_steps && c->n_plants) {
            step_gather(c);
            Py_BEGIN_ALLOW_THREADS
            if ((i = step_step_all(c, t, h, &status, &phase)) < 0) {
                phase = 2;
                i = step_read_all(c, &status);
            }
            Py_END_ALLOW_THREADS
            if (i >= 0) {
                c->index = i;
                c->status = status;
                c->phase = phase;
                return PyLong_FromLong(E_ADVANCE);
            }
            c->op = -2;
            if (step_scatter(c) < 0)
                return NULL;
            c->op = -1;
            c->fresh = 1;
        }
        if (PyErr_CheckSignals() < 0)
            return NULL;
    }
    return PyLong_FromLong(E_OK);
}

static PyMethodDef Chain_methods[] = {
    {"add_python", (PyCFunction)Chain_add_python, METH_O, "add_python(step): a zero-time unit called back"},
    {"add_sources", (PyCFunction)Chain_add_sources, METH_VARARGS,
     "add_sources(k_start, fleet_step, fleet_rows, scripted): the operator sources (chain.py)"},
    {"add_lvca", (PyCFunction)Chain_add_lvca, METH_VARARGS, "add_lvca(...): the LVCA block (chain.py)"},
    {"add_haptic", (PyCFunction)Chain_add_haptic, METH_VARARGS, "add_haptic(...): the haptic block (chain.py)"},
    {"add_delay", (PyCFunction)Chain_add_delay, METH_VARARGS, "add_delay(m, ring): the transport delay"},
    {"add_plants", (PyCFunction)Chain_add_plants, METH_VARARGS, "add_plants(records, n, current, scaled)"},
    {"run", (PyCFunction)Chain_run, METH_VARARGS, run_doc},
    {NULL, NULL, 0, NULL},
};

static PyMemberDef Chain_members[] = {
    {"k", T_LONGLONG, offsetof(Chain, k), READONLY, "the step run() is at, or stopped at"},
    {"rows", T_LONGLONG, offsetof(Chain, rows), READONLY, "rows the last run() recorded"},
    {"calls", T_LONGLONG, offsetof(Chain, calls), READONLY, "FMU calls returned so far (the watchdog's count)"},
    {"op", T_PYSSIZET, offsetof(Chain, op), READONLY,
     "the block that failed (its index), -2 the plants, -1 the master (the row, a signal)"},
    {"index", T_PYSSIZET, offsetof(Chain, index), READONLY, "the plant or robot (bus row) that failed"},
    {"bad_v", T_DOUBLE, offsetof(Chain, bad_v), READONLY, "E_SOURCES: the robot's v_ref (m/s)"},
    {"bad_w", T_DOUBLE, offsetof(Chain, bad_w), READONLY, "E_SOURCES: the robot's omega_ref (rad/s)"},
    {"status", T_INT, offsetof(Chain, status), READONLY, "the failing FMI status"},
    {"phase", T_INT, offsetof(Chain, phase), READONLY, "the advance's failing call: 0 set, 1 doStep, 2 get"},
    {"fresh", T_INT, offsetof(Chain, fresh), 0, "whether the plants' outputs of the next step are read"},
    {NULL, 0, 0, 0, NULL},
};

static PyTypeObject ChainType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "orchestrator._step.Chain",
    .tp_basicsize = sizeof(Chain),
    .tp_dealloc = (destructor)Chain_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC,
    .tp_traverse = (traverseproc)Chain_traverse,
    .tp_clear = (inquiry)Chain_clear,
    .tp_doc = "Chain(data, address, n, width): a run's blocks and plants, one C call per step",
    .tp_methods = Chain_methods,
    .tp_members = Chain_members,
    .tp_init = (initproc)Chain_init,
    .tp_new = PyType_GenericNew,
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "orchestrator._step",
    "A communication step of the master in one C call (orchestrator.chain).", -1, NULL, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__step(void)
{
    if (PyType_Ready(&ChainType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m)
        return NULL;
    Py_INCREF(&ChainType);
    if (PyModule_AddObject(m, "Chain", (PyObject *)&ChainType) < 0) {
        Py_DECREF(&ChainType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
