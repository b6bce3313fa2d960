"""ORCA half-planes of static obstacles (``lvca.Obstacles``): circles as agents at
rest with full responsibility, segments by ``segment_half_planes``; which
(agent, obstacle) pairs cannot bind; and the lines of every (agent, obstacle) pair."""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..obstacles import Obstacles
from .halfplanes import orca_half_planes
from .vectors import _dot, det


def _segment_foot(rel_a, rel_b):
    """Closest point q (k, 2) of segments [a, b] to the agent, relative to it (m), from
    rel_a = a - p_i and rel_b = b - p_i (k, 2), m; and the segments' vectors b - a."""
    edge = rel_b - rel_a
    s = -_dot(rel_a, edge) / _dot(edge, edge)
    s = np.minimum(np.maximum(s, 0.0), 1.0)
    return rel_a + s[:, None] * edge, edge


def segment_half_planes(rel_a, rel_b, velocity, radius, inv_tau, inv_time_step):
    """ORCA half-plane that a static segment imposes on agent i, for many pairs (i, segment).

    The obstacle is the capsule of the segment [a, b] grown by r_i; it is at rest, so
    agent i takes full responsibility: the line is the tangent to the truncated velocity
    obstacle VO^tau (the velocities that reach the capsule within tau) at the point of
    its boundary nearest v_i, and excludes the whole VO^tau (which is convex). That
    boundary is the two legs, tangent from the origin to the capsule scaled by 1/tau,
    and the part of the scaled capsule between them (arcs about a/tau and b/tau, and
    the straight edge on the agent's side when it faces the agent); the nearest of
    these pieces wins, ties in that order. A segment counts from both sides.

    Parameters
    ----------
    rel_a, rel_b : array_like, shape (k, 2)
        a - p_i and b - p_i, m (a != b).
    velocity : array_like, shape (k, 2)
        v_i, m/s.
    radius : array_like, shape (k,)
        r_i, m.
    inv_tau : float
        1/tau, 1/s; 0 for an infinite horizon (the cone with its apex at 0).
    inv_time_step : float
        1/time_step, 1/s. An agent already within r_i of the segment must leave the
        capsule scaled by 1/time_step, i.e. be out of it by the end of the step.

    Returns
    -------
    points : ndarray, shape (k, 2)
        A point on each line (the boundary point), m/s.
    directions : ndarray, shape (k, 2)
        Unit direction of each line; the admissible side is on its left.
    """
    a0 = np.asarray(rel_a, dtype=float)
    b0 = np.asarray(rel_b, dtype=float)
    v = np.asarray(velocity, dtype=float)
    r = np.asarray(radius, dtype=float)
    q, edge = _segment_foot(a0, b0)
    unit_e = edge / np.sqrt(_dot(edge, edge))[:, None]
    # normal of the edge toward the agent (the agent at -a0 relative to a)
    side = np.where(unit_e[:, 0] * -a0[:, 1] - unit_e[:, 1] * -a0[:, 0] < 0.0, 1.0, -1.0)
    toward = side[:, None] * np.column_stack((unit_e[:, 1], -unit_e[:, 0]))
    k = a0.shape[0]
    points = np.zeros((k, 2))
    normals = np.zeros((k, 2))
    colliding = _dot(q, q) <= r * r

    with np.errstate(invalid="ignore", divide="ignore"):
        if colliding.any():
            # Already inside: leave the capsule scaled by 1/time_step.
            c = colliding
            ac, bc = inv_time_step * a0[c], inv_time_step * b0[c]
            ec = bc - ac
            t = _dot(v[c] - ac, ec) / _dot(ec, ec)
            t = np.minimum(np.maximum(t, 0.0), 1.0)
            centre = ac + t[:, None] * ec
            w = v[c] - centre
            w_len = np.hypot(w[:, 0], w[:, 1])
            scale = r[c] * inv_time_step
            unit_w = w / w_len[:, None]
            degenerate = w_len <= 1e-12 * np.maximum(scale, 1e-300)
            if degenerate.any():
                # v_i at the scaled segment: straight away from it, or off its side
                # when the agent is on it.
                qd = q[c][degenerate]
                q_len = np.hypot(qd[:, 0], qd[:, 1])
                away = toward[c][degenerate].copy()
                apart = q_len > 0.0
                away[apart] = -qd[apart] / q_len[apart, None]
                unit_w[degenerate] = away
            points[c] = centre + scale[:, None] * unit_w
            normals[c] = unit_w

        f = ~colliding
        if f.any():
            af, bf, vf, rf = a0[f], b0[f], v[f], r[f]
            A, B, rho, e = inv_tau * af, inv_tau * bf, rf * inv_tau, inv_tau * bf - inv_tau * af

            def tangents(p):
                d2 = _dot(p, p)
                leg = np.sqrt(d2 - rf * rf)
                x, y = p[:, 0], p[:, 1]
                left = np.column_stack((x * leg - y * rf, x * rf + y * leg)) / d2[:, None]
                right = np.column_stack((x * leg + y * rf, -x * rf + y * leg)) / d2[:, None]
                return left, right

            left_a, right_a = tangents(af)
            left_b, right_b = tangents(bf)
            # The capsule's legs: the outermost of the two discs' tangents.
            from_a = (det(left_b, left_a) >= 0.0)[:, None]
            d_left, c_left = np.where(from_a, left_a, left_b), np.where(from_a, A, B)
            from_a = (det(right_a, right_b) >= 0.0)[:, None]
            d_right, c_right = np.where(from_a, right_a, right_b), np.where(from_a, A, B)
            m_left = np.column_stack((-d_left[:, 1], d_left[:, 0]))
            m_right = np.column_stack((d_right[:, 1], -d_right[:, 0]))

            def in_cone(nu):
                # outward normals of the boundary between the legs: from m_left to m_right
                return (det(m_left, nu) >= 0.0) & (det(nu, m_right) >= 0.0)

            def distance(x):
                return np.hypot(vf[:, 0] - x[:, 0], vf[:, 1] - x[:, 1])

            # legs: rays from the tangent points outward
            lam = np.maximum(_dot(vf, d_left), _dot(c_left, d_left))
            best_x = lam[:, None] * d_left
            best_d = distance(best_x)
            best_n = m_left
            candidates = []
            lam = np.maximum(_dot(vf, d_right), _dot(c_right, d_right))
            x = lam[:, None] * d_right
            candidates.append((np.ones(len(vf), dtype=bool), x, distance(x), m_right))
            # the edge facing the agent, when it lies between the legs
            n = toward[f]
            t = _dot(vf - A, e) / _dot(e, e)
            t = np.minimum(np.maximum(t, 0.0), 1.0)
            x = (A + t[:, None] * e) + rho[:, None] * n
            candidates.append((in_cone(n) & (inv_tau > 0.0), x, distance(x), n))
            # the arcs about a/tau (its cap: away from b) and b/tau
            for centre, cap in ((A, -1.0), (B, 1.0)):
                w = vf - centre
                w_len = np.hypot(w[:, 0], w[:, 1])
                nu = w / w_len[:, None]
                ok = (w_len > 0.0) & (cap * _dot(nu, e) >= 0.0) & in_cone(nu)
                candidates.append((ok, centre + rho[:, None] * nu, np.abs(rho - w_len), nu))
            for ok, x, d, nu in candidates:
                better = (ok & (d < best_d))
                best_d = np.where(better, d, best_d)
                best_x = np.where(better[:, None], x, best_x)
                best_n = np.where(better[:, None], nu, best_n)
            points[f] = best_x
            normals[f] = best_n

    return points, np.column_stack((normals[:, 1], -normals[:, 0]))


