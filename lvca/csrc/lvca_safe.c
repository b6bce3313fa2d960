/*
 * lvca_safe.c - the safe variant's last-resort pass (lvca_safe.h).
 *
 * Line by line the operations of lvca/safe_reference.py (solve), in the same
 * order, so that the results are bit-identical. Where numpy and C differ:
 * - np.minimum / np.maximum return their second argument on a tie (so
 *   min(0.0, -0.0) is -0.0) and propagate NaN: np_min / np_max below;
 * - np.sign(0) and np.sign(-0.0) are 0.0;
 * - np.where evaluates both branches: here only the one taken is, which
 *   changes no value (the branches have no side effects);
 * - np.minimum.at over the constraints: a running np_min per robot, exact
 *   in any order (a NaN share, possible only with an infinite stopping
 *   distance or reserve or overflowing coordinates, is absorbing in both).
 *
 * From LVCA_SAFE_SCAN_MIN robots the robots are sorted by x, and each one
 * evaluates its constraints from the nearest neighbours in x outwards,
 * stopping where no further pair can bind it (scan_robot).
 */
#include <math.h>
#include <stdlib.h>

#include "lvca_safe.h"

/* np.minimum and np.maximum: NaN wins, else the second on a tie. */
static double np_min(double a, double b) { return (a < b || a != a) ? a : b; }
static double np_max(double a, double b) { return (a > b || a != a) ? a : b; }

/* np.sign (v_ref is finite). */
static double np_sign(double a) { return a > 0.0 ? 1.0 : (a < 0.0 ? -1.0 : 0.0); }

/* A robot's position and index, sorted by x (then index: a total order). */
typedef struct {
    double x, y;
    int i;
} keyed;

/* Per-robot quantities and running minima of one pass. */
typedef struct {
    const double *x, *y, *fp;
    const double *hx, *hy, *sig, *b_now, *reserve;
    double *share, *share_ok, *away;
    unsigned char *violated;
    long long evaluated;
} pass;

size_t lvca_safe_scratch_size(int n) { return (size_t)LVCA_SAFE_SCRATCH_BYTES(n < 0 ? 0 : n); }

int lvca_safe_find_bad_input(int n, double h, const double *footprint, const double *lag,
                             const double *decel, const double *delay, const double *creep,
                             int *index)
{
    *index = 0;
    if (n < 0)
        return LVCA_SAFE_FIELD_N;
    if (!(h > 0.0 && isfinite(h)))
        return LVCA_SAFE_FIELD_H;
    for (int i = 0; i < n; i++)
        if (!(footprint[i] > 0.0 && isfinite(footprint[i])))
            return *index = i, LVCA_SAFE_FIELD_FOOTPRINT;
    for (int i = 0; i < n; i++)
        if (!(lag[i] >= 0.0 && isfinite(lag[i])))
            return *index = i, LVCA_SAFE_FIELD_LAG;
    for (int i = 0; i < n; i++)
        if (!(decel[i] > 0.0))
            return *index = i, LVCA_SAFE_FIELD_DECEL;
    for (int i = 0; i < n; i++)
        if (!(delay[i] >= 0.0 && isfinite(delay[i])))
            return *index = i, LVCA_SAFE_FIELD_DELAY;
    for (int i = 0; i < n; i++)
        if (!(creep[i] >= 0.0 && isfinite(creep[i])))
            return *index = i, LVCA_SAFE_FIELD_CREEP;
    return LVCA_SAFE_FIELD_NONE;
}

/* One constraint of robot i (a row of safe_reference._gaps): its share (m)
 * and the direction (dx, dy) to the other robot or the obstacle's nearest
 * point, of length dist (m). The cosine is only needed when the gap is
 * already short (violated), so it is computed only then. */
static void constrain(pass *p, int i, double share_c, double dx, double dy, double dist)
{
    if (share_c < p->b_now[i]) {
        double cosine = p->sig[i] * (p->hx[i] * dx + p->hy[i] * dy) / dist;
        p->violated[i] = 1;
        /* NaN (coincident robots): not moving away */
        p->away[i] = np_min(p->away[i], cosine < 0.0 ? -cosine : 0.0);
    } else {
        p->share_ok[i] = np_min(p->share_ok[i], share_c);
    }
    p->share[i] = np_min(p->share[i], share_c);
}

