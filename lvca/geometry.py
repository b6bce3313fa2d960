"""Geometry of the truncated velocity obstacle VO^tau (docs/method.md, paper eq. 1).

Everything here is a pure function, vectorised over pairs by numpy
broadcasting. The public functions take vectors as arrays of shape (..., 2);
the ``_xy`` kernels below them take the x and y components as separate
arrays, which is what :mod:`lvca.reference` calls, because keeping the two
components apart lets every dot and cross product be written as
``ax*bx + ay*by`` with a fixed order of operations. That order is part of the
contract: the C kernel (``lvca/csrc/lvca_kernel.c``) repeats these exact
operations, so both give bit-identical results.

Only + - * / and sqrt are used per pair (no trigonometry, no hypot): they
are correctly rounded in IEEE 754, in numpy and in C alike. The
``_xy`` kernels let NaN and inf flow (they mean "no entry"); run them under
``np.errstate(all="ignore")``, as the public wrappers and the filter do.

Conventions, for one pair (i, j) seen from robot i:

- ``p = p_j - p_i`` (m), ``R = r_i + r_j`` (m), ``tau`` (s, may be inf);
- VO^tau = {w : exists t in [0, tau] with |t w - p| <= R}, a set of
  relative velocities w = v_i - v_j (m/s);
- for |p| > R it is the cone from the origin tangent to the disc D(p, R),
  cut off by the near arc of the circle |w - p/tau| = R/tau (the "cap").
  Its two legs start at the tangent points of the cap: the left leg is
  p-hat rotated by +asin(R/|p|) (counter-clockwise), the right leg by
  -asin(R/|p|). With tau = inf the legs start at the origin.
"""
from __future__ import annotations

import math

import numpy as np

#: Relative tolerance of the entry tests (cap, legs, entering at s = 0).
#: Every slack it grants is on the safe side: a line that touches the
#: boundary within this tolerance counts as entering, so an exact tangency
#: gives a bound instead of depending on the last bit of rounding.
TOL = 1e-12


# --------------------------------------------------------------------------
# membership
# --------------------------------------------------------------------------

def vo_contains_xy(wx, wy, px, py, R2, tau, ww=None, wp=None):
    """Membership w in VO^tau (docs/method.md, "Membership"), by components.

    Parameters
    ----------
    wx, wy : array_like
        Relative velocity w (m/s).
    px, py : array_like
        Relative position p = p_j - p_i (m).
    R2 : array_like
        Squared combined radius R^2 (m^2).
    tau : float
        Time horizon (s), > 0, may be ``math.inf``.
    ww, wp : array_like, optional
        |w|^2 (m^2/s^2) and w.p (m^2/s) when the caller has them already.

    Returns
    -------
    numpy.ndarray of bool
        True where |t* w - p| <= R with t* = clamp(w.p / |w|^2, 0, tau); for
        w = 0, where |p| <= R. The set is closed: touching is inside.
    """
    if ww is None:
        ww = wx * wx + wy * wy
    if wp is None:
        wp = wx * px + wy * py
    # w = 0 gives 0/0 = nan, which fmax turns into t* = 0: the test below
    # then reads |p| <= R, as the spec says
    t = np.fmax(wp / ww, 0.0)
    if tau != math.inf:
        t = np.minimum(t, tau)
    ex = t * wx - px
    ey = t * wy - py
    return ex * ex + ey * ey <= R2


def vo_contains(w, p, R, tau):
    """Membership w in VO^tau_{i|j} (docs/method.md; paper eq. 1).

    Parameters
    ----------
    w : array_like, shape (..., 2)
        Relative velocity v_i - v_j (m/s).
    p : array_like, shape (..., 2)
        Relative position p_j - p_i (m).
    R : array_like, shape (...)
        Combined radius r_i + r_j (m), > 0.
    tau : float
        Time horizon (s), > 0, may be ``math.inf``.

    Returns
    -------
    numpy.ndarray of bool, shape (...)
        True where some t in [0, tau] has |t w - p| <= R.
    """
    w = np.asarray(w, dtype=float)
    p = np.asarray(p, dtype=float)
    R = np.asarray(R, dtype=float)
    with np.errstate(all="ignore"):
        return vo_contains_xy(w[..., 0], w[..., 1], p[..., 0], p[..., 1], R * R, tau)


# --------------------------------------------------------------------------
# first entry of a line a + s b (s >= 0) into VO^tau, |p| > R
# --------------------------------------------------------------------------

