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
 * beyond which no pair can bind it (reach_x, scan_robot). The sort is two
 * counting sorts (by bins of y, each bin then put in order, and by column,
 * stable); a column's first robot within the limit in y is found from a
 * cursor that follows the scanning robot up the columns.
 */
#include <math.h>
#include <stdlib.h>

#include "lvca_safe.h"

/* np.minimum and np.maximum: NaN wins, else the second on a tie. */
static double np_min(double a, double b) { return (a < b || a != a) ? a : b; }
static double np_max(double a, double b) { return (a > b || a != a) ? a : b; }

/* np.sign (v_ref is finite). */
static double np_sign(double a) { return a > 0.0 ? 1.0 : (a < 0.0 ? -1.0 : 0.0); }

/* A robot's position, K = footprint + reserve + b_now (m) and index: the
 * scan sorts them by column, then y, then index, so that a column's
 * neighbours are read in order (no random access into the per-robot arrays). */
typedef struct {
    double x, y, k;
    int i, unused;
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

/* Robot e against robot o (keyed entries), from e's side: pair(I, J, 1 or 2)
 * with I < J, on the entries' copies of x, y and K (the same doubles). */
static void from_side(pass *p, const keyed *e, const keyed *o)
{
    int first = e->i < o->i;
    const keyed *I = first ? e : o, *J = first ? o : e;
    double dx = J->x - I->x;
    double dy = J->y - I->y;
    double dist = sqrt(dx * dx + dy * dy);
    double spare = (dist - (I->k + J->k)) * 0.5;
    int i = e->i;
    constrain(p, i, p->b_now[i] + spare, first ? dx : -dx, first ? dy : -dy, dist);
    p->evaluated++;
}

/* The scan's columns: robots sorted by column (a strip of x of width g),
 * then y; column c holds ks[start[c] .. start[c + 1]), its robots' x within
 * [lo[c], hi[c]] (+inf and -inf when empty). Column c spans nominally
 * [x0 + c g, x0 + (c + 1) g). */
typedef struct {
    const keyed *ks;
    const int *start;
    const double *lo, *hi;
    int *cursor;  /* per column: the place its last first_at returned */
    int count;
    double x0, g;
} columns;

/* First place in column c with y >= y_min (a binary search's answer), walked
 * to from the column's cursor: the scanning robot moves up its column, and
 * its neighbours' columns with it, so the walks are short. For a NaN or -inf
 * y_min (no limit) the column's start, as the binary search would give. */
static int first_at(const columns *C, int c, double y_min)
{
    int a = C->start[c], b = C->start[c + 1];
    if (!(y_min > -INFINITY))
        return a;
    int s = C->cursor[c];
    while (s > a && C->ks[s - 1].y >= y_min)
        s--;
    while (s < b && C->ks[s].y < y_min)
        s++;
    C->cursor[c] = s;
    return s;
}

/* Robot i against the robots of column c within limit of it in y and in x,
 * the limit shrinking as i's share_ok does; returns the limit. */
static double scan_column(pass *p, const columns *C, int c, const keyed *e, double limit, double k_max)
{
    int i = e->i;
    double xi = e->x, yi = e->y;
    /* the comparisons are so written that a NaN limit (no limit) skips nothing */
    if (xi - C->hi[c] > limit || C->lo[c] - xi > limit)
        return limit;  /* every robot of it is farther in x (also: empty) */
    const keyed *ks = C->ks;
    for (int s = first_at(C, c, yi - limit), end = C->start[c + 1]; s < end && !(ks[s].y - yi > limit);
         s++) {
        if (ks[s].i == i || fabs(ks[s].x - xi) > limit)
            continue;
        double before = p->share_ok[i];
        from_side(p, e, ks + s);
        if (p->share_ok[i] != before)
            limit = reach_x(p, i, e->k, k_max);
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
    const keyed *ks = C->ks, *e = ks + k;
    int i = e->i;
    double xi = e->x;
    int first = k - 2 < 0 ? 0 : k - 2, last = k + 2 >= n ? n - 1 : k + 2;
    for (int s = first; s <= last; s++)
        if (s != k)
            from_side(p, e, ks + s);
    double limit = reach_x(p, i, e->k, k_max);
    limit = scan_column(p, C, c, e, limit, k_max);
    int left = c - 1, right = c + 1;
    while (left >= 0 || right < C->count) {
        int go = 0;
        if (left >= 0 && !(xi - (C->x0 + (left + 1) * C->g) > limit + C->g)) {
            limit = scan_column(p, C, left--, e, limit, k_max);
            go = 1;
        } else {
            left = -1;
        }
        if (right < C->count && !((C->x0 + right * C->g) - xi > limit + C->g)) {
            limit = scan_column(p, C, right++, e, limit, k_max);
            go = 1;
        } else {
            right = C->count;
        }
        if (!go)
            break;
    }
}

/* By y, then index: the order within a column (a total order). */
static int by_y(const void *a, const void *b)
{
    const keyed *u = a, *w = b;
    if (u->y != w->y)
        return u->y < w->y ? -1 : 1;
    return (u->i > w->i) - (u->i < w->i);
}

/* Bins of y holding more robots than this are sorted by qsort (by_y), the
 * others by insertion. */
#define SORT_BIN_MAX 24

/* The columns of n robots (their x, y and K), into ks (sorted by column,
 * then y, then index), start, lo, hi and cursor (col: n ints of scratch;
 * tmp: n keyed rows of scratch): about two robot spacings wide, at most n of
 * them. */
static void make_columns(int n, const double *x, const double *y, const double *K, keyed *ks, keyed *tmp,
                         int *start, int *col, double *lo, double *hi, columns *C)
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
    /* 1: by bins of y (n bins; the bin of y is monotonic in y), in index
     * order within a bin, into tmp; start counts the bins here */
    double bin = span_y / n, inv_bin = bin > 0.0 && isfinite(1.0 / bin) ? 1.0 / bin : 0.0;
    for (int b = 0; b <= n; b++)
        start[b] = 0;
    for (int i = 0; i < n; i++) {
        double f = floor((y[i] - y_min) * inv_bin);
        col[i] = f < 0.0 ? 0 : (f >= n ? n - 1 : (int)f);
        start[col[i] + 1]++;
    }
    for (int b = 0; b < n; b++)
        start[b + 1] += start[b];
    for (int i = 0; i < n; i++) {
        keyed *k = tmp + start[col[i]]++;
        k->x = x[i];
        k->y = y[i];
        k->k = K[i];
        k->i = i;
        k->unused = 0;
    }
    /* each bin by y, then index (start[b] is now the end of bin b) */
    for (int b = 0, a = 0; b < n; a = start[b++]) {
        int end = start[b];
        if (end - a > SORT_BIN_MAX) {
            qsort(tmp + a, (size_t)(end - a), sizeof *tmp, by_y);
            continue;
        }
        for (int s = a + 1; s < end; s++) {
            keyed row = tmp[s];
            int t = s;
            while (t > a && by_y(tmp + t - 1, &row) > 0) {
                tmp[t] = tmp[t - 1];
                t--;
            }
            tmp[t] = row;
        }
    }
    /* 2: by column, stable, into ks: each column stays in the order of y */
    for (int c = 0; c <= count; c++)
        start[c] = 0;
    for (int s = 0; s < n; s++) {
        double f = floor((tmp[s].x - x_min) / g);
        col[s] = f < 0.0 ? 0 : (f >= count ? count - 1 : (int)f);
        start[col[s] + 1]++;
    }
    for (int c = 0; c < count; c++)
        start[c + 1] += start[c];
    for (int s = 0; s < n; s++)
        ks[start[col[s]]++] = tmp[s];
    for (int c = count; c > 0; c--)  /* back to each column's first place */
        start[c] = start[c - 1];
    start[0] = 0;
    for (int c = 0; c < count; c++) {
        lo[c] = INFINITY;
        hi[c] = -INFINITY;
        for (int s = start[c]; s < start[c + 1]; s++) {
            lo[c] = ks[s].x < lo[c] ? ks[s].x : lo[c];
            hi[c] = ks[s].x > hi[c] ? ks[s].x : hi[c];
        }
        col[c] = start[c];  /* the cursors (col is free now) */
    }
    C->ks = ks;
    C->start = start;
    C->lo = lo;
    C->hi = hi;
    C->cursor = col;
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
    /* 8-byte alignment for the doubles and the keyed rows; the sort's scratch
     * (tmp: n keyed rows, and K) overlays what is not in use yet */
    char *base = (char *)scratch + ((8 - (uintptr_t)scratch % 8) % 8);
    double *hx = (double *)base, *hy = hx + n, *sig = hy + n, *b_now = sig + n;
    double *reserve = b_now + n, *share_ok = reserve + n, *away = share_ok + n;
    double *own_share = away + n, *col_lo = own_share + n, *col_hi = col_lo + n;
    keyed *tmp = (keyed *)share_ok;  /* 4 n doubles over share_ok ... col_lo */
    keyed *ks = (keyed *)(col_hi + n);
    double *K = (double *)ks;  /* read into tmp before ks is written */
    int *col_start = (int *)(ks + n), *col_of = col_start + n + 1;
    unsigned char *violated = (unsigned char *)(col_of + n);
    if (!share)
        share = own_share;  /* the caller does not want it: the scratch's own */

    lvca_headings(n, theta, hx, hy);
    for (int i = 0; i < n; i++) {
        sig[i] = np_sign(v_ref[i]);
        double a = fabs(v[i]);
        double quad = isinf(decel[i]) ? 0.0 : a * a / (2.0 * decel[i]);
        b_now[i] = lag[i] * a + quad;
        reserve[i] = gap_reserve(v_max[i], delay[i], creep[i]);
    }
    pass p = {x, y, footprint, hx, hy, sig, b_now, reserve, share, share_ok, away, violated, 0};
    double k_max = 0.0;
    int scan = n >= LVCA_SAFE_SCAN_MIN && may_scan(n, &p, &k_max);
    columns C;
    if (scan) {
        for (int i = 0; i < n; i++)
            K[i] = footprint[i] + reserve[i] + b_now[i];  /* pair()'s k_i, the same bits */
        make_columns(n, x, y, K, ks, tmp, col_start, col_of, col_lo, col_hi, &C);
    }
    for (int i = 0; i < n; i++) {  /* after the sort, whose scratch this was */
        share[i] = INFINITY;
        share_ok[i] = INFINITY;
        away[i] = INFINITY;
        violated[i] = 0;
    }
    if (ob)
        for (int i = 0; i < n; i++)
            obstacles(&p, i, ob);
    if (scan) {
        for (int c = 0; c < C.count; c++)
            for (int k = C.start[c]; k < C.start[c + 1]; k++)
                scan_robot(&p, &C, n, k, c, k_max);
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
