/*
 * orca.c - the ORCA baseline (see orca.h), line by line the numpy reference
 * lvca/orca/ (reference.py, lp.py, halfplanes.py, obstacles.py): each function below names the one it follows. Keep them in
 * step: tests/test_orca_kernel.py compares the two with ==.
 */
#include "orca.h"

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* Below this many agents every pair is a candidate (the grid costs more). */
#define GRID_MIN_AGENTS 48

typedef struct {
    double dist;  /* |p_j - p_i|, m */
    int j;
} candidate;

struct orca_workspace {
    /* the half-planes of every agent, in order (orca_workspace_planes) */
    double *points, *directions;
    int64_t *neighbours;
    int64_t planes, planes_cap;
    /* per agent: candidates, the bisector lines of the 3-D program */
    candidate *cand, *cand_tmp;
    double *bisector_points, *bisector_directions;
    double *speed, *reach;
    int *big, *big_list, *cell_start, *cell_items;
    int n_big; /* how many agents big_list holds */
    int64_t *cell_cx, *cell_cy;
    int n_cap, cells_cap;
    size_t bisector_cap; /* lines the bisector scratch holds */
    long long candidates;
};

orca_workspace *orca_workspace_new(void)
{
    return calloc(1, sizeof(orca_workspace));
}

void orca_workspace_free(orca_workspace *ws)
{
    if (!ws)
        return;
    free(ws->points);
    free(ws->directions);
    free(ws->neighbours);
    free(ws->cand);
    free(ws->cand_tmp);
    free(ws->bisector_points);
    free(ws->bisector_directions);
    free(ws->speed);
    free(ws->reach);
    free(ws->big);
    free(ws->big_list);
    free(ws->cell_start);
    free(ws->cell_items);
    free(ws->cell_cx);
    free(ws->cell_cy);
    free(ws);
}

void orca_workspace_planes(const orca_workspace *ws, int64_t *count, const double **points,
                           const double **directions, const int64_t **neighbours)
{
    *count = ws->planes;
    *points = ws->points;
    *directions = ws->directions;
    *neighbours = ws->neighbours;
}

long long orca_workspace_candidates(const orca_workspace *ws)
{
    return ws->candidates;
}

/* Grows *p to hold count elements of size bytes; 0 when out of memory. */
static int grow(void **p, size_t count, size_t size)
{
    if (count > SIZE_MAX / size)
        return 0;
    void *q = realloc(*p, count > 0 ? count * size : 1);
    if (!q)
        return 0;
    *p = q;
    return 1;
}

static int reserve_agents(orca_workspace *ws, int n)
{
    if (n <= ws->n_cap)
        return 1;
    size_t m = (size_t)n;
    if (!grow((void **)&ws->cand, m, sizeof(candidate))
        || !grow((void **)&ws->cand_tmp, m, sizeof(candidate))
        || !grow((void **)&ws->speed, m, sizeof(double))
        || !grow((void **)&ws->reach, m, sizeof(double))
        || !grow((void **)&ws->big, m, sizeof(int))
        || !grow((void **)&ws->big_list, m, sizeof(int))
        || !grow((void **)&ws->cell_items, m, sizeof(int))
        || !grow((void **)&ws->cell_cx, m, sizeof(int64_t))
        || !grow((void **)&ws->cell_cy, m, sizeof(int64_t)))
        return 0;
    ws->n_cap = n;
    return 1;
}

/* The bisector scratch for `lines` lines (at least n: build_grid uses it). */
static int reserve_bisectors(orca_workspace *ws, size_t lines)
{
    if (lines <= ws->bisector_cap)
        return 1;
    if (lines > SIZE_MAX / 2
        || !grow((void **)&ws->bisector_points, 2 * lines, sizeof(double))
        || !grow((void **)&ws->bisector_directions, 2 * lines, sizeof(double)))
        return 0;
    ws->bisector_cap = lines;
    return 1;
}

static int reserve_planes(orca_workspace *ws, int64_t count)
{
    if (count <= ws->planes_cap)
        return 1;
    int64_t cap = ws->planes_cap ? ws->planes_cap : 64;
    while (cap < count)
        cap *= 2;
    if ((uint64_t)cap > SIZE_MAX / 2)
        return 0;
    if (!grow((void **)&ws->points, 2 * (size_t)cap, sizeof(double))
        || !grow((void **)&ws->directions, 2 * (size_t)cap, sizeof(double))
        || !grow((void **)&ws->neighbours, (size_t)cap, sizeof(int64_t)))
        return 0;
    ws->planes_cap = cap;
    return 1;
}

/* -- the half-plane of one pair (orca_half_planes) ---------------------------- */

/* The ORCA half-plane neighbour j imposes on agent i: p = p_j - p_i (m),
 * w_rel = v_i - v_j and v = v_i (m/s), R = r_i + r_j (m), tie = sign(j - i),
 * share the responsibility (1/2; 1 for a circle at rest, w_rel = v_i).
 * Writes a point (m/s) and the unit direction of the line. */
