"""Pure-Python execution path of the LVCA filter, for tiny n.

At n = 4 a numpy call costs more than the arithmetic it does, so this path
runs the pair kernel of :mod:`lvca.filter` and :mod:`lvca.geometry` on Python
floats. It must give the same bits: every expression below repeats the
vectorised one operation for operation, in the same order (see the
functions named in each docstring). A test compares both paths with ==.

Python floats are IEEE doubles and + - * / math.sqrt are correctly rounded,
as in numpy. Headings arrive as cos/sin computed by numpy, so no
trigonometry is evaluated here.
"""
from __future__ import annotations

import math

from .geometry import TOL

_INF = math.inf
_sqrt = math.sqrt
# mirrors lvca.filter.PRUNE_REL / PRUNE_ABS (asserted equal by the tests)
_PRUNE_REL = 1e-6
_PRUNE_ABS = 1e-6


def _in_cone(wx, wy, px, py, R2):
    """v in VO^inf: :func:`lvca.geometry.vo_contains_xy` with tau = inf."""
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
    """:func:`lvca.geometry.line_entry_xy` on floats."""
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
    """:func:`lvca.geometry.contact_time_xy` on floats."""
    wp = w0x * px + w0y * py
    ww = w0x * w0x + w0y * w0y
    q = d2 - R2
    disc = wp * wp - ww * q
    den = wp + _sqrt(disc if disc > 0.0 else 0.0)
    return q / den if den > 0 else _INF


def _overlap(sig, hx, hy, vxo, vyo, phx, phy):
    """:func:`lvca.filter._overlap_bound` on floats."""
    k = sig * (hx * phx + hy * phy)
    if k > 0:
        u = (vxo * phx + vyo * phy) / k
        return u if u > 0.0 else 0.0
    return _INF


def _sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def solve(P, hx, hy, v, v_ref, radius, v_max, tau):
    """v_new (list of m/s) on Python floats; inputs already validated.

    Parameters are lists: positions [[x, y], ...] (m), cos and sin of the
    headings, speeds (m/s), v_ref (m/s), radius (m), v_max (m/s); tau (s).
    """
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
