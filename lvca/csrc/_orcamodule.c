/*
 * _orcamodule.c - lvca._orca, the CPython wrapper of orca.c.
 *
 * The fast kind of input is what the co-simulation passes: float64 numpy
 * arrays of shape (n, 2) (any strides) for positions, velocities and
 * preferred; radius and v_max as a Python float or a 0-d or (n,) float64
 * array; tau and time_step a float or an int; the obstacles, if given, as
 * lvca.Obstacles holds them (C-contiguous float64 (k, 3) circles and (m, 4)
 * segments). solve() takes that kind only
 * and returns None for anything else, or for a bad value; lvca.orca then
 * converts, checks and words the error, in Python, off the fast path. The
 * GIL is held throughout, which is what makes the module's one workspace
 * safe.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include <limits.h>
#include <math.h>
#include <string.h>

#include "orca.h"
#include "pyargs.h"

static orca_workspace *workspace;
static double *packed; /* 8 n contiguous inputs */
static Py_ssize_t packed_n;

/* An (n, 2) array's finite values, interleaved, into dst; 0 if not finite. */
static int gather_xy(PyArrayObject *a, double *dst, Py_ssize_t n)
{
    const char *p = PyArray_BYTES(a);
    npy_intp s0 = PyArray_STRIDE(a, 0), s1 = PyArray_STRIDE(a, 1);
    for (Py_ssize_t i = 0; i < n; i++) {
        double x = *(const double *)(p + i * s0), y = *(const double *)(p + i * s0 + s1);
        if (!isfinite(x) || !isfinite(y))
            return 0;
        dst[2 * i] = x;
        dst[2 * i + 1] = y;
    }
    return 1;
}

/* radius or v_max: a float, a 0-d array or an (n,) array into dst[n],
 * finite and > 0 (positive) or >= 0. 0 when not of the fast kind or bad. */
static int per_robot(PyObject *o, double *dst, Py_ssize_t n, int positive)
{
    PyArrayObject *a = NULL;
    if (!PyFloat_CheckExact(o) && !(a = f64(o, 0))) {
        if (!(a = f64(o, 1)) || PyArray_DIM(a, 0) != n)
            return 0;
        const char *p = PyArray_BYTES(a);
        npy_intp s = PyArray_STRIDE(a, 0);
        for (Py_ssize_t i = 0; i < n; i++) {
            double value = *(const double *)(p + i * s);
            if (!isfinite(value) || (positive ? !(value > 0.0) : !(value >= 0.0)))
                return 0;
            dst[i] = value;
        }
        return 1;
    }
    double value = PyFloat_CheckExact(o) ? PyFloat_AS_DOUBLE(o) : *(const double *)PyArray_DATA(a);
    if (!isfinite(value) || (positive ? !(value > 0.0) : !(value >= 0.0)))
        return 0;
    for (Py_ssize_t i = 0; i < n; i++)
        dst[i] = value;
    return 1;
}

/* An obstacle array: C-contiguous float64 of shape (rows, width), finite,
 * radii (column 2 of circles) > 0; NULL when not. */
static const double *obstacle_rows(PyObject *o, int width, int *rows)
{
    PyArrayObject *a = f64(o, 2);
    if (!a || !PyArray_IS_C_CONTIGUOUS(a) || PyArray_DIM(a, 1) != width || PyArray_DIM(a, 0) > INT_MAX / 8)
        return NULL;
    const double *p = (const double *)PyArray_DATA(a);
    npy_intp count = PyArray_DIM(a, 0);
    for (npy_intp k = 0; k < count * width; k++)
        if (!isfinite(p[k]))
            return NULL;
    if (width == 3)
        for (npy_intp k = 0; k < count; k++)
            if (!(p[3 * k + 2] > 0.0))
                return NULL;
    if (width == 4)
        for (npy_intp k = 0; k < count; k++)
            if (p[4 * k] == p[4 * k + 2] && p[4 * k + 1] == p[4 * k + 3])
                return NULL;
    *rows = (int)count;
    return p;
}

PyDoc_STRVAR(solve_doc,
"solve(positions, velocities, preferred, radius, v_max, tau, time_step[, circles, segments\n"
"      [, neighbor_dist, max_neighbors]])\n"
"    -> (new_velocities, fallback, violation, offsets, points, directions,\n"
"        neighbours) or None\n\n"
"orca_solve on the fast kind of input (see the module docstring); None for\n"
"any other kind, or a bad value. new_velocities (n, 2) m/s, fallback (n,)\n"
"bool, violation (n,) m/s, offsets (n + 1,) int64: agent i's half-planes\n"
"are rows offsets[i]:offsets[i + 1] of points (m, 2), directions (m, 2)\n"
"and neighbours (m,) int64 (-1 - k for obstacle k). circles and segments may\n"
"be None (no obstacles); neighbor_dist (m, >= 0, inf) and max_neighbors (an\n"
"int, -1: no limit) select the neighbour rule (orca.h), all neighbours by\n"
"default.");

