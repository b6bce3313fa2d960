"""The readable numpy reference of the LVCA kernel (docs/method.md).

Every ordered pair is evaluated, with no pruning, from the geometry of
:mod:`lvca.geometry`, vectorised over the unordered pairs i < j. The C
kernel (``lvca/csrc/lvca_kernel.c``) repeats these operations in the same
order, and the tests compare the two with ``==`` on every test scene, the
pruned kernel included. cos and sin of the headings come from the kernel
(:func:`lvca._kernel.headings`), the only place where either evaluates
trigonometry, so the two cannot differ there either.

Inside, "no bound" is NaN or +inf (``x / False``), and bounds are combined
by minima that ignore NaN; the outputs hold +inf instead of NaN, and
+ 0.0 turns every -0.0 into 0.0.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from . import _kernel
from .geometry import TOL, contact_time_xy, line_entry_xy, vo_contains_xy

#: Situation codes (lvca.Situation), as the kernel numbers them.
SELF, OUT_OUT, IN_OUT, OUT_IN, IN_IN, OVERLAP = -1, 0, 1, 2, 3, 4
# the situation seen from j, indexed by the one seen from i (SELF at -1)
_SWAP = np.array([0, 2, 1, 3, 4, -1], dtype=np.int8)


def robots(theta, v, v_ref, v_max):
    """Per-robot quantities of one snapshot (m/s unless noted).

    h = (cos theta, sin theta) from the kernel; the velocity v h; its
    |.|^2 (m^2/s^2); |v|; sign(v); sigma = sign(v_ref); the cap
    min(|v_ref|, v_max); the ray direction sigma h; and the L1 norms of
    both, which scale the entry tests' tolerance (lvca.geometry.TOL).
    """
    hx, hy = _kernel.headings(theta)
    rb = SimpleNamespace(hx=hx, hy=hy)
    rb.vx = v * hx
    rb.vy = v * hy
    rb.ww = rb.vx * rb.vx + rb.vy * rb.vy
    rb.speed = np.abs(v)
    rb.sv = np.sign(v)
    rb.sig = np.sign(v_ref)
    rb.cap = np.minimum(np.abs(v_ref), v_max)
    rb.bx = rb.sig * hx
    rb.by = rb.sig * hy
    rb.nb = np.abs(rb.bx) + np.abs(rb.by)
    rb.na = np.abs(rb.vx) + np.abs(rb.vy)
    return rb


def pair_tasks(P, r, rb, tau, I, J):
    """Situations (seen from I) and every bound of the pairs (I[k], J[k]), I < J.

    Returns ``(code, A, O, u)``: the int8 situation per pair, and one row per
    bound: the robot A it bounds, the other robot O, and u_AO (m/s; NaN or
    inf for none). Run under ``np.errstate(all="ignore")``.
    """
    px = P[J, 0] - P[I, 0]
    py = P[J, 1] - P[I, 1]
    R = r[I] + r[J]
    R2 = R * R
    d2 = px * px + py * py
    over = d2 <= R2
    mpx, mpy = -px, -py
    wpI = rb.vx[I] * px + rb.vy[I] * py
    wpJ = rb.vx[J] * mpx + rb.vy[J] * mpy
    # "heads toward the other as if it stood still": v in VO^inf
    aI = vo_contains_xy(rb.vx[I], rb.vy[I], px, py, R2, math.inf, rb.ww[I], wpI)
    aJ = vo_contains_xy(rb.vx[J], rb.vy[J], mpx, mpy, R2, math.inf, rb.ww[J], wpJ)
    code = np.where(over, np.int8(OVERLAP), aI.astype(np.int8) + 2 * aJ.astype(np.int8)).astype(np.int8)
    A, O, u = [], [], []

    # ray mode (in-out, out-in, out-out): one robot adapts, the other is the
    # obstacle; in out-out the slower adapts, and on equal speeds the lower
    # index (I) is the obstacle
    slower_I = rb.speed[I] < rb.speed[J]
    ray_I = ~over & ~aJ & (aI | slower_I)
    ray_J = ~over & ~aI & (aJ | ~slower_I)
    for ray, a, o, sgn in ((ray_I, I, J, 1.0), (ray_J, J, I, -1.0)):
        k = np.flatnonzero(ray & (rb.sig[a] != 0))
        a, o = a[k], o[k]
        # the line w(s) = -v_o + s sigma_a h_a, with p from a to o
        tol = TOL * (rb.nb[a] + rb.na[o])
        Rk = R[k]
        A.append(a)
        O.append(o)
        u.append(line_entry_xy(-rb.vx[o], -rb.vy[o], rb.bx[a], rb.by[a], px[k] * sgn, py[k] * sgn,
                               Rk, Rk * Rk, d2[k], tau, tol))

    # shared mode (in-in, paper eq. 12): lambda_lim = t_c / tau at w0 = v_I - v_J,
    # u = lambda_lim |v|, free for a robot commanded against its motion
    k = np.flatnonzero(~over & aI & aJ)
    tc = contact_time_xy(rb.vx[I[k]] - rb.vx[J[k]], rb.vy[I[k]] - rb.vy[J[k]], px[k], py[k], R2[k], d2[k])
    lam = np.where(tc == np.inf, np.inf, tc / tau)
    for a, o in ((I[k], J[k]), (J[k], I[k])):
        A.append(a)
        O.append(o)
        u.append(np.where(rb.sig[a] == rb.sv[a], lam * rb.speed[a], np.inf))

    # overlap: neither may shrink the gap; coincident robots take their own
    # heading as the direction to the other
    k = np.flatnonzero(over)
    dn = np.sqrt(d2[k])
    ux = px[k] / dn
    uy = py[k] / dn
    same = dn == 0
    for a, o, sgn in ((I[k], J[k], 1.0), (J[k], I[k], -1.0)):
        phx = np.where(same, rb.hx[a], ux * sgn)
        phy = np.where(same, rb.hy[a], uy * sgn)
        kk = rb.sig[a] * (rb.hx[a] * phx + rb.hy[a] * phy)
        num = rb.vx[o] * phx + rb.vy[o] * phy
        A.append(a)
        O.append(o)
        u.append(np.where(kk > 0, np.maximum(0.0, num / kk), np.inf))
    return code, np.concatenate(A), np.concatenate(O), np.concatenate(u)


def diagnose(P, theta, v, v_ref, radius, v_max, tau):
    """The reference of ``lvca._kernel.diagnose``, on checked float64 inputs.

    Parameters are as :func:`lvca.lvca_filter`'s, with radius and v_max
    scalars or (n,) arrays. Returns ``(situation, pair_bound, binding,
    v_new)``: (n, n) int8 situations and u_ij (m/s, inf for none), the
    binding neighbours (int64, -1 for none) and v_new (m/s, paper eq. 13).
    """
    P = np.asarray(P, dtype=float).reshape(-1, 2)
    n = len(P)
    r = np.broadcast_to(np.asarray(radius, dtype=float), (n,))
    vm = np.broadcast_to(np.asarray(v_max, dtype=float), (n,))
    situation = np.full((n, n), np.int8(SELF), dtype=np.int8)
    pair_bound = np.full((n, n), np.inf)
    if n == 0:
        return situation, pair_bound, np.zeros(0, dtype=np.int64), np.zeros(0)
    with np.errstate(all="ignore"):
        rb = robots(np.asarray(theta, dtype=float), v, v_ref, vm)
        I, J = (a.astype(np.intp) for a in np.triu_indices(n, 1))
        code, A, O, u = pair_tasks(P, r, rb, tau, I, J)
        situation[I, J] = code
        situation[J, I] = _SWAP[code]
        pair_bound[A, O] = np.where(np.isnan(u), np.inf, u) + 0.0
        best = pair_bound.argmin(axis=1)
        best_u = pair_bound[np.arange(n), best]
        binding = np.where((best_u < rb.cap) & (rb.sig != 0), best, -1).astype(np.int64)
        v_new = rb.sig * np.minimum(rb.cap, best_u) + 0.0
    return situation, pair_bound, binding, v_new