static void half_plane(double px, double py, double wrx, double wry, double vx, double vy,
                       double R, double inv_tau, double inv_time_step, double tie, double share,
                       double *point, double *direction)
{
    double dist_sq = px * px + py * py;
    double R_sq = R * R;
    double ux, uy, dx, dy;
    if (dist_sq <= R_sq) {
        /* Already overlapping: leave the cut-off circle of one time step. */
        double wox = wrx - inv_time_step * px, woy = wry - inv_time_step * py;
        double wo_len = hypot(wox, woy);
        double scale = R * inv_time_step;
        double floor_scale = scale > 1e-300 ? scale : 1e-300;
        double uwx, uwy;
        if (wo_len <= 1e-12 * floor_scale) {
            /* Relative velocity at the circle's centre: push i away from j,
             * or along x by index order when they coincide. */
            double pd_len = hypot(px, py);
            if (pd_len > 0.0) {
                uwx = -px / pd_len;
                uwy = -py / pd_len;
            } else {
                uwx = -tie;
                uwy = 0.0;
            }
        } else {
            uwx = wox / wo_len;
            uwy = woy / wo_len;
        }
        dx = uwy;
        dy = -uwx;
        ux = (scale - wo_len) * uwx;
        uy = (scale - wo_len) * uwy;
    } else {
        /* Vector from the cut-off centre p/tau to the relative velocity. */
        double wx = wrx - inv_tau * px, wy = wry - inv_tau * py;
        double w_sq = wx * wx + wy * wy;
        double w_dot_p = wx * px + wy * py;
        if (w_dot_p < 0.0 && w_dot_p * w_dot_p > R_sq * w_sq) {
            /* Project on the cut-off circle. */
            double w_len = sqrt(w_sq);
            double uwx = wx / w_len, uwy = wy / w_len;
            dx = uwy;
            dy = -uwx;
            ux = (R * inv_tau - w_len) * uwx;
            uy = (R * inv_tau - w_len) * uwy;
        } else {
            double leg = sqrt(dist_sq - R * R);
            if (px * wy - py * wx > 0.0) {
                /* Project on left leg. */
                dx = (px * leg - py * R) / dist_sq;
                dy = (px * R + py * leg) / dist_sq;
            } else {
                /* Project on right leg. */
                dx = -(px * leg + py * R) / dist_sq;
                dy = -(-px * R + py * leg) / dist_sq;
            }
            double along = wrx * dx + wry * dy;
            ux = along * dx - wrx;
            uy = along * dy - wry;
        }
    }
    point[0] = vx + share * ux;
    point[1] = vy + share * uy;
    direction[0] = dx;
    direction[1] = dy;
}

/* -- the half-plane of a segment (_segment_foot, segment_half_planes) --------- */

static double clamp01(double s)
{
    /* as np.minimum(np.maximum(s, 0.0), 1.0) */
    s = s >= 0.0 ? s : 0.0;
    return s <= 1.0 ? s : 1.0;
}

/* Closest point q of the segment to the agent, relative to it, from
 * a = a - p_i and b = b - p_i (m); e = b - a. */
static void segment_foot(const double *a, const double *b, double *q, double *e)
{
    e[0] = b[0] - a[0];
    e[1] = b[1] - a[1];
    double s = clamp01(-(a[0] * e[0] + a[1] * e[1]) / (e[0] * e[0] + e[1] * e[1]));
    q[0] = a[0] + s * e[0];
    q[1] = a[1] + s * e[1];
}

/* Left (counter-clockwise) and right tangent directions from the origin to
 * the disc of radius r about p (|p| > r), pointing away from the origin. */
static void tangents(const double *p, double r, double *left, double *right)
{
    double d2 = p[0] * p[0] + p[1] * p[1];
    double leg = sqrt(d2 - r * r);
    left[0] = (p[0] * leg - p[1] * r) / d2;
    left[1] = (p[0] * r + p[1] * leg) / d2;
    right[0] = (p[0] * leg + p[1] * r) / d2;
    right[1] = (-p[0] * r + p[1] * leg) / d2;
}

/* Whether nu lies between the outward normals m_left and m_right. */
static int in_cone(const double *m_left, const double *m_right, const double *nu)
{
    return m_left[0] * nu[1] - m_left[1] * nu[0] >= 0.0 && nu[0] * m_right[1] - nu[1] * m_right[0] >= 0.0;
}

/* Keeps the candidate x (normal nu) at distance d when it is nearer. */
static void take(double d, const double *x, const double *nu, double *best_d, double *best_x,
                 double *best_n)
{
    if (d < *best_d) {
        *best_d = d;
        best_x[0] = x[0];
        best_x[1] = x[1];
        best_n[0] = nu[0];
        best_n[1] = nu[1];
    }
}

/* The ORCA half-plane of the segment [a, b] (a0 = a - p_i, b0 = b - p_i, m)
 * on agent i (velocity v, m/s, radius r, m), full responsibility. */