/* The pair (I, J), I < J (the reference's triu order fixes the operands'
 * order): each of the two leaves the other half of the spare gap.
 * sides: 1 for I's constraint, 2 for J's, 3 for both. */
static void pair(pass *p, int I, int J, int sides)
{
    double dx = p->x[J] - p->x[I];
    double dy = p->y[J] - p->y[I];
    double dist = sqrt(dx * dx + dy * dy);
    double gap = dist - p->fp[I] - p->fp[J] - p->reserve[I] - p->reserve[J];
    double spare = (gap - p->b_now[I] - p->b_now[J]) * 0.5;
    if (sides & 1) {
        constrain(p, I, p->b_now[I] + spare, dx, dy, dist);
        p->evaluated++;
    }
    if (sides & 2) {
        constrain(p, J, p->b_now[J] + spare, -dx, -dy, dist);
        p->evaluated++;
    }
}

/* Robot i against every obstacle: circles, then segments (the whole gap). */
static void obstacles(pass *p, int i, const lvca_obstacles *ob)
{
    double px = p->x[i], py = p->y[i];
    for (int k = 0; k < ob->n_circles; k++) {
        const double *c = ob->circles + 3 * k;
        double dx = c[0] - px;
        double dy = c[1] - py;
        double dist = sqrt(dx * dx + dy * dy);
        double d = dist - c[2];
        constrain(p, i, d - p->fp[i] - p->reserve[i], dx, dy, dist);
    }
    for (int k = 0; k < ob->n_segments; k++) {
        const double *s = ob->segments + 4 * k;
        double ax = s[0], ay = s[1], bx = s[2], by = s[3];
        double abx = bx - ax, aby = by - ay;
        double t = ((px - ax) * abx + (py - ay) * aby) / (abx * abx + aby * aby);
        t = np_min(np_max(t, 0.0), 1.0);
        double dx = ax + t * abx - px;
        double dy = ay + t * aby - py;
        double dist = sqrt(dx * dx + dy * dy);
        constrain(p, i, dist - p->fp[i] - p->reserve[i], dx, dy, dist);
    }
}

/* How far in x (m) a neighbour of robot i may be and still bind it: a
 * constraint at distance d gives i the share
 * b_i + (d - K_i - K_j) / 2 with K = footprint + reserve + b_now, which is
 * >= share_ok_i (so it lowers neither share_ok_i nor share_i, and is not
 * violated) once d >= 2 (share_ok_i - b_i) + K_i + K_j. The relative and
 * absolute slack covers the rounding of the reference's operations. INFINITY
 * (no limit) until i has a constraint that is not violated; NaN (no limit
 * either: every comparison with it is false) once its share_ok is NaN. */
static double reach_x(const pass *p, int i, double k_i, double k_max)
{
    double s = p->share_ok[i];
    if (s == INFINITY)
        return INFINITY;
    return (2.0 * (s - p->b_now[i]) + k_i + k_max) * (1.0 + LVCA_PRUNE_REL) + LVCA_PRUNE_ABS;
}

/* Robot i against robot j, from i's side (the pair's operands in index order). */
static void from_side(pass *p, int i, int j)
{
    if (i < j)
        pair(p, i, j, 1);
    else
        pair(p, j, i, 2);
}

/* Robot i's pair constraints: its neighbours in x order, to the right and
 * then to the left, until the next one is farther in x than reach_x (the
 * limit shrinks as i's share_ok does); one within reach in x but not in y is
 * skipped. The two nearest on each side go first, so that the limit is
 * finite early. k: i's place in the sorted ks. */
