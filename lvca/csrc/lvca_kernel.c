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

/* for the screening in the innermost loops */
#if defined(__GNUC__)
#define LVCA_INLINE static inline __attribute__((always_inline))
#else
#define LVCA_INLINE static inline
#endif

struct lvca_workspace {
    int n_alloc;       /* robots the per-robot buffers hold */
    double *robots;    /* LVCA_NROBOT arrays of n_alloc doubles */
    int *cell_of;      /* grid cell of each robot */
    int *order;        /* robots sorted by cell (stable) */
    int *masks;        /* near_pairs' screening */
    long cells_alloc;
    int *first;        /* first slot of each cell in order, plus one end slot */
    long long evaluated; /* pairs evaluated by the last lvca_solve */
};

/* per-robot arrays held in ws->robots */
enum { R_HX, R_HY, R_VX, R_VY, R_WW, R_SPEED, R_SV, R_SIG, R_CAP, R_BX, R_BY, R_NB, R_NA, R_U,
       R_INPUTS, LVCA_NROBOT = R_INPUTS + 7 };  /* R_INPUTS: 7 inputs in grid order */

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
    free(ws->masks);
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
    int *masks = malloc((size_t)m * sizeof(int));
    if (!robots || !cell_of || !order || !masks) {
        free(robots);
        free(cell_of);
        free(order);
        free(masks);
        return LVCA_ERR_NOMEM;
    }
    free(ws->robots);
    free(ws->cell_of);
    free(ws->order);
    free(ws->masks);
    ws->robots = robots;
    ws->cell_of = cell_of;
    ws->order = order;
    ws->masks = masks;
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
/* pruning (docs/method.md, "Pruning"): which pairs can bind             */
/* -------------------------------------------------------------------- */

/* Up to this many robots, every pair is visited (cheaper than a grid). */
#define ALL_PAIRS_MAX_N 48

/* Which tasks of pair (a, b) may lower u[a] or u[b] (the running bounds,
 * m/s)? Every test is a necessary condition of such a bound, with margins
 * (slack, m/s) far above rounding and above the entry tests' TOL slack.
 * First, without square roots or divisions, for p = (px, py) from a to b:
 * MAY_KEEP (overlap, or something non-finite: evaluate the pair),
 * MAY_RAY_A / MAY_RAY_B (the ray of a, or of b, meets the half-plane
 * w.q >= |q| (|q| - R) / tau that holds VO^tau, within u_A: with
 * X = tau (a.q + u_A max(b.q, 0)) and R' = R + tau slack, X >= d2 - |q| R',
 * squared; this implies the spec's rule gap <= (|v_O| + u_A) tau), and
 * MAY_SHARED (both head toward the other: p within R of each one's ray,
 * where that test is well conditioned). 0: the pair cannot bind. */
enum { MAY_KEEP = 1, MAY_RAY_A = 2, MAY_RAY_B = 4, MAY_SHARED = 8 };

LVCA_INLINE int may_be_near(const ctx *c, int a, int b, double px, double py, const double *u)
{
    const double tau = c->tau;
    double R = c->r[a] + c->r[b], R2 = R * R, d2 = px * px + py * py;
    double ua = u[a], ub = u[b];
    double wpa = c->vx[a] * px + c->vy[a] * py, wpb = -(c->vx[b] * px + c->vy[b] * py);
    double bpa = c->bx[a] * px + c->by[a] * py, bpb = c->bx[b] * px + c->by[b] * py;
    double ra = wpb + ua * pos(bpa), rb = wpa + ub * pos(-bpb);
    int ray_a, ray_b;
    double all;
    if (tau == INF) {  /* the half-plane through the apex: w.q >= 0 */
        double far = -c->slack * sqrt(d2);
        ray_a = (ua > 0.0) & (ra >= far);
        ray_b = (ub > 0.0) & (rb >= far);
        all = ra + rb + far;
    } else {
        double Rs = R + tau * c->slack, Rs2d2 = Rs * Rs * d2 * (1.0 + 1e-9);
        double ea = d2 - tau * ra, eb = d2 - tau * rb;
        ray_a = (ua > 0.0) & ((ea <= 0.0) | (ea * ea <= Rs2d2));
        ray_b = (ub > 0.0) & ((eb <= 0.0) | (eb * eb <= Rs2d2));
        all = ea * ea + eb * eb + Rs2d2;
    }
    int toward = (wpa > 0.0) & (wpb > 0.0);
    if (toward) {
        double cra = px * c->vy[a] - py * c->vx[a], crb = px * c->vy[b] - py * c->vx[b];
        int tight = (d2 < 1e6 * R2) & (c->ww[a] > 1e-250) & (c->ww[b] > 1e-250);
        toward = (!tight) | ((cra * cra <= R2 * c->ww[a] * (1.0 + 1e-6))
                             & (crb * crb <= R2 * c->ww[b] * (1.0 + 1e-6)));
        all += cra * cra + crb * crb + R2 * (c->ww[a] + c->ww[b]);
    }
    int keep = (d2 <= R2) | !(all - all == 0.0);
    return keep * MAY_KEEP | ray_a * MAY_RAY_A | ray_b * MAY_RAY_B | toward * MAY_SHARED;
}