static void segment_half_plane(const double *a0, const double *b0, const double *v, double r,
                               double inv_tau, double inv_time_step, double *point,
                               double *direction)
{
    double q[2], edge[2];
    segment_foot(a0, b0, q, edge);
    double e_len = sqrt(edge[0] * edge[0] + edge[1] * edge[1]);
    double ue0 = edge[0] / e_len, ue1 = edge[1] / e_len;
    double side = ue0 * -a0[1] - ue1 * -a0[0] < 0.0 ? 1.0 : -1.0;
    double toward[2] = {side * ue1, side * -ue0};
    double x[2], nu[2];
    if (q[0] * q[0] + q[1] * q[1] <= r * r) {
        /* Already inside: leave the capsule scaled by 1/time_step. */
        double ac0 = inv_time_step * a0[0], ac1 = inv_time_step * a0[1];
        double ec0 = inv_time_step * b0[0] - ac0, ec1 = inv_time_step * b0[1] - ac1;
        double t = clamp01(((v[0] - ac0) * ec0 + (v[1] - ac1) * ec1) / (ec0 * ec0 + ec1 * ec1));
        double c0 = ac0 + t * ec0, c1 = ac1 + t * ec1;
        double w0 = v[0] - c0, w1 = v[1] - c1;
        double w_len = hypot(w0, w1);
        double scale = r * inv_time_step;
        double floor_scale = scale > 1e-300 ? scale : 1e-300;
        if (w_len <= 1e-12 * floor_scale) {
            double q_len = hypot(q[0], q[1]);
            if (q_len > 0.0) {
                nu[0] = -q[0] / q_len;
                nu[1] = -q[1] / q_len;
            } else {
                nu[0] = toward[0];
                nu[1] = toward[1];
            }
        } else {
            nu[0] = w0 / w_len;
            nu[1] = w1 / w_len;
        }
        point[0] = c0 + scale * nu[0];
        point[1] = c1 + scale * nu[1];
    } else {
        double A[2] = {inv_tau * a0[0], inv_tau * a0[1]}, B[2] = {inv_tau * b0[0], inv_tau * b0[1]};
        double rho = r * inv_tau, e[2] = {B[0] - A[0], B[1] - A[1]};
        double left_a[2], right_a[2], left_b[2], right_b[2];
        tangents(a0, r, left_a, right_a);
        tangents(b0, r, left_b, right_b);
        /* The capsule's legs: the outermost of the two discs' tangents. */
        int a_left = left_b[0] * left_a[1] - left_b[1] * left_a[0] >= 0.0;
        const double *d_left = a_left ? left_a : left_b, *c_left = a_left ? A : B;
        int a_right = right_a[0] * right_b[1] - right_a[1] * right_b[0] >= 0.0;
        const double *d_right = a_right ? right_a : right_b, *c_right = a_right ? A : B;
        double m_left[2] = {-d_left[1], d_left[0]}, m_right[2] = {d_right[1], -d_right[0]};
        /* legs: rays from the tangent points outward */
        double lam = v[0] * d_left[0] + v[1] * d_left[1];
        double lam0 = c_left[0] * d_left[0] + c_left[1] * d_left[1];
        lam = lam >= lam0 ? lam : lam0;
        double best_x[2] = {lam * d_left[0], lam * d_left[1]};
        double best_n[2] = {m_left[0], m_left[1]};
        double best_d = hypot(v[0] - best_x[0], v[1] - best_x[1]);
        lam = v[0] * d_right[0] + v[1] * d_right[1];
        lam0 = c_right[0] * d_right[0] + c_right[1] * d_right[1];
        lam = lam >= lam0 ? lam : lam0;
        x[0] = lam * d_right[0];
        x[1] = lam * d_right[1];
        take(hypot(v[0] - x[0], v[1] - x[1]), x, m_right, &best_d, best_x, best_n);
        /* the edge facing the agent, when it lies between the legs */
        if (in_cone(m_left, m_right, toward) && inv_tau > 0.0) {
            double t = clamp01(((v[0] - A[0]) * e[0] + (v[1] - A[1]) * e[1]) / (e[0] * e[0] + e[1] * e[1]));
            x[0] = (A[0] + t * e[0]) + rho * toward[0];
            x[1] = (A[1] + t * e[1]) + rho * toward[1];
            take(hypot(v[0] - x[0], v[1] - x[1]), x, toward, &best_d, best_x, best_n);
        }
        /* the arcs about a/tau (its cap: away from b) and b/tau */
        for (int end = 0; end < 2; end++) {
            const double *centre = end ? B : A;
            double w0 = v[0] - centre[0], w1 = v[1] - centre[1];
            double w_len = hypot(w0, w1);
            if (!(w_len > 0.0))
                continue;
            nu[0] = w0 / w_len;
            nu[1] = w1 / w_len;
            double along = nu[0] * e[0] + nu[1] * e[1];
            if (!((end ? along : -along) >= 0.0) || !in_cone(m_left, m_right, nu))
                continue;
            x[0] = centre[0] + rho * nu[0];
            x[1] = centre[1] + rho * nu[1];
            take(fabs(rho - w_len), x, nu, &best_d, best_x, best_n);
        }
        point[0] = best_x[0];
        point[1] = best_x[1];
        nu[0] = best_n[0];
        nu[1] = best_n[1];
    }
    direction[0] = nu[1];
    direction[1] = -nu[0];
}

