/* Steps many FMU instances in one call from Python.
 *
 * The master calls the FMI functions that fmpy loaded; from Python every ctypes
 * call costs about a microsecond, more than one RK4 sub-step of our plant. This
 * loop makes the same calls, in the same order, through the same function
 * pointers, so results are identical to the per-unit path, with one crossing of
 * the Python/C boundary per communication step instead of three per robot.
 */
#include "fmi_plant.h"

/* FMI status above Warning is a failure for a fixed-step master. */
#define FAILED(s) ((s) > 1)

/* Reads every plant's outputs; returns the index of the first failure or -1.
 * *current names the plant being called, for a watchdog in another thread. */
long lvca_read_all(plant_t *p, size_t n, int *status, volatile long *current)
{
    for (size_t i = 0; i < n; i++) {
        *current = (long)i;
        int s = p[i].fmi_version == 3
            ? ((get3_t)p[i].get)(p[i].instance, p[i].vr_out, p[i].n_out, p[i].out, p[i].n_out)
            : ((get2_t)p[i].get)(p[i].instance, p[i].vr_out, p[i].n_out, p[i].out);
        if (FAILED(s)) { *status = s; return (long)i; }
    }
    return -1;
}

/* Sets every plant's inputs and advances it from t by h (s); *phase says
 * which call failed: 0 set, 1 doStep. Returns the failing index or -1. */
long lvca_step_all(plant_t *p, size_t n, double t, double h, int *status, int *phase,
                   volatile long *current)
{
    bool event, terminate, early;
    double last;
    for (size_t i = 0; i < n; i++) {
        int s;
        *current = (long)i;
        if (p[i].fmi_version == 3) {
            s = ((set3_t)p[i].set)(p[i].instance, p[i].vr_in, p[i].n_in, p[i].in, p[i].n_in);
            if (FAILED(s)) { *status = s; *phase = 0; return (long)i; }
            terminate = false;
            s = ((do3_t)p[i].do_step)(p[i].instance, t, h, true, &event, &terminate, &early, &last);
            if (!FAILED(s) && terminate) s = TERMINATE_REQUESTED;
        } else {
            s = ((set2_t)p[i].set)(p[i].instance, p[i].vr_in, p[i].n_in, p[i].in);
            if (FAILED(s)) { *status = s; *phase = 0; return (long)i; }
            s = ((do2_t)p[i].do_step)(p[i].instance, t, h, 1);
        }
        if (FAILED(s)) { *status = s; *phase = 1; return (long)i; }
    }
    return -1;
}

/* Advances every plant from t by h, then reads every plant's outputs at t + h:
 * the same calls in the same order as lvca_step_all and the next lvca_read_all,
 * in one crossing from Python. *phase: 0 set, 1 doStep, 2 get outputs. */
long lvca_advance_all(plant_t *p, size_t n, double t, double h, int *status, int *phase,
                      volatile long *current)
{
    long i = lvca_step_all(p, n, t, h, status, phase, current);
    if (i >= 0) return i;
    *phase = 2;
    return lvca_read_all(p, n, status, current);
}
