/* step.h - the types of orchestrator._step (step.c: the Python type and the loop;
 * step_ops.c: the plants' FMI calls and the blocks C runs). See step.c. */
#ifndef LVCA_STEP_H
#define LVCA_STEP_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "lvca_kernel.h"
#include "lvca_obstacles.h"
#include "lvca_safe.h"
#include "fmi_plant.h"

/* bus columns (orchestrator.units.SIGNALS; chain.py checks them) */
enum { C_X, C_Y, C_THETA, C_V, C_OMEGA, C_V_REF, C_OMEGA_REF, C_V_FILTER, C_OMEGA_FILTER, C_FORCE,
       C_V_NEW, C_OMEGA_NEW };
#define N_OUTPUTS 5
/* math.tau */
#define TAU 6.2831853071795864769252867665590057683943

/* error codes of run() (chain.py: STEP_ERRORS) */
#define E_OK 0
#define E_READ 1         /* a plant's get outputs failed: index, status */
#define E_ADVANCE 2      /* set / doStep / get outputs of the advance: index, status, phase */
#define E_NON_FINITE 3   /* a plant output is not finite */
#define E_SOURCES 4      /* the commands of robot (row) index are not finite: bad_v, bad_w */
#define E_REDO 5         /* the block op refused its inputs: chain.py runs it in Python */

/* ------------------------------------------------------------------------ */
/* the plants (plant_t: fmi_plant.h), and the scaling                        */

/* FMUPlant's ports other than the bus's own (not _direct) */
typedef struct {
    Py_ssize_t plant, row;
    int n_out, cols[N_OUTPUTS], has_omega, have_prev;
    double scale[N_OUTPUTS], in_scale[2], theta_prev;
    double *out, *in; /* the plant's _out_buf and _in_buf */
} scaled_t;

#define FAILED(s) ((s) > 1)

/* a scripted operator source (operators/scripted.py ScriptedSource): its compiled components */
typedef struct {
    int kind;                 /* 0 step, 1 ramp, 2 sine (scripted._compile) */
    double start, value, e0, e1;
} component_t;

/* a scripted source, or a recorded one (operators/recorded.py RecordedSource) */
typedef struct {
    int recorded;
    Py_ssize_t row;
    double v_offset, w_offset, v_max;
    component_t *v, *w;       /* scripted: into the op's components */
    Py_ssize_t n_v, n_w;
    const double *times, *rv, *rw;  /* recorded: n rows, borrowed (chain.py keeps them) */
    Py_ssize_t n;
    int linear;
} scripted_t;

/* ------------------------------------------------------------------------ */

enum { OP_PYTHON, OP_SOURCES, OP_LVCA, OP_HAPTIC, OP_DELAY };

typedef struct {
    int kind;
    PyObject *call;           /* python: unit.step; sources: Fleet.step (bound) */
    PyCFunction cfunc;        /* sources: Fleet.step's C function, called with cself */
    PyObject *cself;
    long long k_start;
    Py_ssize_t *fleet_rows;   /* sources: the bus row of each fleet model */
    scripted_t *scripted;     /* sources: the scripted and recorded ones, in SourcesBlock._others' order */
    Py_ssize_t n_scripted;
    component_t *components;
    /* lvca */
    int enabled, safe, with_ob;
    double tau, h;
    double *radius, *v_max, *fp, *lag, *decel, *delay, *creep; /* owned copies, n each */
    double *circles, *segments;                               /* owned copies */
    lvca_obstacles ob;
    double *anchor;           /* the HoldState's arrays, borrowed (the Python chain keeps them) */
    unsigned char *anchored;
    /* haptic */
    double k_v;
    int layer;
    double *f_max, *gain, *energy, *dissipated, *last;   /* energy ... last borrowed */
    unsigned char *tdpa, *acts, *mine;                   /* owned copies */
    Py_ssize_t c_req, c_felt, c_e, c_diss;
    /* delay */
    long long m;
    double *ring;             /* borrowed: (m + 1, n, 2) */
} op_t;

typedef struct {
    PyObject_HEAD
    PyObject *data_obj;       /* the bus's array (row(data) gets it) */
    double *data;
    Py_ssize_t n, width;
    op_t *ops;
    Py_ssize_t n_ops;
    plant_t *plants;
    Py_ssize_t n_plants;
    volatile long *current;   /* fastcall.FMUFleet._current: the plant in an FMU call, -1 between */
    scaled_t *scaled;
    Py_ssize_t n_scaled;
    int fresh, any_python;
    double h;                 /* s, the run's step (the scaled plants' omega estimate) */
    lvca_workspace *ws;
    double *scratch;          /* x, y, theta, v, v_ref, v_paper, v_new, share, bound (n each) */
    void *safe_scratch;
    signed char *mode;
    /* where run() stopped, and the counters the watchdog reads */
    long long k, rows, calls;
    Py_ssize_t op, index;
    int status, phase;
    double bad_v, bad_w;      /* E_SOURCES: the robot's non-finite commands */
} Chain;


/* step_ops.c: the plants' FMI calls and the blocks C runs itself */
long step_read_all(Chain *c, int *status);
long step_step_all(Chain *c, double t, double h, int *status, int *phase);
int step_scatter(Chain *c);
void step_gather(Chain *c);
int step_lvca(Chain *c, op_t *o);
void step_haptic(Chain *c, op_t *o);
void step_delay(Chain *c, op_t *o, long long k);
Py_ssize_t step_scripted(Chain *c, op_t *o, double t, Py_ssize_t last);
int step_finite_outputs(Chain *c);

#endif /* LVCA_STEP_H */