/* Does the ray e0 + s b, s in [0, s_max], come within `margin` (m/s) of the
 * cone f+ >= 0, f- >= 0 around q that holds VO^tau? f(w) = R q.w -+ L q x w
 * is linear, and f / |q|^2 is the distance to a leg's line: the ray misses
 * when both its ends lie beyond one leg. Arguments are q.e0, q x e0, q.b,
 * q x b. */
static int ray_meets_cone(double dt0, double cr0, double dtb, double crb, double s_max,
                          double R, double L, double d2, double margin)
{
    double m = -margin * d2;
    double fp0 = R * dt0 - L * cr0, fpb = R * dtb - L * crb;
    double fm0 = R * dt0 + L * cr0, fmb = R * dtb + L * crb;
    double all = fp0 + fpb + fm0 + fmb;
    return (!((fp0 < m) & (fp0 + s_max * fpb < m)) & !((fm0 < m) & (fm0 + s_max * fmb < m)))
           | !(all - all == 0.0);
}

/* The rest of the tests, for the tasks may_be_near left (mask): the cone of
 * each ray, and the shared bound (t_c / tau) |v| >= gap |v| / ((|v_a| +
 * |v_b|) tau) against the running bound. 1 if a task may bind. */
static int may_bind(const ctx *c, int a, int b, int mask, const double *u)
{
    if (mask & MAY_KEEP)
        return 1;
    double px = c->x[b] - c->x[a], py = c->y[b] - c->y[a];
    double R = c->r[a] + c->r[b], R2 = R * R, d2 = px * px + py * py;
    if (mask & MAY_SHARED) {
        double d = sqrt(d2);
        double gap = (d - R) - LVCA_PRUNE_REL * d;
        if (shared_may_bind(c, a, b, gap, u) || shared_may_bind(c, b, a, gap, u))
            return 1;
    }
    if (!(mask & (MAY_RAY_A | MAY_RAY_B)))
        return 0;
    double L = sqrt(d2 - R2);
    /* the ray of a: q = p, from -v_b along b_a */
    if ((mask & MAY_RAY_A)
        && ray_meets_cone(-(c->vx[b] * px + c->vy[b] * py), -(px * c->vy[b] - py * c->vx[b]),
                          c->bx[a] * px + c->by[a] * py, px * c->by[a] - py * c->bx[a], u[a], R, L,
                          d2, c->slack))
        return 1;
    /* the ray of b: q = -p, from -v_a along b_b */
    return (mask & MAY_RAY_B)
           && ray_meets_cone(c->vx[a] * px + c->vy[a] * py, px * c->vy[a] - py * c->vx[a],
                             -(c->bx[b] * px + c->by[b] * py), -(px * c->by[b] - py * c->bx[b]),
                             u[b], R, L, d2, c->slack);
}

/* Lowers u[I] and u[J] by the bounds of pair (I, J): pair_bounds' own, so
 * that the result is the unpruned one. I must be the robot of the lower
 * index in the caller's numbering (the out-out tie rule). */
static void lower(ctx *c, int I, int J, double *u)
{
    double uI, uJ;
    c->evaluated++;
    pair_bounds(c, I, J, MODE_ALL, &uI, &uJ);
    /* a NaN bound (overflowed inputs) is no bound, as numpy's fmin */
    if (uI < u[I])
        u[I] = uI;
    if (uJ < u[J])
        u[J] = uJ;
}

static void all_pairs(ctx *c, int n, double *u)
{
    for (int I = 0; I < n; I++)
        for (int J = I + 1; J < n; J++) {
            int mask = may_be_near(c, I, J, c->x[J] - c->x[I], c->y[J] - c->y[I], u);
            if (mask && may_bind(c, I, J, mask, u))
                lower(c, I, J, u);
        }
}