/* -- the linear programs (lp1_on_line, lp2_disc, lp3_min_violation) ----------- */

/* Best velocity on line `line` subject to lines 0 .. line-1 and the disc of
 * radius `radius`: the point closest to target, or, with
 * optimise_direction, the point furthest along the unit vector target.
 * Returns 0 when no point of the line is admissible (out untouched). */
static int lp1_on_line(const double *points, const double *directions, int line, double radius,
                       const double *target, int optimise_direction, double *out)
{
    double p0 = points[2 * line], p1 = points[2 * line + 1];
    double d0 = directions[2 * line], d1 = directions[2 * line + 1];
    double p_dot_d = p0 * d0 + p1 * d1;
    double discriminant = p_dot_d * p_dot_d + radius * radius - (p0 * p0 + p1 * p1);
    if (discriminant < 0.0)
        return 0; /* the line misses the speed disc */
    double root = sqrt(discriminant);
    double t_low = -p_dot_d - root;
    double t_high = -p_dot_d + root;
    if (line > 0) {
        /* Along p + t d, line j's margin is a + t b. */
        double rise_max = -INFINITY, fall_min = INFINITY;
        int rising = 0, falling = 0;
        for (int j = 0; j < line; j++) {
            double q0 = points[2 * j], q1 = points[2 * j + 1];
            double e0 = directions[2 * j], e1 = directions[2 * j + 1];
            double a = e0 * (p1 - q1) - e1 * (p0 - q0);
            double b = e0 * d1 - e1 * d0;
            if (fabs(b) <= ORCA_PARALLEL) {
                if (a < -ORCA_FEASIBILITY_SLACK)
                    return 0; /* a parallel line j excludes the whole line */
                continue;
            }
            double crossing = -a / b;
            if (b > 0.0) {
                if (!rising || crossing > rise_max)
                    rise_max = crossing; /* line j bounds the segment from below */
                rising = 1;
            } else {
                if (!falling || crossing < fall_min)
                    fall_min = crossing; /* line j bounds the segment from above */
                falling = 1;
            }
        }
        if (rising && rise_max > t_low)
            t_low = rise_max;
        if (falling && fall_min < t_high)
            t_high = fall_min;
        if (t_low > t_high) {
            if (t_low - t_high > ORCA_FEASIBILITY_SLACK)
                return 0;
            /* Zero width up to rounding: one point, the middle. */
            t_low = t_high = 0.5 * (t_low + t_high);
        }
    }
    double t;
    if (optimise_direction) {
        /* Linear objective: the end of the segment furthest along target. */
        t = target[0] * d0 + target[1] * d1 > 0.0 ? t_high : t_low;
    } else {
        /* Closest point to target: its projection, clamped to the segment
         * (as Python's min(max(proj, t_low), t_high)). */
        double proj = d0 * (target[0] - p0) + d1 * (target[1] - p1);
        double x = t_low > proj ? t_low : proj;
        t = t_high < x ? t_high : x;
    }
    out[0] = p0 + t * d0;
    out[1] = p1 + t * d1;
    return 1;
}

/* Incremental 2-D program over m lines and the disc; velocity (2) out.
 * Returns -1 when feasible, else the first line that made it infeasible
 * (velocity then is the optimum of the lines before it). */
static int lp2_disc(const double *points, const double *directions, int m, double radius,
                    const double *target, int optimise_direction, double *velocity)
{
    if (optimise_direction) {
        velocity[0] = target[0] * radius;
        velocity[1] = target[1] * radius;
    } else {
        double speed = hypot(target[0], target[1]);
        if (speed > radius) {
            double s = radius / speed;
            velocity[0] = target[0] * s;
            velocity[1] = target[1] * s;
        } else {
            velocity[0] = target[0];
            velocity[1] = target[1];
        }
    }
    for (int k = 0; k < m; k++) {
        double violation = directions[2 * k] * (points[2 * k + 1] - velocity[1])
                           - directions[2 * k + 1] * (points[2 * k] - velocity[0]);
        if (violation > 0.0) {
            double on_line[2];
            if (!lp1_on_line(points, directions, k, radius, target, optimise_direction, on_line))
                return k;
            velocity[0] = on_line[0];
            velocity[1] = on_line[1];
        }
    }
    return -1;
}

/* The 3-D program: the velocity of the disc (in/out) that minimises the
 * largest violation of lines hard .. m-1, starting at first_failed (>=
 * hard), lines 0 .. hard-1 holding; bisector_* hold 2 m doubles of
 * scratch. Returns that largest violation (m/s). */