def leg_entries_xy(ax, ay, bx, by, px, py, R, d2, L, tau, tol):
    """Where the line a + s b enters VO^tau through its left or right leg.

    The leg is {mu d : mu >= L / tau} with |d| = 1 and L = sqrt(|p|^2 - R^2);
    it is written here as {kappa l : kappa >= L / (tau |p|^2)} with the
    unnormalised l = L p +/- R p_perp (|l| = |p|^2), which needs no
    trigonometry. Only crossings in the entering direction count.

    Parameters
    ----------
    ax, ay : array_like
        Start a of the line (m/s), assumed outside VO^tau.
    bx, by : array_like
        Direction b of the line (per unit of s; a unit vector in the filter).
    px, py : array_like
        Relative position p (m), |p| > R.
    R, d2, L : array_like
        R (m), |p|^2 (m^2) and sqrt(|p|^2 - R^2) (m).
    tau : float
        Time horizon (s), > 0, may be ``math.inf`` (legs from the origin).
    tol : array_like
        Absolute slack on the velocity plane (m/s), see :data:`TOL`.

    Returns
    -------
    (s_left, s_right) : numpy.ndarray
        max(s, 0) of each leg's crossing, or NaN or +inf where that leg is
        not entered (never a finite number then), so that ``numpy.fmin``
        picks the entry.
    """
    # cross(a, b): the leg parameter's numerator, the same for both legs
    cab = ax * by - ay * bx
    # tangent point of the cap on the leg (the origin for tau = inf), minus slack
    kmin = (L / tau - tol) / d2
    mtol = -tol
    lp = L * px
    lq = L * py
    rq = R * py
    rp = R * px
    # left leg: l = L p + R p_perp, the inside is clockwise of it;
    # right leg: l = L p - R p_perp, the inside is counter-clockwise of it
    llx, lly = lp - rq, lq + rp
    rlx, rly = lp + rq, lq - rp
    det_l = llx * by - lly * bx
    det_r = rlx * by - rly * bx
    out = []
    for lx, ly, det, ok, other in ((llx, lly, det_l, det_l < 0, det_r >= 0),
                                   (rlx, rly, det_r, det_r > 0, det_l <= 0)):
        s = (ax * ly - ay * lx) / det
        kappa = cab / det
        # at the apex (tau = inf, kappa = 0) both legs meet: the line enters
        # only if it also heads inside the other leg
        ok &= (s >= mtol) & (kappa >= kmin) & ((kappa > 0) | other)
        # dividing by False (0) leaves nan or +inf: "no entry" for fmin
        out.append(np.maximum(s, 0.0) / ok)
    return out[0], out[1]


def cap_entry_xy(ax, ay, bx, by, px, py, R, R2, tau, tol):
    """Where the line a + s b enters VO^tau through the cap arc (finite tau).

    The cap is the near arc of |w - p/tau| = R/tau. Multiplied by tau, that
    is |tau w - p| = R, which keeps round cases exact (the spec's static
    check gives s = 0.4 exactly). The entering root of the circle counts if
    it lies on the near arc, (tau w - p).p <= -R^2.

    Parameters
    ----------
    ax, ay, bx, by, px, py : array_like
        As in :func:`leg_entries_xy`.
    R, R2 : array_like
        R (m) and R^2 (m^2).
    tau : float
        Time horizon (s), finite and > 0.
    tol : array_like
        Absolute slack on the velocity plane (m/s).

    Returns
    -------
    numpy.ndarray
        max(s, 0) of the entry, or NaN or +inf where the cap is not entered.
    """
    ex = tau * ax - px
    ey = tau * ay - py
    A = bx * bx + by * by
    beta = bx * ex + by * ey
    C = ex * ex + ey * ey - R2
    disc = beta * beta - A * C
    ttol = tau * tol
    # the line passes within R + tau*tol of the circle's centre: touching counts
    ok = disc >= -2.0 * A * R * ttol
    s = (-beta - np.sqrt(np.maximum(disc, 0.0))) / (tau * A)
    st = s * tau
    # the entering root must lie on the arc that faces the origin (one on the
    # far arc is never the first entry: the line crossed a leg before it)
    ok &= (s >= -tol) & ((ex + st * bx) * px + (ey + st * by) * py
                         <= ttol * (np.abs(px) + np.abs(py)) - R2)
    return np.maximum(s, 0.0) / ok