static PyObject *solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 7 && nargs != 9 && nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "solve() takes 7, 9 or 11 arguments");
        return NULL;
    }
    int n_circles = 0, n_segments = 0;
    const double *circles = NULL, *segments = NULL;
    if (nargs >= 9 && !(args[7] == Py_None && args[8] == Py_None)
        && (!(circles = obstacle_rows(args[7], 3, &n_circles))
            || !(segments = obstacle_rows(args[8], 4, &n_segments))))
        Py_RETURN_NONE;
    double neighbor_dist = INFINITY;
    int max_neighbors = -1;
    if (nargs == 11) {
        int overflow = 0;
        long k = PyLong_CheckExact(args[10]) ? PyLong_AsLongAndOverflow(args[10], &overflow) : -2;
        if (k == -1 && PyErr_Occurred())
            PyErr_Clear(), k = -2;
        if (!number(args[9], &neighbor_dist) || !(neighbor_dist >= 0.0) || overflow || k < -1
            || k > INT_MAX)
            Py_RETURN_NONE;
        max_neighbors = (int)k;
    }
    PyArrayObject *xy[3];
    for (int k = 0; k < 3; k++)
        if (!(xy[k] = f64(args[k], 2)) || PyArray_DIM(xy[k], 1) != 2
            || PyArray_DIM(xy[k], 0) != PyArray_DIM(xy[0], 0))
            Py_RETURN_NONE;
    Py_ssize_t n = PyArray_DIM(xy[0], 0);
    if (n > INT_MAX / 8) {
        PyErr_Format(PyExc_ValueError, "positions has %zd rows: the ORCA kernel takes at most %d agents",
                     n, INT_MAX / 8);
        return NULL;
    }
    double tau, time_step;
    if (!number(args[5], &tau) || !number(args[6], &time_step) || !(tau > 0.0)
        || !(isfinite(time_step) && time_step > 0.0))
        Py_RETURN_NONE;
    Py_ssize_t need = n < 1 ? 1 : n;
    if (need > packed_n) {
        double *p = PyMem_Realloc(packed, (size_t)need * 8 * sizeof(double));
        if (!p)
            return PyErr_NoMemory();
        packed = p;
        packed_n = need;
    }
    double *pos = packed, *vel = packed + 2 * need, *pref = packed + 4 * need;
    double *radius = packed + 6 * need, *v_max = packed + 7 * need;
    if (!gather_xy(xy[0], pos, n) || !gather_xy(xy[1], vel, n) || !gather_xy(xy[2], pref, n)
        || !per_robot(args[3], radius, n, 1) || !per_robot(args[4], v_max, n, 0))
        Py_RETURN_NONE;
    if (!workspace && !(workspace = orca_workspace_new()))
        return PyErr_NoMemory();

    npy_intp dims2[2] = {n, 2}, dims1 = n, dims_off = n + 1;
    PyObject *new_v = PyArray_SimpleNew(2, dims2, NPY_DOUBLE);
    PyObject *fallback = PyArray_SimpleNew(1, &dims1, NPY_BOOL);
    PyObject *violation = PyArray_SimpleNew(1, &dims1, NPY_DOUBLE);
    PyObject *offsets = PyArray_SimpleNew(1, &dims_off, NPY_INT64);
    PyObject *points = NULL, *directions = NULL, *neighbours = NULL;
    if (!new_v || !fallback || !violation || !offsets)
        goto fail;
    int rc = orca_solve((int)n, pos, vel, pref, radius, v_max, tau, time_step, neighbor_dist,
                        max_neighbors, n_circles, circles,
                        n_segments, segments,
                        (double *)PyArray_DATA((PyArrayObject *)new_v),
                        (uint8_t *)PyArray_DATA((PyArrayObject *)fallback),
                        (double *)PyArray_DATA((PyArrayObject *)violation),
                        (int64_t *)PyArray_DATA((PyArrayObject *)offsets), workspace);
    if (rc != ORCA_OK) {
        PyErr_NoMemory();
        goto fail;
    }
    int64_t m;
    const double *pp, *dd;
    const int64_t *nb;
    orca_workspace_planes(workspace, &m, &pp, &dd, &nb);
    npy_intp planes2[2] = {(npy_intp)m, 2}, planes1 = (npy_intp)m;
    points = PyArray_SimpleNew(2, planes2, NPY_DOUBLE);
    directions = PyArray_SimpleNew(2, planes2, NPY_DOUBLE);
    neighbours = PyArray_SimpleNew(1, &planes1, NPY_INT64);
    if (!points || !directions || !neighbours)
        goto fail;
    if (m) {
        memcpy(PyArray_DATA((PyArrayObject *)points), pp, (size_t)m * 2 * sizeof(double));
        memcpy(PyArray_DATA((PyArrayObject *)directions), dd, (size_t)m * 2 * sizeof(double));
        memcpy(PyArray_DATA((PyArrayObject *)neighbours), nb, (size_t)m * sizeof(int64_t));
    }
    return Py_BuildValue("(NNNNNNN)", new_v, fallback, violation, offsets, points, directions,
                         neighbours);
fail:
    Py_XDECREF(new_v);
    Py_XDECREF(fallback);
    Py_XDECREF(violation);
    Py_XDECREF(offsets);
    Py_XDECREF(points);
    Py_XDECREF(directions);
    Py_XDECREF(neighbours);
    return NULL;
}

PyDoc_STRVAR(candidates_doc,
"candidates() -> int\n\n"
"How many ordered pairs the last solve() tested against the far-pair rule;\n"
"n (n - 1) when the grid pruned nothing.");

static PyObject *candidates(PyObject *self, PyObject *unused)
{
    (void)self;
    (void)unused;
    return PyLong_FromLongLong(workspace ? orca_workspace_candidates(workspace) : 0);
}

static PyMethodDef methods[] = {
    {"solve", (PyCFunction)(void (*)(void))solve, METH_FASTCALL, solve_doc},
    {"candidates", candidates, METH_NOARGS, candidates_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_orca",
    "The ORCA baseline (lvca/csrc/orca.c) for lvca.orca.",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__orca(void)
{
    import_array();
    PyObject *m = PyModule_Create(&module);
    if (!m)
        return NULL;
    if (PyModule_AddObject(m, "PARALLEL", PyFloat_FromDouble(ORCA_PARALLEL)) < 0
        || PyModule_AddObject(m, "FEASIBILITY_SLACK", PyFloat_FromDouble(ORCA_FEASIBILITY_SLACK)) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