static void scan_robot(pass *p, const keyed *ks, int n, int k, double k_max)
{
    int i = ks[k].i;
    double xi = ks[k].x, yi = ks[k].y;
    double k_i = p->fp[i] + p->reserve[i] + p->b_now[i];
    int first = k - 2 < 0 ? 0 : k - 2, last = k + 2 >= n ? n - 1 : k + 2;
    for (int s = first; s <= last; s++)
        if (s != k)
            from_side(p, i, ks[s].i);
    double limit = reach_x(p, i, k_i, k_max);
    for (int s = last + 1; s < n && ks[s].x - xi <= limit; s++) {
        if (fabs(ks[s].y - yi) > limit)
            continue;
        double before = p->share_ok[i];
        from_side(p, i, ks[s].i);
        if (p->share_ok[i] != before)
            limit = reach_x(p, i, k_i, k_max);
    }
    for (int s = first - 1; s >= 0 && xi - ks[s].x <= limit; s--) {
        if (fabs(ks[s].y - yi) > limit)
            continue;
        double before = p->share_ok[i];
        from_side(p, i, ks[s].i);
        if (p->share_ok[i] != before)
            limit = reach_x(p, i, k_i, k_max);
    }
}

static int by_x(const void *a, const void *b)
{
    const keyed *u = a, *w = b;
    if (u->x != w->x)
        return u->x < w->x ? -1 : 1;
    return (u->i > w->i) - (u->i < w->i);
}

/* The largest command magnitude s >= 0 (m/s) whose reach h s + B(max(|v|, s))
 * stays within share (m): safe_reference.reach_speed, its branches in its
 * order of precedence (share < b_now, then share = inf, then the two
 * branches of the inner np.where). */
static double reach_speed(double share, double b_now, double speed, double h, double lag,
                          double decel)
{
    if (share < b_now)
        return 0.0;
    if (share == INFINITY)
        return INFINITY;
    if (h * speed + b_now >= share)
        return (share - b_now) / h;
    double hl = h + lag;
    if (isinf(decel))
        return share / hl;
    return 2.0 * share / (hl + sqrt(hl * hl + 2.0 * share / decel));
}

/* m: what each gap keeps for what the braking model leaves out
 * (safe_reference.reserve): the travel during the loop's delay, the creep
 * around an anchor, and rounding (the creep during a stop is in the model). */
static double gap_reserve(double v_max, double lag, double decel, double delay, double creep)
{
    (void)lag;
    (void)decel;
    return v_max * delay + creep * (1.0 / LVCA_SAFE_HOLD_KP) + LVCA_SAFE_MARGIN;
}

/* Whether the scan may skip pairs: every K finite and every coordinate
 * small enough for a distance not to overflow (so that no pair share is
 * NaN: skipping a NaN would change the minimum). */
static int may_scan(int n, const pass *p, double *k_max)
{
    double m = 0.0;
    for (int i = 0; i < n; i++) {
        if (!(fabs(p->x[i]) <= 1e150 && fabs(p->y[i]) <= 1e150))
            return 0;
        double k = p->fp[i] + p->reserve[i] + p->b_now[i];
        if (!(k <= 1e300))  /* also inf and NaN */
            return 0;
        m = k > m ? k : m;
    }
    *k_max = m;
    return 1;
}