static double lp3_min_violation(const double *points, const double *directions, int m,
                                int first_failed, double radius, double *velocity, int hard,
                                double *bisector_points, double *bisector_directions)
{
    double worst = 0.0;
    /* the hard lines join every program as they are */
    memcpy(bisector_points, points, (size_t)hard * 2 * sizeof(double));
    memcpy(bisector_directions, directions, (size_t)hard * 2 * sizeof(double));
    for (int i = first_failed; i < m; i++) {
        double p0 = points[2 * i], p1 = points[2 * i + 1];
        double d0 = directions[2 * i], d1 = directions[2 * i + 1];
        if (d0 * (p1 - velocity[1]) - d1 * (p0 - velocity[0]) <= worst)
            continue;
        /* The set where line j is violated no more than line i is a
         * half-plane with direction g = d_j - d_i (same direction: skipped). */
        double c_i = d0 * p1 - d1 * p0;
        int kept = hard;
        for (int j = hard; j < i; j++) {
            double g0 = directions[2 * j] - d0, g1 = directions[2 * j + 1] - d1;
            double c = c_i - (directions[2 * j] * points[2 * j + 1]
                              - directions[2 * j + 1] * points[2 * j]);
            double g_len = hypot(g0, g1);
            if (!(g_len > ORCA_PARALLEL))
                continue;
            double gu0 = g0 / g_len, gu1 = g1 / g_len;
            double offset = c / g_len;
            /* A point q on the bisector: -offset times its left normal. */
            bisector_points[2 * kept] = -offset * -gu1;
            bisector_points[2 * kept + 1] = -offset * gu0;
            bisector_directions[2 * kept] = gu0;
            bisector_directions[2 * kept + 1] = gu1;
            kept++;
        }
        double into_line_i[2] = {-d1, d0};
        double candidate_v[2];
        if (lp2_disc(bisector_points, bisector_directions, kept, radius, into_line_i, 1,
                     candidate_v) < 0) {
            velocity[0] = candidate_v[0];
            velocity[1] = candidate_v[1];
        } /* else rounding made it look infeasible: keep the previous velocity */
        worst = d0 * (p1 - velocity[1]) - d1 * (p0 - velocity[0]);
    }
    return worst;
}

/* -- neighbour search ------------------------------------------------------------ */

/* Whether (i, j) is a neighbour of i: not _ignorable_pairs (the pair's
 * half-plane provably contains i's whole speed disc). Stores the distance.
 * A pair far beyond the rule's distance (by a relative 1e-8, far above the
 * rounding of either test) is skipped before the hypot. */
static int relevant(const double *positions, const double *radius, const double *v_max,
                    const double *speed, double tau, double inv_tau, int i, int j, double *dist)
{
    double px = positions[2 * j] - positions[2 * i];
    double py = positions[2 * j + 1] - positions[2 * i + 1];
    double R = radius[i] + radius[j];
    double needed = 3.0 * speed[i] + speed[j] + 2.0 * v_max[i];
    if (inv_tau > 0.0) {
        double limit = (R + needed * tau) * (1.0 + 1e-8);
        if (px * px + py * py > limit * limit)
            return 0;
    }
    double d = hypot(px, py);
    double gap_speed = (d - R) * inv_tau;
    *dist = d;
    return !(gap_speed > needed);
}

/* Whether j is a neighbour of i under RVO2's rule (rvo2_neighbours): its
 * squared distance, written out as RVO2's absSq(p_i - p_j), strictly below
 * neighbor_dist^2 (range_sq). Stores that squared distance. */
static int within_range(const double *positions, double range_sq, int i, int j, double *dist_sq)
{
    double dx = positions[2 * i] - positions[2 * j];
    double dy = positions[2 * i + 1] - positions[2 * j + 1];
    double d2 = dx * dx + dy * dy;
    *dist_sq = d2;
    return d2 < range_sq;
}

/* Nearest first, ties by index: the reference's stable argsort of the
 * distances (or squared distances, under RVO2's rule) over increasing indices. */
static int before(candidate x, candidate y)
{
    return x.dist < y.dist || (x.dist == y.dist && x.j < y.j);
}

/* Sorts c[0 .. count-1] by before(): insertion sort of runs of 16, then
 * bottom-up merges through tmp (count elements). */
static void sort_candidates(candidate *c, int count, candidate *tmp)
{
    enum { RUN = 16 };
    for (int lo = 0; lo < count; lo += RUN) {
        int hi = lo + RUN < count ? lo + RUN : count;
        for (int a = lo + 1; a < hi; a++) {
            candidate x = c[a];
            int b = a - 1;
            while (b >= lo && before(x, c[b])) {
                c[b + 1] = c[b];
                b--;
            }
            c[b + 1] = x;
        }
    }
    candidate *src = c, *dst = tmp;
    for (int width = RUN; width < count; width *= 2) {
        for (int lo = 0; lo < count; lo += 2 * width) {
            int mid = lo + width < count ? lo + width : count;
            int hi = lo + 2 * width < count ? lo + 2 * width : count;
            int a = lo, b = mid, k = lo;
            while (a < mid && b < hi)
                dst[k++] = before(src[b], src[a]) ? src[b++] : src[a++];
            while (a < mid)
                dst[k++] = src[a++];
            while (b < hi)
                dst[k++] = src[b++];
        }
        candidate *t = src;
        src = dst;
        dst = t;
    }
    if (src != c)
        memcpy(c, src, (size_t)count * sizeof(candidate));
}

