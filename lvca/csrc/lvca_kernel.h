/*
 * lvca_kernel.h - the LVCA filter in plain C99 (no Python, no numpy).
 *
 * Collision avoidance on the linear velocity only (docs/method.md; paper
 * eqs. 7-14): from one snapshot of n robots, each operator's linear
 * reference v_ref is cut to v_new so that no pair collides within the
 * horizon tau. omega is not the filter's business: callers pass omega_ref
 * through untouched.
 *
 * One source for the Python extension (lvca/csrc/_kernelmodule.c) and for
 * the LVCA FMU (models/LVCA). Build with -std=c99 -O2 -ffp-contract=off and
 * never -ffast-math: the results are bit-identical to the numpy reference
 * (lvca/reference.py on lvca/geometry.py), which uses the same + - * / sqrt
 * in the same order. The only libm calls besides sqrt are cos and sin of the
 * headings (one sincos call where glibc has it: the same bits), made at one
 * call site, which lvca_headings() shares and the numpy reference calls too.
 *
 * Units: positions m, headings rad, speeds and v_ref and v_max m/s, radius
 * m, tau s (may be INFINITY), k_v N*s/m, force N.
 *
 * Arrays: every per-robot array has n contiguous doubles (robot i at [i]);
 * the caller owns all of them, inputs are only read, outputs only written.
 * Outputs must not alias inputs.
 *
 * Thread safety: the functions keep no global state. Calls are reentrant
 * when each thread passes its own workspace (or NULL). A workspace must not
 * be used by two calls at once.
 *
 * Memory: a workspace (lvca_workspace_new) holds scratch buffers that grow
 * to the largest n seen and are reused by later calls, so that a
 * co-simulation step allocates nothing. Passing NULL makes the call
 * allocate and free its own scratch. lvca_workspace_free releases it.
 */
#ifndef LVCA_KERNEL_H
#define LVCA_KERNEL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Return codes. */
#define LVCA_OK 0          /* success */
#define LVCA_ERR_INPUT 1   /* a bad input: see lvca_find_bad_input */
#define LVCA_ERR_NOMEM 2   /* scratch memory could not be allocated */

/* Fields, in the order of the arguments (for lvca_find_bad_input). */
#define LVCA_FIELD_NONE -1
#define LVCA_FIELD_X 0       /* positions[i, 0] */
#define LVCA_FIELD_Y 1       /* positions[i, 1] */
#define LVCA_FIELD_THETA 2   /* headings */
#define LVCA_FIELD_V 3       /* speeds */
#define LVCA_FIELD_V_REF 4
#define LVCA_FIELD_RADIUS 5  /* must be finite and > 0 */
#define LVCA_FIELD_V_MAX 6   /* must be finite and >= 0 */
#define LVCA_FIELD_TAU 7     /* must be > 0 (INFINITY allowed), not NaN */
#define LVCA_FIELD_N 8       /* n < 0 */

/* Situation of an ordered pair (i, j), seen from i (paper 4.1-4.4). */
#define LVCA_SELF -1     /* the diagonal: a robot and itself */
#define LVCA_OUT_OUT 0   /* neither heads toward the other: the slower adapts */
#define LVCA_IN_OUT 1    /* i heads toward j, j does not: i adapts */
#define LVCA_OUT_IN 2    /* j heads toward i: j adapts, no bound on i */
#define LVCA_IN_IN 3     /* both: one common factor lambda (eq. 12) */
#define LVCA_OVERLAP 4   /* |p_j - p_i| <= r_i + r_j: the overlap rule */

/* Relative tolerance of the entry tests (as lvca.geometry.TOL). */
#define LVCA_TOL 1e-12
/* Safety margins of the pruning tests, relative and absolute (m). */
#define LVCA_PRUNE_REL 1e-6
#define LVCA_PRUNE_ABS 1e-6

typedef struct lvca_workspace lvca_workspace;

/* A new, empty workspace, or NULL when out of memory. */
lvca_workspace *lvca_workspace_new(void);
/* Releases a workspace (NULL is fine). */
void lvca_workspace_free(lvca_workspace *ws);
/* A caller-provided, fixed-size workspace, for callers that must not
 * allocate per call (the LVCA FMU): lvca_workspace_init lays a workspace for
 * up to n robots out in the caller's buffer of size bytes (at least
 * lvca_workspace_size(n); any alignment) and returns it, or NULL when the
 * buffer is too small. It serves calls with up to n robots (more give
 * LVCA_ERR_NOMEM), keeps no pointer outside the buffer, needs no
 * lvca_workspace_free (which ignores it), and holds nothing between calls:
 * a copy of the buffer is not a workspace, but init may be called again on
 * it, or on any buffer, before each call. */
