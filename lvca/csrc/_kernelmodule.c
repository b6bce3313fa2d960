/*
 * _kernelmodule.c - lvca._kernel, the CPython wrapper of lvca_kernel.c (and
 * of the safe variant's pass, lvca_safe.c: solve_safe, at the end).
 *
 * The fast kind of input is what the co-simulation passes: float64 numpy
 * arrays (any strides) of the right shapes, radius and v_max as a Python
 * float or a 0-d or (n,) float64 array, tau a float or an int. solve() and
 * diagnose() take that kind only and return None for anything else, or for
 * a bad value; lvca.filter then converts, checks and words the error, in
 * Python, off the fast path. The GIL is held throughout, which is what
 * makes the module's one workspace safe.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <limits.h>
#include <stdlib.h>

#include "lvca_kernel.h"
#include "lvca_obstacles.h"
#include "lvca_safe.h"
#include "pyargs.h"

static lvca_workspace *workspace;
static PyObject *input_error;  /* lvca.InputError */
static double *packed;       /* 7 n contiguous inputs */
static Py_ssize_t packed_n;

/* Copies a 1-d float64 array's n values (any stride) into dst. */
static void gather(PyArrayObject *a, double *dst, Py_ssize_t n)
{
    const char *p = PyArray_BYTES(a);
    npy_intp s = n ? PyArray_STRIDE(a, 0) : 0;
    for (Py_ssize_t i = 0; i < n; i++)
        dst[i] = *(const double *)(p + i * s);
}

/* radius or v_max: a float, a 0-d array or an (n,) array, into dst[n];
 * *count is 1 for a shared value. Returns 0 when not of the fast kind. */
static int per_robot(PyObject *o, double *dst, Py_ssize_t n, int *count)
{
    double value;
    if (PyFloat_CheckExact(o)) {
        value = PyFloat_AS_DOUBLE(o);
    } else {
        PyArrayObject *a = f64(o, 0);
        if (a) {
            value = *(const double *)PyArray_DATA(a);
        } else if ((a = f64(o, 1)) && PyArray_DIM(a, 0) == n) {
            gather(a, dst, n);
            *count = (int)n;
            return 1;
        } else {
            return 0;
        }
    }
    dst[0] = value;  /* checked before it is broadcast (n may be 0) */
    *count = 1;
    return 1;
}

typedef struct {
    Py_ssize_t n;
    double *x, *y, *theta, *v, *v_ref, *radius, *v_max;
    double tau;
} inputs;

/* The seven arguments as contiguous, checked doubles; 0 when they are not
 * of the fast kind or hold a bad value, -1 on a memory error. */
static int unpack(PyObject *const *args, inputs *in)
{
    PyArrayObject *P = f64(args[0], 2);
    if (!P || PyArray_DIM(P, 1) != 2)
        return 0;
    Py_ssize_t n = PyArray_DIM(P, 0);
    if (n > INT_MAX / 8) {
        PyErr_Format(input_error, "positions has %zd rows: the kernel takes at most %d robots",
                     n, INT_MAX / 8);
        return -1;
    }
    PyArrayObject *per[3];
    for (int k = 0; k < 3; k++)
        if (!(per[k] = f64(args[1 + k], 1)) || PyArray_DIM(per[k], 0) != n)
            return 0;
    double tau;
    if (!number(args[6], &tau))
        return 0;
    Py_ssize_t need = n < 1 ? 1 : n;
    if (need > packed_n) {
        double *p = PyMem_Realloc(packed, (size_t)need * 7 * sizeof(double));
        if (!p) {
            PyErr_NoMemory();
            return -1;
        }
        packed = p;
        packed_n = need;
    }
    double *b = packed;
    in->n = n;
    in->x = b;
    in->y = b + need;
    in->theta = b + 2 * need;
    in->v = b + 3 * need;
    in->v_ref = b + 4 * need;
    in->radius = b + 5 * need;
    in->v_max = b + 6 * need;
    in->tau = tau;
    const char *pd = PyArray_BYTES(P);
    npy_intp s0 = PyArray_STRIDE(P, 0), s1 = PyArray_STRIDE(P, 1);
    for (Py_ssize_t i = 0; i < n; i++) {
        in->x[i] = *(const double *)(pd + i * s0);
        in->y[i] = *(const double *)(pd + i * s0 + s1);
    }
    gather(per[0], in->theta, n);
    gather(per[1], in->v, n);
    gather(per[2], in->v_ref, n);
    int n_radius, n_v_max;
    if (!per_robot(args[4], in->radius, n, &n_radius) || !per_robot(args[5], in->v_max, n, &n_v_max))
        return 0;
    /* the per-robot values are checked by the kernel's call itself
     * (LVCA_ERR_INPUT: None); a shared radius or v_max, and tau, here, since
     * n may be 0 */
    int index;
    if (lvca_find_bad_input(0, NULL, NULL, NULL, NULL, NULL, in->radius, n_radius == 1,
                            in->v_max, n_v_max == 1, tau, &index) != LVCA_FIELD_NONE)
        return 0;
    for (Py_ssize_t i = 1; i < n; i++) {
        if (n_radius == 1)
            in->radius[i] = in->radius[0];
        if (n_v_max == 1)
            in->v_max[i] = in->v_max[0];
    }
    return 1;
}