static int compare_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

typedef struct {
    int on;              /* 0: every pair is a candidate */
    double x0, y0, cell; /* origin and cell side, m */
    int64_t cx_max, cy_max;
    uint32_t mask;       /* buckets - 1 (a power of two) */
    double small_reach;  /* largest reach of an agent in the grid, m */
    double slack;        /* absolute margin of the search, m */
} grid;

/* Cells are hashed into buckets; a bucket lists its agents with their cell,
 * so a query takes only the agents of the cell it asks for. */
static uint32_t bucket_of(int64_t cx, int64_t cy, uint32_t mask)
{
    uint64_t h = (uint64_t)cx * 0x9E3779B97F4A7C15u ^ (uint64_t)cy * 0xC2B2AE3D27D4EB4Fu;
    return (uint32_t)(h >> 32) & mask;
}

/* A pair (i, j) can only be a neighbour when |p_j - p_i| <= reach_i +
 * reach_j, with reach_k = r_k + tau (3 |v_k| + 2 v_max_k) for all neighbours:
 * the reference's rule keeps it only if (|p| - r_i - r_j) / tau <= 3 |v_i| +
 * |v_j| + 2 v_max_i; and reach_k = neighbor_dist / 2 under RVO2's rule.
 * Agents of exceptional reach ("big", > 2x the 90th percentile) are not in
 * the grid: they are paired with everyone. Returns 0 when out of memory. */
static int build_grid(orca_workspace *ws, int n, const double *positions, const double *radius,
                      const double *v_max, double tau, double neighbor_dist, int every_pair, grid *g)
{
    g->on = 0;
    if (n < GRID_MIN_AGENTS || (every_pair ? isinf(tau) : isinf(neighbor_dist)))
        return 1;
    double *reach = ws->reach;
    for (int k = 0; k < n; k++) {
        /* RVO2's rule: j is a neighbour of i only within neighbor_dist of it */
        reach[k] = every_pair ? radius[k] + tau * (3.0 * ws->speed[k] + 2.0 * v_max[k])
                              : 0.5 * neighbor_dist;
        if (!isfinite(reach[k]))
            return 1;
    }
    /* the 90th percentile, on a copy in the bisector scratch */
    double *sorted = ws->bisector_points;
    memcpy(sorted, reach, (size_t)n * sizeof(double));
    qsort(sorted, (size_t)n, sizeof(double), compare_double);
    double cut = 2.0 * sorted[(int)(0.9 * (n - 1))];
    double x0 = INFINITY, y0 = INFINITY, small = 0.0, magnitude = 0.0;
    ws->n_big = 0;
    for (int k = 0; k < n; k++) {
        double x = positions[2 * k], y = positions[2 * k + 1];
        if (fabs(x) + fabs(y) > magnitude)
            magnitude = fabs(x) + fabs(y);
        ws->big[k] = reach[k] > cut;
        if (ws->big[k]) {
            ws->big_list[ws->n_big++] = k;
            continue;
        }
        if (reach[k] > small)
            small = reach[k];
        if (x < x0) x0 = x;
        if (y < y0) y0 = y;
    }
    g->slack = 1e-9 + 1e-12 * magnitude;
    /* a query spans about 5 x 5 cells */
    double cell = small * (1.0 + 1e-9) + g->slack;
    g->x0 = x0;
    g->y0 = y0;
    g->cell = cell;
    g->small_reach = small;
    g->cx_max = g->cy_max = 0;
    int64_t *key = (int64_t *)ws->bisector_points; /* 2 n doubles of scratch: cx, cy */
    for (int k = 0; k < n; k++) {
        if (ws->big[k])
            continue;
        double fx = floor((positions[2 * k] - x0) / cell), fy = floor((positions[2 * k + 1] - y0) / cell);
        if (!(fx < 1e15 && fy < 1e15))
            return 1; /* cells beyond counting: every pair */
        key[2 * k] = (int64_t)fx;
        key[2 * k + 1] = (int64_t)fy;
        if (key[2 * k] > g->cx_max) g->cx_max = key[2 * k];
        if (key[2 * k + 1] > g->cy_max) g->cy_max = key[2 * k + 1];
    }
    uint32_t buckets = 1;
    while (buckets < 2u * (uint32_t)n && buckets < (1u << 30))
        buckets *= 2;
    if ((int)buckets + 1 > ws->cells_cap) {
        if (!grow((void **)&ws->cell_start, (size_t)buckets + 1, sizeof(int)))
            return 0;
        ws->cells_cap = (int)buckets + 1;
    }
    g->mask = buckets - 1;
    /* counting sort of the small agents into buckets, by increasing index */
    int *start = ws->cell_start;
    memset(start, 0, ((size_t)buckets + 1) * sizeof(int));
    int *bucket = (int *)ws->bisector_directions; /* n ints of scratch */
    for (int k = 0; k < n; k++) {
        if (ws->big[k])
            continue;
        bucket[k] = (int)bucket_of(key[2 * k], key[2 * k + 1], g->mask);
        start[bucket[k] + 1]++;
    }
    for (uint32_t c = 0; c < buckets; c++)
        start[c + 1] += start[c];
    for (int k = 0; k < n; k++)
        if (!ws->big[k]) {
            int s = start[bucket[k]]++;
            ws->cell_items[s] = k;
            ws->cell_cx[s] = key[2 * k];
            ws->cell_cy[s] = key[2 * k + 1];
        }
    /* start[c] is now the end of bucket c: shift back */
    for (uint32_t c = buckets; c > 0; c--)
        start[c] = start[c - 1];
    start[0] = 0;
    g->on = 1;
    return 1;
}

