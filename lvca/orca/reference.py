"""``orca_velocities_reference``: ORCA in numpy, the readable reference that the
tests compare the C kernel with, bit for bit."""
from __future__ import annotations

import math

import numpy as np

from .checks import _checked
from .halfplanes import _ignorable_pairs, orca_half_planes
from .lp import solve_lines
from .neighbours import all_neighbours, neighbour_rule, rvo2_neighbours
from .obstacles import obstacle_arrays, obstacle_lines
from .records import HalfPlanes, OrcaDiagnostics


def orca_velocities_reference(positions, velocities, preferred, radius, v_max, tau, time_step,
                              obstacles=None, neighbor_dist=math.inf, max_neighbors=None):
    """``orca_velocities`` in numpy: the readable reference of the C kernel.

    Same parameters, results (bit for bit) and errors. Every pair's half-plane
    is computed (``orca_half_planes``), and every (agent, obstacle) pair's
    (``orca_half_planes`` with responsibility 1 for circles,
    ``segment_half_planes``). With all neighbours (the default) the pairs of
    ``_ignorable_pairs`` are dropped; under RVO2's rule each agent keeps those of
    ``rvo2_neighbours``, in its order. The obstacles of ``_ignorable_obstacles`` are
    dropped; each agent runs ``solve_lines``. Used by the tests, not at run time.
    """
    neighbor_dist, max_neighbors = neighbour_rule(neighbor_dist, max_neighbors)
    every_pair = all_neighbours(neighbor_dist, max_neighbors)
    circles, segments = obstacle_arrays(obstacles)
    pos, vel, pref, r, vmax, tau, time_step = _checked(
        positions, velocities, preferred, radius, v_max, tau, time_step)
    n = pos.shape[0]
    inv_tau = 0.0 if math.isinf(tau) else 1.0 / tau

    rel_position = pos[None, :, :] - pos[:, None, :]  # [i, j] = p_j - p_i
    rel_velocity = vel[:, None, :] - vel[None, :, :]  # [i, j] = v_i - v_j
    combined = r[:, None] + r[None, :]
    own = np.broadcast_to(vel[:, None, :], (n, n, 2))
    index = np.arange(n)
    tie = np.sign(index[None, :] - index[:, None]).astype(float)
    points, directions = orca_half_planes(
        rel_position.reshape(-1, 2), rel_velocity.reshape(-1, 2), own.reshape(-1, 2),
        combined.reshape(-1), inv_tau, 1.0 / time_step, tie.reshape(-1))
    points = points.reshape(n, n, 2)
    directions = directions.reshape(n, n, 2)

    dist = np.hypot(rel_position[..., 0], rel_position[..., 1])
    speed = np.hypot(vel[:, 0], vel[:, 1])
    relevant = ~_ignorable_pairs(dist, combined, speed, vmax, inv_tau)
    np.fill_diagonal(relevant, False)
    obstacle_points, obstacle_directions, obstacle_relevant = obstacle_lines(
        pos, vel, r, vmax, circles, segments, inv_tau, 1.0 / time_step)

    new_velocities = np.empty((n, 2))
    fallback = np.zeros(n, dtype=bool)
    violation = np.zeros(n)
    planes = []
    for i in range(n):
        near = np.flatnonzero(obstacle_relevant[i])
        if every_pair:
            neighbours = np.flatnonzero(relevant[i])
            neighbours = neighbours[np.argsort(dist[i, neighbours], kind="stable")]
        else:
            neighbours = rvo2_neighbours(pos, i, neighbor_dist, max_neighbors)
        hp = HalfPlanes(np.concatenate((obstacle_points[i, near], points[i, neighbours])),
                        np.concatenate((obstacle_directions[i, near], directions[i, neighbours])),
                        np.concatenate((-1 - near, neighbours)))
        new_velocities[i], fallback[i] = solve_lines(hp.points, hp.directions, near.size, vmax[i],
                                                     pref[i])
        if hp.neighbours.size:
            violation[i] = max(0.0, float(hp.violation(new_velocities[i]).max()))
        planes.append(hp)
    offsets = np.zeros(n + 1, dtype=np.int64)
    offsets[1:] = np.cumsum([len(hp.neighbours) for hp in planes])
    stacked = [np.concatenate([getattr(hp, name) for hp in planes] + [empty])
               for name, empty in (("points", np.zeros((0, 2))), ("directions", np.zeros((0, 2))),
                                   ("neighbours", np.zeros(0, dtype=np.int64)))]
    return new_velocities, OrcaDiagnostics(fallback, violation, offsets, *stacked)
