/*
 * orca.h - the ORCA baseline in plain C99 (no Python, no numpy).
 *
 * Optimal reciprocal collision avoidance for holonomic discs (van den Berg,
 * Guy, Lin and Manocha, ISRR 2009, as RVO2 does it): one half-plane per
 * relevant static obstacle (full responsibility, first, never relaxed) and
 * per relevant neighbour (responsibility 1/2), the 2-D linear program on the
 * v_max disc, and the 3-D minimum-violation fallback.
 *
 * The readable reference is lvca/orca/reference.py (orca_velocities_reference): this
 * file makes the same + - * / sqrt hypot in the same order, so the results
 * are bit-identical to it. Build with -std=c99 -O2 -ffp-contract=off and
 * never -ffast-math. The only libm calls are sqrt and hypot (numpy's
 * np.hypot is the same libm hypot).
 *
 * Units: positions m, velocities and v_max m/s, radius m, tau and
 * time_step s (tau may be INFINITY).
 *
 * Arrays: positions, velocities, preferred and new_velocities hold n (x, y)
 * pairs, interleaved ([2 i], [2 i + 1]); radius and v_max n values each;
 * circles n_circles rows (cx, cy, r) and segments n_segments rows
 * (ax, ay, bx, by), m, row after row (lvca.Obstacles).
 * Outputs must not alias inputs.
 *
 * Thread safety: no global state; a workspace must not be used by two
 * calls at once.
 */
#ifndef ORCA_H
#define ORCA_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define ORCA_OK 0         /* success */
#define ORCA_ERR_NOMEM 2  /* scratch memory could not be allocated */

/* |sin| of the angle below which two lines count as parallel (as
 * lvca.orca._PARALLEL). */
#define ORCA_PARALLEL 1e-12
/* Margin (m/s) by which a line may miss admitting a point before the
 * program counts as infeasible (as lvca.orca._FEASIBILITY_SLACK). */
#define ORCA_FEASIBILITY_SLACK 1e-12

typedef struct orca_workspace orca_workspace;

/* A new, empty workspace, or NULL when out of memory. */
orca_workspace *orca_workspace_new(void);
/* Releases a workspace (NULL is fine). */
void orca_workspace_free(orca_workspace *ws);

/* New velocities of n agents from one snapshot (lvca.orca.orca_velocities).
 *
 * Inputs must be finite, radius > 0, v_max >= 0, tau > 0 (INFINITY
 * allowed), time_step finite and > 0, circle radii > 0, segments a != b:
 * the caller checks them. No obstacles: n_circles = n_segments = 0 (the
 * pointers are then not read).
 *
 * The neighbour rule (lvca/orca/neighbours.py): with neighbor_dist INFINITY
 * and max_neighbors < 0, all neighbours: a pair (i, j) is skipped exactly
 * when lvca.orca._ignorable_pairs says so, so the half-planes are those of
 * the all-pairs reference, nearest first by hypot (ties by index).
 * Otherwise RVO2's: agent i takes the agents j with (x_i - x_j)^2 +
 * (y_i - y_j)^2 < neighbor_dist^2, the max_neighbors nearest of them (no
 * limit when < 0), nearest first by that squared distance (ties by index).
 * neighbor_dist >= 0 (m). Neighbours are found on a uniform grid (every
 * pair when neighbor_dist is INFINITY under RVO2's rule). Agent i's
 * half-planes come after the obstacles' (circles, then segments, by index,
 * skipped exactly when lvca.orca._ignorable_obstacles says so).
 *
 * Outputs: new_velocities (2 n), fallback[i] = 1 where the 3-D program
 * chose the velocity, violation[i] >= 0 (m/s), and offsets (n + 1): agent
 * i's half-planes are rows offsets[i] .. offsets[i + 1] - 1 of
 * orca_workspace_planes(), valid until the next call on ws.
 * Returns ORCA_OK or ORCA_ERR_NOMEM. */
int orca_solve(int n, const double *positions, const double *velocities,
               const double *preferred, const double *radius, const double *v_max,
               double tau, double time_step, double neighbor_dist, int max_neighbors,
               int n_circles, const double *circles,
               int n_segments, const double *segments, double *new_velocities,
               uint8_t *fallback, double *violation, int64_t *offsets, orca_workspace *ws);

/* The half-planes of the last orca_solve on ws: *count rows of points and
 * directions (2 doubles each, m/s and unit; admissible side on the left of
 * the direction) and neighbours (the agent that imposed each, or -1 - k for
 * obstacle k: circles 0 .. n_circles - 1, then segments). */
void orca_workspace_planes(const orca_workspace *ws, int64_t *count, const double **points,
                           const double **directions, const int64_t **neighbours);

/* How many candidate pairs the last orca_solve tested (for tests and
 * benchmarks): n (n - 1) when every pair was, fewer when the grid pruned. */
long long orca_workspace_candidates(const orca_workspace *ws);

#ifdef __cplusplus
}
#endif

#endif /* ORCA_H */