/* Appends to cand the neighbours of i among the agents of the grid and the
 * big ones; returns the new count. */
static int grid_neighbours(orca_workspace *ws, const grid *g, int n, int i, const double *positions,
                           const double *radius, const double *v_max, const double *speed,
                           double tau, double inv_tau, int every_pair, double range_sq,
                           candidate *cand, int count)
{
    (void)n;
    double x = positions[2 * i], y = positions[2 * i + 1], dist;
    double search = (ws->reach[i] + g->small_reach) * (1.0 + 1e-9) + g->slack;
    double fx0 = floor((x - search - g->x0) / g->cell), fx1 = floor((x + search - g->x0) / g->cell);
    double fy0 = floor((y - search - g->y0) / g->cell), fy1 = floor((y + search - g->y0) / g->cell);
    int64_t cx0 = fx0 < 0.0 ? 0 : (int64_t)fx0, cy0 = fy0 < 0.0 ? 0 : (int64_t)fy0;
    int64_t cx1 = fx1 > (double)g->cx_max ? g->cx_max : (int64_t)fx1;
    int64_t cy1 = fy1 > (double)g->cy_max ? g->cy_max : (int64_t)fy1;
    for (int64_t cy = cy0; cy <= cy1; cy++)
        for (int64_t cx = cx0; cx <= cx1; cx++) {
            uint32_t c = bucket_of(cx, cy, g->mask);
            for (int s = ws->cell_start[c]; s < ws->cell_start[c + 1]; s++) {
                int j = ws->cell_items[s];
                if (j == i || ws->cell_cx[s] != cx || ws->cell_cy[s] != cy)
                    continue;
                ws->candidates++;
                if (every_pair ? relevant(positions, radius, v_max, speed, tau, inv_tau, i, j, &dist)
                               : within_range(positions, range_sq, i, j, &dist))
                    cand[count++] = (candidate){dist, j};
            }
        }
    for (int b = 0; b < ws->n_big; b++) {
        int j = ws->big_list[b]; /* by increasing index, as the reference's order needs for ties */
        if (j != i) {
            ws->candidates++;
            if (every_pair ? relevant(positions, radius, v_max, speed, tau, inv_tau, i, j, &dist)
                           : within_range(positions, range_sq, i, j, &dist))
                cand[count++] = (candidate){dist, j};
        }
    }
    return count;
}

/* -- ORCA for a snapshot (orca_velocities_reference) ----------------------------- */