/* The module's workspace; the environment variable LVCA_KERNEL_LANES (read
 * once) limits the lanes of its screening (lvca_workspace_limit_lanes), so
 * that the tests can run every variant on one machine. */
static int ensure_workspace(void)
{
    if (!workspace) {
        if (!(workspace = lvca_workspace_new())) {
            PyErr_NoMemory();
            return 0;
        }
        const char *lanes = getenv("LVCA_KERNEL_LANES");
        if (lanes)
            lvca_workspace_limit_lanes(workspace, atoi(lanes));
    }
    return 1;
}

/* The common start of solve() and diagnose(): 1 with *in ready, 0 for the
 * caller to return None (not the fast kind, or a bad value), -1 on an error. */
static int prepare(const char *name, PyObject *const *args, Py_ssize_t nargs, inputs *in)
{
    if (nargs != 7) {
        PyErr_Format(PyExc_TypeError, "%s() takes 7 arguments", name);
        return -1;
    }
    int ok = unpack(args, in);
    if (ok <= 0)
        return ok;
    return ensure_workspace() ? 1 : -1;
}

static PyObject *kernel_error(int rc)
{
    if (rc == LVCA_ERR_NOMEM)
        return PyErr_NoMemory();
    PyErr_Format(PyExc_RuntimeError, "lvca kernel: unexpected return code %d", rc);
    return NULL;
}

PyDoc_STRVAR(solve_doc,
"solve(positions, headings, speeds, v_ref, radius, v_max, tau) -> v_new or None\n\n"
"lvca_solve on the fast kind of input (see the module docstring); None\n"
"for any other kind, or a bad value.");

static PyObject *solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    inputs in;
    int ok = prepare("solve", args, nargs, &in);
    if (ok <= 0) {
        if (ok < 0)
            return NULL;
        Py_RETURN_NONE;
    }
    npy_intp dim = in.n;
    PyObject *out = PyArray_SimpleNew(1, &dim, NPY_DOUBLE);
    if (!out)
        return NULL;
    int rc = lvca_solve((int)in.n, in.x, in.y, in.theta, in.v, in.v_ref, in.radius, in.v_max,
                        in.tau, 0.0, (double *)PyArray_DATA((PyArrayObject *)out), NULL,
                        workspace);
    if (rc != LVCA_OK) {
        Py_DECREF(out);
        if (rc == LVCA_ERR_INPUT)
            Py_RETURN_NONE;  /* lvca.filter words the error */
        return kernel_error(rc);
    }
    return out;
}

PyDoc_STRVAR(diagnose_doc,
"diagnose(positions, headings, speeds, v_ref, radius, v_max, tau)\n"
"    -> (situation, pair_bound, binding, v_new) or None\n\n"
"lvca_diagnose: every pair, unpruned; (n, n) int8 situations and pair\n"
"bounds (m/s), int64 binding neighbours, v_new (m/s). None as solve().");