/* The uniform grid: robots sorted by cell (stable), cells of side g. */
typedef struct {
    double lo_x, lo_y, g;
    long cx, cy;
    int *first;  /* first slot of each cell, and the end */
    int *order;  /* robot of each slot */
} grid;

/* Stage 1: every pair within r1 (beyond it no ray-mode or overlap bound
 * can bind), each once: a cell with itself and four of its neighbours.
 * Robots are numbered by slot here; orig gives the caller's index, whose
 * order decides the out-out tie. The candidates of one robot are first
 * screened by may_be_near, into `keep` and `masks` (n ints each), then by
 * may_bind, and evaluated. */
static void near_pairs(ctx *c, const grid *G, double r1, double *u, int *keep, int *masks)
{
    const int *first = G->first, *orig = G->order;
    const long cx = G->cx, cy = G->cy;
    double r1sq = r1 * r1;
    for (long qy = 0; qy < cy; qy++)
        for (long qx = 0; qx < cx; qx++) {
            long k = qy * cx + qx;
            /* the rest of this cell and the next one in the row, then the
             * three cells above: two runs of consecutive slots */
            int end0 = first[qx + 1 < cx ? k + 2 : k + 1];
            long lo = qx > 0 ? qx - 1 : 0, hi = qx + 1 < cx ? qx + 1 : cx - 1;
            int b1 = qy + 1 < cy ? first[(qy + 1) * cx + lo] : 0;
            int e1 = qy + 1 < cy ? first[(qy + 1) * cx + hi + 1] : 0;
            for (int a = first[k]; a < first[k + 1]; a++) {
                double xa = c->x[a], ya = c->y[a];
                /* within r1, without branches: candidates into keep */
                int found = 0;
                for (int b = a + 1; b < end0; b++) {
                    double dx = c->x[b] - xa, dy = c->y[b] - ya;
                    keep[found] = b;
                    found += dx * dx + dy * dy <= r1sq;
                }
                for (int b = b1; b < e1; b++) {
                    double dx = c->x[b] - xa, dy = c->y[b] - ya;
                    keep[found] = b;
                    found += dx * dx + dy * dy <= r1sq;
                }
                /* the cheap screening, compacting keep in place */
                int kept = 0;
                for (int s = 0; s < found; s++) {
                    int b = keep[s];
                    int mask = may_be_near(c, a, b, c->x[b] - xa, c->y[b] - ya, u);
                    keep[kept] = b;
                    masks[kept] = mask;
                    kept += mask != 0;
                }
                for (int s = 0; s < kept; s++) {
                    int b = keep[s];
                    if (!may_bind(c, a, b, masks[s], u))
                        continue;
                    if (orig[a] < orig[b])
                        lower(c, a, b, u);
                    else
                        lower(c, b, a, u);
                }
            }
        }
}

/* Stage 2: far in-in partners. v_i in VO^inf puts p_j within R of i's ray
 * p_i + t s_i (s_i = sign(v_i) h_i), and binding needs a gap below
 * tau u_i (|v_i| + max |v_j|) / |v_i|, since t_c >= gap / |w0|. The ray is
 * walked from t0 (closer partners were in stage 1) in pieces of length g;
 * the cells that meet the bounding box of a piece's strip of half-width
 * lat_max hold every robot of that strip (cand: room for n ints). */
