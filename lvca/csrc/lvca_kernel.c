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
 *
 * The screening, which only decides which pairs are evaluated, runs two or
 * four candidates at a time (SSE2 or AVX2; one elsewhere); its tests are
 * necessary conditions with margins, so how it rounds cannot change a
 * result. A pair it lets through then has its situation found by the pair
 * code's own in_cone tests (may_bind), and only the task that situation
 * gives is evaluated: in ray mode the adapter's line entry alone
 * (lower_ray). The bounds themselves are scalar code.
 */
#ifndef LVCA_LANES_PASS  /* the kernel (the screening's lanes: at the end) */

#include "lvca_kernel.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define INF INFINITY

/* for the screening in the innermost loops */
#if defined(__GNUC__)
#define LVCA_INLINE static inline __attribute__((always_inline))
#else
#define LVCA_INLINE static inline
#endif

/* -------------------------------------------------------------------- */
/* lanes of the screening                                                */
/* -------------------------------------------------------------------- */

/* The screening, screen() and strip(), runs LANES candidates at a time.
 * Its two functions are written once, in the section "the screening's
 * lanes" at the end of this file, and the file includes itself to compile
 * them twice: "narrow", for SSE2 (two lanes; one lane without GCC or Clang
 * or without SSE2), and "wide", on x86-64 with GCC or Clang, for AVX2
 * (four lanes), which lvca_solve uses when the CPU has it. Their tests are
 * the same necessary conditions with margins, so both give the same
 * v_new, bit for bit. */
#if defined(__GNUC__) && defined(__x86_64__) && !defined(LVCA_SCALAR_SCREENING)
#define LVCA_WIDE 1
#include <immintrin.h>
#else
#define LVCA_WIDE 0
#endif
#define LVCA_MAX_LANES 4

/* Per-robot buffers are padded by PAD >= LVCA_MAX_LANES entries, so that a screening
 * load may run past the last robot (the lanes beyond are masked off). */
#define PAD 8

struct lvca_workspace {
    int n_alloc;       /* robots the per-robot buffers hold */
    int fixed;         /* in a caller's buffer (lvca_workspace_init): never reallocated */
    int narrow;        /* lvca_workspace_limit_lanes: no wide screening */
    long cells_alloc;  /* ints in first */
    double *robots;    /* LVCA_NROBOT arrays of n_alloc + PAD doubles */
    int *cell_of;      /* grid cell of each robot, then the screening's candidates */
    int *order;        /* robots sorted by cell (stable) */
    int *masks;        /* the screening's task masks, and the far walk's candidates */
    int *first;        /* first slot of each cell in order, plus one end slot */
    long long evaluated; /* pairs evaluated by the last lvca_solve */
};

/* per-robot arrays held in ws->robots */
enum { R_HX, R_HY, R_VX, R_VY, R_WW, R_SPEED, R_SV, R_SIG, R_CAP, R_BX, R_BY, R_NB, R_NA, R_U,
       R_INPUTS, LVCA_NROBOT = R_INPUTS + 7 };  /* R_INPUTS: 7 inputs in grid order */

/* Up to this many robots, every pair is visited (cheaper than a grid). */
#define ALL_PAIRS_MAX_N 48

/* LVCA_WORKSPACE_BYTES (lvca_kernel.h) counts on these numbers. */
typedef char check_workspace_bytes[(8 * LVCA_NROBOT + 4 * 3 == 180 && PAD == 8 && LVCA_MAX_LANES <= PAD
                                    && sizeof(struct lvca_workspace) <= 128
                                    && LVCA_MAX_CELLS(ALL_PAIRS_MAX_N) == 0
                                    && LVCA_MAX_CELLS(ALL_PAIRS_MAX_N + 1) > 0) ? 1 : -1];

/* What the pair code reads: the inputs and the per-robot quantities, all
 * padded by PAD entries. */
