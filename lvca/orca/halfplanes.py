"""The ORCA half-plane that one agent imposes on another, vectorised over pairs,
with the share of responsibility the agent takes; and which pairs cannot bind."""
from __future__ import annotations

import numpy as np

from .vectors import _dot, det


def orca_half_planes(rel_position, rel_velocity, velocity, combined_radius,
                     inv_tau, inv_time_step, tie_sign=None, responsibility=0.5):
    """ORCA half-plane that neighbour j imposes on agent i, for many pairs (i, j).

    Parameters
    ----------
    rel_position : array_like, shape (k, 2)
        p_j - p_i, m.
    rel_velocity : array_like, shape (k, 2)
        v_i - v_j, m/s (current velocities).
    velocity : array_like, shape (k, 2)
        v_i, m/s: the half-plane is placed around agent i's current velocity.
    combined_radius : array_like, shape (k,)
        r_i + r_j, m.
    inv_tau : float
        1/tau, 1/s; 0 for an infinite horizon (the cone is not cut off).
    inv_time_step : float
        1/time_step, 1/s; sets the cut-off circle used when the discs overlap.
    tie_sign : array_like, shape (k,), optional
        +1 or -1 per pair, with opposite signs for (i, j) and (j, i). Used only
        when two overlapping agents sit at the same point with the same velocity,
        where no direction is preferred: agent i is then pushed along
        -tie_sign * x. Default +1.
    responsibility : float
        The share of u that agent i takes: 1/2 between agents, 1 against an
        obstacle at rest (rel_velocity = velocity = v_i).

    Returns
    -------
    points : ndarray, shape (k, 2)
        v_i + responsibility * u for each pair, m/s.
    directions : ndarray, shape (k, 2)
        Unit direction of each line; the admissible side is on its left.

    Notes
    -----
    The half-planes of (i, j) and (j, i) are point-symmetric: u_ji = -u_ij and the
    directions are opposite, which is what makes the avoidance reciprocal.
    """
    p = np.asarray(rel_position, dtype=float)
    w_rel = np.asarray(rel_velocity, dtype=float)
    v_own = np.asarray(velocity, dtype=float)
    R = np.asarray(combined_radius, dtype=float)
    k = p.shape[0]
    if tie_sign is None:
        tie_sign = np.ones(k)
    tie_sign = np.asarray(tie_sign, dtype=float)

    dist_sq = _dot(p, p)
    R_sq = R * R
    u = np.zeros((k, 2))
    direction = np.zeros((k, 2))

    overlapping = dist_sq <= R_sq
    # Vector from the cut-off centre p/tau to the relative velocity.
    w = w_rel - inv_tau * p
    w_sq = _dot(w, w)
    w_dot_p = _dot(w, p)
    on_cutoff = ~overlapping & (w_dot_p < 0.0) & (w_dot_p * w_dot_p > R_sq * w_sq)
    on_legs = ~overlapping & ~on_cutoff

    # Project on the cut-off circle: w points from its centre into the angular
    # sector whose nearest boundary point lies on the arc.
    if on_cutoff.any():
        w_len = np.sqrt(w_sq[on_cutoff])
        unit_w = w[on_cutoff] / w_len[:, None]
        direction[on_cutoff] = np.column_stack((unit_w[:, 1], -unit_w[:, 0]))
        u[on_cutoff] = (R[on_cutoff] * inv_tau - w_len)[:, None] * unit_w

    if on_legs.any():
        pl = p[on_legs]
        Rl = R[on_legs]
        dl = dist_sq[on_legs]
        leg = np.sqrt(dl - Rl * Rl)
        left = det(pl, w[on_legs]) > 0.0
        # Project on left leg: p turned counter-clockwise by asin(R/|p|), pointing
        # away from the apex, so the cone lies on its right.
        left_dir = np.column_stack((pl[:, 0] * leg - pl[:, 1] * Rl,
                                    pl[:, 0] * Rl + pl[:, 1] * leg)) / dl[:, None]
        # Project on right leg: p turned clockwise by asin(R/|p|), reversed so that
        # the cone again lies on its right.
        right_dir = -np.column_stack((pl[:, 0] * leg + pl[:, 1] * Rl,
                                      -pl[:, 0] * Rl + pl[:, 1] * leg)) / dl[:, None]
        d = np.where(left[:, None], left_dir, right_dir)
        wr = w_rel[on_legs]
        along = _dot(wr, d)
        direction[on_legs] = d
        u[on_legs] = along[:, None] * d - wr

    # Already overlapping: leave the cut-off circle of one time step, the
    # velocities that separate the discs by the end of the step.
    if overlapping.any():
        po = p[overlapping]
        wo = w_rel[overlapping] - inv_time_step * po
        wo_len = np.hypot(wo[:, 0], wo[:, 1])
        scale = R[overlapping] * inv_time_step
        degenerate = wo_len <= 1e-12 * np.maximum(scale, 1e-300)
        unit_w = np.empty_like(wo)
        unit_w[~degenerate] = wo[~degenerate] / wo_len[~degenerate, None]
        if degenerate.any():
            # Relative velocity exactly at the circle's centre: push i straight
            # away from j, or along x by index order when they coincide.
            pd = po[degenerate]
            pd_len = np.hypot(pd[:, 0], pd[:, 1])
            away = np.zeros_like(pd)
            apart = pd_len > 0.0
            away[apart] = -pd[apart] / pd_len[apart, None]
            away[~apart, 0] = -tie_sign[overlapping][degenerate][~apart]
            unit_w[degenerate] = away
        direction[overlapping] = np.column_stack((unit_w[:, 1], -unit_w[:, 0]))
        u[overlapping] = (scale - wo_len)[:, None] * unit_w

    return v_own + responsibility * u, direction


def _ignorable_pairs(dist, combined_radius, speed, v_max, inv_tau):
    """Mask (n, n) of pairs (i, j) whose half-plane contains agent i's whole disc.

    Parameters: ``dist`` and ``combined_radius`` (n, n) in m, ``speed`` = |v_i|
    and ``v_max`` (n,) in m/s, ``inv_tau`` in 1/s (0: nothing is ignorable).

    Every relative velocity in VO^tau is at least (|p| - R)/tau long, so |u| is at
    least that minus |v_i - v_j|; the half-plane then admits every |v| <= v_max_i
    once |u|/2 >= v_max_i + |v_i|. Such a half-plane can never bind, so skipping it
    changes neither the feasible optimum nor the fallback's minimum violation.
    (A bound on v_max alone, (v_max_i + v_max_j) tau + R, would not be safe: it
    misses current speeds above v_max and a slow neighbour's small |u|.)
    """
    gap_speed = (dist - combined_radius) * inv_tau
    needed = 3.0 * speed[:, None] + speed[None, :] + 2.0 * v_max[:, None]
    return gap_speed > needed