int orca_solve(int n, const double *positions, const double *velocities,
               const double *preferred, const double *radius, const double *v_max,
               double tau, double time_step, double neighbor_dist, int max_neighbors,
               int n_circles, const double *circles,
               int n_segments, const double *segments, double *new_velocities,
               uint8_t *fallback, double *violation, int64_t *offsets, orca_workspace *ws)
{
    ws->planes = 0;
    ws->candidates = 0;
    offsets[0] = 0;
    if (n <= 0)
        return ORCA_OK;
    int n_obstacles = n_circles + n_segments;
    if (!reserve_agents(ws, n) || !reserve_bisectors(ws, (size_t)n + (size_t)n_obstacles))
        return ORCA_ERR_NOMEM;
    double inv_tau = isinf(tau) ? 0.0 : 1.0 / tau;
    double inv_time_step = 1.0 / time_step;
    double *speed = ws->speed;
    for (int k = 0; k < n; k++)
        speed[k] = hypot(velocities[2 * k], velocities[2 * k + 1]);
    /* all neighbours (every pair that can bind), or RVO2's rule */
    int every_pair = isinf(neighbor_dist) && max_neighbors < 0;
    double range_sq = neighbor_dist * neighbor_dist;
    grid g;
    if (!build_grid(ws, n, positions, radius, v_max, tau, neighbor_dist, every_pair, &g))
        return ORCA_ERR_NOMEM;

    for (int i = 0; i < n; i++) {
        /* the neighbours of i, nearest first */
        candidate *cand = ws->cand;
        int count = 0;
        double dist;
        if (!g.on || ws->big[i]) {
            for (int j = 0; j < n; j++)
                if (j != i && (every_pair ? relevant(positions, radius, v_max, speed, tau, inv_tau, i, j, &dist)
                                          : within_range(positions, range_sq, i, j, &dist)))
                    cand[count++] = (candidate){dist, j};
            ws->candidates += n - 1;
        } else {
            count = grid_neighbours(ws, &g, n, i, positions, radius, v_max, speed, tau, inv_tau,
                                    every_pair, range_sq, cand, 0);
        }
        sort_candidates(cand, count, ws->cand_tmp);
        /* RVO2 keeps the max_neighbors nearest */
        if (!every_pair && max_neighbors >= 0 && count > max_neighbors)
            count = max_neighbors;

        /* the obstacles' half-planes (obstacle_lines), then theirs */
        int64_t first = ws->planes;
        if (!reserve_planes(ws, first + n_obstacles + count))
            return ORCA_ERR_NOMEM;
        double *points = ws->points + 2 * first, *directions = ws->directions + 2 * first;
        const double *p_i = positions + 2 * i, *v_i = velocities + 2 * i;
        double needed = v_max[i] + 2.0 * speed[i];
        int hard = 0;
        /* Beyond reach + tau needed (by a relative 1e-8, far above the rounding
         * of either test) an obstacle is skipped before the exact rule. */
        double reach = needed * tau * (1.0 + 1e-8);
        for (int k = 0; k < n_circles; k++) {
            const double *c = circles + 3 * k;
            double px = c[0] - p_i[0], py = c[1] - p_i[1], R = radius[i] + c[2];
            double limit = R * (1.0 + 1e-8) + reach;
            if (inv_tau > 0.0 && px * px + py * py > limit * limit)
                continue;
            if ((hypot(px, py) - R) * inv_tau > needed)
                continue; /* _ignorable_obstacles */
            half_plane(px, py, v_i[0], v_i[1], v_i[0], v_i[1], R, inv_tau, inv_time_step, 1.0, 1.0,
                       points + 2 * hard, directions + 2 * hard);
            ws->neighbours[first + hard++] = -1 - k;
        }
        for (int k = 0; k < n_segments; k++) {
            const double *s = segments + 4 * k;
            double a0[2] = {s[0] - p_i[0], s[1] - p_i[1]}, b0[2] = {s[2] - p_i[0], s[3] - p_i[1]};
            if (inv_tau > 0.0) {
                /* no point of the segment is nearer than its middle less half its length */
                double mx = 0.5 * (a0[0] + b0[0]), my = 0.5 * (a0[1] + b0[1]);
                double hx = 0.5 * (b0[0] - a0[0]), hy = 0.5 * (b0[1] - a0[1]);
                double limit = radius[i] * (1.0 + 1e-8) + reach;
                double m2 = mx * mx + my * my, h2 = hx * hx + hy * hy;
                if (m2 > limit * limit && m2 > h2 * (1.0 + 1e-8)) {
                    double gap = sqrt(m2) - sqrt(h2) * (1.0 + 1e-8);
                    if (gap > limit)
                        continue;
                }
            }
            double q[2], e[2];
            segment_foot(a0, b0, q, e);
            if ((hypot(q[0], q[1]) - radius[i]) * inv_tau > needed)
                continue;
            segment_half_plane(a0, b0, v_i, radius[i], inv_tau, inv_time_step, points + 2 * hard,
                               directions + 2 * hard);
            ws->neighbours[first + hard++] = -1 - (n_circles + k);
        }
        for (int k = 0; k < count; k++) {
            int j = cand[k].j;
            half_plane(positions[2 * j] - positions[2 * i], positions[2 * j + 1] - positions[2 * i + 1],
                       velocities[2 * i] - velocities[2 * j], velocities[2 * i + 1] - velocities[2 * j + 1],
                       velocities[2 * i], velocities[2 * i + 1], radius[i] + radius[j], inv_tau,
                       inv_time_step, j > i ? 1.0 : -1.0, 0.5, points + 2 * (hard + k),
                       directions + 2 * (hard + k));
            ws->neighbours[first + hard + k] = j;
        }
        count += hard;
        ws->planes = first + count;
        offsets[i + 1] = ws->planes;

        /* the linear programs (solve_lines) */
        double *v = new_velocities + 2 * i;
        int failed = lp2_disc(points, directions, count, v_max[i], preferred + 2 * i, 0, v);
        fallback[i] = failed >= 0;
        if (failed >= 0 && failed < hard) /* the obstacles alone leave nothing */
            lp3_min_violation(points, directions, hard, failed, v_max[i], v, 0,
                              ws->bisector_points, ws->bisector_directions);
        else if (failed >= 0)
            lp3_min_violation(points, directions, count, failed, v_max[i], v, hard,
                              ws->bisector_points, ws->bisector_directions);
        /* rounding can leave the result just outside the speed disc (a line's
         * intersection with a disc of radius 0 misses the origin by 1e-9): _in_disc */
        double speed_i = hypot(v[0], v[1]);
        if (speed_i > v_max[i]) {
            double f = v_max[i] / speed_i;
            v[0] *= f;
            v[1] *= f;
        }
        double worst = 0.0;
        for (int k = 0; k < count; k++) {
            double e = directions[2 * k] * (points[2 * k + 1] - v[1])
                       - directions[2 * k + 1] * (points[2 * k] - v[0]);
            if (e > worst)
                worst = e;
        }
        violation[i] = worst;
    }
    return ORCA_OK;
}