def _ignorable_obstacles(dist, combined_radius, speed, v_max, inv_tau):
    """Mask of (agent, obstacle) pairs whose half-plane contains the agent's whole disc.

    ``dist``: distance (m) from the agent's centre to the circle's centre or to the
    segment; ``combined_radius``: r_i + rho (circle) or r_i (segment), m; ``speed`` =
    |v_i| and ``v_max`` in m/s; ``inv_tau`` in 1/s. As ``_ignorable_pairs`` with the
    obstacle at rest and full responsibility: |u| >= gap/tau - |v_i|, and the
    half-plane admits every |v| <= v_max once |u| >= v_max + |v_i|.
    """
    return (dist - combined_radius) * inv_tau > v_max + 2.0 * speed


def obstacle_arrays(obstacles):
    """(circles (k, 3): x, y, radius in m; segments (m, 4): x_a, y_a, x_b, y_b in m) of an
    ``lvca.Obstacles``, or both empty for None; an InputError for anything else."""
    if obstacles is None:
        return np.zeros((0, 3)), np.zeros((0, 4))
    if not isinstance(obstacles, Obstacles):
        raise InputError(f"obstacles must be an lvca.Obstacles or None, got {type(obstacles).__name__}; "
                         "build one with lvca.Obstacles(circles, segments) or Obstacles.from_shapes")
    return obstacles.circles, obstacles.segments


