"""The baseline of bench_lvca.py: lvca_filter as it was before the C kernel.

Copied from lvca/filter.py and lvca/_scalar.py of commit 74f3546 (the three
Python execution paths: pure Python for n <= 16, numpy over all pairs, and
a cKDTree-pruned search for n >= 100), trimmed to what the benchmark calls:
``lvca_filter_path(path, ...)``, with path "auto" for the old default. Only
the benchmark imports it; the geometry is today's lvca.geometry, whose
operations did not change. Kept as it was, not maintained.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from lvca.errors import InputError
from lvca.geometry import TOL, contact_time_xy, line_entry_xy, vo_contains_xy

_INF = math.inf
_sqrt = math.sqrt
_PRUNE_REL = 1e-6
_PRUNE_ABS = 1e-6


def _in_cone(wx, wy, px, py, R2):
    ww = wx * wx + wy * wy
    wp = wx * px + wy * py
    # numpy's fmax(wp / ww, 0), including its IEEE answers for ww = 0
    t = wp / ww if ww else (_INF if wp > 0 else 0.0)
    if t < 0.0:
        t = 0.0
    ex = t * wx - px
    ey = t * wy - py
    return ex * ex + ey * ey <= R2


def _line_entry(ax, ay, bx, by, px, py, R, R2, d2, tau, tol):
    L = _sqrt(d2 - R2)
    s = _INF
    cab = ax * by - ay * bx
    kmin = (L / tau - tol) / d2
    lr = R * py
    lu = R * px
    # left leg, entered clockwise; right leg, entered counter-clockwise
    llx = L * px - lr
    lly = L * py + lu
    rlx = L * px + lr
    rly = L * py - lu
    det_l = llx * by - lly * bx
    det_r = rlx * by - rly * bx
    if det_l < 0:
        sl = (ax * lly - ay * llx) / det_l
        kappa = cab / det_l
        # at the apex both legs meet: the line must head inside the other one too
        if sl >= -tol and kappa >= kmin and (kappa > 0 or det_r >= 0):
            s = sl
    if det_r > 0:
        sr = (ax * rly - ay * rlx) / det_r
        kappa = cab / det_r
        if sr >= -tol and kappa >= kmin and (kappa > 0 or det_l <= 0) and sr < s:
            s = sr
    if tau != _INF:
        # cap arc of |tau w - p| = R
        ex = tau * ax - px
        ey = tau * ay - py
        A = bx * bx + by * by
        beta = bx * ex + by * ey
        C = ex * ex + ey * ey - R2
        disc = beta * beta - A * C
        ttol = tau * tol
        if disc >= -2.0 * A * R * ttol:
            sc = (-beta - _sqrt(disc if disc > 0.0 else 0.0)) / (tau * A)
            st = sc * tau
            if (sc >= -tol and sc < s
                    and (ex + st * bx) * px + (ey + st * by) * py <= ttol * (abs(px) + abs(py)) - R2):
                s = sc
    return s if s > 0.0 else 0.0


def _contact_time(w0x, w0y, px, py, R2, d2):
    wp = w0x * px + w0y * py
    ww = w0x * w0x + w0y * w0y
    q = d2 - R2
    disc = wp * wp - ww * q
    den = wp + _sqrt(disc if disc > 0.0 else 0.0)
    return q / den if den > 0 else _INF


def _overlap(sig, hx, hy, vxo, vyo, phx, phy):
    k = sig * (hx * phx + hy * phy)
    if k > 0:
        u = (vxo * phx + vyo * phy) / k
        return u if u > 0.0 else 0.0
    return _INF


def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _scalar_solve(P, hx, hy, v, v_ref, radius, v_max, tau):
    # module constants as locals (cheaper lookups in the pair loop)
    prune_rel, prune_abs, inf, sqrt, tol_rel = _PRUNE_REL, _PRUNE_ABS, _INF, _sqrt, TOL
    n = len(P)
    z = [0.0] * n
    vx, vy, speed, sv, sig, cap, bx, by, nb, na, ww = (
        z, z[:], z[:], z[:], z[:], z[:], z[:], z[:], z[:], z[:], z[:])
    for i in range(n):
        vi, ci, si = v[i], hx[i], hy[i]
        vx[i] = vxi = vi * ci
        vy[i] = vyi = vi * si
        ww[i] = vxi * vxi + vyi * vyi
        speed[i] = abs(vi)
        sv[i] = 1.0 if vi > 0 else (-1.0 if vi < 0 else 0.0)
        x = v_ref[i]
        sig[i] = g = 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)
        cap[i] = min(abs(x), v_max[i])
        bx[i] = bxi = g * ci
        by[i] = byi = g * si
        nb[i] = abs(bxi) + abs(byi)
        na[i] = abs(vxi) + abs(vyi)
    u = list(cap)
    for i in range(n - 1):
        xi, yi = P[i]
        vxi, vyi, ri, si, wwi = vx[i], vy[i], radius[i], sig[i], ww[i]
        for j in range(i + 1, n):
            xj, yj = P[j]
            px = xj - xi
            py = yj - yi
            R = ri + radius[j]
            R2 = R * R
            d2 = px * px + py * py
            vxj, vyj, sj = vx[j], vy[j], sig[j]
            if d2 <= R2:
                # overlap: neither may shrink the gap
                dn = sqrt(d2)
                if dn == 0:
                    b_i = _overlap(si, hx[i], hy[i], vxj, vyj, hx[i], hy[i])
                    b_j = _overlap(sj, hx[j], hy[j], vxi, vyi, hx[j], hy[j])
                else:
                    ux = px / dn
                    uy = py / dn
                    b_i = _overlap(si, hx[i], hy[i], vxj, vyj, ux, uy)
                    b_j = _overlap(sj, hx[j], hy[j], vxi, vyi, -ux, -uy)
                if b_i < u[i]:
                    u[i] = b_i
                if b_j < u[j]:
                    u[j] = b_j
                continue
            # a_i = _in_cone(vxi, vyi, px, py, R2), inlined
            wp = vxi * px + vyi * py
            t = wp / wwi if wwi else (inf if wp > 0 else 0.0)
            if t < 0.0:
                t = 0.0
            ex = t * vxi - px
            ey = t * vyi - py
            a_i = ex * ex + ey * ey <= R2
            # a_j = _in_cone(vxj, vyj, -px, -py, R2), inlined
            mpx = -px
            mpy = -py
            wwj = ww[j]
            wp = vxj * mpx + vyj * mpy
            t = wp / wwj if wwj else (inf if wp > 0 else 0.0)
            if t < 0.0:
                t = 0.0
            ex = t * vxj - mpx
            ey = t * vyj - mpy
            a_j = ex * ex + ey * ey <= R2
            if a_i and a_j:
                # in-in: one common factor lambda_lim = t_c / tau
                tc = _contact_time(vxi - vxj, vyi - vyj, px, py, R2, d2)
                lam = inf if tc == inf else tc / tau
                if si == sv[i]:
                    b = lam * speed[i]
                    if b < u[i]:
                        u[i] = b
                if sj == sv[j]:
                    b = lam * speed[j]
                    if b < u[j]:
                        u[j] = b
                continue
            if a_i:
                k, o, qx, qy = i, j, px, py
            elif a_j:
                k, o, qx, qy = j, i, -px, -py
            elif speed[i] < speed[j]:
                k, o, qx, qy = i, j, px, py
            else:
                # equal speeds: the lower index (i) is the obstacle
                k, o, qx, qy = j, i, -px, -py
            if sig[k] == 0:
                continue
            ax, ay, bkx, bky, ck = -vx[o], -vy[o], bx[k], by[k], cap[k]
            if ck <= 0:
                continue
            # VO^tau lies in w.p >= |p| (|p| - R) / tau: skip rays that stay short
            # of it up to cap_k (lvca.filter._ray_tasks, same margins)
            bp = bkx * qx + bky * qy
            d = sqrt(d2)
            reach = ax * qx + ay * qy + ck * (bp if bp > 0.0 else 0.0)
            reach += prune_rel * (na[o] + nb[k] + ck) * d + prune_abs * ck
            if reach < (d2 - R * d) / tau:
                continue
            tol = tol_rel * (nb[k] + na[o])
            b = _line_entry(ax, ay, bkx, bky, qx, qy, R, R2, d2, tau, tol)
            if b < u[k]:
                u[k] = b
    return [sig[i] * u[i] + 0.0 for i in range(n)]


#: Largest n served by the pure-Python path.
SCALAR_MAX_N = 16
#: Smallest n served by the pruned path (finite tau only).
PRUNED_MIN_N = 100
#: Pairs per chunk of numpy work: temporaries stay below 256 kB, which malloc
#: recycles without page faults (4x cheaper per element than bigger chunks).
CHUNK_PAIRS = 1 << 15
#: Safety margins of the pruning tests (relative, absolute in m): they only
#: keep more pairs than needed, so a skipped pair is far from binding even
#: after rounding.
PRUNE_REL = 1e-6
PRUNE_ABS = 1e-6
#: The pruned path gives way to chunked all pairs above this many candidate
#: pairs (a crowd packed much tighter than its horizon).
PRUNED_MAX_PAIRS = 1 << 23


# --------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------

_FIELDS = ("positions", "headings", "speeds", "v_ref", "radius", "v_max")


def _as_float(name, value):
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric: {exc}") from None


_NDARRAY = np.ndarray
_FLOAT64 = np.dtype(float)


def _shaped(positions, headings, speeds, v_ref, radius, v_max, tau):
    # (a float64 ndarray is its own np.asarray: skip the call, for tiny n)
    if type(positions) is _NDARRAY and positions.dtype is _FLOAT64:
        P = positions
    else:
        P = _as_float("positions", positions)
    if P.ndim == 1 and P.size == 0:
        P = P.reshape(0, 2)
    if P.ndim != 2 or P.shape[1] != 2:
        raise InputError(f"positions must have shape (n, 2) in m; got shape {P.shape}")
    n = P.shape[0]
    per_robot = []
    for name, value in (("headings", headings), ("speeds", speeds), ("v_ref", v_ref)):
        a = value if type(value) is _NDARRAY and value.dtype is _FLOAT64 else _as_float(name, value)
        if a.shape != (n,):
            raise InputError(
                f"{name} has shape {a.shape} but positions has shape {P.shape}: expected ({n},)"
            )
        per_robot.append(a)
    for name, value in (("radius", radius), ("v_max", v_max)):
        a = value if type(value) is _NDARRAY and value.dtype is _FLOAT64 else _as_float(name, value)
        if a.shape not in ((), (n,)):
            raise InputError(
                f"{name} has shape {a.shape} but positions has shape {P.shape}: "
                f"expected a scalar or ({n},)"
            )
        per_robot.append(a)
    try:
        tau = float(tau)
    except (TypeError, ValueError):
        raise InputError(f"tau must be a number of seconds; got {tau!r}") from None
    if not tau > 0:  # also catches NaN
        raise InputError(f"tau = {tau!r} s: tau must be > 0 (math.inf is allowed)")
    return (P, *per_robot, tau)


def _bad_value(name, index, value):
    where = f"{name}[{', '.join(map(str, index))}]" if index else name
    robot = f" (robot {index[0]})" if index else ""
    if not math.isfinite(value):
        return InputError(f"{where} = {value!r}{robot}: every input must be finite (only tau may be inf)")
    if name == "radius":
        return InputError(f"{where} = {value!r}{robot}: radius must be > 0 m")
    return InputError(f"{where} = {value!r}{robot}: v_max must be >= 0 m/s")


def _check_values(arrays):
    for name, a in zip(_FIELDS, arrays):
        if name == "radius":
            bad = ~(a > 0) | ~np.isfinite(a)
        elif name == "v_max":
            bad = ~(a >= 0) | ~np.isfinite(a)
        else:
            bad = ~np.isfinite(a)
        if bad.any():
            index = tuple(int(k) for k in np.argwhere(bad)[0])
            raise _bad_value(name, index, float(a[index]))


def _check_lists(lists, arrays):
    isfinite = math.isfinite
    # fast answer for good inputs: a sum is finite unless a term is not (or
    # it overflows, which the detailed pass below then clears)
    total = sum(lists[1]) + sum(lists[2]) + sum(lists[3]) + sum(lists[4]) + sum(lists[5])
    if isfinite(total + sum(map(sum, lists[0]))) and min(lists[4]) > 0 and min(lists[5]) >= 0:
        return
    shapes = [a.shape for a in arrays[:6]]
    for name, values, shape in zip(_FIELDS, lists, shapes):
        if name == "positions":
            for i, (px, py) in enumerate(values):
                if not isfinite(px):
                    raise _bad_value(name, (i, 0), px)
                if not isfinite(py):
                    raise _bad_value(name, (i, 1), py)
            continue
        for i, x in enumerate(values):
            index = (i,) if shape else ()
            if not isfinite(x):
                raise _bad_value(name, index, x)
            if name == "radius" and not x > 0:
                raise _bad_value(name, index, x)
            if name == "v_max" and not x >= 0:
                raise _bad_value(name, index, x)
            if not shape:
                break


# --------------------------------------------------------------------------
# per-robot quantities (numpy); lvca._scalar computes the same ones in Python
# --------------------------------------------------------------------------

class _Robots:

    __slots__ = ("n", "x", "y", "hx", "hy", "vx", "vy", "ww", "speed", "sv", "sig",
                 "cap", "bx", "by", "nb", "na", "r", "r_max", "prune_slack")

    def __init__(self, P, hx, hy, v, v_ref, radius, v_max):
        n = P.shape[0]
        self.n = n
        self.x = np.ascontiguousarray(P[:, 0])
        self.y = np.ascontiguousarray(P[:, 1])
        self.hx, self.hy = hx, hy
        self.vx = v * hx
        self.vy = v * hy
        self.ww = self.vx * self.vx + self.vy * self.vy
        self.speed = np.abs(v)
        self.sv = np.sign(v)
        self.sig = np.sign(v_ref)
        self.cap = np.minimum(np.abs(v_ref), v_max)
        self.bx = self.sig * hx
        self.by = self.sig * hy
        self.nb = np.abs(self.bx) + np.abs(self.by)
        self.na = np.abs(self.vx) + np.abs(self.vy)
        # one radius for all (the usual case) saves the gathers of R per pair
        self.r = float(radius) if radius.ndim == 0 else np.ascontiguousarray(radius)
        self.r_max = float(np.max(radius)) if n else 0.0
        # pruning margin per metre of |p| (m/s): relative to the largest
        # |a|, |b| and cap, so that it dwarfs the entry tests' TOL slack
        self.prune_slack = (PRUNE_REL * (float(self.na.max()) + 2.0 + float(self.cap.max()))
                            + PRUNE_ABS if n else 0.0)


def _sub(a, k):
    return a if isinstance(a, float) else a.take(k)


# --------------------------------------------------------------------------
# the pair kernel, vectorised over pairs (I[k], J[k]), I[k] != J[k]
#
# Inside the kernel "no bound" is NaN or +inf, and bounds are combined with
# fmin, because numpy's where and boolean indexing cost several times an
# arithmetic operation. Callers run it under np.errstate(all="ignore").
# --------------------------------------------------------------------------

class _Pairs:

    __slots__ = ("I", "J", "px", "py", "R", "R2", "d2", "over", "wpI", "wpJ", "aI", "aJ")

    def __init__(self, rb: _Robots, I, J):
        self.I, self.J = I, J
        self.px = px = rb.x.take(J) - rb.x.take(I)
        self.py = py = rb.y.take(J) - rb.y.take(I)
        if isinstance(rb.r, float):
            self.R = rb.r + rb.r
        else:
            self.R = rb.r.take(I) + rb.r.take(J)
        self.R2 = R2 = self.R * self.R
        self.d2 = px * px + py * py
        self.over = self.d2 <= R2
        vxI, vyI, vxJ, vyJ = rb.vx.take(I), rb.vy.take(I), rb.vx.take(J), rb.vy.take(J)
        mpx, mpy = -px, -py
        # v_I.p and v_J.(-p), which the ray-mode pruning reuses
        self.wpI = vxI * px + vyI * py
        self.wpJ = vxJ * mpx + vyJ * mpy
        # "heads toward the other as if it stood still": v in VO^inf
        self.aI = vo_contains_xy(vxI, vyI, px, py, R2, math.inf, rb.ww.take(I), self.wpI)
        self.aJ = vo_contains_xy(vxJ, vyJ, mpx, mpy, R2, math.inf, rb.ww.take(J), self.wpJ)

    def situation(self):
        code = self.aI.astype(np.int8) + 2 * self.aJ.astype(np.int8)
        return np.where(self.over, np.int8(Situation.OVERLAP), code).astype(np.int8)


def _ray_tasks(rb: _Robots, pr: _Pairs, tau, prune):
    I, J = pr.I, pr.J
    aI, aJ = pr.aI, pr.aJ
    nov = ~pr.over
    slower_I = rb.speed.take(I) < rb.speed.take(J)
    # out-out: the slower adapts; on equal speeds the lower index is the
    # obstacle (callers pass I < J). At most one robot of a pair adapts here.
    ray_I = nov & ~aJ & (aI | slower_I)
    ray_J = nov & ~aI & (aJ | ~slower_I)
    if prune:
        px, py, d2 = pr.px, pr.py, pr.d2
        d = np.sqrt(d2)
        far = (d2 - pr.R * d) / tau
        # one margin for all, which also covers the entry tests' slack
        far -= rb.prune_slack * d
        capI, capJ = rb.cap.take(I), rb.cap.take(J)
        # a.p + cap max(b.p, 0) with a = -v_obstacle, p from adapter to obstacle
        bp = rb.bx.take(I) * px + rb.by.take(I) * py
        ray_I &= pr.wpJ + capI * np.maximum(bp, 0.0) >= far
        bp = rb.bx.take(J) * px + rb.by.take(J) * py
        ray_J &= pr.wpI + capJ * np.maximum(-bp, 0.0) >= far
        ray_I &= capI > 0
        ray_J &= capJ > 0
    else:
        ray_I &= rb.sig.take(I) != 0
        ray_J &= rb.sig.take(J) != 0
    k = np.flatnonzero(ray_I | ray_J)
    is_I = ray_I.take(k)
    Ik, Jk = I.take(k), J.take(k)
    A = Jk + (Ik - Jk) * is_I
    O = Ik + Jk - A
    # p from the adapter to the obstacle: (px, py) or its exact negation
    sgn = is_I * 2.0 - 1.0
    px = pr.px.take(k) * sgn
    py = pr.py.take(k) * sgn
    d2 = pr.d2.take(k)
    R = _sub(pr.R, k)
    vxO, vyO = rb.vx.take(O), rb.vy.take(O)
    tol = TOL * (rb.nb.take(A) + rb.na.take(O))
    u = line_entry_xy(-vxO, -vyO, rb.bx.take(A), rb.by.take(A), px, py, R, R * R, d2, tau, tol)
    return A, O, u


def _shared_bound(rb: _Robots, i, tc, tau):
    lam = np.where(tc == np.inf, np.inf, tc / tau)
    return np.where(rb.sig.take(i) == rb.sv.take(i), lam * rb.speed.take(i), np.inf)


def _contact_times(rb: _Robots, pr: _Pairs, k):
    I, J = pr.I.take(k), pr.J.take(k)
    w0x = rb.vx.take(I) - rb.vx.take(J)
    w0y = rb.vy.take(I) - rb.vy.take(J)
    return I, J, contact_time_xy(w0x, w0y, pr.px.take(k), pr.py.take(k), _sub(pr.R2, k), pr.d2.take(k))


def _shared_tasks(rb: _Robots, pr: _Pairs, tau):
    I, J, tc = _contact_times(rb, pr, np.flatnonzero(~pr.over & pr.aI & pr.aJ))
    A = np.concatenate((I, J))
    O = np.concatenate((J, I))
    u = np.concatenate((_shared_bound(rb, I, tc, tau), _shared_bound(rb, J, tc, tau)))
    return A, O, u


def _overlap_bound(rb: _Robots, i, j, phx, phy):
    hx, hy = rb.hx.take(i), rb.hy.take(i)
    k = rb.sig.take(i) * (hx * phx + hy * phy)
    num = rb.vx.take(j) * phx + rb.vy.take(j) * phy
    return np.where(k > 0, np.maximum(0.0, num / k), np.inf)


def _overlap_tasks(rb: _Robots, pr: _Pairs):
    k = np.flatnonzero(pr.over)
    I, J = pr.I.take(k), pr.J.take(k)
    dn = np.sqrt(pr.d2.take(k))
    ux = pr.px.take(k) / dn
    uy = pr.py.take(k) / dn
    # coincident robots: each takes its own heading as the direction to the other
    same = dn == 0
    uI = _overlap_bound(rb, I, J, np.where(same, rb.hx.take(I), ux), np.where(same, rb.hy.take(I), uy))
    uJ = _overlap_bound(rb, J, I, np.where(same, rb.hx.take(J), -ux), np.where(same, rb.hy.take(J), -uy))
    return np.concatenate((I, J)), np.concatenate((J, I)), np.concatenate((uI, uJ))


def _pair_tasks(rb: _Robots, I, J, tau, prune=False):
    pr = _Pairs(rb, I, J)
    parts = [_ray_tasks(rb, pr, tau, prune), _shared_tasks(rb, pr, tau)]
    if pr.over.any():
        parts.append(_overlap_tasks(rb, pr))
    A = np.concatenate([p[0] for p in parts])
    O = np.concatenate([p[1] for p in parts])
    u = np.concatenate([p[2] for p in parts])
    return pr, A, O, u


# --------------------------------------------------------------------------
# execution paths: each returns u_i (m/s), before the sign of v_ref
# --------------------------------------------------------------------------

@lru_cache(maxsize=16)
def _upper_pairs(n):
    I, J = (a.astype(np.intp) for a in np.triu_indices(n, 1))
    I.flags.writeable = J.flags.writeable = False  # shared by every call
    return I, J


def _pair_chunks(n):
    if n * (n - 1) // 2 <= CHUNK_PAIRS:
        yield _upper_pairs(n)
        return
    rows = max(1, CHUNK_PAIRS // n)
    for i0 in range(0, n - 1, rows):
        i1 = min(n - 1, i0 + rows)
        counts = n - 1 - np.arange(i0, i1)
        I = np.repeat(np.arange(i0, i1), counts)
        # J runs from i+1 to n-1 within each row
        start = np.cumsum(counts) - counts
        J = np.arange(I.size) - np.repeat(start, counts) + I + 1
        yield I, J


def _solve_all_pairs(rb: _Robots, tau):
    u = rb.cap.copy()
    for I, J in _pair_chunks(rb.n):
        _, A, _, ub = _pair_tasks(rb, I, J, tau, prune=True)
        np.fmin.at(u, A, ub)
    return u


def _solve_pruned(rb: _Robots, tau):
    from scipy.spatial import cKDTree

    pts = np.column_stack((rb.x, rb.y))
    sp_max = float(rb.speed.max())
    R_max = 2.0 * rb.r_max
    # stage 1: every pair a ray-mode or overlap bound can come from
    # (the margin also covers the entry tests' slack, see _ray_tasks)
    r1 = ((R_max + (float(rb.cap.max()) + sp_max) * tau) * (1.0 + PRUNE_REL) + PRUNE_ABS
          + tau * PRUNE_REL * (float(rb.na.max()) + 2.0))
    if _too_many_pairs(pts, r1):
        return _solve_all_pairs(rb, tau)
    tree = cKDTree(pts, balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(r1, output_type="ndarray")
    u = rb.cap.copy()
    for c0 in range(0, len(pairs), CHUNK_PAIRS):
        chunk = pairs[c0:c0 + CHUNK_PAIRS].T.copy()
        _, A, _, ub = _pair_tasks(rb, chunk[0], chunk[1], tau, prune=True)
        np.fmin.at(u, A, ub)
    # stage 2: far in-in partners (see the module docstring)
    for I, J in _far_in_in_candidates(rb, pts, u, tau, r1, R_max, sp_max):
        pr = _Pairs(rb, I, J)
        i, _, tc = _contact_times(rb, pr, np.flatnonzero(~pr.over & pr.aI & pr.aJ))
        np.fmin.at(u, i, _shared_bound(rb, i, tc, tau))
    return u


def _too_many_pairs(pts, r):
    n = len(pts)
    if n * (n - 1) // 2 <= PRUNED_MAX_PAIRS:
        return False
    xs = np.sort(pts[:, 0])
    strip = np.searchsorted(xs, xs + r, side="right") - np.arange(1, n + 1)
    return int(strip.sum()) > PRUNED_MAX_PAIRS


#: Samples per chunk of the far in-in search.
_FAR_CHUNK = 1 << 12
_NEIGHBOUR_CELLS = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)], dtype=np.intp)


def _far_in_in_candidates(rb: _Robots, pts, u, tau, r1, R_max, sp_max):
    speed = rb.speed
    active = (rb.sig == rb.sv) & (rb.sv != 0)
    reach = tau * u * (speed + sp_max) / speed * (1.0 + PRUNE_REL) + PRUNE_ABS + R_max
    # (per coordinate: contiguous reductions are much cheaper than axis=0 on pts)
    lo_x, lo_y = rb.x.min(), rb.y.min()
    span_x, span_y = rb.x.max() - lo_x, rb.y.max() - lo_y
    reach = np.minimum(reach, float(np.hypot(span_x, span_y)) + R_max)
    t0 = math.sqrt(max(0.0, (r1 * (1.0 - PRUNE_REL)) ** 2 - R_max * R_max)) - PRUNE_ABS
    idx = np.flatnonzero(active & (reach > t0))
    if idx.size == 0:
        return
    # the grid: robots sorted by cell, with each cell's first slot and count
    n = rb.n
    g = 1.5 * R_max
    if (span_x // g + 1) * (span_y // g + 1) > 4 * n + 4096:
        # a sparse crowd (or outliers): coarser cells keep the grid O(n)
        g = max(g, math.sqrt(span_x * span_y / (4 * n + 4096)) * 1.01)
    cells_x = int(span_x // g) + 1
    cells_y = int(span_y // g) + 1
    # (1.01: the strip test's margins must stay inside the 3 x 3 cells)
    step = 2.0 * math.sqrt(g * g - (1.01 * R_max) ** 2)
    # two empty cells of padding on each side: the 3 x 3 cells around any
    # sample within one cell of the crowd are inside, with no bounds checks
    width = cells_x + 4
    cell = (((rb.y - lo_y) // g).astype(np.intp) + 2) * width + ((rb.x - lo_x) // g).astype(np.intp) + 2
    n_cells = width * (cells_y + 4)
    # the same stable order; 16-bit keys take numpy's radix sort
    order = np.argsort(cell.astype(np.int16) if n_cells <= 1 << 15 else cell, kind="stable")
    count = np.bincount(cell, minlength=n_cells)
    first = np.cumsum(count) - count
    around = (_NEIGHBOUR_CELLS[:, 1] * width + _NEIGHBOUR_CELLS[:, 0])[None, :]
    sx = rb.sv * rb.hx
    sy = rb.sv * rb.hy
    lat_max = R_max * (1.0 + PRUNE_REL) + PRUNE_ABS
    # sample k sits at t0 + (k + 1/2) step and covers step/2 on either side
    n_samples = np.ceil((reach.take(idx) - t0) / step).astype(np.intp)
    csum = np.cumsum(n_samples)
    splits = np.searchsorted(csum, np.arange(_FAR_CHUNK, int(csum[-1]), _FAR_CHUNK))
    for own, ns in zip(np.split(idx, splits), np.split(n_samples, splits)):
        if own.size == 0:
            continue
        owner = np.repeat(own, ns)
        t = t0 + (np.arange(owner.size) - np.repeat(np.cumsum(ns) - ns, ns) + 0.5) * step
        qx = ((rb.x.take(owner) + t * sx.take(owner) - lo_x) // g).astype(np.intp)
        qy = ((rb.y.take(owner) + t * sy.take(owner) - lo_y) // g).astype(np.intp)
        # samples more than one cell off the crowd see no robot
        near = np.flatnonzero((qx >= -1) & (qx <= cells_x) & (qy >= -1) & (qy <= cells_y))
        owner = owner.take(near)
        c = (((qy.take(near) + 2) * width + qx.take(near) + 2)[:, None] + around).ravel()
        cnt = count.take(c)
        total = int(cnt.sum())
        if total == 0:
            continue
        # the non-empty cells, and one repeat: each candidate's cell among them
        nz = np.flatnonzero(cnt)
        cnt = cnt.take(nz)
        k = np.repeat(np.arange(nz.size), cnt)
        slot = (first.take(c.take(nz)) - (np.cumsum(cnt) - cnt)).take(k) + np.arange(total)
        J = order.take(slot)
        I = owner.take(nz.take(k) // len(_NEIGHBOUR_CELLS))
        # exact strip test: lateral offset <= R_max, ahead by t0 .. reach
        dxp = rb.x.take(J) - rb.x.take(I)
        dyp = rb.y.take(J) - rb.y.take(I)
        sxi, syi = sx.take(I), sy.take(I)
        along = dxp * sxi + dyp * syi
        lateral = np.abs(sxi * dyp - syi * dxp)
        keep = np.flatnonzero((lateral <= lat_max) & (along >= t0 - lat_max)
                              & (along <= reach.take(I)) & (I != J))
        if keep.size:
            yield I.take(keep), J.take(keep)


def choose_path(n, tau):
    if n <= SCALAR_MAX_N:
        return "scalar"
    if n >= PRUNED_MIN_N and tau != math.inf:
        return "pruned"
    return "all_pairs"


PATHS = ("scalar", "all_pairs", "pruned")


def _solve(shaped, path):
    P, th, v, vr, r, vm, tau = shaped
    n = P.shape[0]
    if path == "auto":
        path = choose_path(n, tau)
    if path not in PATHS:
        raise ValueError(f"path must be 'auto' or one of {PATHS}; got {path!r}")
    if n == 0:
        _check_values((P, th, v, vr, r, vm))  # a scalar radius or v_max may still be wrong
        return np.zeros(0)
    if path == "scalar":
        lists = (P.tolist(), th.tolist(), v.tolist(), vr.tolist(),
                 r.tolist() if r.ndim else [float(r)], vm.tolist() if vm.ndim else [float(vm)])
        _check_lists(lists, shaped)
        hx = np.cos(th).tolist()
        hy = np.sin(th).tolist()
        r_l = lists[4] if r.ndim else lists[4] * n
        vm_l = lists[5] if vm.ndim else lists[5] * n
        return np.array(_scalar_solve(lists[0], hx, hy, lists[2], lists[3], r_l, vm_l, tau))
    _check_values((P, th, v, vr, r, vm))
    rb = _Robots(P, np.cos(th), np.sin(th), v, vr, r, vm)
    with np.errstate(all="ignore"):
        u = _solve_all_pairs(rb, tau) if path == "all_pairs" else _solve_pruned(rb, tau)
    # + 0.0 turns -0.0 into 0.0, so every path returns the same bytes
    return rb.sig * u + 0.0


def lvca_filter_path(path, positions, headings, speeds, v_ref, radius, v_max, tau):
    return _solve(_shaped(positions, headings, speeds, v_ref, radius, v_max, tau), path)
