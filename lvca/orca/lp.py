"""The linear programs of ORCA: the 1-D program on one line, the incremental 2-D
program in the speed disc, the 3-D fallback that minimises the largest violation,
and ``solve_lines``, which chains them for one agent."""
from __future__ import annotations

import math

import numpy as np

from .vectors import _violation, det

# |sin| of the angle between two line directions below which they count as
# parallel: their crossing point would be ill-conditioned.
_PARALLEL = 1e-12
# Margin (m/s) a parallel line may be short of admitting a whole line before
# the pair counts as infeasible; absorbs rounding of equal or touching lines.
_FEASIBILITY_SLACK = 1e-12


def lp1_on_line(points, directions, line, radius, target, optimise_direction=False):
    """Best velocity on one line, subject to the earlier lines and the speed disc.

    Parameters
    ----------
    points, directions : ndarray, shape (m, 2)
        The half-planes (m/s; unit directions, admissible side on the left).
    line : int
        Index of the line to optimise on; lines ``0 .. line-1`` constrain it.
    radius : float
        Speed limit v_max, m/s.
    target : ndarray, shape (2,)
        Preferred velocity (m/s), or a unit direction if ``optimise_direction``.
    optimise_direction : bool
        False: the point closest to ``target``. True: the point furthest along
        ``target``.

    Returns
    -------
    feasible : bool
        False if no point of the line is admissible.
    velocity : ndarray, shape (2,) or None
        The optimum on the line, m/s; None when infeasible.
    """
    p = points[line]
    d = directions[line]
    # dot products written out (np.dot goes through BLAS, which may fuse them)
    p_dot_d = p[0] * d[0] + p[1] * d[1]
    discriminant = p_dot_d * p_dot_d + radius * radius - (p[0] * p[0] + p[1] * p[1])
    if discriminant < 0.0:
        # The line misses the speed disc.
        return False, None
    root = math.sqrt(discriminant)
    t_low = -p_dot_d - root
    t_high = -p_dot_d + root

    if line > 0:
        # Along p + t d, line j's margin is a + t b.
        a = det(directions[:line], p - points[:line])
        b = det(directions[:line], d[None, :])
        parallel = np.abs(b) <= _PARALLEL
        if np.any(a[parallel] < -_FEASIBILITY_SLACK):
            # A parallel line j excludes the whole line.
            return False, None
        crossing = -a[~parallel] / b[~parallel]
        rising = b[~parallel] > 0.0
        if rising.any():
            # Line j bounds the segment from below.
            t_low = max(t_low, float(crossing[rising].max()))
        if (~rising).any():
            # Line j bounds the segment from above.
            t_high = min(t_high, float(crossing[~rising].min()))
        if t_low > t_high:
            if t_low - t_high > _FEASIBILITY_SLACK:
                return False, None
            # Zero width up to rounding (lines crossing on the segment): one
            # point, the middle; the same slack as for parallel lines.
            t_low = t_high = 0.5 * (t_low + t_high)

    if optimise_direction:
        # Linear objective: take the end of the segment furthest along target.
        t = t_high if target[0] * d[0] + target[1] * d[1] > 0.0 else t_low
    else:
        # Closest point to target: its projection, clamped to the segment.
        t = min(max(float(d[0] * (target[0] - p[0]) + d[1] * (target[1] - p[1])), t_low), t_high)
    return True, p + t * d


def lp2_disc(points, directions, radius, target, optimise_direction=False):
    """Best velocity in the intersection of the half-planes and the speed disc.

    Incremental 2-D linear program: when the current optimum violates line k,
    the new optimum lies on line k (``lp1_on_line``).

    Parameters
    ----------
    points, directions : ndarray, shape (m, 2)
        The half-planes (m/s; unit directions, admissible side on the left).
    radius : float
        Speed limit v_max, m/s.
    target : ndarray, shape (2,)
        Preferred velocity (m/s), or a unit direction if ``optimise_direction``.
    optimise_direction : bool
        False: closest point to ``target``. True: furthest along ``target``.

    Returns
    -------
    velocity : ndarray, shape (2,)
        The optimum, m/s. When infeasible, the optimum of lines
        ``0 .. failed_line-1``, which satisfies those lines.
    failed_line : int or None
        Index of the first line that made the program infeasible; None if it is
        feasible.
    """
    target = np.asarray(target, dtype=float)
    if optimise_direction:
        velocity = target * radius
    else:
        speed = float(np.hypot(target[0], target[1]))  # libm's hypot, as the C kernel
        velocity = target * (radius / speed) if speed > radius else target.copy()

    start = 0
    m = points.shape[0]
    while start < m:
        violated = np.flatnonzero(_violation(points[start:], directions[start:], velocity) > 0.0)
        if violated.size == 0:
            break
        line = start + int(violated[0])
        feasible, on_line = lp1_on_line(points, directions, line, radius, target,
                                        optimise_direction)
        if not feasible:
            return velocity, line
        velocity = on_line
        start = line + 1
    return velocity, None