static PyObject *diagnose(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    inputs in;
    int ok = prepare("diagnose", args, nargs, &in);
    if (ok <= 0) {
        if (ok < 0)
            return NULL;
        Py_RETURN_NONE;
    }
    npy_intp nn[2] = {in.n, in.n}, n1 = in.n;
    PyObject *sit = PyArray_SimpleNew(2, nn, NPY_INT8);
    PyObject *pb = PyArray_SimpleNew(2, nn, NPY_DOUBLE);
    PyObject *bind = PyArray_SimpleNew(1, &n1, NPY_INT64);
    PyObject *v_new = PyArray_SimpleNew(1, &n1, NPY_DOUBLE);
    if (!sit || !pb || !bind || !v_new)
        goto fail;
    int rc = lvca_diagnose((int)in.n, in.x, in.y, in.theta, in.v, in.v_ref, in.radius, in.v_max,
                           in.tau, (int8_t *)PyArray_DATA((PyArrayObject *)sit),
                           (double *)PyArray_DATA((PyArrayObject *)pb),
                           (int64_t *)PyArray_DATA((PyArrayObject *)bind),
                           (double *)PyArray_DATA((PyArrayObject *)v_new), workspace);
    if (rc == LVCA_ERR_INPUT) {
        Py_DECREF(sit);
        Py_DECREF(pb);
        Py_DECREF(bind);
        Py_DECREF(v_new);
        Py_RETURN_NONE;  /* lvca.filter words the error */
    }
    if (rc != LVCA_OK) {
        kernel_error(rc);
        goto fail;
    }
    return Py_BuildValue("(NNNN)", sit, pb, bind, v_new);
fail:
    Py_XDECREF(sit);
    Py_XDECREF(pb);
    Py_XDECREF(bind);
    Py_XDECREF(v_new);
    return NULL;
}

/* The obstacles' circles (k, 3) and segments (m, 4): C-contiguous float64
 * arrays (lvca.Obstacles holds them so, validated); 0 (with a TypeError)
 * for anything else. */
static int unpack_obstacles(PyObject *circles, PyObject *segments, lvca_obstacles *ob)
{
    PyArrayObject *c = f64(circles, 2), *s = f64(segments, 2);
    if (!c || !s || PyArray_DIM(c, 1) != 3 || PyArray_DIM(s, 1) != 4 || !PyArray_IS_C_CONTIGUOUS(c)
        || !PyArray_IS_C_CONTIGUOUS(s) || PyArray_DIM(c, 0) > INT_MAX / 8
        || PyArray_DIM(s, 0) > INT_MAX / 8 - PyArray_DIM(c, 0)) {
        PyErr_SetString(PyExc_TypeError, "obstacles: circles (k, 3) and segments (m, 4) must be "
                                         "C-contiguous float64 arrays (use lvca.Obstacles)");
        return 0;
    }
    ob->n_circles = (int)PyArray_DIM(c, 0);
    ob->circles = (const double *)PyArray_DATA(c);
    ob->n_segments = (int)PyArray_DIM(s, 0);
    ob->segments = (const double *)PyArray_DATA(s);
    return 1;
}

static long long obstacles_evaluated;
static long long safe_evaluated_count;

PyDoc_STRVAR(solve_obstacles_doc,
"solve_obstacles(positions, headings, speeds, v_ref, radius, v_max, tau, circles, segments)\n"
"    -> v_new or None\n\n"
"lvca_solve, then lvca_obstacles_apply (the static obstacles: circles (k, 3),\n"
"segments (m, 4), C-contiguous float64). None as solve().");

/* The common start of solve_obstacles() and diagnose_obstacles(): the obstacles
 * into *ob, run (solve or diagnose) on the first seven arguments into *res, and
 * those inputs again into *in. 1 to go on; 0 to return *res as it is (NULL on
 * an error, None for lvca.filter to word a bad value). */
