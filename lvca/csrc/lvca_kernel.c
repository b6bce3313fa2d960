/*
 * lvca_kernel.c - the LVCA filter (docs/method.md), plain C99.
 *
 * Every pair bound repeats, operation for operation and in the same order,
 * the numpy reference: lvca/geometry.py (the velocity-obstacle geometry)
 * and lvca/reference.py (the per-robot and per-pair quantities). Build with
 * -ffp-contract=off and without -ffast-math, so that + - * / sqrt round as
 * numpy's do; a change here needs the same change there (the tests compare
 * both with ==).
 *
 * Where numpy uses NaN for "no entry" (0/False), this file uses INFINITY;
 * both mean "no bound", and every bound is combined by a minimum that
 * ignores them. Zero signs are normalised (+ 0.0) on every output.
 */
#include "lvca_kernel.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define INF INFINITY

struct lvca_workspace {
    int n_alloc;       /* robots the per-robot buffers hold */
    double *robots;    /* LVCA_NROBOT arrays of n_alloc doubles */
    int *cell_of;      /* grid cell of each robot */
    int *order;        /* robots sorted by cell (stable) */
    long cells_alloc;
    int *first;        /* first slot of each cell in order, plus one end slot */
    long long evaluated; /* pairs evaluated by the last lvca_solve */
};

/* per-robot arrays held in ws->robots */
enum { R_HX, R_HY, R_VX, R_VY, R_WW, R_SPEED, R_SV, R_SIG, R_CAP, R_BX, R_BY, R_NB, R_NA, R_U,
       R_GX, R_GY, LVCA_NROBOT };  /* R_GX, R_GY: positions in grid order */

/* What the pair code reads: the inputs and the per-robot quantities. */
typedef struct {
    const double *x, *y, *r;
    const double *hx, *hy, *vx, *vy, *ww, *speed, *sv, *sig, *cap, *bx, *by, *nb, *na;
    double tau;
    double slack;  /* pruning margin per metre of |p| (m/s) */
    long long evaluated;  /* pair_bounds calls (lvca_workspace_evaluated) */
} ctx;

/* -------------------------------------------------------------------- */
/* small helpers with numpy's semantics                                  */
/* -------------------------------------------------------------------- */