def obstacle_lines(pos, vel, r, vmax, circles, segments, inv_tau, inv_time_step):
    """Every (agent, obstacle) half-plane and whether it can bind.

    ``pos`` (n, 2) m, ``vel`` (n, 2) m/s, ``r`` (n,) m and ``vmax`` (n,) m/s are the agents';
    ``circles``, ``segments`` as :func:`obstacle_arrays` gives them (m); ``inv_tau`` = 1/tau
    and ``inv_time_step`` = 1/time_step in 1/s (``inv_tau`` 0 for an infinite horizon). The
    obstacle is at rest and the agent takes full responsibility.

    Returns points (m/s) and unit directions (n, k + m, 2) of the lines, admissible on the
    left, and a mask (n, k + m) of the pairs that can bind (``_ignorable_obstacles``):
    circles first, then segments, by index.
    """
    n = pos.shape[0]
    k, m = len(circles), len(segments)
    speed = np.hypot(vel[:, 0], vel[:, 1])
    points = np.zeros((n, k + m, 2))
    directions = np.zeros((n, k + m, 2))
    relevant = np.zeros((n, k + m), dtype=bool)
    if k:
        rel = circles[None, :, :2] - pos[:, None, :]
        combined = r[:, None] + circles[None, :, 2]
        own = np.broadcast_to(vel[:, None, :], (n, k, 2)).reshape(-1, 2)
        p, d = orca_half_planes(rel.reshape(-1, 2), own, own, combined.reshape(-1), inv_tau,
                                inv_time_step, responsibility=1.0)
        points[:, :k], directions[:, :k] = p.reshape(n, k, 2), d.reshape(n, k, 2)
        dist = np.hypot(rel[..., 0], rel[..., 1])
        relevant[:, :k] = ~_ignorable_obstacles(dist, combined, speed[:, None], vmax[:, None], inv_tau)
    if m:
        rel_a = (segments[None, :, 0:2] - pos[:, None, :]).reshape(-1, 2)
        rel_b = (segments[None, :, 2:4] - pos[:, None, :]).reshape(-1, 2)
        own = np.broadcast_to(vel[:, None, :], (n, m, 2)).reshape(-1, 2)
        radius = np.broadcast_to(r[:, None], (n, m)).reshape(-1)
        p, d = segment_half_planes(rel_a, rel_b, own, radius, inv_tau, inv_time_step)
        points[:, k:], directions[:, k:] = p.reshape(n, m, 2), d.reshape(n, m, 2)
        q, _ = _segment_foot(rel_a, rel_b)
        dist = np.hypot(q[:, 0], q[:, 1]).reshape(n, m)
        relevant[:, k:] = ~_ignorable_obstacles(dist, r[:, None], speed[:, None], vmax[:, None], inv_tau)
    return points, directions, relevant