static int with_obstacles(const char *name, PyObject *self, PyObject *const *args, Py_ssize_t nargs,
                          PyObject *(*run)(PyObject *, PyObject *const *, Py_ssize_t),
                          lvca_obstacles *ob, inputs *in, PyObject **res)
{
    *res = NULL;
    if (nargs != 9) {
        PyErr_Format(PyExc_TypeError, "%s() takes 9 arguments", name);
        return 0;
    }
    if (!unpack_obstacles(args[7], args[8], ob))
        return 0;
    *res = run(self, args, 7);
    if (!*res || *res == Py_None)
        return 0;
    unpack(args, in);  /* checked by run(): the same doubles again */
    return 1;
}

static PyObject *solve_obstacles(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    lvca_obstacles ob;
    inputs in;
    PyObject *out;
    if (!with_obstacles("solve_obstacles", self, args, nargs, solve, &ob, &in, &out))
        return out;
    int rc = lvca_obstacles_apply((int)in.n, in.x, in.y, in.theta, in.v_ref, in.radius, in.tau, &ob,
                                  (double *)PyArray_DATA((PyArrayObject *)out), &obstacles_evaluated);
    if (rc != LVCA_OK) {
        Py_DECREF(out);
        return kernel_error(rc);
    }
    return out;
}

PyDoc_STRVAR(diagnose_obstacles_doc,
"diagnose_obstacles(positions, headings, speeds, v_ref, radius, v_max, tau, circles, segments)\n"
"    -> (situation, pair_bound, binding, v_new, obstacle_bound, binding_obstacle) or None\n\n"
"diagnose(), then every (robot, obstacle) bound (n, m) (m/s) and the binding\n"
"obstacle (int64, -1 for none), lvca_obstacles_diagnose. None as solve().");

static PyObject *diagnose_obstacles(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    lvca_obstacles ob;
    inputs in;
    PyObject *res;
    if (!with_obstacles("diagnose_obstacles", self, args, nargs, diagnose, &ob, &in, &res))
        return res;
    npy_intp dims[2] = {in.n, (npy_intp)ob.n_circles + ob.n_segments}, n1 = in.n;
    PyObject *obound = PyArray_SimpleNew(2, dims, NPY_DOUBLE);
    PyObject *bind_o = PyArray_SimpleNew(1, &n1, NPY_INT64);
    if (!obound || !bind_o) {
        Py_DECREF(res);
        Py_XDECREF(obound);
        Py_XDECREF(bind_o);
        return NULL;
    }
    PyArrayObject *bind = (PyArrayObject *)PyTuple_GET_ITEM(res, 2);
    PyArrayObject *v_new = (PyArrayObject *)PyTuple_GET_ITEM(res, 3);
    lvca_obstacles_diagnose((int)in.n, in.x, in.y, in.theta, in.v_ref, in.radius, in.v_max, in.tau, &ob,
                            (double *)PyArray_DATA((PyArrayObject *)obound),
                            (int64_t *)PyArray_DATA(bind),
                            (int64_t *)PyArray_DATA((PyArrayObject *)bind_o),
                            (double *)PyArray_DATA(v_new));
    PyObject *out = Py_BuildValue("(OOOONN)", PyTuple_GET_ITEM(res, 0), PyTuple_GET_ITEM(res, 1),
                                  (PyObject *)bind, (PyObject *)v_new, obound, bind_o);
    Py_DECREF(res);
    return out;
}

PyDoc_STRVAR(obstacles_evaluated_doc,
"obstacles_evaluated() -> int\n\n"
"How many (robot, obstacle) bounds the last solve_obstacles() evaluated; the others were pruned.");

static PyObject *obstacles_evaluated_fn(PyObject *self, PyObject *unused)
{
    (void)self;
    (void)unused;
    return PyLong_FromLongLong(obstacles_evaluated);
}

/* -------------------------------------------------------------------- */
/* the safe variant's pass (lvca_safe.c)                                  */
/* -------------------------------------------------------------------- */

static double *safe_packed;  /* the pass's inputs (12 n) and scratch */
static size_t safe_packed_bytes;

/* A behaved (n,) float64 array as n contiguous doubles: its own data when
 * contiguous, else gathered into dst; NULL when not of that kind. */
