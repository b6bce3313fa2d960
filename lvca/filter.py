"""The LVCA filter: a new linear reference per robot (lvca.md; paper eqs. 7-13).

``lvca_filter`` is the fast call the co-simulation master makes at every
communication step; ``lvca_filter_diagnostics`` gives the same v_new together
with what explains it (situations, bounds, binding neighbours, forces).

Execution paths, chosen by :func:`choose_path`, all bit-identical:

- ``"scalar"``: pure Python over all pairs, for tiny n (the paper's n = 4),
  where numpy's per-call overhead would dominate (:mod:`lvca._scalar`);
- ``"all_pairs"``: numpy over all unordered pairs, in chunks that keep memory
  bounded; always used with tau = inf, where nothing can be pruned;
- ``"pruned"``: a cKDTree neighbour search that skips pairs that cannot bind.

Every path computes each pair's bound with the same floating-point
operations in the same order, and a robot's bound is a minimum (exact, and
independent of order), so the paths agree to the last bit (the tests check
every path against the unpruned ``lvca_filter_diagnostics``).

Pruning. VO^tau lies in the half-plane w.p >= |p| (|p| - R) / tau, so a
ray-mode task whose ray w(s), s in [0, cap_i], stays out of it cannot bind
robot i (cap_i = min(|v_ref_i|, v_max_i)); every path skips such tasks,
with margins far above rounding. This implies the spec's last paragraph:
a pair whose gap exceeds (v_i^max + |v_j|) tau cannot bind in ray mode, and
the pruned path's cKDTree search keeps only pairs within
2 max r + (max cap + max |v|) tau. But the spec's bound does not hold for
the shared mode (in-in): there u_ij = (t_c / tau) |v_i|, and a slow robot
heading at a fast one far away gets a bound below its command. Example: i
creeping at 0.05 m/s along +x, j 20 m ahead at 0.5 m/s along -x, R = 1 m,
tau = 5 s: u_ij = 19 / 0.55 / 5 * 0.05 = 0.345 m/s although the gap is
19 m. To stay identical to the all-pairs result, the pruned path also walks
each robot's own ray for such far in-in partners, up to the distance where
their bound (>= gap |v_i| / (tau (|v_i| + |v_j|))) cannot go below the
robot's bound from its near pairs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache

import numpy as np

from . import _scalar
from .errors import InputError
from .geometry import TOL, contact_time_xy, line_entry_xy, vo_contains_xy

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


class Situation(IntEnum):
    """Situation of an ordered pair (i, j), seen from robot i (paper §4.1-4.4).

    ``IN`` means "heads toward the other as if it stood still":
    v_i in VO^inf_{i|j}. The first word is robot i, the second robot j.
    """

    #: Diagonal sentinel of the (n, n) situation matrix: a robot and itself.
    SELF = -1
    #: Neither heads toward the other: the slower adapts (ties: higher index).
    OUT_OUT = 0
    #: i heads toward j, j does not: i adapts, j is the obstacle.
    IN_OUT = 1
    #: j heads toward i, i does not: j adapts, i is the obstacle (no bound on i).
    OUT_IN = 2
    #: Both head toward each other: both adapt by one factor (paper eq. 12).
    IN_IN = 3
    #: |p_j - p_i| <= r_i + r_j: the overlap rule applies to both.
    OVERLAP = 4


# Situation seen from j, indexed by the situation seen from i (SELF at -1).
_SWAP = np.array([0, 2, 1, 3, 4, -1], dtype=np.int8)


@dataclass(frozen=True)
class FilterDiagnostics:
    """What the filter computed, for one snapshot (n robots).

    Attributes
    ----------
    v_new : numpy.ndarray, shape (n,)
        New linear reference (m/s), identical to ``lvca_filter``'s.
    situation : numpy.ndarray of int8, shape (n, n)
        ``situation[i, j]`` is the :class:`Situation` of (i, j) seen from i;
        the diagonal holds ``Situation.SELF`` (-1).
    pair_bound : numpy.ndarray, shape (n, n)
        u_ij (m/s), the bound pair (i, j) puts on sigma_i v_new_i; inf where
        it puts none (i is the obstacle, the ray never enters, v_ref_i = 0,
        the diagonal).
    bound : numpy.ndarray, shape (n,)
        u_i = min(|v_ref_i|, v_max_i, min_j u_ij) (m/s), 0 where v_ref_i = 0;
        v_new = sign(v_ref) * bound (paper eq. 13).
    binding : numpy.ndarray of int64, shape (n,)
        The neighbour j whose u_ij is u_i and below min(|v_ref_i|, v_max_i)
        (the lowest such index on ties), or -1 when no pair binds.
    force : numpy.ndarray or None, shape (n,)
        Haptic force (N) of paper eq. 14 when ``k_v`` was given, else None.
    """

    v_new: np.ndarray
    situation: np.ndarray
    pair_bound: np.ndarray
    bound: np.ndarray
    binding: np.ndarray
    force: np.ndarray | None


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
    """Arrays of the right shapes, tau as float; finiteness is checked later."""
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
    """Raise on the first non-finite value, radius <= 0 or v_max < 0 (numpy)."""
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
    """The same checks as :func:`_check_values`, on Python lists (tiny n).

    ``arrays`` starts with the six arrays the lists came from (only their
    shapes are used, and only to report a bad value).
    """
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
    """Per-robot arrays of one snapshot, derived once per call (numpy)."""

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
    """a[k] for an array, a itself for a scalar (a radius shared by all)."""
    return a if isinstance(a, float) else a.take(k)


# --------------------------------------------------------------------------
# the pair kernel, vectorised over pairs (I[k], J[k]), I[k] != J[k]
#
# Inside the kernel "no bound" is NaN or +inf, and bounds are combined with
# fmin, because numpy's where and boolean indexing cost several times an
# arithmetic operation. Callers run it under np.errstate(all="ignore").
# --------------------------------------------------------------------------

class _Pairs:
    """Geometry and classification of pairs (I[k], J[k]), seen from I[k]."""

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
        """Situation code of each pair seen from I (int8)."""
        code = self.aI.astype(np.int8) + 2 * self.aJ.astype(np.int8)
        return np.where(self.over, np.int8(Situation.OVERLAP), code).astype(np.int8)


def _ray_tasks(rb: _Robots, pr: _Pairs, tau, prune):
    """Ray-mode bounds: (adapter, obstacle, u) for pairs where one robot adapts.

    With ``prune``, tasks whose ray cannot reach VO^tau before cap_i are
    skipped: VO^tau lies in the half-plane w.p >= |p| (|p| - R) / tau, and
    the ray's w(s).p for s in [0, cap_i] is at most
    a.p + cap_i max(b.p, 0). Such a task's bound would exceed cap_i, so
    v_new does not change; diagnostics do not prune.
    """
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
    """u_ij = lambda_lim |v_i| with lambda_lim = t_c / tau (paper eq. 12)."""
    lam = np.where(tc == np.inf, np.inf, tc / tau)
    return np.where(rb.sig.take(i) == rb.sv.take(i), lam * rb.speed.take(i), np.inf)


def _contact_times(rb: _Robots, pr: _Pairs, k):
    """t_c (s) of pairs k at their current relative velocity v_I - v_J."""
    I, J = pr.I.take(k), pr.J.take(k)
    w0x = rb.vx.take(I) - rb.vx.take(J)
    w0y = rb.vy.take(I) - rb.vy.take(J)
    return I, J, contact_time_xy(w0x, w0y, pr.px.take(k), pr.py.take(k), _sub(pr.R2, k), pr.d2.take(k))


def _shared_tasks(rb: _Robots, pr: _Pairs, tau):
    """Shared-mode bounds (in-in) for both robots of each pair."""
    I, J, tc = _contact_times(rb, pr, np.flatnonzero(~pr.over & pr.aI & pr.aJ))
    A = np.concatenate((I, J))
    O = np.concatenate((J, I))
    u = np.concatenate((_shared_bound(rb, I, tc, tau), _shared_bound(rb, J, tc, tau)))
    return A, O, u


def _overlap_bound(rb: _Robots, i, j, phx, phy):
    """Overlap rule for robot i: keep the gap from shrinking (lvca.md, Overlap)."""
    hx, hy = rb.hx.take(i), rb.hy.take(i)
    k = rb.sig.take(i) * (hx * phx + hy * phy)
    num = rb.vx.take(j) * phx + rb.vy.take(j) * phy
    return np.where(k > 0, np.maximum(0.0, num / k), np.inf)


def _overlap_tasks(rb: _Robots, pr: _Pairs):
    """Overlap bounds for both robots of each overlapping pair."""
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
    """All bounds that pairs (I, J), I < J, put on either robot: pairs, (A, O, u)."""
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
    """Every unordered pair (i < j), in chunks of at most about CHUNK_PAIRS."""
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
    """Cheap upper bound on the pairs within r: pairs within r along x."""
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
    """Chunks (I, J) of ordered pairs beyond stage 1 whose in-in bound may be below u_I.

    v_i in VO^inf means that p_j lies within R of i's ray p_i + t s_i,
    s_i = sign(v_i) h_i. Binding needs a gap below
    G_i = tau u_i (|v_i| + max |v_j|) / |v_i|, since t_c >= gap / |w0|. The
    search walks each ray from t0 = sqrt(r1^2 - R_max^2) (closer partners
    were in stage 1) to G_i + R_max, on a grid of cells of side
    g = 1.5 R_max: the 3 x 3 cells around samples spaced
    step = 2 sqrt(g^2 - R_max^2) cover the strip of half-width R_max over
    step/2 on either side of the sample; the candidates are then tested
    exactly (with the pruning margins). A partner may come twice.
    """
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
    """The execution path ``lvca_filter`` uses for n robots and horizon tau (s).

    Returns ``"scalar"`` for n <= :data:`SCALAR_MAX_N`, ``"pruned"`` for
    n >= :data:`PRUNED_MIN_N` with finite tau, else ``"all_pairs"``.
    """
    if n <= SCALAR_MAX_N:
        return "scalar"
    if n >= PRUNED_MIN_N and tau != math.inf:
        return "pruned"
    return "all_pairs"


PATHS = ("scalar", "all_pairs", "pruned")


def _solve(shaped, path):
    """v_new (m/s) from shaped inputs on the given path."""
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
        return np.array(_scalar.solve(lists[0], hx, hy, lists[2], lists[3], r_l, vm_l, tau))
    _check_values((P, th, v, vr, r, vm))
    rb = _Robots(P, np.cos(th), np.sin(th), v, vr, r, vm)
    with np.errstate(all="ignore"):
        u = _solve_all_pairs(rb, tau) if path == "all_pairs" else _solve_pruned(rb, tau)
    # + 0.0 turns -0.0 into 0.0, so every path returns the same bytes
    return rb.sig * u + 0.0


# --------------------------------------------------------------------------
# public calls
# --------------------------------------------------------------------------

def lvca_filter(positions, headings, speeds, v_ref, radius, v_max, tau) -> np.ndarray:
    """New linear velocity references v_new (lvca.md; paper eqs. 7-13).

    v_new_i = sign(v_ref_i) * min(|v_ref_i|, v_max_i, min_j u_ij), where u_ij
    is the bound pair (i, j) puts on robot i in its situation (paper
    §4.1-4.4, eqs. 8-12, and the overlap rule). omega is not the filter's
    business: the caller passes omega_ref through untouched. The filter holds
    no state and uses one snapshot, so no result depends on robot order
    (except the documented out-out tie: on equal speeds the lower index is
    the obstacle).

    Parameters
    ----------
    positions : array_like, shape (n, 2)
        Robot positions p_i (m). Strided views are fine.
    headings : array_like, shape (n,)
        Headings theta_i (rad).
    speeds : array_like, shape (n,)
        Current signed forward speeds v_i (m/s), negative when reversing.
    v_ref : array_like, shape (n,)
        The operators' linear references (m/s).
    radius : float or array_like, shape (n,)
        Safety radii r_i (m), > 0.
    v_max : float or array_like, shape (n,)
        Largest admissible |v| per robot (m/s), >= 0.
    tau : float
        Time horizon (s), > 0; ``math.inf`` is allowed.

    Returns
    -------
    numpy.ndarray, shape (n,)
        v_new (m/s): |v_new| <= |v_ref|, and sign(v_new) = sign(v_ref) or 0.

    Raises
    ------
    lvca.InputError (a ValueError)
        On mismatched shapes (both shapes are given), a NaN or infinite value
        (field and robot index are given), radius <= 0, v_max < 0, tau <= 0.
    """
    return _solve(_shaped(positions, headings, speeds, v_ref, radius, v_max, tau), "auto")


def lvca_filter_path(path, positions, headings, speeds, v_ref, radius, v_max, tau) -> np.ndarray:
    """``lvca_filter`` on a chosen execution path: "scalar", "all_pairs" or "pruned".

    For tests and benchmarks; every path returns the same bits. Arguments
    and result as :func:`lvca_filter`.
    """
    return _solve(_shaped(positions, headings, speeds, v_ref, radius, v_max, tau), path)


def lvca_filter_diagnostics(positions, headings, speeds, v_ref, radius, v_max, tau,
                            k_v=None) -> FilterDiagnostics:
    """``lvca_filter`` plus what explains its result, for analysis and plots.

    Every pair is evaluated, with no pruning, into (n, n) matrices (so n^2
    memory: meant for the paper's handful of robots, fine up to a few
    thousand), and v_new is derived from them; it equals ``lvca_filter``'s
    bit for bit, which the tests use to check the pruned paths.

    Parameters
    ----------
    positions, headings, speeds, v_ref, radius, v_max, tau
        As in :func:`lvca_filter`.
    k_v : float, optional
        Haptic gain of paper eq. 14 (N*s/m; the paper uses 25 N*s/m). When
        given, the force is computed as well.

    Returns
    -------
    FilterDiagnostics
        v_new, the (n, n) situations and pair bounds, each robot's bound and
        binding neighbour, and the force when k_v is given.
    """
    P, th, v, vr, r, vm, tau = _shaped(positions, headings, speeds, v_ref, radius, v_max, tau)
    n = P.shape[0]
    situation = np.full((n, n), np.int8(Situation.SELF), dtype=np.int8)
    pair_bound = np.full((n, n), np.inf)
    _check_values((P, th, v, vr, r, vm))
    if n:
        rb = _Robots(P, np.cos(th), np.sin(th), v, vr, r, vm)
        with np.errstate(all="ignore"):
            for I, J in _pair_chunks(n):
                pr, A, O, u = _pair_tasks(rb, I, J, tau)
                code = pr.situation()
                situation[I, J] = code
                situation[J, I] = _SWAP[code]
                pair_bound[A, O] = np.where(np.isnan(u), np.inf, u)
        best = pair_bound.argmin(axis=1)
        best_u = pair_bound[np.arange(n), best]
        binding = np.where((best_u < rb.cap) & (rb.sig != 0), best, -1).astype(np.int64)
        # paper eq. 13: v_new = sigma min(|v_ref|, v_max, min_j u_ij)
        v_new = rb.sig * np.minimum(rb.cap, best_u) + 0.0
    else:
        v_new, binding = np.zeros(0), np.zeros(0, dtype=np.int64)
    force = None if k_v is None else haptic_force(vr, v_new, k_v)
    return FilterDiagnostics(
        v_new=v_new,
        situation=situation,
        pair_bound=pair_bound,
        bound=np.abs(v_new),
        binding=binding,
        force=force,
    )


def haptic_force(v_ref, v_new, k_v) -> np.ndarray:
    """Haptic force of paper eq. 14: f = -k_v (v_ref - v_new), in N.

    Parameters
    ----------
    v_ref, v_new : array_like, same shape
        Operator reference and filtered reference (m/s).
    k_v : float
        Gain (N*s/m), finite; the paper uses 25 N*s/m.

    Returns
    -------
    numpy.ndarray
        The force (N): zero when the command is not cut, and pushing against
        the command when it is.
    """
    if not math.isfinite(k_v):
        raise InputError(f"k_v = {k_v!r} N*s/m: the haptic gain must be finite")
    return -k_v * (np.asarray(v_ref, dtype=float) - np.asarray(v_new, dtype=float))
