"""NH-ORCA: optimal reciprocal collision avoidance for differential-drive robots.

Alonso-Mora, Breitenmoser, Rufli, Beardsley and Siegwart, "Optimal Reciprocal
Collision Avoidance for Multiple Non-Holonomic Robots" (DARS 2010); the method the
LVCA paper cites as [5] (with the car-like extension of ICRA 2012). Each robot picks
a holonomic velocity u by ORCA and tracks it with a controller whose largest
deviation from the straight holonomic motion is bounded by epsilon (m), so:

- ORCA runs on discs enlarged by epsilon (r_i + epsilon_i);
- static obstacles (:class:`lvca.Obstacles`) give lvca.orca's obstacle half-planes,
  also for the enlarged radii;
- the speed disc of ORCA is replaced by P^AHV, a convex polygon of the holonomic
  velocities the robot can track with error <= epsilon within its limits
  (:func:`ahv_polygon`), whose edges are hard constraints of the linear program;
- the robot applies the tracking controller's (v, omega) (:func:`tracking_commands`).

The tracking controller (DARS 2010, §4): with theta_H = wrap(angle(u) - theta) the
heading error (rad) and V = |u| (m/s), the robot turns at the constant rate
omega = theta_H / T_i, T_i = max(T, |theta_H| / omega_max) (s), on an arc, then drives
straight along u at speed V. Along the arc it drives at the speed that minimises the
distance to the holonomic motion p + u t at the end of the arc,

    v* = V * (theta_H / 2) / tan(theta_H / 2)           (v* = V at theta_H = 0),

which leaves the tracking error E = V T_i |sin(theta_H / 2)| (m) at t = T_i, the
largest over the arc (the tests check it by integrating the unicycle); after the arc
both move with u, so the error stays E. Hence a holonomic velocity is trackable with
error <= epsilon when

    V <= V_max(theta_H) = min(v_max, epsilon / (T_i |sin(theta_H / 2)|)).

The robots here have separate limits |v| <= v_max and |omega| <= omega_max (the
paper's wheel-speed limits couple them; the project's unicycle plants are commanded
in v and omega). A robot that drives backwards (v_ref < 0) tracks with its rear:
its heading is theta + pi and it applies v = -v*.

Everything is computed from one frozen snapshot; numpy only (the ORCA half-planes and
the 2-D linear program are those of :mod:`lvca.orca`), no FMI.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# lvca.orca's public names only: what the two methods share is part of its interface
from .orca import (ZERO_SPEED, HalfPlanes, det, lp2_disc, lp3_min_violation, obstacle_arrays, obstacle_lines,
                   orca_half_planes, wrap_angle, xy_array)

__all__ = [
    "AHVPolygon",
    "NHOrcaResult",
    "ahv_polygon",
    "arc_speed_factor",
    "max_trackable_speed",
    "nh_orca_velocities",
    "tracking_commands",
    "tracking_error",
    "turn_time",
]

# Vertices of P^AHV: its boundary sampled every 5 degrees.
POLYGON_SAMPLES = 72
# Directions at which the polygon is checked to lie inside the trackable set.
_CHECK_SAMPLES = 64 * POLYGON_SAMPLES
# Relative margin the polygon keeps from the trackable set's boundary, for the
# boundary between the checked directions.
_MARGIN = 1e-4


def turn_time(theta_h, T, omega_max):
    """T_i = max(T, |theta_H| / omega_max), s: how long the arc to heading theta_H takes."""
    return np.maximum(T, np.abs(theta_h) / omega_max)


def arc_speed_factor(theta_h):
    """v* / V = (theta_H / 2) / tan(theta_H / 2): the arc speed that minimises the error at T_i.

    1 at theta_H = 0, falling to 0 at |theta_H| = pi (turn on the spot); dimensionless.
    """
    half = 0.5 * np.abs(np.asarray(theta_h, dtype=float))
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(half > 1e-8, half * np.cos(half) / np.sin(half), 1.0 - half * half / 3.0)
    return np.clip(factor, 0.0, 1.0)


def tracking_error(speed, theta_h, T, omega_max):
    """Largest distance (m) between the tracked arc and the holonomic motion: V T_i |sin(theta_H/2)|.

    ``speed`` V in m/s, ``theta_h`` the heading error in rad, ``T`` in s, ``omega_max`` in rad/s.
    """
    return np.asarray(speed) * turn_time(theta_h, T, omega_max) * np.abs(np.sin(0.5 * np.asarray(theta_h)))


def max_trackable_speed(theta_h, T, epsilon, v_max, omega_max):
    """V_max(theta_H) = min(v_max, epsilon / (T_i |sin(theta_H/2)|)), m/s.

    The largest holonomic speed in the direction theta_H (rad, from the heading) that
    the controller tracks with error <= ``epsilon`` (m); ``T`` in s, ``v_max`` in m/s,
    ``omega_max`` in rad/s.
    """
    s = np.abs(np.sin(0.5 * np.asarray(theta_h, dtype=float)))
    with np.errstate(divide="ignore"):
        bound = np.where(s > 0.0, epsilon / (turn_time(theta_h, T, omega_max) * s), np.inf)
    return np.minimum(v_max, bound)


@dataclass(frozen=True)
class AHVPolygon:
    """P^AHV in the robot frame (heading along +x): the lines of a convex polygon.

    Attributes
    ----------
    points : ndarray, shape (m, 2)
        A point on each edge line, m/s.
    directions : ndarray, shape (m, 2)
        Unit direction of each line; the admissible side is its left (as lvca.orca).
    vertices : ndarray, shape (m, 2)
        The sampled boundary points the lines run through, before the shrink, m/s.
    scale : float
        The factor (<= 1) the polygon was shrunk by to lie inside the trackable set.
    """

    points: np.ndarray
    directions: np.ndarray
    vertices: np.ndarray
    scale: float

    def lines_at(self, heading: float, reverse: bool = False):
        """The lines in the world frame for a robot at ``heading`` (rad); ``reverse``: rear first."""
        a = heading + (math.pi if reverse else 0.0)
        c, s = math.cos(a), math.sin(a)
        rot = np.array([[c, -s], [s, c]])
        return self.points @ rot.T, self.directions @ rot.T

    def contains(self, velocity, heading: float, reverse: bool = False, tol: float = 0.0) -> bool:
        """Whether world-frame ``velocity`` (m/s) lies in the polygon (violation <= ``tol``)."""
        p, d = self.lines_at(heading, reverse)
        v = np.asarray(velocity, dtype=float)
        return bool((det(d, p - v) <= tol).all())


def _radial_extent(points, directions, angles):
    """How far (m/s) the polygon reaches from the origin along each angle (rad)."""
    normal = np.column_stack((directions[:, 1], -directions[:, 0]))  # outward
    offset = normal[:, 0] * points[:, 0] + normal[:, 1] * points[:, 1]
    u = np.column_stack((np.cos(angles), np.sin(angles)))
    along = u @ normal.T
    with np.errstate(divide="ignore"):
        reach = np.where(along > 0.0, offset[None, :] / along, np.inf)
    return reach.min(axis=1)


def ahv_polygon(T: float, epsilon: float, v_max: float, omega_max: float,
                samples: int = POLYGON_SAMPLES) -> AHVPolygon | None:
    """P^AHV: a convex polygon inside the holonomic velocities trackable with error <= epsilon.

    The trackable set {V (cos a, sin a) : V <= V_max(a)} (:func:`max_trackable_speed`)
    is star-shaped about 0 but not always convex. Its boundary is sampled at
    ``samples`` angles; the polygon is the kernel of that star polygon (the
    intersection of its edges' inner half-planes: convex, and inside the star polygon),
    checked against V_max at 64x as many angles and shrunk where it reaches past it.

    Parameters: ``T`` (s, > 0), ``epsilon`` (m, > 0), ``v_max`` (m/s, >= 0),
    ``omega_max`` (rad/s, > 0). Returns None for v_max = 0 (only the zero velocity).
    """
    if not (T > 0.0 and epsilon > 0.0 and v_max >= 0.0 and omega_max > 0.0):
        raise ValueError(f"ahv_polygon needs T > 0 s, epsilon > 0 m, v_max >= 0 m/s and omega_max > 0 "
                         f"rad/s, got T={T}, epsilon={epsilon}, v_max={v_max}, omega_max={omega_max}")
    if v_max == 0.0:
        return None
    angles = -math.pi + 2.0 * math.pi * np.arange(samples) / samples
    reach = max_trackable_speed(angles, T, epsilon, v_max, omega_max)
    vertices = reach[:, None] * np.column_stack((np.cos(angles), np.sin(angles)))
    edge = np.roll(vertices, -1, axis=0) - vertices
    directions = edge / np.hypot(edge[:, 0], edge[:, 1])[:, None]
    check = -math.pi + 2.0 * math.pi * (np.arange(_CHECK_SAMPLES) + 0.5) / _CHECK_SAMPLES
    allowed = max_trackable_speed(check, T, epsilon, v_max, omega_max)
    scale = min(1.0, float((allowed / _radial_extent(vertices, directions, check)).min())) * (1.0 - _MARGIN)
    return AHVPolygon(vertices * scale, directions, vertices, scale)


def tracking_commands(velocity_xy, theta, reverse, T, omega_max, v_max):
    """The tracking controller: unicycle commands (v, omega) toward holonomic velocities.

    Parameters
    ----------
    velocity_xy : array_like, shape (n, 2)
        Holonomic velocities u in the world frame, m/s.
    theta : array_like, shape (n,)
        Headings, rad.
    reverse : array_like of bool, shape (n,)
        Robots that drive backwards: they track with their rear (heading theta + pi).
    T : float
        Time to reach the heading of u, s, > 0.
    omega_max : float
        Largest |omega|, rad/s, > 0.
    v_max : float or array_like, shape (n,)
        Largest |v|, m/s.

    Returns
    -------
    v, omega : ndarray, shape (n,)
        v = +-V (theta_H/2)/tan(theta_H/2) (m/s, the sign of the driving direction),
        omega = theta_H / T_i (rad/s); both 0 where |u| < 1e-9 m/s.
    """
    u = xy_array("velocity_xy", velocity_xy)
    back = np.asarray(reverse, dtype=bool)
    heading = np.asarray(theta, dtype=float) + np.where(back, np.pi, 0.0)
    speed = np.hypot(u[:, 0], u[:, 1])
    moving = speed >= ZERO_SPEED
    theta_h = wrap_angle(np.arctan2(u[:, 1], u[:, 0]) - heading)
    omega = np.where(moving, theta_h / turn_time(theta_h, T, omega_max), 0.0)
    v = np.where(moving, np.minimum(speed * arc_speed_factor(theta_h), v_max), 0.0)
    return np.where(back, -v, v), np.clip(omega, -omega_max, omega_max)


@dataclass(frozen=True)
class NHOrcaResult:
    """What :func:`nh_orca_velocities` chose and why.

    Attributes
    ----------
    velocities : ndarray, shape (n, 2)
        The holonomic velocities u, m/s, each inside its robot's P^AHV.
    fallback : ndarray of bool, shape (n,)
        Where the enlarged half-planes and P^AHV had no common point and u minimises
        the largest half-plane violation inside P^AHV (the obstacles' kept hard, unless
        they alone leave nothing of P^AHV: then over them only).
    violation : ndarray, shape (n,)
        Largest violation (m/s) of the robot's half-planes by u, floored at 0.
    half_planes : tuple of lvca.orca.HalfPlanes
        Each robot's ORCA half-planes for the enlarged radii: the obstacles' first
        (``neighbours`` -1 - obstacle index: circles, then segments), then the robots',
        nearest first.
    preferred_free : ndarray of bool, shape (n,)
        Where the preferred velocity satisfies every half-plane (no conflict).
    """

    velocities: np.ndarray
    fallback: np.ndarray
    violation: np.ndarray
    half_planes: tuple
    preferred_free: np.ndarray


def nh_orca_velocities(positions, velocities, preferred, headings, reverse, radius, epsilon,
                       polygons, v_max, tau, time_step, obstacles=None) -> NHOrcaResult:
    """Holonomic velocities of n differential-drive robots by NH-ORCA, from one snapshot.

    Parameters
    ----------
    positions, velocities, preferred : array_like, shape (n, 2)
        Centres (m), current velocities (m/s) and preferred velocities (m/s).
    headings : array_like, shape (n,)
        rad; P^AHV turns with them.
    reverse : array_like of bool, shape (n,)
        Robots driving backwards (P^AHV about theta + pi).
    radius : array_like, shape (n,)
        Safety radii r_i, m, > 0.
    epsilon : float
        Tracking error bound, m, > 0: the discs are r_i + epsilon.
    polygons : sequence of AHVPolygon or None, length n
        Each robot's P^AHV (:func:`ahv_polygon`); None: the zero velocity only.
    v_max : array_like, shape (n,)
        m/s, the disc of the linear program (P^AHV lies inside it).
    tau, time_step : float
        ORCA's horizon (s, may be inf) and the step (s), as :func:`lvca.orca.orca_velocities`.
    obstacles : lvca.Obstacles or None
        Static circles and segments: lvca.orca's obstacle half-planes (full
        responsibility) for the enlarged radii, hard like P^AHV's lines.
    """
    pos = xy_array("positions", positions)
    n = pos.shape[0]
    vel = xy_array("velocities", velocities, "positions", pos.shape)
    pref = xy_array("preferred", preferred, "positions", pos.shape)
    heading = np.asarray(headings, dtype=float)
    back = np.asarray(reverse, dtype=bool)
    r = np.asarray(radius, dtype=float) + float(epsilon)
    vmax = np.broadcast_to(np.asarray(v_max, dtype=float), (n,))
    inv_tau = 0.0 if math.isinf(tau) else 1.0 / float(tau)

    i_idx, j_idx = np.nonzero(~np.eye(n, dtype=bool))
    rel_position = pos[j_idx] - pos[i_idx]
    points, directions = orca_half_planes(rel_position, vel[i_idx] - vel[j_idx], vel[i_idx],
                                          r[i_idx] + r[j_idx], inv_tau, 1.0 / float(time_step),
                                          np.sign(j_idx - i_idx).astype(float))
    dist = np.hypot(rel_position[:, 0], rel_position[:, 1])
    circles, segments = obstacle_arrays(obstacles)
    obstacle_points, obstacle_directions, obstacle_relevant = obstacle_lines(
        pos, vel, r, vmax, circles, segments, inv_tau, 1.0 / float(time_step))

    out = np.zeros((n, 2))
    fallback = np.zeros(n, dtype=bool)
    violation = np.zeros(n)
    free = np.ones(n, dtype=bool)
    planes = []
    for i in range(n):
        rows = np.flatnonzero(i_idx == i)
        rows = rows[np.argsort(dist[rows], kind="stable")]
        near = np.flatnonzero(obstacle_relevant[i])
        hp = HalfPlanes(np.concatenate((obstacle_points[i, near], points[rows])),
                        np.concatenate((obstacle_directions[i, near], directions[rows])),
                        np.concatenate((-1 - near, j_idx[rows])))
        planes.append(hp)
        if polygons[i] is not None:  # else v = 0 is all it can do
            hard_p, hard_d = polygons[i].lines_at(heading[i], bool(back[i]))
            m, hard = hard_p.shape[0], hard_p.shape[0] + near.size
            lines_p = np.concatenate([hard_p, hp.points])
            lines_d = np.concatenate([hard_d, hp.directions])
            v, failed = lp2_disc(lines_p, lines_d, vmax[i], pref[i])
            if failed is not None:
                # P^AHV (whose lines come first and hold alone: it contains 0) stays hard
                # always; the obstacles' stay hard unless they alone are infeasible with it.
                if failed < hard:
                    v, _ = lp3_min_violation(lines_p[:hard], lines_d[:hard], failed, vmax[i], v, hard=m)
                else:
                    v, _ = lp3_min_violation(lines_p, lines_d, failed, vmax[i], v, hard=hard)
                fallback[i] = True
            out[i] = v
        if hp.neighbours.size:
            free[i] = bool((hp.violation(pref[i]) <= 0.0).all())
            violation[i] = max(0.0, float(hp.violation(out[i]).max()))
    return NHOrcaResult(out, fallback, violation, tuple(planes), free)