static const double *safe_vector(PyObject *o, Py_ssize_t n, double *dst)
{
    PyArrayObject *a = f64(o, 1);
    if (!a || PyArray_DIM(a, 0) != n)
        return NULL;
    if (PyArray_IS_C_CONTIGUOUS(a))
        return (const double *)PyArray_DATA(a);
    gather(a, dst, n);
    return dst;
}

/* A per-robot value of the fast kind (a float, a 0-d or (n,) float64
 * array: per_robot's) as n doubles in dst; 0 when not of that kind. */
static int safe_per_robot(PyObject *o, Py_ssize_t n, double *dst)
{
    int count;
    if (!per_robot(o, dst, n, &count))
        return 0;
    if (count == 1)
        for (Py_ssize_t i = 1; i < n; i++)
            dst[i] = dst[0];
    return 1;
}

/* A C-contiguous, aligned, writable array of type with ndim dimensions,
 * (n, 2) or (n,), or NULL. */
static PyArrayObject *safe_state(PyObject *o, int type, int ndim, Py_ssize_t n)
{
    PyArrayObject *a = PyArray_Check(o) ? (PyArrayObject *)o : NULL;
    if (!a || PyArray_TYPE(a) != type || PyArray_NDIM(a) != ndim || PyArray_DIM(a, 0) != n
        || (ndim == 2 && PyArray_DIM(a, 1) != 2) || !PyArray_IS_C_CONTIGUOUS(a)
        || !PyArray_ISWRITEABLE(a) || !PyArray_ISALIGNED(a))
        return NULL;
    return a;
}

PyDoc_STRVAR(solve_safe_doc,
"solve_safe(positions, headings, speeds, v_ref, v_max, v_paper, h, footprint, lag, decel,\n"
"           delay, creep, anchor, anchored, circles, segments) -> (v_new, mode, share, bound) or None\n\n"
"lvca_safe_solve (lvca/csrc/lvca_safe.h), the pass of lvca.safe_reference.solve bit for bit,\n"
"on the fast kind of input: positions (n, 2), headings, speeds, v_ref and v_paper (the paper\n"
"filter's v_new) (n,) float64 arrays (any strides); v_max, footprint, lag, decel, delay and\n"
"creep floats, 0-d or (n,) float64 arrays; h a float or an int (s); anchor (n, 2) float64 and\n"
"anchored (n,) bool, C-contiguous and writable, updated in place; circles (k, 3) and\n"
"segments (m, 4) as solve_obstacles() takes them, or both None. None for any other kind of\n"
"argument, or a bad value (nothing is changed then): lvca.safe checks and words it. Returns\n"
"v_new (m/s), mode (int8, lvca.safe.MODES), share (m) and bound (m/s).");