def lp3_min_violation(points, directions, first_failed, radius, velocity, hard=0):
    """Velocity in the speed disc that minimises the largest half-plane violation.

    The 3-D linear program min_{|v| <= radius} max_k det(d_k, p_k - v), solved one
    line at a time: when line i is violated more than the current maximum, the new
    optimum has line i as the worst one, so it is the point furthest into line i's
    half-plane among those where no earlier line is violated more (a 2-D program
    over bisector half-planes, ``lp2_disc`` with a direction objective).
    The first ``hard`` lines (the obstacles') are never relaxed: they join every such
    program as they are, and the maximum runs over the lines after them (RVO2's
    ``numObstLines``).

    Parameters
    ----------
    points, directions : ndarray, shape (m, 2)
        The half-planes (m/s; unit directions, admissible side on the left).
    first_failed : int
        The ``failed_line`` of ``lp2_disc``; lines before it are all satisfied by
        ``velocity``.
    radius : float
        Speed limit v_max, m/s.
    velocity : ndarray, shape (2,)
        The partial result of ``lp2_disc``, m/s.
    hard : int
        How many leading lines must hold; ``first_failed >= hard``, and
        ``velocity`` meets them.

    Returns
    -------
    velocity : ndarray, shape (2,)
        The minimax velocity, m/s.
    violation : float
        Its largest violation of the lines after ``hard``, m/s (> 0 when the 2-D
        program was infeasible).
    """
    velocity = np.asarray(velocity, dtype=float)
    worst = 0.0
    for i in range(first_failed, points.shape[0]):
        p_i = points[i]
        d_i = directions[i]
        if det(d_i, p_i - velocity) <= worst:
            continue
        # viol_i(v) - viol_j(v) = c + det(g, v) with g = d_j - d_i: the set where
        # line j is violated no more than line i is a half-plane with direction g.
        g = directions[hard:i] - d_i
        c = det(d_i, p_i) - det(directions[hard:i], points[hard:i])
        g_len = np.hypot(g[:, 0], g[:, 1])
        # Same direction: the difference is a constant, already positive here.
        keep = g_len > _PARALLEL
        g_unit = g[keep] / g_len[keep, None]
        offset = c[keep] / g_len[keep]
        # A point q on each bisector: det(g_unit, q) = -offset.
        left_normal = np.column_stack((-g_unit[:, 1], g_unit[:, 0]))
        bisector_points = -offset[:, None] * left_normal
        into_line_i = np.array([-d_i[1], d_i[0]])
        candidate, failed = lp2_disc(np.concatenate((points[:hard], bisector_points)),
                                     np.concatenate((directions[:hard], g_unit)), radius,
                                     into_line_i, optimise_direction=True)
        if failed is None:
            velocity = candidate
        # else: rounding made the (non-empty) program look infeasible; keep the
        # previous velocity.
        worst = float(det(d_i, p_i - velocity))
    return velocity, worst


def solve_lines(points, directions, hard, radius, target):
    """The velocity of one agent from its half-planes, the first ``hard`` of them obstacles'.

    ``lp2_disc`` on all of them; if infeasible, ``lp3_min_violation`` with the
    obstacle lines hard, or, when the obstacle lines alone are infeasible, over them
    only. Returns (velocity (2,) m/s, whether the 3-D program chose it).
    """
    v, failed = lp2_disc(points, directions, radius, target)
    if failed is None:
        return _in_disc(v, radius), False
    if failed < hard:
        v, _ = lp3_min_violation(points[:hard], directions[:hard], failed, radius, v)
    else:
        v, _ = lp3_min_violation(points, directions, failed, radius, v, hard=hard)
    return _in_disc(v, radius), True


def _in_disc(v, radius):
    """``v`` (m/s) scaled back onto the speed disc of ``radius`` (m/s) if rounding left it outside
    (a line's intersection with a disc of radius 0 can miss the origin by 1e-9)."""
    s = np.hypot(v[0], v[1])
    return v * (radius / s) if s > radius else v