def line_entry_xy(ax, ay, bx, by, px, py, R, R2, d2, tau, tol):
    """Smallest s >= 0 at which a + s b enters VO^tau, by components.

    The start a must lie outside VO^tau (the ray mode guarantees it); an
    entry within ``tol`` before the start counts as s = 0. Returns NaN or
    +inf where the line never enters. Arguments as in
    :func:`leg_entries_xy` and :func:`cap_entry_xy`.
    """
    L = np.sqrt(d2 - R2)
    # left and right legs: the whole boundary when tau = inf
    s_left, s_right = leg_entries_xy(ax, ay, bx, by, px, py, R, d2, L, tau, tol)
    s = np.fmin(s_left, s_right)
    if tau != math.inf:
        # the cap arc between the legs' starting points
        s = np.fmin(s, cap_entry_xy(ax, ay, bx, by, px, py, R, R2, tau, tol))
    return s


def ray_entry(a, b, p, R, tau):
    """First s >= 0 at which the line w(s) = a + s b is in VO^tau (closed form).

    This is the ray-mode bound of docs/method.md (paper eqs. 8-10, lambda_lim * |v_i|
    per unit of heading): with a = -v_j and b = sigma h_i it is u_ij.

    Parameters
    ----------
    a : array_like, shape (..., 2)
        Start of the line, relative velocity (m/s).
    b : array_like, shape (..., 2)
        Direction of the line, nonzero (m/s per unit of s; unit in the filter).
    p : array_like, shape (..., 2)
        Relative position p_j - p_i (m), |p| > R (no overlap).
    R : array_like, shape (...)
        Combined radius (m), > 0.
    tau : float
        Time horizon (s), > 0, may be ``math.inf``.

    Returns
    -------
    numpy.ndarray, shape (...)
        0 where a is already in VO^tau, inf where the line never enters, else
        the s of the entry point (touching counts, see :data:`TOL`).

    Raises
    ------
    ValueError
        If some pair overlaps (|p| <= R): VO^tau is then the whole plane.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    p = np.asarray(p, dtype=float)
    R = np.asarray(R, dtype=float)
    ax, ay, bx, by, px, py = a[..., 0], a[..., 1], b[..., 0], b[..., 1], p[..., 0], p[..., 1]
    R2 = R * R
    d2 = px * px + py * py
    if np.any(d2 <= R2):
        raise ValueError("ray_entry: some pair overlaps (|p| <= R); VO^tau is the whole plane there")
    tol = TOL * (np.abs(ax) + np.abs(ay) + np.abs(bx) + np.abs(by))
    with np.errstate(all="ignore"):
        s = line_entry_xy(ax, ay, bx, by, px, py, R, R2, d2, tau, tol)
        s = np.where(np.isnan(s), np.inf, s)
        return np.where(vo_contains_xy(ax, ay, px, py, R2, tau), 0.0, s)


# --------------------------------------------------------------------------
# shared mode (in-in, paper eq. 12)
# --------------------------------------------------------------------------

def contact_time_xy(w0x, w0y, px, py, R2, d2):
    """First time of contact t_c (s) at constant relative velocity w0.

    t_c = (w0.p - sqrt((w0.p)^2 - |w0|^2 (|p|^2 - R^2))) / |w0|^2 (docs/method.md,
    shared mode), evaluated in the equivalent form
    (|p|^2 - R^2) / (w0.p + sqrt(...)), which does not cancel when the
    contact is close. Assumes w0 in VO^inf and |p| > R; returns inf where the
    two never touch (w0.p + sqrt(...) <= 0, e.g. w0 = 0).
    """
    wp = w0x * px + w0y * py
    ww = w0x * w0x + w0y * w0y
    q = d2 - R2
    disc = wp * wp - ww * q
    den = wp + np.sqrt(np.maximum(disc, 0.0))
    return np.where(den > 0, q / den, np.inf)


def contact_time(w0, p, R):
    """First time of contact (s) of two discs at constant relative velocity.

    Parameters
    ----------
    w0 : array_like, shape (..., 2)
        Relative velocity v_i - v_j (m/s), inside VO^inf.
    p : array_like, shape (..., 2)
        Relative position p_j - p_i (m), |p| > R.
    R : array_like, shape (...)
        Combined radius (m).

    Returns
    -------
    numpy.ndarray, shape (...)
        t_c (s); lambda_lim = t_c / tau is paper eq. 12's bound.
    """
    w0 = np.asarray(w0, dtype=float)
    p = np.asarray(p, dtype=float)
    R = np.asarray(R, dtype=float)
    px, py = p[..., 0], p[..., 1]
    with np.errstate(all="ignore"):
        return contact_time_xy(w0[..., 0], w0[..., 1], px, py, R * R, px * px + py * py)