static PyObject *solve_safe(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 16) {
        PyErr_SetString(PyExc_TypeError, "solve_safe() takes 16 arguments");
        return NULL;
    }
    PyArrayObject *P = f64(args[0], 2);
    double h;
    if (!P || PyArray_DIM(P, 1) != 2 || !number(args[6], &h))
        Py_RETURN_NONE;
    Py_ssize_t n = PyArray_DIM(P, 0);
    if (n > INT_MAX / 128) {
        PyErr_Format(input_error, "positions has %zd rows: the kernel takes at most %d robots", n,
                     INT_MAX / 128);
        return NULL;
    }
    lvca_obstacles ob = {0, NULL, 0, NULL};
    int with_ob = !(args[14] == Py_None && args[15] == Py_None);
    if (with_ob && !unpack_obstacles(args[14], args[15], &ob)) {
        PyErr_Clear();
        Py_RETURN_NONE;
    }
    PyArrayObject *anchor = safe_state(args[12], NPY_DOUBLE, 2, n);
    PyArrayObject *anchored = safe_state(args[13], NPY_BOOL, 1, n);
    if (!anchor || !anchored)
        Py_RETURN_NONE;
    Py_ssize_t m = n < 1 ? 1 : n;
    size_t need = (size_t)m * 12 * sizeof(double) + lvca_safe_scratch_size((int)n);
    if (need > safe_packed_bytes) {
        double *b = PyMem_Realloc(safe_packed, need);
        if (!b)
            return PyErr_NoMemory();
        safe_packed = b;
        safe_packed_bytes = need;
    }
    /* x, y; then headings, speeds, v_ref, v_paper (arrays); then v_max,
     * footprint, lag, decel, delay, creep (per robot) */
    double *x = safe_packed, *y = x + m;
    const char *pd = PyArray_BYTES(P);
    npy_intp s0 = PyArray_STRIDE(P, 0), s1 = PyArray_STRIDE(P, 1);
    for (Py_ssize_t i = 0; i < n; i++) {
        x[i] = *(const double *)(pd + i * s0);
        y[i] = *(const double *)(pd + i * s0 + s1);
    }
    static const int arg_of[10] = {1, 2, 3, 5, 4, 7, 8, 9, 10, 11};
    const double *in[10];
    for (int k = 0; k < 10; k++) {
        double *slot = safe_packed + (2 + k) * m;
        if (k < 4 ? !(in[k] = safe_vector(args[arg_of[k]], n, slot))
                  : !safe_per_robot(args[arg_of[k]], n, slot))
            Py_RETURN_NONE;
        if (k >= 4)
            in[k] = slot;
    }
    const double *theta = in[0], *v = in[1], *v_ref = in[2], *v_paper = in[3], *v_max = in[4];
    const double *fp = in[5], *lag = in[6], *decel = in[7], *delay = in[8], *creep = in[9];
    int index;
    if (lvca_find_bad_input((int)n, x, y, theta, v, v_ref, fp, (int)n, v_max, (int)n, 1.0, &index)
            != LVCA_FIELD_NONE
        || lvca_safe_find_bad_input((int)n, h, fp, lag, decel, delay, creep, &index) != LVCA_SAFE_FIELD_NONE)
        Py_RETURN_NONE;  /* lvca.safe words it */
    npy_intp dim = n;
    PyObject *v_new = PyArray_SimpleNew(1, &dim, NPY_DOUBLE);
    PyObject *mode = PyArray_SimpleNew(1, &dim, NPY_INT8);
    PyObject *share = PyArray_SimpleNew(1, &dim, NPY_DOUBLE);
    PyObject *bound = PyArray_SimpleNew(1, &dim, NPY_DOUBLE);
    if (!v_new || !mode || !share || !bound)
        goto fail;
    int rc = lvca_safe_solve((int)n, x, y, theta, v, v_ref, v_max, v_paper, h, fp, lag, decel, delay, creep,
                             with_ob ? &ob : NULL, (double *)PyArray_DATA(anchor),
                             (unsigned char *)PyArray_DATA(anchored),
                             (double *)PyArray_DATA((PyArrayObject *)v_new),
                             (int8_t *)PyArray_DATA((PyArrayObject *)mode),
                             (double *)PyArray_DATA((PyArrayObject *)share),
                             (double *)PyArray_DATA((PyArrayObject *)bound), safe_packed + 12 * m,
                             &safe_evaluated_count);
    if (rc != LVCA_OK) {
        kernel_error(rc);
        goto fail;
    }
    return Py_BuildValue("(NNNN)", v_new, mode, share, bound);
fail:
    Py_XDECREF(v_new);
    Py_XDECREF(mode);
    Py_XDECREF(share);
    Py_XDECREF(bound);
    return NULL;
}

PyDoc_STRVAR(safe_evaluated_doc,
"safe_evaluated() -> int\n\n"
"How many (robot, robot) constraints the last solve_safe() evaluated (a pair is two; n (n - 1)\n"
"for all pairs): the others were skipped as unable to bind.");

static PyObject *safe_evaluated(PyObject *self, PyObject *unused)
{
    (void)self;
    (void)unused;
    return PyLong_FromLongLong(safe_evaluated_count);
}

PyDoc_STRVAR(headings_doc,
"headings(theta) -> (cos theta, sin theta)\n\n"
"The kernel's own cos and sin (lvca_headings), elementwise, as float64\n"
"arrays of theta's shape: the numpy reference takes them from here.");