size_t lvca_workspace_size(int n);
lvca_workspace *lvca_workspace_init(void *buffer, size_t size, int n);
/* The grid's largest number of cells for n robots, and the bytes of a
 * workspace in a caller's buffer: integer constant expressions when n is
 * one (usable in #if and to size an array); lvca_workspace_size(n) is
 * LVCA_WORKSPACE_BYTES(n). */
#define LVCA_MAX_CELLS(n) ((n) <= 48 ? 0L : 4L * (n) + 4096L)
#define LVCA_WORKSPACE_BYTES(n) (256L + 180L * ((n) + 8L) + 4L * (LVCA_MAX_CELLS(n) + 1L))
/* How many pairs the last lvca_solve on ws evaluated in full (the rest
 * were pruned): for tests and benchmarks. */
long long lvca_workspace_evaluated(const lvca_workspace *ws);
/* For tests and benchmarks: calls on ws screen at most `lanes` candidate
 * pairs at a time (1 to 3: two, with SSE2; 0, the default: four, with AVX2,
 * where the CPU has it). The results are the same. */
void lvca_workspace_limit_lanes(lvca_workspace *ws, int lanes);

/* Heading vectors h_i = (cos theta_i, sin theta_i): the one place where the
 * kernel (and the numpy reference, through the Python module) evaluates
 * trigonometry. theta in rad; hx, hy: n doubles each. */
void lvca_headings(int n, const double *theta, double *hx, double *hy);

/* The first bad input in argument order, robot by robot within a field:
 * returns its LVCA_FIELD_* (LVCA_FIELD_NONE when all are good) and stores
 * the robot index in *index (0 for tau and n). radius and v_max hold
 * n_radius and n_v_max values (1 for one value shared by all, or n). */
int lvca_find_bad_input(int n, const double *x, const double *y, const double *theta,
                        const double *v, const double *v_ref, const double *radius,
                        int n_radius, const double *v_max, int n_v_max, double tau,
                        int *index);

/* The filter (paper eqs. 7-13): v_new_i = sign(v_ref_i) * u_i with
 * u_i = min(|v_ref_i|, v_max_i, min_j u_ij), and, when force is not NULL,
 * the haptic force of eq. 14, force_i = -k_v (v_ref_i - v_new_i) (N).
 *
 * Neighbours are found on a uniform grid; pairs that cannot bind are
 * skipped by the pruning rules of docs/method.md (the far in-in case
 * included), so v_new equals the all-pairs result bit for bit. -0.0 is
 * never returned (v_new = 0.0 where v_ref = 0).
 *
 * radius and v_max: n values each (the Python module broadcasts scalars).
 * Returns LVCA_OK, LVCA_ERR_INPUT (nothing written; use
 * lvca_find_bad_input to know which) or LVCA_ERR_NOMEM. */
int lvca_solve(int n, const double *x, const double *y, const double *theta,
               const double *v, const double *v_ref, const double *radius,
               const double *v_max, double tau, double k_v, double *v_new,
               double *force, lvca_workspace *ws);

/* Every pair, unpruned, for analysis (lvca_filter_diagnostics):
 * situation and pair_bound are n*n row-major ([i*n + j], seen from i):
 * the LVCA_* situation (LVCA_SELF on the diagonal) and u_ij in m/s
 * (INFINITY where the pair puts no bound on i). binding[i] is the lowest j
 * with u_ij = u_i < min(|v_ref_i|, v_max_i), or -1. v_new as lvca_solve.
 * Same inputs and return codes as lvca_solve. */
int lvca_diagnose(int n, const double *x, const double *y, const double *theta,
                  const double *v, const double *v_ref, const double *radius,
                  const double *v_max, double tau, int8_t *situation,
                  double *pair_bound, int64_t *binding, double *v_new,
                  lvca_workspace *ws);

/* The ray-mode entry of one pair (docs/method.md): the smallest s >= 0 at
 * which the line a + s b enters VO^tau of p (m) and R (m), |p| > R, with
 * the entry tests' slack tol (m/s), or INFINITY when it never enters. The
 * pair code's own function, for the static obstacles (lvca_obstacles.c):
 * a circle is a pair with a robot at rest (a = 0). */
double lvca_line_entry(double ax, double ay, double bx, double by, double px, double py,
                       double R, double tau, double tol);

#ifdef __cplusplus
}
#endif

#endif /* LVCA_KERNEL_H */
