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
 * From LVCA_SAFE_SCAN_MIN robots the robots are sorted into columns (strips
 * of x, each sorted by y), and each robot evaluates its constraints from its
 * own column outwards, only those of the robots within a limit in x and in y
 * beyond which no pair can bind it (reach_x, scan_robot).
 */
#include <math.h>
#include <stdlib.h>

#include "lvca_safe.h"

/* np.minimum and np.maximum: NaN wins, else the second on a tie. */
static double np_min(double a, double b) { return (a < b || a != a) ? a : b; }
static double np_max(double a, double b) { return (a > b || a != a) ? a : b; }

/* np.sign (v_ref is finite). */
static double np_sign(double a) { return a > 0.0 ? 1.0 : (a < 0.0 ? -1.0 : 0.0); }

/* A robot's position, index and column (the scan sorts them by column, then y, then index). */
typedef struct {
    double x, y;
    int i, col;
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
    /* K_I + K_J commutes: the same bits whichever robot has the lower index */
    double k_i = p->fp[I] + p->reserve[I] + p->b_now[I];
    double k_j = p->fp[J] + p->reserve[J] + p->b_now[J];
    double spare = (dist - (k_i + k_j)) * 0.5;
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

/* The scan's columns: robots sorted by column (a strip of x of width g),
 * then y; column c holds ks[start[c] .. start[c + 1]), its robots' x within
 * [lo[c], hi[c]] (+inf and -inf when empty). Column c spans nominally
 * [x0 + c g, x0 + (c + 1) g). */
typedef struct {
    const keyed *ks;
    const int *start;
    const double *lo, *hi;
    int count;
    double x0, g;
} columns;

/* First place in column c with y >= y_min (binary search). */
static int first_at(const columns *C, int c, double y_min)
{
    int a = C->start[c], b = C->start[c + 1];
    while (a < b) {
        int mid = a + (b - a) / 2;
        if (C->ks[mid].y < y_min)
            a = mid + 1;
        else
            b = mid;
    }
    return a;
}

/* Robot i against the robots of column c within limit of it in y and in x,
 * the limit shrinking as i's share_ok does; returns the limit. */
static double scan_column(pass *p, const columns *C, int c, int i, double xi, double yi, double limit,
                          double k_i, double k_max)
{
    /* the comparisons are so written that a NaN limit (no limit) skips nothing */
    if (xi - C->hi[c] > limit || C->lo[c] - xi > limit)
        return limit;  /* every robot of it is farther in x (also: empty) */
    for (int s = first_at(C, c, yi - limit); s < C->start[c + 1] && !(C->ks[s].y - yi > limit); s++) {
        int j = C->ks[s].i;
        if (j == i || fabs(C->ks[s].x - xi) > limit)
            continue;
        double before = p->share_ok[i];
        from_side(p, i, j);
        if (p->share_ok[i] != before)
            limit = reach_x(p, i, k_i, k_max);
    }
    return limit;
}

/* Robot i's pair constraints (i at ks[k], in column c): first its two
 * neighbours on each side in the sorted order (nearest in y in its column,
 * so that the limit is finite early), then its column and the others
 * outwards, until a column's nominal edge is farther than the limit (reach_x)
 * plus one column (the columns' rounding); within a column only the robots
 * within the limit in y and x are evaluated. */
static void scan_robot(pass *p, const columns *C, int n, int k, int c, double k_max)
{
    const keyed *ks = C->ks;
    int i = ks[k].i;
    double xi = ks[k].x, yi = ks[k].y;
    double k_i = p->fp[i] + p->reserve[i] + p->b_now[i];
    int first = k - 2 < 0 ? 0 : k - 2, last = k + 2 >= n ? n - 1 : k + 2;
    for (int s = first; s <= last; s++)
        if (s != k)
            from_side(p, i, ks[s].i);
    double limit = reach_x(p, i, k_i, k_max);
    limit = scan_column(p, C, c, i, xi, yi, limit, k_i, k_max);
    int left = c - 1, right = c + 1;
    while (left >= 0 || right < C->count) {
        int go = 0;
        if (left >= 0 && !(xi - (C->x0 + (left + 1) * C->g) > limit + C->g)) {
            limit = scan_column(p, C, left--, i, xi, yi, limit, k_i, k_max);
            go = 1;
        } else {
            left = -1;
        }
        if (right < C->count && !((C->x0 + right * C->g) - xi > limit + C->g)) {
            limit = scan_column(p, C, right++, i, xi, yi, limit, k_i, k_max);
            go = 1;
        } else {
            right = C->count;
        }
        if (!go)
            break;
    }
}

/* Sorted by column, then y, then index: a total order. */
static int by_column(const void *a, const void *b)
{
    const keyed *u = a, *w = b;
    if (u->col != w->col)
        return u->col < w->col ? -1 : 1;
    if (u->y != w->y)
        return u->y < w->y ? -1 : 1;
    return (u->i > w->i) - (u->i < w->i);
}

/* The columns of n robots (their x and y), into ks (sorted), start, lo and
 * hi (col: n ints of scratch): about two robot spacings wide, at most n of
 * them. */
static void make_columns(int n, const double *x, const double *y, keyed *ks, int *start, int *col,
                         double *lo, double *hi, columns *C)
{
    double x_min = x[0], x_max = x[0], y_min = y[0], y_max = y[0];
    for (int i = 1; i < n; i++) {
        x_min = x[i] < x_min ? x[i] : x_min;
        x_max = x[i] > x_max ? x[i] : x_max;
        y_min = y[i] < y_min ? y[i] : y_min;
        y_max = y[i] > y_max ? y[i] : y_max;
    }
    double span_x = x_max - x_min, span_y = y_max - y_min;
    double g = 2.0 * sqrt(span_x * (span_y > 0.0 ? span_y : span_x) / n);
    if (g < span_x / n)
        g = span_x / n;  /* at most n columns (outliers make them wide) */
    int count = 1;
    if (g > 0.0 && isfinite(g)) {
        double cols = floor(span_x / g) + 1.0;
        count = cols < n ? (int)cols : n;
    } else {
        g = 1.0;  /* every x equal: one column */
    }
    /* a counting sort by column, then each column by y */
    for (int c = 0; c <= count; c++)
        start[c] = 0;
    for (int i = 0; i < n; i++) {
        double f = floor((x[i] - x_min) / g);
        col[i] = f < 0.0 ? 0 : (f >= count ? count - 1 : (int)f);
        start[col[i] + 1]++;
    }
    for (int c = 0; c < count; c++)
        start[c + 1] += start[c];
    for (int i = 0; i < n; i++) {
        keyed *k = ks + start[col[i]]++;
        k->x = x[i];
        k->y = y[i];
        k->i = i;
        k->col = col[i];
    }
    for (int c = count; c > 0; c--)  /* back to each column's first place */
        start[c] = start[c - 1];
    start[0] = 0;
    for (int c = 0; c < count; c++) {
        qsort(ks + start[c], (size_t)(start[c + 1] - start[c]), sizeof *ks, by_column);
        lo[c] = INFINITY;
        hi[c] = -INFINITY;
        for (int s = start[c]; s < start[c + 1]; s++) {
            lo[c] = ks[s].x < lo[c] ? ks[s].x : lo[c];
            hi[c] = ks[s].x > hi[c] ? ks[s].x : hi[c];
        }
    }
    C->ks = ks;
    C->start = start;
    C->lo = lo;
    C->hi = hi;
    C->count = count;
    C->x0 = x_min;
    C->g = g;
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
static double gap_reserve(double v_max, double delay, double creep)
{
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
    double *col_lo = (double *)(ks + n), *col_hi = col_lo + n;
    int *col_start = (int *)(col_hi + n), *col_of = col_start + n + 1;
    unsigned char *violated = (unsigned char *)(col_of + n);

    lvca_headings(n, theta, hx, hy);
    for (int i = 0; i < n; i++) {
        sig[i] = np_sign(v_ref[i]);
        double a = fabs(v[i]);
        double quad = isinf(decel[i]) ? 0.0 : a * a / (2.0 * decel[i]);
        b_now[i] = lag[i] * a + quad;
        reserve[i] = gap_reserve(v_max[i], delay[i], creep[i]);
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
        columns C;
        make_columns(n, x, y, ks, col_start, col_of, col_lo, col_hi, &C);
        for (int k = 0; k < n; k++)
            scan_robot(&p, &C, n, k, ks[k].col, k_max);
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
        /* the hold's gain: stable on a plant that follows within a step, stronger on a lag */
        double kd = np_min(LVCA_SAFE_HOLD_KD_MAX, LVCA_SAFE_HOLD_KD * np_max(1.0, 2.0 * lag[i] / h));
        if (!moving && anchored[i]) {
            double authority = np_max(4.0 * creep[i], 0.05 * vm);
            double e = (x[i] - anchor[2 * i]) * hx[i] + (y[i] - anchor[2 * i + 1]) * hy[i];
            out = np_min(np_max(-LVCA_SAFE_HOLD_KP * e - kd * v[i], -authority), authority);
            m = LVCA_SAFE_ANCHOR;
        } else if (!moving) {
            out = np_min(np_max(-kd * v[i], -vm), vm);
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