static void far_in_in(ctx *c, const grid *G, int n, double r1, double R_max, double sp_max,
                      double diag, double *u, int *cand)
{
    const double PR = LVCA_PRUNE_REL, PA = LVCA_PRUNE_ABS, tau = c->tau, g = G->g;
    const int *first = G->first;
    double lat_max = R_max * (1.0 + PR) + PA, box = lat_max + 1e-9 * g;
    double t0sq = (r1 * (1.0 - PR)) * (r1 * (1.0 - PR)) - R_max * R_max;
    double t0 = sqrt(t0sq > 0.0 ? t0sq : 0.0) - PA;
    for (int i = 0; i < n; i++) {
        if (!(c->sig[i] == c->sv[i] && c->sv[i] != 0.0))
            continue;  /* no shared bound on i */
        double speed = c->speed[i];
        double reach = tau * u[i] * (speed + sp_max) / speed * (1.0 + PR) + PA + R_max;
        reach = reach < diag ? reach : diag;
        if (!(reach > t0))
            continue;
        double sx = c->sv[i] * c->hx[i], sy = c->sv[i] * c->hy[i];
        double xi = c->x[i], yi = c->y[i];
        long pieces = (long)ceil((reach - (t0 - lat_max)) / g);
        for (long k = 0; k < pieces; k++) {
            double ta = t0 - lat_max + (double)k * g, tb = ta + g < reach ? ta + g : reach;
            double xa = xi + ta * sx, xb = xi + tb * sx, ya = yi + ta * sy, yb = yi + tb * sy;
            double x0 = (xa < xb ? xa : xb) - box, x1 = (xa < xb ? xb : xa) + box;
            double y0 = (ya < yb ? ya : yb) - box, y1 = (ya < yb ? yb : ya) + box;
            double fx0 = floor((x0 - G->lo_x) / g), fx1 = floor((x1 - G->lo_x) / g);
            double fy0 = floor((y0 - G->lo_y) / g), fy1 = floor((y1 - G->lo_y) / g);
            /* cells off the crowd hold nobody */
            long cx0 = fx0 < 0.0 ? 0 : (long)fx0, cy0 = fy0 < 0.0 ? 0 : (long)fy0;
            long cx1 = fx1 >= (double)G->cx ? G->cx - 1 : (long)fx1;
            long cy1 = fy1 >= (double)G->cy ? G->cy - 1 : (long)fy1;
            /* the robots of the strip, without branches, into cand */
            int found = 0;
            for (long ny = cy0; ny <= cy1 && cx0 <= cx1; ny++)
                /* cells cx0 .. cx1 of a row are consecutive slots */
                for (int j = first[ny * G->cx + cx0]; j < first[ny * G->cx + cx1 + 1]; j++) {
                    double dx = c->x[j] - xi, dy = c->y[j] - yi;
                    double along = dx * sx + dy * sy, lateral = fabs(sx * dy - sy * dx);
                    cand[found] = j;
                    found += (lateral <= lat_max) & (along >= t0 - lat_max) & (along <= reach) & (j != i);
                }
            for (int s = 0; s < found; s++) {
                int j = cand[s];
                double dx = c->x[j] - xi, dy = c->y[j] - yi;
                /* j must head toward i as well: p_i within R of j's ray */
                double wpj = -(c->vx[j] * dx + c->vy[j] * dy), d2 = dx * dx + dy * dy;
                double R = c->r[i] + c->r[j], R2 = R * R, ww = c->ww[j];
                double crj = dx * c->vy[j] - dy * c->vx[j];
                if (!(wpj > 0.0) || (d2 < 1e6 * R2 && ww > 1e-250 && isfinite(crj * crj)
                                     && crj * crj > R2 * ww * (1.0 + 1e-6)))
                    continue;
                double d = sqrt(d2);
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

/* -------------------------------------------------------------------- */
/* the solver                                                            */
/* -------------------------------------------------------------------- */

int lvca_solve(int n, const double *x, const double *y, const double *theta,
               const double *v, const double *v_ref, const double *radius,
               const double *v_max, double tau, double k_v, double *v_new,
               double *force, lvca_workspace *ws)
{
    const double PR = LVCA_PRUNE_REL, PA = LVCA_PRUNE_ABS;
    int index;
    if (lvca_find_bad_input(n, x, y, theta, v, v_ref, radius, n, v_max, n, tau, &index)
        != LVCA_FIELD_NONE)
        return LVCA_ERR_INPUT;
    lvca_workspace *own = NULL;
    if (!ws && !(ws = own = lvca_workspace_new()))
        return LVCA_ERR_NOMEM;
    int rc = reserve_robots(ws, n);
    if (rc != LVCA_OK)
        goto done;
    /* the extent of the crowd, and r1 with |v h|_1 <= sqrt(2) |v| for the
     * largest |v_x| + |v_y| (a larger r1 is only slower) */
    double sp_max = 0.0, r_max = 0.0, cap_max = 0.0;
    double lo_x = n ? x[0] : 0.0, hi_x = lo_x, lo_y = n ? y[0] : 0.0, hi_y = lo_y;
    for (int i = 0; i < n; i++) {
        double s = fabs(v[i]), a = fabs(v_ref[i]), cap = a <= v_max[i] ? a : v_max[i];
        sp_max = s > sp_max ? s : sp_max;
        r_max = radius[i] > r_max ? radius[i] : r_max;
        cap_max = cap > cap_max ? cap : cap_max;
        lo_x = x[i] < lo_x ? x[i] : lo_x;
        hi_x = x[i] > hi_x ? x[i] : hi_x;
        lo_y = y[i] < lo_y ? y[i] : lo_y;
        hi_y = y[i] > hi_y ? y[i] : hi_y;
    }
    double R_max = 2.0 * r_max;
    double r1 = (R_max + (cap_max + sp_max) * tau) * (1.0 + PR) + PA
                + tau * PR * (1.4142135623730951 * sp_max * (1.0 + 1e-12) + 2.0);
    double span_x = hi_x - lo_x, span_y = hi_y - lo_y;
    size_t m = (size_t)ws->n_alloc;
    double *u = ws->robots + (size_t)R_U * m;
    ctx c;
    if (n <= ALL_PAIRS_MAX_N || !isfinite(r1) || !isfinite(span_x) || !isfinite(span_y)
        || r1 >= span_x + span_y) {
        prepare(&c, ws, n, x, y, theta, v, v_ref, radius, v_max, tau);
        all_pairs(&c, n, u);
        for (int i = 0; i < n; i++) {
            /* paper eq. 13; + 0.0 turns -0.0 into 0.0 */
            v_new[i] = c.sig[i] * u[i] + 0.0;
            if (force)
                force[i] = -k_v * (v_ref[i] - v_new[i]);  /* eq. 14 */
        }
        ws->evaluated = c.evaluated;
        goto done;
    }
    /* the grid: cells of side g >= r1, coarser for a sparse crowd (or
     * outliers) so that it stays O(n) */
    double lat_max = R_max * (1.0 + PR) + PA;
    double g = r1 * (1.0 + 1e-9);
    g = g < 1.5 * lat_max ? 1.5 * lat_max : g;
    double max_cells = 4.0 * n + 4096.0;
    if ((span_x / g + 1.0) * (span_y / g + 1.0) > max_cells) {
        double g2 = sqrt(span_x * span_y / max_cells) * 1.01;
        g = g2 > g ? g2 : g;
        if ((span_x / g + 1.0) * (span_y / g + 1.0) > 4.0 * max_cells)
            g = (span_x > span_y ? span_x : span_y) / sqrt(max_cells);
    }
    grid G = {lo_x, lo_y, g, (long)(span_x / g) + 1, (long)(span_y / g) + 1, NULL, ws->order};
    long cells = G.cx * G.cy;
    if ((rc = reserve_cells(ws, cells)) != LVCA_OK)
        goto done;
    G.first = ws->first;
    int *cell_of = ws->cell_of, *first = G.first, *order = G.order;
    memset(first, 0, (size_t)(cells + 1) * sizeof(int));
    for (int i = 0; i < n; i++) {
        long qx = (long)((x[i] - lo_x) / g), qy = (long)((y[i] - lo_y) / g);
        qx = qx < G.cx ? qx : G.cx - 1;
        qy = qy < G.cy ? qy : G.cy - 1;
        cell_of[i] = (int)(qy * G.cx + qx);
        first[cell_of[i] + 1]++;
    }
    for (long k = 0; k < cells; k++)
        first[k + 1] += first[k];
    for (int i = 0; i < n; i++)  /* counting sort; first[k] ends as the start of k + 1 */
        order[first[cell_of[i]]++] = i;
    for (long k = cells; k > 0; k--)
        first[k] = first[k - 1];
    first[0] = 0;
    /* the inputs in slot order, so that neighbours are neighbours in memory */
    double *in = ws->robots + (size_t)R_INPUTS * m;
    double *sx = in, *sy = in + m, *sth = in + 2 * m, *sv = in + 3 * m, *svr = in + 4 * m;
    double *sr = in + 5 * m, *svm = in + 6 * m;
    for (int s = 0; s < n; s++) {
        int i = order[s];
        sx[s] = x[i];
        sy[s] = y[i];
        sth[s] = theta[i];
        sv[s] = v[i];
        svr[s] = v_ref[i];
        sr[s] = radius[i];
        svm[s] = v_max[i];
    }
    prepare(&c, ws, n, sx, sy, sth, sv, svr, sr, svm, tau);
    near_pairs(&c, &G, r1, u, cell_of, ws->masks);  /* cell_of is free now */
    far_in_in(&c, &G, n, r1, R_max, sp_max, sqrt(span_x * span_x + span_y * span_y) + R_max, u,
              ws->masks);
    for (int s = 0; s < n; s++) {
        int i = order[s];
        v_new[i] = c.sig[s] * u[s] + 0.0;
        if (force)
            force[i] = -k_v * (v_ref[i] - v_new[i]);
    }
    ws->evaluated = c.evaluated;
done:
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