int lvca_safe_solve(int n, const double *x, const double *y, const double *theta,
                    const double *v, const double *v_ref, const double *v_max,
                    const double *v_paper, double h, const double *footprint,
                    const double *lag, const double *decel, const double *delay,
                    const double *creep, const lvca_obstacles *ob, double *anchor,
                    unsigned char *anchored, double *v_new, int8_t *mode, double *share,
                    double *bound, void *scratch, long long *evaluated)
{
    int index;
    if (lvca_safe_find_bad_input(n, h, footprint, lag, decel, delay, creep, &index)
        != LVCA_SAFE_FIELD_NONE)
        return LVCA_ERR_INPUT;
    void *own = NULL;
    if (!scratch && !(scratch = own = malloc(lvca_safe_scratch_size(n))))
        return LVCA_ERR_NOMEM;
    /* 8-byte alignment for the doubles and the keyed rows */
    char *base = (char *)scratch + ((8 - (uintptr_t)scratch % 8) % 8);
    double *hx = (double *)base, *hy = hx + n, *sig = hy + n, *b_now = sig + n;
    double *reserve = b_now + n, *share_ok = reserve + n, *away = share_ok + n;
    if (!share)
        share = away + n;  /* the caller does not want it: the scratch's own */
    keyed *ks = (keyed *)(away + 2 * n);
    unsigned char *violated = (unsigned char *)(ks + n);

    lvca_headings(n, theta, hx, hy);
    for (int i = 0; i < n; i++) {
        sig[i] = np_sign(v_ref[i]);
        double a = fabs(v[i]);
        double quad = isinf(decel[i]) ? 0.0 : a * a / (2.0 * decel[i]);
        b_now[i] = lag[i] * a + quad;
        reserve[i] = gap_reserve(v_max[i], lag[i], decel[i], delay[i], creep[i]);
        share[i] = INFINITY;
        share_ok[i] = INFINITY;
        away[i] = INFINITY;
        violated[i] = 0;
    }
    pass p = {x, y, footprint, hx, hy, sig, b_now, reserve, share, share_ok, away, violated, 0};
    if (ob)
        for (int i = 0; i < n; i++)
            obstacles(&p, i, ob);
    double k_max;
    if (n >= LVCA_SAFE_SCAN_MIN && may_scan(n, &p, &k_max)) {
        for (int i = 0; i < n; i++) {
            ks[i].x = x[i];
            ks[i].y = y[i];
            ks[i].i = i;
        }
        qsort(ks, (size_t)n, sizeof *ks, by_x);
        for (int k = 0; k < n; k++)
            scan_robot(&p, ks, n, k, k_max);
    } else {
        for (int I = 0; I < n; I++)
            for (int J = I + 1; J < n; J++)
                pair(&p, I, J, 3);
    }

    for (int i = 0; i < n; i++) {
        double speed = fabs(v[i]), vm = v_max[i], u_paper = fabs(v_paper[i]);
        /* a gap already short: move only away from it, as fast as heading away */
        double b = reach_speed(share_ok[i], b_now[i], speed, h, lag[i], decel[i]);
        b = np_min(b, violated[i] ? away[i] * vm : INFINITY);
        if (bound)
            bound[i] = b;
        double allowed = np_min(u_paper, b);
        int moving = allowed > 0.0;
        int m;
        if (violated[i] && away[i] > 0.0)
            m = LVCA_SAFE_ESCAPE;
        else if (b < u_paper)
            m = LVCA_SAFE_LAST_RESORT;
        else if (u_paper < np_min(fabs(v_ref[i]), vm))
            m = LVCA_SAFE_PAPER;
        else
            m = LVCA_SAFE_FREE;
        double out = sig[i] * allowed + 0.0;
        /* held: brake against the measured motion, then hold the place where it settled */
        double settle = 2.0 * creep[i] + 0.01 * vm;
        if (moving) {
            anchored[i] = 0;
        } else if (!anchored[i] && speed <= settle) {
            anchor[2 * i] = x[i];
            anchor[2 * i + 1] = y[i];
            anchored[i] = 1;
        }
        if (!moving && anchored[i]) {
            double authority = np_max(4.0 * creep[i], 0.05 * vm);
            double e = (x[i] - anchor[2 * i]) * hx[i] + (y[i] - anchor[2 * i + 1]) * hy[i];
            out = np_min(np_max(-LVCA_SAFE_HOLD_KP * e - LVCA_SAFE_HOLD_KD * v[i], -authority),
                         authority);
            m = LVCA_SAFE_ANCHOR;
        } else if (!moving) {
            out = np_min(np_max(-LVCA_SAFE_HOLD_KD * v[i], -vm), vm);
            m = LVCA_SAFE_BRAKE;
        }
        v_new[i] = out + 0.0;
        if (mode)
            mode[i] = (int8_t)m;
    }
    if (evaluated)
        *evaluated = p.evaluated;
    free(own);
    return LVCA_OK;
}