static PyObject *headings(PyObject *self, PyObject *arg)
{
    (void)self;
    PyArrayObject *th = (PyArrayObject *)PyArray_FROMANY(arg, NPY_DOUBLE, 0, 0,
                                                         NPY_ARRAY_IN_ARRAY);
    if (!th)
        return NULL;
    npy_intp size = PyArray_SIZE(th);
    if (size > INT_MAX) {
        Py_DECREF(th);
        PyErr_SetString(PyExc_ValueError, "headings: too many values");
        return NULL;
    }
    PyObject *hx = PyArray_SimpleNew(PyArray_NDIM(th), PyArray_DIMS(th), NPY_DOUBLE);
    PyObject *hy = PyArray_SimpleNew(PyArray_NDIM(th), PyArray_DIMS(th), NPY_DOUBLE);
    if (!hx || !hy) {
        Py_DECREF(th);
        Py_XDECREF(hx);
        Py_XDECREF(hy);
        return NULL;
    }
    lvca_headings((int)size, (const double *)PyArray_DATA(th),
                  (double *)PyArray_DATA((PyArrayObject *)hx),
                  (double *)PyArray_DATA((PyArrayObject *)hy));
    Py_DECREF(th);
    return Py_BuildValue("(NN)", hx, hy);
}

PyDoc_STRVAR(evaluated_doc,
"evaluated() -> int\n\n"
"How many pairs the last solve() evaluated in full; the others were pruned.");

static PyObject *evaluated(PyObject *self, PyObject *unused)
{
    (void)self;
    (void)unused;
    return PyLong_FromLongLong(workspace ? lvca_workspace_evaluated(workspace) : 0);
}

static PyMethodDef methods[] = {
    {"solve", (PyCFunction)(void (*)(void))solve, METH_FASTCALL, solve_doc},
    {"diagnose", (PyCFunction)(void (*)(void))diagnose, METH_FASTCALL, diagnose_doc},
    {"solve_obstacles", (PyCFunction)(void (*)(void))solve_obstacles, METH_FASTCALL, solve_obstacles_doc},
    {"diagnose_obstacles", (PyCFunction)(void (*)(void))diagnose_obstacles, METH_FASTCALL,
     diagnose_obstacles_doc},
    {"obstacles_evaluated", obstacles_evaluated_fn, METH_NOARGS, obstacles_evaluated_doc},
    {"solve_safe", (PyCFunction)(void (*)(void))solve_safe, METH_FASTCALL, solve_safe_doc},
    {"safe_evaluated", safe_evaluated, METH_NOARGS, safe_evaluated_doc},
    {"headings", headings, METH_O, headings_doc},
    {"evaluated", evaluated, METH_NOARGS, evaluated_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_kernel",
    "The LVCA kernel (lvca/csrc/lvca_kernel.c) for lvca.filter; see docs/method.md.",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__kernel(void)
{
    import_array();
    PyObject *errors = PyImport_ImportModule("lvca.errors");
    if (!errors)
        return NULL;
    input_error = PyObject_GetAttrString(errors, "InputError");
    Py_DECREF(errors);
    if (!input_error)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m)
        return NULL;
    if (PyModule_AddIntConstant(m, "SELF", LVCA_SELF) < 0 || PyModule_AddIntConstant(m, "OUT_OUT", LVCA_OUT_OUT) < 0
        || PyModule_AddIntConstant(m, "IN_OUT", LVCA_IN_OUT) < 0
        || PyModule_AddIntConstant(m, "OUT_IN", LVCA_OUT_IN) < 0
        || PyModule_AddIntConstant(m, "IN_IN", LVCA_IN_IN) < 0
        || PyModule_AddIntConstant(m, "OVERLAP", LVCA_OVERLAP) < 0
        || PyModule_AddIntConstant(m, "SAFE_SCAN_MIN", LVCA_SAFE_SCAN_MIN) < 0
        || PyModule_AddObject(m, "TOL", PyFloat_FromDouble(LVCA_TOL)) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