typedef struct {
    const double *x, *y, *r;
    const double *hx, *hy, *vx, *vy, *ww, *speed, *sv, *sig, *cap, *bx, *by, *nb, *na;
    double tau;
    double slack;  /* pruning margin per metre of |p| (m/s) */
    int wide;      /* screen on the wide lanes (AVX2) */
    int moderate;  /* no input near overflow: the screening's sums stay finite */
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
    double t = wp / ww;  /* used only where wp > 0 (no branch: it is unpredictable) */
    double ex = t * wx - px;
    double ey = t * wy - py;
    return (wp > 0.0) & (ex * ex + ey * ey <= R2);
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
    /* both legs computed, and chosen without branches (they are
     * unpredictable); a quotient is used only where its test holds */
    /* left leg: the inside is clockwise of it (det_l < 0) */
    double sl = (ax * lly - ay * llx) / det_l;
    double kl = cab / det_l;
    /* at the apex both legs meet: the line must head inside the other too */
    int ok_l = (det_l < 0.0) & (sl >= mtol) & (kl >= kmin) & ((kl > 0.0) | (det_r >= 0.0));
    /* right leg: the inside is counter-clockwise of it (det_r > 0) */
    double sr = (ax * rly - ay * rlx) / det_r;
    double kr = cab / det_r;
    int ok_r = (det_r > 0.0) & (sr >= mtol) & (kr >= kmin) & ((kr > 0.0) | (det_l <= 0.0));
    double s_left = ok_l ? pos(sl) : INF, s_right = ok_r ? pos(sr) : INF;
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

double lvca_line_entry(double ax, double ay, double bx, double by, double px, double py,
                       double R, double tau, double tol)
{
    return line_entry(ax, ay, bx, by, px, py, R, R * R, px * px + py * py, tau, tol);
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

#if defined(__GLIBC__) && !defined(LVCA_NO_SINCOS)
/* glibc's sincos runs the code of its cos and sin, sharing the argument
 * reduction: the same bits in less time (glibc 2.36: checked on 2e8
 * arguments, huge ones included; and the reference takes its headings from
 * here too). Declared here: -std=c99 hides it. */
extern void sincos(double x, double *sin_x, double *cos_x);
#define LVCA_SINCOS 1
#endif

/* The heading vector of theta: the one libm call site of the kernel (the
 * solver calls it through prepare(), the reference through lvca_headings). */
static void heading(double theta, double *hx, double *hy)
{
#ifdef LVCA_SINCOS
    sincos(theta, hy, hx);
#else
    *hx = cos(theta);
    *hy = sin(theta);
#endif
}

void lvca_headings(int n, const double *theta, double *hx, double *hy)
{
    for (int i = 0; i < n; i++)
        heading(theta[i], hx + i, hy + i);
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


/* -------------------------------------------------------------------- */
/* workspace                                                             */
/* -------------------------------------------------------------------- */

/* doubles (or ints) per per-robot array of a workspace for n_alloc robots */
static size_t stride(int n_alloc) { return (size_t)n_alloc + PAD; }

lvca_workspace *lvca_workspace_new(void) { return calloc(1, sizeof(lvca_workspace)); }

size_t lvca_workspace_size(int n)
{
    return n < 0 ? 0 : (size_t)LVCA_WORKSPACE_BYTES((size_t)n);
}

lvca_workspace *lvca_workspace_init(void *buffer, size_t size, int n)
{
    if (!buffer || n < 0 || size < lvca_workspace_size(n))
        return NULL;
    /* 16 of the 256 bytes of LVCA_WORKSPACE_BYTES' header align it, 128 hold it */
    char *base = (char *)buffer + ((16 - (uintptr_t)buffer % 16) % 16);
    lvca_workspace *ws = (lvca_workspace *)(void *)base;
    size_t m = stride(n);
    memset(ws, 0, sizeof *ws);
    ws->fixed = 1;
    ws->n_alloc = n;
    ws->cells_alloc = LVCA_MAX_CELLS(n) + 1;
    base += 128;
    ws->robots = (double *)(void *)base;
    base += m * LVCA_NROBOT * sizeof(double);
    ws->cell_of = (int *)(void *)base;
    ws->order = ws->cell_of + m;
    ws->masks = ws->order + m;
    ws->first = ws->masks + m;
    return ws;
}

long long lvca_workspace_evaluated(const lvca_workspace *ws) { return ws->evaluated; }

void lvca_workspace_limit_lanes(lvca_workspace *ws, int lanes) { ws->narrow = lanes > 0 && lanes < 4; }

void lvca_workspace_free(lvca_workspace *ws)
{
    if (!ws || ws->fixed)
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
    if (n <= ws->n_alloc && ws->robots)  /* a fresh workspace has none, even for n = 0 */
        return LVCA_OK;
    if (ws->fixed)
        return LVCA_ERR_NOMEM;
    int n_alloc = n < 64 ? 64 : n;
    size_t m = stride(n_alloc);
    double *robots = malloc(m * LVCA_NROBOT * sizeof(double));
    int *cell_of = malloc(m * sizeof(int));
    int *order = malloc(m * sizeof(int));
    int *masks = malloc(m * sizeof(int));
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
    ws->n_alloc = n_alloc;
    return LVCA_OK;
}

static int reserve_cells(lvca_workspace *ws, long cells)
{
    if (cells + 1 <= ws->cells_alloc)
        return LVCA_OK;
    if (ws->fixed)
        return LVCA_ERR_NOMEM;
    int *first = malloc((size_t)(cells + 1) * sizeof(int));
    if (!first)
        return LVCA_ERR_NOMEM;
    free(ws->first);
    ws->first = first;
    ws->cells_alloc = cells + 1;
    return LVCA_OK;
}

/* A bound on the magnitudes for which the screening needs no test of
 * finiteness (prepare(): c->moderate). */
#define MODERATE 1e40

static double speed_or_radius(double v, double r)
{
    double a = fabs(v);
    return a >= r ? a : r;
}

/* The robots into ws, robot order[s] (s when order is NULL) at slot s: x,
 * y and radius, and the per-robot quantities of reference.robots(); u =
 * cap; the padding that the screening loads zeroed. */
static void prepare(ctx *c, lvca_workspace *ws, int n, const int *order, const double *x_in,
                    const double *y_in, const double *theta, const double *v_in, const double *v_ref,
                    const double *radius, const double *v_max, double tau)
{
    double *b = ws->robots;
    size_t m = stride(ws->n_alloc);
    double *x = b + R_INPUTS * m, *y = x + m, *r = x + 5 * m;  /* the other input slots are unused */
    double *hx = b + R_HX * m, *hy = b + R_HY * m, *vx = b + R_VX * m, *vy = b + R_VY * m;
    double *ww = b + R_WW * m, *speed = b + R_SPEED * m, *sv = b + R_SV * m;
    double *sig = b + R_SIG * m, *cap = b + R_CAP * m, *bx = b + R_BX * m, *by = b + R_BY * m;
    double *nb = b + R_NB * m, *na = b + R_NA * m, *u = b + R_U * m;
    double na_max = 0.0, cap_max = 0.0, mag = 0.0;
    for (int s = 0; s < n; s++) {
        int i = order ? order[s] : s;
        x[s] = x_in[i];
        y[s] = y_in[i];
        r[s] = radius[i];
        hx[s] = theta[i];  /* theta in slot order, turned into the heading below */
    }
    for (int s = 0; s < n; s++)  /* apart: the calls would split the loop below */
        heading(hx[s], hx + s, hy + s);
    for (int s = 0; s < n; s++) {
        int i = order ? order[s] : s;
        double v = v_in[i];
        double ax = fabs(x[s]), ay = fabs(y[s]), axy = ax >= ay ? ax : ay;
        double sr = speed_or_radius(v, r[s]);
        mag = axy > mag ? axy : mag;
        mag = sr > mag ? sr : mag;
        vx[s] = v * hx[s];
        vy[s] = v * hy[s];
        ww[s] = vx[s] * vx[s] + vy[s] * vy[s];
        speed[s] = fabs(v);
        sv[s] = sign(v);
        sig[s] = sign(v_ref[i]);
        double a = fabs(v_ref[i]);
        cap[s] = a <= v_max[i] ? a : v_max[i];
        bx[s] = sig[s] * hx[s];
        by[s] = sig[s] * hy[s];
        nb[s] = fabs(bx[s]) + fabs(by[s]);
        na[s] = fabs(vx[s]) + fabs(vy[s]);
        u[s] = cap[s];
        if (na[s] > na_max)
            na_max = na[s];
        if (cap[s] > cap_max)
            cap_max = cap[s];
    }
    for (int k = 0; k < PAD; k++)  /* the padding the screening loads */
        x[n + k] = y[n + k] = r[n + k] = vx[n + k] = vy[n + k] = ww[n + k] = bx[n + k] = by[n + k]
            = u[n + k] = 0.0;
    c->x = x;
    c->y = y;
    c->r = r;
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
    /* every coordinate, radius, speed, cap and a finite tau below MODERATE:
     * the screening's products (of up to six such factors) stay finite */
    c->moderate = mag <= MODERATE && cap_max <= MODERATE && (tau == INF || tau <= MODERATE);
    c->evaluated = 0;
#if LVCA_WIDE
    c->wide = !ws->narrow && __builtin_cpu_supports("avx2");
#else
    c->wide = 0;
#endif
}

/* -------------------------------------------------------------------- */
/* pruning (docs/method.md, "Pruning"): which pairs can bind             */
/* -------------------------------------------------------------------- */

/* The tasks of a pair that the screening lets through (0: none). */
enum { MAY_KEEP = 1, MAY_RAY_A = 2, MAY_RAY_B = 4, MAY_SHARED = 8 };


/* screen_narrow, strip_narrow and (LVCA_WIDE) screen_wide, strip_wide */
#define LVCA_LANES_PASS 1
#include "lvca_kernel.c"
#undef LVCA_LANES_PASS
#if LVCA_WIDE
#define LVCA_LANES_PASS 2
#include "lvca_kernel.c"
#undef LVCA_LANES_PASS
#endif

/* screen() on the widest lanes the call may use (c->wide) */
static int screen(const ctx *c, int a, const int *runs, int nruns, double within,
                  const double *u, int *keep, int *masks, int kept)
{
#if LVCA_WIDE
    if (c->wide)
        return screen_wide(c, a, runs, nruns, within, u, keep, masks, kept);
#endif
    return screen_narrow(c, a, runs, nruns, within, u, keep, masks, kept);
}

/* strip() on the widest lanes the call may use (c->wide) */
static int strip(const ctx *c, int i, const int *runs, int nruns, double sx, double sy,
                 double t_lo, double t_hi, double lat, int *cand)
{
#if LVCA_WIDE
    if (c->wide)
        return strip_wide(c, i, runs, nruns, sx, sy, t_lo, t_hi, lat, cand);
#endif
    return strip_narrow(c, i, runs, nruns, sx, sy, t_lo, t_hi, lat, cand);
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

/* What evaluate() does with a screened pair (a, b). */
enum { TASK_NONE, TASK_PAIR, TASK_RAY_A, TASK_RAY_B };

/* The rest of the tests, for the tasks screen() left (mask): the
 * situation, as pair_bounds finds it, then the one task it has: the shared
 * bounds, (t_c / tau) |v| >= gap |v| / ((|v_a| + |v_b|) tau) against the
 * running bounds, or the cone of the adapter's ray. TASK_PAIR: evaluate the
 * pair in full (lower()); TASK_RAY_A (B): only a's (b's) ray bound can
 * lower a running bound; TASK_NONE: nothing can. a_first: a has the lower
 * index in the caller's numbering (the out-out tie). */
static int may_bind(const ctx *c, int a, int b, int mask, int a_first, const double *u)
{
    if (mask & MAY_KEEP)
        return TASK_PAIR;
    double px = c->x[b] - c->x[a], py = c->y[b] - c->y[a];
    double R = c->r[a] + c->r[b], R2 = R * R, d2 = px * px + py * py;
    /* d2 > R2 here (no MAY_KEEP): pair_bounds' in_cone tests, bit for bit */
    int in_a = in_cone(c->vx[a], c->vy[a], px, py, R2, c->ww[a], c->vx[a] * px + c->vy[a] * py);
    int in_b = in_cone(c->vx[b], c->vy[b], -px, -py, R2, c->ww[b], c->vx[b] * -px + c->vy[b] * -py);
    if (in_a && in_b) {  /* in-in: the shared bounds only */
        if (!(mask & MAY_SHARED))
            return TASK_NONE;
        double d = sqrt(d2);
        double gap = (d - R) - LVCA_PRUNE_REL * d;
        return shared_may_bind(c, a, b, gap, u) || shared_may_bind(c, b, a, gap, u) ? TASK_PAIR
                                                                                   : TASK_NONE;
    }
    /* ray mode: one robot adapts (pair_bounds' rule; on equal speeds the
     * robot of the lower index is the obstacle) */
    int a_adapts = in_a || (!in_b && (a_first ? c->speed[a] < c->speed[b] : !(c->speed[b] < c->speed[a])));
    if (!(mask & (a_adapts ? MAY_RAY_A : MAY_RAY_B)) || c->sig[a_adapts ? a : b] == 0.0)
        return TASK_NONE;
    double L = sqrt(d2 - R2);
    if (a_adapts)  /* the ray of a: q = p, from -v_b along b_a */
        return ray_meets_cone(-(c->vx[b] * px + c->vy[b] * py), -(px * c->vy[b] - py * c->vx[b]),
                              c->bx[a] * px + c->by[a] * py, px * c->by[a] - py * c->bx[a], u[a], R, L,
                              d2, c->slack)
                   ? TASK_RAY_A
                   : TASK_NONE;
    /* the ray of b: q = -p, from -v_a along b_b */
    return ray_meets_cone(c->vx[a] * px + c->vy[a] * py, px * c->vy[a] - py * c->vx[a],
                          -(c->bx[b] * px + c->by[b] * py), -(px * c->by[b] - py * c->bx[b]), u[b], R, L,
                          d2, c->slack)
               ? TASK_RAY_B
               : TASK_NONE;
}

/* Lowers u[I] and u[J] by the bounds of pair (I, J): pair_bounds' own, so
 * that the result is the unpruned one. I must be the robot of the lower
 * index in the caller's numbering (the out-out tie rule). */
static void lower(ctx *c, int I, int J, double *u)
{
    double uI, uJ;
    c->evaluated++;
    pair_bounds(c, I, J, MODE_ALL, &uI, &uJ);
    /* a NaN bound (overflowed inputs) is no bound, as numpy's fmin (and
     * without branches: minsd) */
    u[I] = uI < u[I] ? uI : u[I];
    u[J] = uJ < u[J] ? uJ : u[J];
}

/* Lowers u[A] by the ray-mode bound of adapter A against obstacle O:
 * pair_bounds' own line_entry call, with p from A to O (its px, or -px),
 * R = r_A + r_O and d2 the same, bit for bit. */
static void lower_ray(ctx *c, int A, int O, double *u)
{
    c->evaluated++;
    double px = c->x[O] - c->x[A], py = c->y[O] - c->y[A];
    double R = c->r[A] + c->r[O];
    double tol = LVCA_TOL * (c->nb[A] + c->na[O]);
    double uA = line_entry(-c->vx[O], -c->vy[O], c->bx[A], c->by[A], px, py, R, R * R,
                           px * px + py * py, c->tau, tol);
    u[A] = uA < u[A] ? uA : u[A];
}

/* Evaluates robot a's screened candidates (keep, masks: kept of them) that
 * may_bind lets through. orig: the caller's index of each slot, whose
 * order decides the out-out tie (NULL when slots are the caller's). */
static void evaluate(ctx *c, int a, const int *keep, const int *masks, int kept,
                     const int *orig, double *u)
{
    for (int s = 0; s < kept; s++) {
        int b = keep[s];
        int first = !orig || orig[a] < orig[b];  /* random in slot order: no branch */
        switch (may_bind(c, a, b, masks[s], first, u)) {
        case TASK_PAIR:
            lower(c, first ? a : b, first ? b : a, u);
            break;
        case TASK_RAY_A:
            lower_ray(c, a, b, u);
            break;
        case TASK_RAY_B:
            lower_ray(c, b, a, u);
            break;
        default:
            break;
        }
    }
}

static void all_pairs(ctx *c, int n, double *u, int *keep, int *masks)
{
    for (int a = 0; a + 1 < n; a++) {
        int run[2] = {a + 1, n};
        evaluate(c, a, keep, masks, screen(c, a, run, 1, INF, u, keep, masks, 0), NULL, u);
    }
}

/* -------------------------------------------------------------------- */
/* the neighbour search                                                  */
/* -------------------------------------------------------------------- */

/* Cells have a side of about r1 / GRID_SUB (coarser for a sparse crowd):
 * the runs of cells a robot visits then hug its disc of radius r1 (2 beat
 * 3 and 4 on the benchmark: fewer, longer runs). */
#define GRID_SUB 2
/* runs of slots screened at once (the own row and the GRID_SUB + 1 rows
 * above; rows of a far in-in walk) */
#define MAX_RUNS 6

/* The uniform grid: robots sorted by cell (stable), cells of side g. */
typedef struct {
    double lo_x, lo_y, g, inv_g;
    long cx, cy;
    int *first;  /* first slot of each cell, and the end */
    int *order;  /* robot of each slot */
} grid;

/* The cell column (row) of coordinate t (lo: the crowd's lowest x, or y),
 * clamped to [0, count - 1]: the ends of runs of cells, which callers
 * widen by their own rounding margins. */
static long cell_at(double t, double lo, double inv_g, long count)
{
    double f = (t - lo) * inv_g;  /* truncating a positive f is its floor */
    return !(f > 0.0) ? 0 : (f < (double)count ? (long)f : count - 1);
}

/* Stage 1: every pair within r1 (beyond it no ray-mode or overlap bound
 * can bind), each once. Robot a, in cell (qx, qy), pairs with the rest of
 * its cell and the cells to its right in its row, and with the rows above,
 * each row over the columns that come within r1 of a (plus a margin for
 * rounding): runs of consecutive slots, screened by screen(), then
 * evaluated. Robots are numbered by slot here; orig gives the caller's
 * index, whose order decides the out-out tie. */
static void near_pairs(ctx *c, const grid *G, double r1, double *u, int *keep, int *masks)
{
    const int *first = G->first, *orig = G->order;
    const long cx = G->cx, cy = G->cy;
    const double g = G->g, r1sq = r1 * r1;
    for (long qy = 0; qy < cy; qy++)
        for (long qx = 0; qx < cx; qx++) {
            long k = qy * cx + qx;
            for (int a = first[k]; a < first[k + 1]; a++) {
                double xa = c->x[a], ya = c->y[a];
                double eps = 1e-9 * (g + r1 + fabs(xa - G->lo_x) + fabs(ya - G->lo_y));
                long right = cell_at(xa + r1 + eps, G->lo_x, G->inv_g, cx);
                right = right > qx ? right : qx;
                int runs[2 * MAX_RUNS] = {a + 1, first[qy * cx + right + 1]}, nruns = 1, kept = 0;
                for (long ny = qy + 1; ny < cy; ny++) {
                    double dy = G->lo_y + (double)ny * g - ya - eps;  /* to the row's lower edge */
                    if (dy > r1)
                        break;
                    double w = (dy > 0.0 ? sqrt(r1sq - dy * dy) : r1) + eps;
                    long c0 = cell_at(xa - w, G->lo_x, G->inv_g, cx);
                    long c1 = cell_at(xa + w, G->lo_x, G->inv_g, cx);
                    if (nruns == MAX_RUNS) {  /* only on coarse grids */
                        kept = screen(c, a, runs, nruns, r1sq, u, keep, masks, kept);
                        nruns = 0;
                    }
                    runs[2 * nruns] = first[ny * cx + c0];
                    runs[2 * nruns++ + 1] = first[ny * cx + c1 + 1];
                }
                kept = screen(c, a, runs, nruns, r1sq, u, keep, masks, kept);
                evaluate(c, a, keep, masks, kept, orig, u);
            }
        }
}


/* Lowers u[i] by the shared bounds of the strip's robots (cand, found of
 * them) that may bind. */
static void far_partners(ctx *c, int i, const int *cand, int found, double *u)
{
    for (int s = 0; s < found; s++) {
        int j = cand[s];
        double dx = c->x[j] - c->x[i], dy = c->y[j] - c->y[i];
        double d = sqrt(dx * dx + dy * dy), R = c->r[i] + c->r[j];
        if (!shared_may_bind(c, i, j, (d - R) - LVCA_PRUNE_REL * d, u))
            continue;
        double ui, unused;
        c->evaluated++;
        pair_bounds(c, i, j, MODE_SHARED, &ui, &unused);
        u[i] = ui < u[i] ? ui : u[i];
    }
}

/* Stage 2: far in-in partners. v_i in VO^inf puts p_j within R of i's ray
 * p_i + t s_i (s_i = sign(v_i) h_i), and binding needs a gap below
 * tau u_i (|v_i| + max |v_j|) / |v_i|, since t_c >= gap / |w0|. The ray is
 * walked from t0 (closer partners were in stage 1) to that reach, row of
 * cells by row: the columns where the strip of half-width lat_max crosses
 * a row (plus a margin for rounding) hold every robot of the strip there.
 * cand: room for n + LVCA_MAX_LANES ints. */
static void far_in_in(ctx *c, const grid *G, int n, double r1, double R_max, double sp_max,
                      double diag, double *u, int *cand)
{
    const double PR = LVCA_PRUNE_REL, PA = LVCA_PRUNE_ABS, tau = c->tau, g = G->g;
    const int *first = G->first;
    const long cx = G->cx, cy = G->cy;
    double lat_max = R_max * (1.0 + PR) + PA;
    double t0sq = (r1 * (1.0 - PR)) * (r1 * (1.0 - PR)) - R_max * R_max;
    double t0 = sqrt(t0sq > 0.0 ? t0sq : 0.0) - PA;
    /* a partner at along < t0 and within lat_max of the ray is within r1,
     * so stage 1 had it: checked here with a margin that dwarfs rounding
     * (else the walk starts lat_max earlier) */
    double ta = t0 * t0 + lat_max * lat_max <= r1 * r1 * (1.0 - 1e-9) ? t0 : t0 - lat_max;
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
        double eps = 1e-9 * (g + reach + fabs(xi - G->lo_x) + fabs(yi - G->lo_y));
        /* the strip's half-extent across the ray, in x and in y */
        double ex = lat_max * fabs(sy) + eps, ey = lat_max * fabs(sx) + eps;
        double y_a = yi + ta * sy, y_b = yi + reach * sy;
        long row0 = cell_at((y_a < y_b ? y_a : y_b) - ey, G->lo_y, G->inv_g, cy);
        long row1 = cell_at((y_a < y_b ? y_b : y_a) + ey, G->lo_y, G->inv_g, cy);
        int runs[2 * MAX_RUNS], nruns = 0;
        for (long ny = row0; ny <= row1; ny++) {
            /* the piece of the centre line whose strip meets this row */
            double t_lo = ta, t_hi = reach;
            if (sy != 0.0) {
                double y0 = G->lo_y + (double)ny * g - ey - yi, y1 = y0 + g + 2.0 * ey;
                double tA = (sy > 0.0 ? y0 : y1) / sy, tB = (sy > 0.0 ? y1 : y0) / sy;
                t_lo = tA > t_lo ? tA : t_lo;
                t_hi = tB < t_hi ? tB : t_hi;
                if (!(t_lo <= t_hi))
                    continue;
            }
            double x_a = xi + t_lo * sx, x_b = xi + t_hi * sx;
            long c0 = cell_at((x_a < x_b ? x_a : x_b) - ex, G->lo_x, G->inv_g, cx);
            long c1 = cell_at((x_a < x_b ? x_b : x_a) + ex, G->lo_x, G->inv_g, cx);
            runs[2 * nruns] = first[ny * cx + c0];
            runs[2 * nruns++ + 1] = first[ny * cx + c1 + 1];
            if (nruns == MAX_RUNS) {
                far_partners(c, i, cand, strip(c, i, runs, nruns, sx, sy, ta, reach, lat_max, cand), u);
                nruns = 0;
            }
        }
        if (nruns)
            far_partners(c, i, cand, strip(c, i, runs, nruns, sx, sy, ta, reach, lat_max, cand), u);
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
    /* the inputs checked (as lvca_find_bad_input, without its branches: t - t
     * is 0 exactly for a finite t), and in the same pass the extent of the
     * crowd, for r1 with |v h|_1 <= sqrt(2) |v| for the largest |v_x| + |v_y|
     * (a larger r1 is only slower) */
    int index, bad = !(tau > 0.0) | (n < 0);
    double sp_max = 0.0, r_max = 0.0, cap_max = 0.0;
    double lo_x = n > 0 ? x[0] : 0.0, hi_x = lo_x, lo_y = n > 0 ? y[0] : 0.0, hi_y = lo_y;
    for (int i = 0; i < n; i++) {
        double f = (x[i] - x[i]) + (y[i] - y[i]) + (theta[i] - theta[i]) + (v[i] - v[i])
                   + (v_ref[i] - v_ref[i]) + (radius[i] - radius[i]) + (v_max[i] - v_max[i]);
        bad |= !(f == 0.0) | !(radius[i] > 0.0) | !(v_max[i] >= 0.0);
        double s = fabs(v[i]), a = fabs(v_ref[i]), cap = a <= v_max[i] ? a : v_max[i];
        sp_max = s > sp_max ? s : sp_max;
        r_max = radius[i] > r_max ? radius[i] : r_max;
        cap_max = cap > cap_max ? cap : cap_max;
        lo_x = x[i] < lo_x ? x[i] : lo_x;
        hi_x = x[i] > hi_x ? x[i] : hi_x;
        lo_y = y[i] < lo_y ? y[i] : lo_y;
        hi_y = y[i] > hi_y ? y[i] : hi_y;
    }
    if (bad && lvca_find_bad_input(n, x, y, theta, v, v_ref, radius, n, v_max, n, tau, &index)
                   != LVCA_FIELD_NONE)
        return LVCA_ERR_INPUT;
    lvca_workspace *own = NULL;
    if (!ws && !(ws = own = lvca_workspace_new()))
        return LVCA_ERR_NOMEM;
    int rc = reserve_robots(ws, n);
    if (rc != LVCA_OK)
        goto done;
    double R_max = 2.0 * r_max;
    double r1 = (R_max + (cap_max + sp_max) * tau) * (1.0 + PR) + PA
                + tau * PR * (1.4142135623730951 * sp_max * (1.0 + 1e-12) + 2.0);
    double span_x = hi_x - lo_x, span_y = hi_y - lo_y;
    size_t m = stride(ws->n_alloc);
    double *u = ws->robots + (size_t)R_U * m;
    const int *order = NULL;
    ctx c;
    if (n <= ALL_PAIRS_MAX_N || !isfinite(r1) || !isfinite(span_x) || !isfinite(span_y)
        || r1 >= span_x + span_y) {
        prepare(&c, ws, n, NULL, x, y, theta, v, v_ref, radius, v_max, tau);
        all_pairs(&c, n, u, ws->cell_of, ws->masks);
    } else {
        /* the grid: cells of side r1 / GRID_SUB, coarser for a sparse
         * crowd (or outliers), so that there are at most LVCA_MAX_CELLS */
        double g = r1 / GRID_SUB * (1.0 + 1e-9), max_cells = (double)LVCA_MAX_CELLS(n);
        if ((floor(span_x / g) + 1.0) * (floor(span_y / g) + 1.0) > max_cells) {
            double g2 = sqrt(span_x * span_y / max_cells) * 1.01;
            g = g2 > g ? g2 : g;
            while ((floor(span_x / g) + 1.0) * (floor(span_y / g) + 1.0) > max_cells)
                g *= 1.25;  /* an elongated crowd */
        }
        grid G = {lo_x, lo_y, g, 1.0 / g, (long)(span_x / g) + 1, (long)(span_y / g) + 1, NULL,
                  ws->order};
        long cells = G.cx * G.cy;
        if ((rc = reserve_cells(ws, cells)) != LVCA_OK)
            goto done;
        G.first = ws->first;
        int *cell_of = ws->cell_of, *first = G.first, *slot_of = G.order;
        memset(first, 0, (size_t)(cells + 1) * sizeof(int));
        for (int i = 0; i < n; i++) {
            long qx = (long)((x[i] - lo_x) * G.inv_g), qy = (long)((y[i] - lo_y) * G.inv_g);  /* as cell_at */
            qx = qx < G.cx ? qx : G.cx - 1;
            qy = qy < G.cy ? qy : G.cy - 1;
            cell_of[i] = (int)(qy * G.cx + qx);
            first[cell_of[i] + 1]++;
        }
        for (long k = 0; k < cells; k++)
            first[k + 1] += first[k];
        for (int i = 0; i < n; i++)  /* counting sort; first[k] ends as the start of k + 1 */
            slot_of[first[cell_of[i]]++] = i;
        for (long k = cells; k > 0; k--)
            first[k] = first[k - 1];
        first[0] = 0;
        /* the inputs in slot order, so that neighbours are neighbours in memory */
        order = G.order;
        prepare(&c, ws, n, order, x, y, theta, v, v_ref, radius, v_max, tau);
        near_pairs(&c, &G, r1, u, cell_of, ws->masks);  /* cell_of is free now */
        far_in_in(&c, &G, n, r1, R_max, sp_max, sqrt(span_x * span_x + span_y * span_y) + R_max, u,
                  ws->masks);
    }
    for (int s = 0; s < n; s++) {
        int i = order ? order[s] : s;
        v_new[i] = c.sig[s] * u[s] + 0.0;  /* paper eq. 13; + 0.0 turns -0.0 into 0.0 */
        if (force)
            force[i] = -k_v * (v_ref[i] - v_new[i]);  /* eq. 14 */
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
        prepare(&c, ws, n, NULL, x, y, theta, v, v_ref, radius, v_max, tau);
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

#else /* LVCA_LANES_PASS */

/* -------------------------------------------------------------------- */
/* the screening's lanes, compiled once per pass (see "lanes" above)     */
/* -------------------------------------------------------------------- */

/* vd: LANES doubles, with + - * (GCC and Clang vectors); vle, vlt, veq:
 * comparisons lane by lane; vbits: bit k set where lane k holds; vpos(a):
 * max(a, 0). */
#if LVCA_LANES_PASS == 2
#define LANES 4
#define LANE_FN(name) name##_wide
#if defined(__clang__)
#define LANE_ATTR __attribute__((target("avx2")))
#else  /* GCC: -O3 here measures 4 % faster in all (AVX2 has no FMA to contract into) */
#define LANE_ATTR __attribute__((target("avx2"), optimize("O3")))
#endif
#define vd __m256d
#define vset(a) _mm256_set1_pd(a)
#define vload(p) _mm256_loadu_pd(p)
#define vle(a, b) _mm256_cmp_pd(a, b, _CMP_LE_OQ)
#define vlt(a, b) _mm256_cmp_pd(a, b, _CMP_LT_OQ)
#define veq(a, b) _mm256_cmp_pd(a, b, _CMP_EQ_OQ)
#define vbits(m) _mm256_movemask_pd(m)
#define vpos(a) _mm256_and_pd(a, _mm256_cmp_pd(_mm256_setzero_pd(), a, _CMP_LT_OQ))
#define vm __m256d
#define vand(a, b) _mm256_and_pd(a, b)
#define vor(a, b) _mm256_or_pd(a, b)
#define vandn(a, b) _mm256_andnot_pd(a, b)
#define vnotfin(a) _mm256_cmp_pd(_mm256_sub_pd(a, a), _mm256_setzero_pd(), _CMP_NEQ_UQ)
#define vmask(k) _mm256_castsi256_pd(_mm256_set1_epi64x(k ? -1 : 0))
#elif defined(__GNUC__) && (LVCA_WIDE || defined(__SSE2__)) && !defined(LVCA_SCALAR_SCREENING)
#include <emmintrin.h>
#define LANES 2
#define LANE_FN(name) name##_narrow
#define LANE_ATTR
#define vd __m128d
#define vset(a) _mm_set1_pd(a)
#define vload(p) _mm_loadu_pd(p)
#define vle(a, b) _mm_cmple_pd(a, b)
#define vlt(a, b) _mm_cmplt_pd(a, b)
#define veq(a, b) _mm_cmpeq_pd(a, b)
#define vbits(m) _mm_movemask_pd(m)
#define vpos(a) _mm_and_pd(a, _mm_cmplt_pd(_mm_setzero_pd(), a))
#define vm __m128d
#define vand(a, b) _mm_and_pd(a, b)
#define vor(a, b) _mm_or_pd(a, b)
#define vandn(a, b) _mm_andnot_pd(a, b)
#define vnotfin(a) _mm_cmpneq_pd(_mm_sub_pd(a, a), _mm_setzero_pd())
#define vmask(k) _mm_castsi128_pd(_mm_set1_epi64x(k ? -1 : 0))
#else
#define LANES 1
#define LANE_FN(name) name##_narrow
#define LANE_ATTR
#define vd double
#define vset(a) (a)
#define vload(p) (*(p))
#define vle(a, b) ((a) <= (b))
#define vlt(a, b) ((a) < (b))
#define veq(a, b) ((a) == (b))
#define vbits(m) (m)
#define vpos(a) ((a) > 0.0 ? (a) : 0.0)
#define vm int
#define vand(a, b) ((a) & (b))
#define vor(a, b) ((a) | (b))
#define vandn(a, b) ((!(a)) & (b))
#define vnotfin(a) (!((a) - (a) == 0.0))
#define vmask(k) ((k) ? 1 : 0)
#endif
/* vm: a mask of LANES lanes; vand, vor, vandn (~a & b) combine masks;
 * vnotfin(a): lanes where a is not finite; vmask(k): all lanes k (0 or 1) */
/* the lanes k < count */
#define VHEAD(count) ((count) >= LANES ? (1 << LANES) - 1 : (1 << (count)) - 1)

/* Which tasks of the pairs (a, b), b in the nruns runs of slots
 * [runs[2 k], runs[2 k + 1]), may lower u[a] or u[b] (the running bounds,
 * m/s)? LANES candidates at a time; those within `within` (m^2) of a with
 * a task left are appended to keep (b) and masks (the tasks) from index
 * kept, and the new count is returned (keep and masks need room for kept
 * plus the runs' slots plus LANES). Every test is a necessary
 * condition of such a bound, with margins (slack, m/s) far above rounding
 * and above the entry tests' TOL slack, and without square roots or
 * divisions, for p = (px, py) from a to b:
 * MAY_KEEP (overlap, or something non-finite: evaluate the pair),
 * MAY_RAY_A / MAY_RAY_B (the ray of a, or of b, meets the half-plane
 * w.q >= |q| (|q| - R) / tau that holds VO^tau, within u_A: with
 * X = tau (a.q + u_A max(b.q, 0)) and R' = R + tau slack, X >= d2 - |q| R',
 * squared; for tau = inf, a.q + u_A max(b.q, 0) >= -slack |q|; this
 * implies the spec's rule gap <= (|v_O| + u_A) tau), and
 * MAY_SHARED (both head toward the other: p within R of each one's ray,
 * where that test is well conditioned). */
static LANE_ATTR int LANE_FN(screen)(const ctx *c, int a, const int *runs, int nruns,
                                     double within, const double *u, int *keep, int *masks,
                                     int kept)
{
    const vd zero = vset(0.0), lim = vset(within), tau = vset(c->tau);
    const vd xa = vset(c->x[a]), ya = vset(c->y[a]), ra = vset(c->r[a]), ua = vset(u[a]);
    const vd vxa = vset(c->vx[a]), vya = vset(c->vy[a]), wwa = vset(c->ww[a]);
    const vd bxa = vset(c->bx[a]), bya = vset(c->by[a]);
    const vd tslack = vset(c->tau * c->slack), slack2 = vset(c->slack * c->slack);
    const vd R2wwa = vset(c->ww[a] * (1.0 + 1e-6));
    const int finite_tau = c->tau != INF, check_all = !c->moderate;
    const vm ua_pos = vmask(u[a] > 0.0), wwa_ok = vmask(c->ww[a] > 1e-250);
    for (int run = 0; run < nruns; run++)
    for (int b = runs[2 * run], hi = runs[2 * run + 1]; b < hi; b += LANES) {
        vd px = vload(c->x + b) - xa, py = vload(c->y + b) - ya;
        vd d2 = px * px + py * py;
        vm near = vle(d2, lim);
        vd R = ra + vload(c->r + b), R2 = R * R;
        vd ub = vload(u + b), vxb = vload(c->vx + b), vyb = vload(c->vy + b);
        vd wwb = vload(c->ww + b);
        vd wpa = vxa * px + vya * py, wpb = -(vxb * px + vyb * py);
        vd bpa = bxa * px + bya * py, bpb = vload(c->bx + b) * px + vload(c->by + b) * py;
        vd rA = wpb + ua * vpos(bpa), rB = wpa + ub * vpos(-bpb);
        vm ray_a, ray_b;
        vd all = zero;
        if (finite_tau) {
            vd Rs = R + tslack, Rs2d2 = Rs * Rs * d2 * vset(1.0 + 1e-9);
            vd ea = d2 - tau * rA, eb = d2 - tau * rB;
            ray_a = vor(vle(ea, zero), vle(ea * ea, Rs2d2));
            ray_b = vor(vle(eb, zero), vle(eb * eb, Rs2d2));
            if (check_all)
                all = ea * ea + eb * eb + Rs2d2;
        } else {  /* the half-plane through the apex, w.q >= -slack |q| */
            vd s2d2 = slack2 * d2 * vset(1.0 + 1e-9);
            ray_a = vor(vle(zero, rA), vle(rA * rA, s2d2));
            ray_b = vor(vle(zero, rB), vle(rB * rB, s2d2));
            if (check_all)
                all = rA * rA + rB * rB + s2d2;
        }
        ray_a = vand(ray_a, ua_pos);
        ray_b = vand(ray_b, vlt(zero, ub));
        vd cra = px * vya - py * vxa, crb = px * vyb - py * vxb;
        vd cra2 = cra * cra, crb2 = crb * crb;
        vm tight = vand(vand(vlt(d2, vset(1e6) * R2), wwa_ok), vlt(vset(1e-250), wwb));
        vm cross = vand(vle(cra2, R2 * R2wwa), vle(crb2, R2 * wwb * vset(1.0 + 1e-6)));
        /* toward: both w.p > 0, and (where tight) both crosses within R */
        vm toward = vandn(vandn(cross, tight), vand(vlt(zero, wpa), vlt(zero, wpb)));
        vm keep_pair = vle(d2, R2);
        if (check_all)  /* something not finite (inputs near overflow): evaluate the pair */
            keep_pair = vor(keep_pair, vnotfin(all + cra2 + crb2 + R2 * (wwa + wwb)));
        int in = vbits(vand(vor(vor(keep_pair, ray_a), vor(ray_b, toward)), near)) & VHEAD(hi - b);
        if (!in)
            continue;
        int kp = vbits(keep_pair), ka = vbits(ray_a), kb = vbits(ray_b), kt = vbits(toward);
        for (int k = 0; k < LANES; k++) {  /* without branches: lanes are unpredictable */
            keep[kept] = b + k;
            masks[kept] = (kp >> k & 1) * MAY_KEEP | (ka >> k & 1) * MAY_RAY_A
                          | (kb >> k & 1) * MAY_RAY_B | (kt >> k & 1) * MAY_SHARED;
            kept += in >> k & 1;
        }
    }
    return kept;
}

/* The robots j of the runs of slots (as screen's) in robot i's strip: at
 * along in [t_lo, t_hi] on the ray p_i + t s, within lat of it, j != i,
 * and heading toward i (p_i within R of j's ray, where that test is well
 * conditioned). Into cand (room for the runs' slots plus LANES); returns
 * their count. */
static LANE_ATTR int LANE_FN(strip)(const ctx *c, int i, const int *runs, int nruns, double sx,
                                    double sy, double t_lo, double t_hi, double lat, int *cand)
{
    const vd zero = vset(0.0), xi = vset(c->x[i]), yi = vset(c->y[i]), ri = vset(c->r[i]);
    const vd Sx = vset(sx), Sy = vset(sy), T0 = vset(t_lo), T1 = vset(t_hi);
    const vd L = vset(lat), mL = vset(-lat);
    int found = 0;
    for (int run = 0; run < nruns; run++)
    for (int j = runs[2 * run], hi = runs[2 * run + 1]; j < hi; j += LANES) {
        vd dx = vload(c->x + j) - xi, dy = vload(c->y + j) - yi;
        vd along = dx * Sx + dy * Sy, lateral = Sx * dy - Sy * dx;
        vd vxj = vload(c->vx + j), vyj = vload(c->vy + j), wwj = vload(c->ww + j);
        vd R = ri + vload(c->r + j), R2 = R * R, d2 = dx * dx + dy * dy;
        vd wpj = -(vxj * dx + vyj * dy), crj = dx * vyj - dy * vxj, cr2 = crj * crj;
        int away = vbits(vlt(d2, vset(1e6) * R2)) & vbits(vlt(vset(1e-250), wwj))
                   & vbits(veq(cr2 - cr2, zero)) & vbits(vlt(R2 * wwj * vset(1.0 + 1e-6), cr2));
        int in = vbits(vle(lateral, L)) & vbits(vle(mL, lateral)) & vbits(vle(T0, along))
                 & vbits(vle(along, T1)) & vbits(vlt(zero, wpj)) & ~away & VHEAD(hi - j);
        if (!in)
            continue;
        for (int k = 0; k < LANES; k++) {
            cand[found] = j + k;
            found += (in >> k & 1) & (j + k != i);
        }
    }
    return found;
}

#undef LANES
#undef LANE_FN
#undef LANE_ATTR
#undef vd
#undef vset
#undef vload
#undef vle
#undef vlt
#undef veq
#undef vbits
#undef vpos
#undef vm
#undef vand
#undef vor
#undef vandn
#undef vnotfin
#undef vmask
#undef VHEAD

#endif /* LVCA_LANES_PASS */