static double sign(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

/* np.maximum(a, 0.0) for a that is never NaN where it is used */
static double pos(double a) { return a >= 0.0 ? a : 0.0; }

/* np.fmin(a, b) on the bounds: INFINITY (numpy's NaN) never wins */
static double fmin_np(double a, double b) { return (a <= b) ? a : b; }

/* -------------------------------------------------------------------- */
/* geometry (lvca/geometry.py)                                           */
/* -------------------------------------------------------------------- */

/* v in VO^inf: vo_contains_xy with tau = inf; d2 > R2 (no overlap).
 * For wp <= 0 (or w = 0) t* = 0 and the test reads |p|^2 <= R^2: false. */
static int in_cone(double wx, double wy, double px, double py, double R2, double ww, double wp)
{
    if (!(wp > 0.0))
        return 0;
    double t = wp / ww;
    double ex = t * wx - px;
    double ey = t * wy - py;
    return ex * ex + ey * ey <= R2;
}

/* leg_entries_xy, both legs, combined by fmin */
static double leg_entry(double ax, double ay, double bx, double by, double px, double py,
                        double R, double d2, double L, double tau, double tol)
{
    double cab = ax * by - ay * bx;
    /* tangent point of the cap on the leg (the origin for tau = inf), minus slack */
    double kmin = (L / tau - tol) / d2;
    double mtol = -tol;
    double lp = L * px, lq = L * py, rq = R * py, rp = R * px;
    /* left leg: l = L p + R p_perp; right leg: l = L p - R p_perp */
    double llx = lp - rq, lly = lq + rp;
    double rlx = lp + rq, rly = lq - rp;
    double det_l = llx * by - lly * bx;
    double det_r = rlx * by - rly * bx;
    double s_left = INF, s_right = INF;
    if (det_l < 0.0) {  /* the inside is clockwise of the left leg */
        double s = (ax * lly - ay * llx) / det_l;
        double kappa = cab / det_l;
        /* at the apex both legs meet: the line must head inside the other too */
        if (s >= mtol && kappa >= kmin && (kappa > 0.0 || det_r >= 0.0))
            s_left = pos(s);
    }
    if (det_r > 0.0) {  /* the inside is counter-clockwise of the right leg */
        double s = (ax * rly - ay * rlx) / det_r;
        double kappa = cab / det_r;
        if (s >= mtol && kappa >= kmin && (kappa > 0.0 || det_l <= 0.0))
            s_right = pos(s);
    }
    return fmin_np(s_left, s_right);
}

/* cap_entry_xy: the near arc of |tau w - p| = R (finite tau) */
static double cap_entry(double ax, double ay, double bx, double by, double px, double py,
                        double R, double R2, double tau, double tol)
{
    double ex = tau * ax - px;
    double ey = tau * ay - py;
    double A = bx * bx + by * by;
    double beta = bx * ex + by * ey;
    double C = ex * ex + ey * ey - R2;
    double disc = beta * beta - A * C;
    double ttol = tau * tol;
    /* the line passes within R + tau*tol of the circle's centre: touching counts */
    if (!(disc >= -2.0 * A * R * ttol))
        return INF;
    double s = (-beta - sqrt(disc >= 0.0 ? disc : 0.0)) / (tau * A);
    double st = s * tau;
    /* the entering root must lie on the arc that faces the origin */
    if (s >= -tol && (ex + st * bx) * px + (ey + st * by) * py <= ttol * (fabs(px) + fabs(py)) - R2)
        return pos(s);
    return INF;
}

/* line_entry_xy: smallest s >= 0 where a + s b enters VO^tau, or INFINITY */
static double line_entry(double ax, double ay, double bx, double by, double px, double py,
                         double R, double R2, double d2, double tau, double tol)
{
    double L = sqrt(d2 - R2);
    double s = leg_entry(ax, ay, bx, by, px, py, R, d2, L, tau, tol);
    if (tau != INF)
        s = fmin_np(s, cap_entry(ax, ay, bx, by, px, py, R, R2, tau, tol));
    return s;
}

/* contact_time_xy: first time of contact (s) at relative velocity w0 */
static double contact_time(double w0x, double w0y, double px, double py, double R2, double d2)
{
    double wp = w0x * px + w0y * py;
    double ww = w0x * w0x + w0y * w0y;
    double q = d2 - R2;
    double disc = wp * wp - ww * q;
    double den = wp + sqrt((disc >= 0.0 || disc != disc) ? disc : 0.0);
    return den > 0.0 ? q / den : INF;
}

/* -------------------------------------------------------------------- */
/* bounds of one pair (lvca/reference.py)                                */
/* -------------------------------------------------------------------- */

/* Shared mode (in-in, eq. 12): u = lambda_lim |v_i|, lambda_lim = t_c / tau,
 * free when the operator commands against the current motion. */
static double shared_bound(const ctx *c, int i, double tc)
{
    double lam = tc == INF ? INF : tc / c->tau;
    return c->sig[i] == c->sv[i] ? lam * c->speed[i] : INF;
}

/* Overlap rule for robot i: keep the gap from shrinking (NaN stays NaN). */
static double overlap_bound(const ctx *c, int i, int j, double phx, double phy)
{
    double k = c->sig[i] * (c->hx[i] * phx + c->hy[i] * phy);
    double num = c->vx[j] * phx + c->vy[j] * phy;
    if (!(k > 0.0))
        return INF;
    double u = num / k;
    return (0.0 >= u) ? 0.0 : u;
}

enum { MODE_ALL, MODE_SHARED };

/* The bounds pair (I, J) puts on I and on J (INFINITY or NaN: none), and
 * its situation seen from I. MODE_ALL evaluates every task (the
 * diagnostics and the reference; needs I < J for the out-out tie rule);
 * MODE_SHARED only gives I's in-in bound (any I != J). */
static int pair_bounds(const ctx *c, int I, int J, int mode, double *uI, double *uJ)
{
    double px = c->x[J] - c->x[I];
    double py = c->y[J] - c->y[I];
    double R = c->r[I] + c->r[J];
    double R2 = R * R;
    double d2 = px * px + py * py;
    *uI = INF;
    *uJ = INF;
    if (d2 <= R2) {
        if (mode == MODE_SHARED)
            return LVCA_OVERLAP;
        double dn = sqrt(d2);
        if (dn == 0.0) {
            /* coincident robots: each takes its own heading as the direction */
            *uI = overlap_bound(c, I, J, c->hx[I], c->hy[I]);
            *uJ = overlap_bound(c, J, I, c->hx[J], c->hy[J]);
        } else {
            double ux = px / dn, uy = py / dn;
            *uI = overlap_bound(c, I, J, ux, uy);
            *uJ = overlap_bound(c, J, I, -ux, -uy);
        }
        return LVCA_OVERLAP;
    }
    double mpx = -px, mpy = -py;
    double wpI = c->vx[I] * px + c->vy[I] * py;
    double wpJ = c->vx[J] * mpx + c->vy[J] * mpy;
    /* "heads toward the other as if it stood still": v in VO^inf */
    int aI = in_cone(c->vx[I], c->vy[I], px, py, R2, c->ww[I], wpI);
    int aJ = in_cone(c->vx[J], c->vy[J], mpx, mpy, R2, c->ww[J], wpJ);
    int code = aI + 2 * aJ;
    if (aI && aJ) {
        double w0x = c->vx[I] - c->vx[J];
        double w0y = c->vy[I] - c->vy[J];
        double tc = contact_time(w0x, w0y, px, py, R2, d2);
        *uI = shared_bound(c, I, tc);
        if (mode != MODE_SHARED)
            *uJ = shared_bound(c, J, tc);
        return code;
    }
    if (mode == MODE_SHARED)
        return code;
    /* ray mode: in-out, out-in, or out-out where the slower adapts (on equal
     * speeds the lower index I is the obstacle) */
    int ray_I = aI || (!aJ && c->speed[I] < c->speed[J]);
    int A = ray_I ? I : J, O = ray_I ? J : I;
    if (c->sig[A] == 0.0)
        return code;
    double tol = LVCA_TOL * (c->nb[A] + c->na[O]);
    /* the line w(s) = -v_O + s sigma_A h_A, with p from the adapter to the obstacle */
    double u = line_entry(-c->vx[O], -c->vy[O], c->bx[A], c->by[A], ray_I ? px : mpx,
                          ray_I ? py : mpy, R, R * R, d2, c->tau, tol);
    if (ray_I)
        *uI = u;
    else
        *uJ = u;
    return code;
}

/* Can an in-in bound of the pair lower u_i below its current value? No if
 * u_ij = (t_c / tau) |v_i| >= gap |v_i| / ((|v_i| + |v_j|) tau) >= u_i,
 * with margins far above rounding (t_c >= gap / |w0|). */
static int shared_may_bind(const ctx *c, int i, int j, double gap, const double *u)
{
    if (!(c->sig[i] == c->sv[i] && c->sv[i] != 0.0))
        return 0;
    return !(gap * c->speed[i] >= u[i] * (c->speed[i] + c->speed[j]) * c->tau * (1.0 + LVCA_PRUNE_REL));
}

/* Lowers u[I] and u[J] (running bounds, m/s) by the bounds of pair (I, J),
 * I < J, skipping every task that cannot go below them (docs/method.md,
 * "Pruning"); the tasks it evaluates are pair_bounds' own. */
static void pair_update(ctx *c, int I, int J, double *u)
{
    double px = c->x[J] - c->x[I];
    double py = c->y[J] - c->y[I];
    double R = c->r[I] + c->r[J];
    double d2 = px * px + py * py;
    if (d2 > R * R) {
        double wpI = c->vx[I] * px + c->vy[I] * py;
        double wpJ = -(c->vx[J] * px + c->vy[J] * py);
        /* the test below implies gap <= tau (|v_O| + u_A + slack) (the
         * spec's rule): first that, without a square root */
        double lim_I = (R + c->tau * (c->speed[J] + u[I] + c->slack)) * (1.0 + 1e-9);
        double lim_J = (R + c->tau * (c->speed[I] + u[J] + c->slack)) * (1.0 + 1e-9);
        if (d2 > lim_I * lim_I && d2 > lim_J * lim_J && !(wpI > 0.0 && wpJ > 0.0))
            return;
        /* VO^tau lies in w.p >= |p| (|p| - R) / tau, and the ray's w(s).p for
         * s in [0, u_A] is at most a.p + u_A max(b.p, 0) (a = -v_O, p from A
         * to O): a ray that stays short of it, by a margin that dwarfs the
         * entry tests' TOL slack, cannot go below u_A */
        double d = sqrt(d2);
        double far = (d2 - R * d) / c->tau;
        far -= c->slack * d;
        double bpI = c->bx[I] * px + c->by[I] * py;
        double bpJ = c->bx[J] * px + c->by[J] * py;
        int ray_I = u[I] > 0.0 && wpJ + u[I] * pos(bpI) >= far;
        int ray_J = u[J] > 0.0 && wpI + u[J] * pos(-bpJ) >= far;
        if (!ray_I && !ray_J) {
            /* only an in-in bound is left: both must head toward the other */
            if (!(wpI > 0.0 && wpJ > 0.0))
                return;
            double gap = (d - R) - LVCA_PRUNE_REL * d;
            if (!shared_may_bind(c, I, J, gap, u) && !shared_may_bind(c, J, I, gap, u))
                return;
        }
    }
    double uI, uJ;
    c->evaluated++;
    pair_bounds(c, I, J, MODE_ALL, &uI, &uJ);
    /* a NaN bound (overflowed inputs) is no bound, as numpy's fmin */
    if (uI < u[I])
        u[I] = uI;
    if (uJ < u[J])
        u[J] = uJ;
}

/* -------------------------------------------------------------------- */
/* inputs, workspace, per-robot quantities                               */
/* -------------------------------------------------------------------- */

void lvca_headings(int n, const double *theta, double *hx, double *hy)
{
    for (int i = 0; i < n; i++) {
        hx[i] = cos(theta[i]);
        hy[i] = sin(theta[i]);
    }
}

int lvca_find_bad_input(int n, const double *x, const double *y, const double *theta,
                        const double *v, const double *v_ref, const double *radius,
                        int n_radius, const double *v_max, int n_v_max, double tau,
                        int *index)
{
    *index = 0;
    if (n < 0)
        return LVCA_FIELD_N;
    for (int i = 0; i < n; i++) {
        *index = i;
        if (!isfinite(x[i]))
            return LVCA_FIELD_X;
        if (!isfinite(y[i]))
            return LVCA_FIELD_Y;
    }
    const double *per[3] = {theta, v, v_ref};
    for (int f = 0; f < 3; f++)
        for (int i = 0; i < n; i++)
            if (!isfinite(per[f][i])) {
                *index = i;
                return LVCA_FIELD_THETA + f;
            }
    for (int i = 0; i < n_radius; i++)
        if (!(isfinite(radius[i]) && radius[i] > 0.0)) {
            *index = i;
            return LVCA_FIELD_RADIUS;
        }
    for (int i = 0; i < n_v_max; i++)
        if (!(isfinite(v_max[i]) && v_max[i] >= 0.0)) {
            *index = i;
            return LVCA_FIELD_V_MAX;
        }
    *index = 0;
    if (!(tau > 0.0))
        return LVCA_FIELD_TAU;
    return LVCA_FIELD_NONE;
}

lvca_workspace *lvca_workspace_new(void) { return calloc(1, sizeof(lvca_workspace)); }

long long lvca_workspace_evaluated(const lvca_workspace *ws) { return ws->evaluated; }

void lvca_workspace_free(lvca_workspace *ws)
{
    if (!ws)
        return;
    free(ws->robots);
    free(ws->cell_of);
    free(ws->order);
    free(ws->first);
    free(ws);
}

static int reserve_robots(lvca_workspace *ws, int n)
{
    if (n <= ws->n_alloc)
        return LVCA_OK;
    int m = n < 64 ? 64 : n;
    double *robots = malloc((size_t)m * LVCA_NROBOT * sizeof(double));
    int *cell_of = malloc((size_t)m * sizeof(int));
    int *order = malloc((size_t)m * sizeof(int));
    if (!robots || !cell_of || !order) {
        free(robots);
        free(cell_of);
        free(order);
        return LVCA_ERR_NOMEM;
    }
    free(ws->robots);
    free(ws->cell_of);
    free(ws->order);
    ws->robots = robots;
    ws->cell_of = cell_of;
    ws->order = order;
    ws->n_alloc = m;
    return LVCA_OK;
}

static int reserve_cells(lvca_workspace *ws, long cells)
{
    if (cells + 1 <= ws->cells_alloc)
        return LVCA_OK;
    int *first = malloc((size_t)(cells + 1) * sizeof(int));
    if (!first)
        return LVCA_ERR_NOMEM;
    free(ws->first);
    ws->first = first;
    ws->cells_alloc = cells + 1;
    return LVCA_OK;
}

/* The per-robot quantities of reference.robots(), into ws; u = cap. */
static void prepare(ctx *c, lvca_workspace *ws, int n, const double *x, const double *y,
                    const double *theta, const double *v, const double *v_ref,
                    const double *radius, const double *v_max, double tau)
{
    double *b = ws->robots;
    size_t m = (size_t)ws->n_alloc;
    double *hx = b + R_HX * m, *hy = b + R_HY * m, *vx = b + R_VX * m, *vy = b + R_VY * m;
    double *ww = b + R_WW * m, *speed = b + R_SPEED * m, *sv = b + R_SV * m;
    double *sig = b + R_SIG * m, *cap = b + R_CAP * m, *bx = b + R_BX * m, *by = b + R_BY * m;
    double *nb = b + R_NB * m, *na = b + R_NA * m, *u = b + R_U * m;
    lvca_headings(n, theta, hx, hy);
    double na_max = 0.0, cap_max = 0.0;
    for (int i = 0; i < n; i++) {
        vx[i] = v[i] * hx[i];
        vy[i] = v[i] * hy[i];
        ww[i] = vx[i] * vx[i] + vy[i] * vy[i];
        speed[i] = fabs(v[i]);
        sv[i] = sign(v[i]);
        sig[i] = sign(v_ref[i]);
        double a = fabs(v_ref[i]);
        cap[i] = a <= v_max[i] ? a : v_max[i];
        bx[i] = sig[i] * hx[i];
        by[i] = sig[i] * hy[i];
        nb[i] = fabs(bx[i]) + fabs(by[i]);
        na[i] = fabs(vx[i]) + fabs(vy[i]);
        u[i] = cap[i];
        if (na[i] > na_max)
            na_max = na[i];
        if (cap[i] > cap_max)
            cap_max = cap[i];
    }
    c->x = x;
    c->y = y;
    c->r = radius;
    c->hx = hx;
    c->hy = hy;
    c->vx = vx;
    c->vy = vy;
    c->ww = ww;
    c->speed = speed;
    c->sv = sv;
    c->sig = sig;
    c->cap = cap;
    c->bx = bx;
    c->by = by;
    c->nb = nb;
    c->na = na;
    c->tau = tau;
    /* relative to the largest |a|, |b| and cap, so that it dwarfs the entry
     * tests' TOL slack */
    c->slack = LVCA_PRUNE_REL * (na_max + 2.0 + cap_max) + LVCA_PRUNE_ABS;
    c->evaluated = 0;
}

/* -------------------------------------------------------------------- */
/* the solver                                                            */
/* -------------------------------------------------------------------- */

/* Up to this many robots, every pair is visited (cheaper than a grid). */
#define ALL_PAIRS_MAX_N 48

static void all_pairs(ctx *c, int n, double *u)
{
    for (int I = 0; I < n; I++)
        for (int J = I + 1; J < n; J++) {
            pair_update(c, I, J, u);
        }
}

/* u_i = min(cap_i, min_j u_ij) over the pairs that can bind (docs/method.md,
 * "Pruning"): on a uniform grid of cells of side g >= r1, stage 1 visits
 * every pair within r1, beyond which no ray-mode or overlap bound can bind;
 * stage 2 walks each robot's own ray for far in-in partners, whose shared
 * bound lambda_lim |v_i| does not fall with the gap as fast. */
static int grid_solve(ctx *c, lvca_workspace *ws, int n, double *u)
{
    const double PR = LVCA_PRUNE_REL, PA = LVCA_PRUNE_ABS, tau = c->tau;
    if (n < 2)
        return LVCA_OK;
    double sp_max = 0.0, r_max = 0.0, cap_max = 0.0, na_max = 0.0;
    double lo_x = c->x[0], hi_x = c->x[0], lo_y = c->y[0], hi_y = c->y[0];
    for (int i = 0; i < n; i++) {
        sp_max = c->speed[i] > sp_max ? c->speed[i] : sp_max;
        r_max = c->r[i] > r_max ? c->r[i] : r_max;
        cap_max = c->cap[i] > cap_max ? c->cap[i] : cap_max;
        na_max = c->na[i] > na_max ? c->na[i] : na_max;
        lo_x = c->x[i] < lo_x ? c->x[i] : lo_x;
        hi_x = c->x[i] > hi_x ? c->x[i] : hi_x;
        lo_y = c->y[i] < lo_y ? c->y[i] : lo_y;
        hi_y = c->y[i] > hi_y ? c->y[i] : hi_y;
    }
    double R_max = 2.0 * r_max;
    /* every pair a ray-mode or overlap bound can come from (the margin also
     * covers the entry tests' slack) */
    double r1 = (R_max + (cap_max + sp_max) * tau) * (1.0 + PR) + PA + tau * PR * (na_max + 2.0);
    double span_x = hi_x - lo_x, span_y = hi_y - lo_y;
    if (n <= ALL_PAIRS_MAX_N || !isfinite(r1) || !isfinite(span_x) || !isfinite(span_y)
        || r1 >= span_x + span_y) {
        all_pairs(c, n, u);
        return LVCA_OK;
    }
    double lat_max = R_max * (1.0 + PR) + PA;
    double g = r1 * (1.0 + 1e-9);
    if (g < 1.5 * lat_max)
        g = 1.5 * lat_max;
    double max_cells = 4.0 * n + 4096.0;
    if ((span_x / g + 1.0) * (span_y / g + 1.0) > max_cells) {
        /* a sparse crowd (or outliers): coarser cells keep the grid O(n) */
        double g2 = sqrt(span_x * span_y / max_cells) * 1.01;
        g = g2 > g ? g2 : g;
        if ((span_x / g + 1.0) * (span_y / g + 1.0) > 4.0 * max_cells)
            g = (span_x > span_y ? span_x : span_y) / sqrt(max_cells);
    }
    long cx = (long)(span_x / g) + 1, cy = (long)(span_y / g) + 1;
    if (reserve_cells(ws, cx * cy) != LVCA_OK)
        return LVCA_ERR_NOMEM;
    int *cell_of = ws->cell_of, *order = ws->order, *first = ws->first;
    long cells = cx * cy;
    memset(first, 0, (size_t)(cells + 1) * sizeof(int));
    for (int i = 0; i < n; i++) {
        long qx = (long)((c->x[i] - lo_x) / g), qy = (long)((c->y[i] - lo_y) / g);
        qx = qx < cx ? qx : cx - 1;
        qy = qy < cy ? qy : cy - 1;
        cell_of[i] = (int)(qy * cx + qx);
        first[cell_of[i] + 1]++;
    }
    for (long k = 0; k < cells; k++)
        first[k + 1] += first[k];
    /* counting sort, stable; first[k] is then the end of cell k - 1 */
    for (int i = 0; i < n; i++)
        order[first[cell_of[i]]++] = i;
    for (long k = cells; k > 0; k--)
        first[k] = first[k - 1];
    first[0] = 0;
    double *gx = ws->robots + (size_t)R_GX * (size_t)ws->n_alloc;
    double *gy = ws->robots + (size_t)R_GY * (size_t)ws->n_alloc;
    for (int sl = 0; sl < n; sl++) {
        gx[sl] = c->x[order[sl]];
        gy[sl] = c->y[order[sl]];
    }

    /* stage 1: the pairs within r1, each once: a cell with itself and with
     * four of its neighbours */
    double r1sq = r1 * r1;
    static const int fwd[4][2] = {{1, 0}, {-1, 1}, {0, 1}, {1, 1}};
    for (long qy = 0; qy < cy; qy++)
        for (long qx = 0; qx < cx; qx++) {
            long k = qy * cx + qx;
            for (int sa = first[k]; sa < first[k + 1]; sa++) {
                int a = order[sa];
                double xa = gx[sa], ya = gy[sa];
                for (int e = -1; e < 4; e++) {
                    int sb0, sb1;
                    if (e < 0) {
                        sb0 = sa + 1;
                        sb1 = first[k + 1];
                    } else {
                        long nx = qx + fwd[e][0], ny = qy + fwd[e][1];
                        if (nx < 0 || nx >= cx || ny >= cy)
                            continue;
                        sb0 = first[ny * cx + nx];
                        sb1 = first[ny * cx + nx + 1];
                    }
                    for (int sb = sb0; sb < sb1; sb++) {
                        double dx = gx[sb] - xa, dy = gy[sb] - ya;
                        if (dx * dx + dy * dy > r1sq)
                            continue;
                        int b = order[sb];
                        pair_update(c, a < b ? a : b, a < b ? b : a, u);
                    }
                }
            }
        }

    /* stage 2: far in-in partners. v_i in VO^inf puts p_j within R of i's
     * ray p_i + t s_i (s_i = sign(v_i) h_i), and binding needs a gap below
     * tau u_i (|v_i| + max |v_j|) / |v_i|, since t_c >= gap / |w0|. Samples
     * every `step` along the ray from t0 (closer partners were in stage 1):
     * the 3 x 3 cells around a sample hold the disc of radius g about it,
     * so the strip of half-width lat_max over step/2 on either side. */
    double t0sq = (r1 * (1.0 - PR)) * (r1 * (1.0 - PR)) - R_max * R_max;
    double t0 = sqrt(t0sq > 0.0 ? t0sq : 0.0) - PA;
    double diag = sqrt(span_x * span_x + span_y * span_y) + R_max;
    double step = 2.0 * sqrt((0.99 * g) * (0.99 * g) - lat_max * lat_max);
    for (int i = 0; i < n; i++) {
        if (!(c->sig[i] == c->sv[i] && c->sv[i] != 0.0))
            continue;
        double speed = c->speed[i];
        double reach = tau * u[i] * (speed + sp_max) / speed * (1.0 + PR) + PA + R_max;
        reach = reach < diag ? reach : diag;
        if (!(reach > t0))
            continue;
        double sx = c->sv[i] * c->hx[i], sy = c->sv[i] * c->hy[i];
        double xi = c->x[i], yi = c->y[i];
        long ns = (long)ceil((reach - t0) / step);
        for (long s = 0; s < ns; s++) {
            double t = t0 + ((double)s + 0.5) * step;
            double fx = floor((xi + t * sx - lo_x) / g), fy = floor((yi + t * sy - lo_y) / g);
            if (fx < -1.0 || fx > (double)cx || fy < -1.0 || fy > (double)cy)
                continue;  /* more than one cell off the crowd: no robot near */
            long qx = (long)fx, qy = (long)fy;
            for (long ny = qy - 1; ny <= qy + 1; ny++) {
                if (ny < 0 || ny >= cy)
                    continue;
                for (long nx = qx - 1; nx <= qx + 1; nx++) {
                    if (nx < 0 || nx >= cx)
                        continue;
                    long k = ny * cx + nx;
                    for (int sb = first[k]; sb < first[k + 1]; sb++) {
                        double dx = gx[sb] - xi, dy = gy[sb] - yi;
                        double along = dx * sx + dy * sy;
                        double lateral = fabs(sx * dy - sy * dx);
                        if (!(lateral <= lat_max) || !(along >= t0 - lat_max) || !(along <= reach))
                            continue;
                        int j = order[sb];
                        if (j == i)
                            continue;
                        double d = sqrt(dx * dx + dy * dy);
                        double R = c->r[i] + c->r[j];
                        if (!shared_may_bind(c, i, j, (d - R) - LVCA_PRUNE_REL * d, u))
                            continue;
                        double ui, unused;
                        c->evaluated++;
                        pair_bounds(c, i, j, MODE_SHARED, &ui, &unused);
                        if (ui < u[i])
                            u[i] = ui;
                    }
                }
            }
        }
    }
    return LVCA_OK;
}

int lvca_solve(int n, const double *x, const double *y, const double *theta,
               const double *v, const double *v_ref, const double *radius,
               const double *v_max, double tau, double k_v, double *v_new,
               double *force, lvca_workspace *ws)
{
    int index;
    if (lvca_find_bad_input(n, x, y, theta, v, v_ref, radius, n, v_max, n, tau, &index)
        != LVCA_FIELD_NONE)
        return LVCA_ERR_INPUT;
    lvca_workspace *own = NULL;
    if (!ws && !(ws = own = lvca_workspace_new()))
        return LVCA_ERR_NOMEM;
    int rc = reserve_robots(ws, n);
    if (rc == LVCA_OK) {
        ctx c;
        prepare(&c, ws, n, x, y, theta, v, v_ref, radius, v_max, tau);
        double *u = ws->robots + (size_t)R_U * (size_t)ws->n_alloc;
        rc = grid_solve(&c, ws, n, u);
        ws->evaluated = c.evaluated;
        if (rc == LVCA_OK)
            for (int i = 0; i < n; i++) {
                /* paper eq. 13; + 0.0 turns -0.0 into 0.0 */
                v_new[i] = c.sig[i] * u[i] + 0.0;
                if (force)
                    force[i] = -k_v * (v_ref[i] - v_new[i]);  /* eq. 14 */
            }
    }
    lvca_workspace_free(own);
    return rc;
}

int lvca_diagnose(int n, const double *x, const double *y, const double *theta,
                  const double *v, const double *v_ref, const double *radius,
                  const double *v_max, double tau, int8_t *situation,
                  double *pair_bound, int64_t *binding, double *v_new,
                  lvca_workspace *ws)
{
    int index;
    if (lvca_find_bad_input(n, x, y, theta, v, v_ref, radius, n, v_max, n, tau, &index)
        != LVCA_FIELD_NONE)
        return LVCA_ERR_INPUT;
    lvca_workspace *own = NULL;
    if (!ws && !(ws = own = lvca_workspace_new()))
        return LVCA_ERR_NOMEM;
    int rc = reserve_robots(ws, n);
    if (rc == LVCA_OK) {
        ctx c;
        prepare(&c, ws, n, x, y, theta, v, v_ref, radius, v_max, tau);
        size_t nn = (size_t)n;
        for (size_t i = 0; i < nn; i++) {
            situation[i * nn + i] = LVCA_SELF;
            pair_bound[i * nn + i] = INF;
        }
        /* the situation seen from J, indexed by the one seen from I */
        static const int8_t swap[5] = {LVCA_OUT_OUT, LVCA_OUT_IN, LVCA_IN_OUT, LVCA_IN_IN,
                                       LVCA_OVERLAP};
        for (int I = 0; I < n; I++)
            for (int J = I + 1; J < n; J++) {
                double uI, uJ;
                int code = pair_bounds(&c, I, J, MODE_ALL, &uI, &uJ);
                situation[I * nn + J] = (int8_t)code;
                situation[J * nn + I] = swap[code];
                pair_bound[I * nn + J] = (uI != uI ? INF : uI) + 0.0;
                pair_bound[J * nn + I] = (uJ != uJ ? INF : uJ) + 0.0;
            }
        for (size_t i = 0; i < nn; i++) {
            /* the lowest j of the row minimum (numpy's argmin) */
            const double *row = pair_bound + i * nn;
            size_t best = 0;
            for (size_t j = 1; j < nn; j++)
                if (row[j] < row[best])
                    best = j;
            double cap = c.cap[i], bu = row[best];
            binding[i] = (bu < cap && c.sig[i] != 0.0) ? (int64_t)best : -1;
            v_new[i] = c.sig[i] * (cap <= bu ? cap : bu) + 0.0;
        }
    }
    lvca_workspace_free(own);
    return rc;
}
