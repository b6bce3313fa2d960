"""Which agents an agent's ORCA takes as neighbours, and in what order.

Two rules (``docs/baselines.md``, "ORCA's neighbours"):

- **RVO2's** (``neighbor_dist`` finite or ``max_neighbors`` given): agent i takes the
  agents j != i with |p_i - p_j|^2 < neighbor_dist^2 (strictly, as RVO2's
  ``Agent::insertAgentNeighbor``), at most ``max_neighbors`` of them, the closest; its
  half-planes follow in that order, nearest first. The squared distance is RVO2's,
  (x_i - x_j)^2 + (y_i - y_j)^2 written out, and so is the order: RVO2 inserts each agent
  its k-D tree visits into a list sorted by squared distance, after those of equal
  distance, and once the list is full only a strictly closer agent gets in (it replaces
  the farthest). The list is therefore the ``max_neighbors`` smallest squared distances;
  where two are equal RVO2 keeps the one its tree visited first, which depends on the
  tree's history of partitions, and we keep the lower index (what RVO2 does when it
  visits the agents in index order). No pair is dropped for being unable to bind.
- **All neighbours** (``neighbor_dist`` inf and ``max_neighbors`` None): every pair
  whose half-plane can cut agent i's speed disc (``_ignorable_pairs``), nearest first by
  |p_j - p_i| (hypot), ties by index: ORCA on every pair, exactly.
"""
from __future__ import annotations

import math
import numbers

import numpy as np

from ..errors import InputError


def neighbour_rule(neighbor_dist, max_neighbors):
    """(neighbor_dist in m as a float, max_neighbors as an int, -1 for no limit), checked.

    ``neighbor_dist``: a number >= 0 m, inf allowed (no range limit); ``max_neighbors``: an
    integer >= 0 or None (no limit). Both unlimited select the all-neighbours rule. Raises an
    InputError naming the parameter and its value.
    """
    if isinstance(neighbor_dist, bool) or not isinstance(neighbor_dist, numbers.Real):
        raise InputError(f"neighbor_dist must be a number of m (>= 0, inf allowed), got {neighbor_dist!r}")
    nd = float(neighbor_dist)
    if not nd >= 0.0:  # also rejects nan
        raise InputError(f"neighbor_dist must be >= 0 m (inf allowed), got {nd}")
    if max_neighbors is None:
        return nd, -1
    if isinstance(max_neighbors, bool) or not isinstance(max_neighbors, numbers.Integral):
        raise InputError(f"max_neighbors must be an integer >= 0 or None (no limit), got {max_neighbors!r}")
    k = int(max_neighbors)
    if k < 0 or k > 2**31 - 1:
        raise InputError(f"max_neighbors must be an integer >= 0 (at most 2**31 - 1) or None, got {k}")
    return nd, k


def all_neighbours(neighbor_dist, max_neighbors_code):
    """Whether the checked rule (:func:`neighbour_rule`) is the all-neighbours one."""
    return math.isinf(neighbor_dist) and max_neighbors_code < 0


def rvo2_neighbours(pos, i, neighbor_dist, max_neighbors_code):
    """Agent i's neighbours under RVO2's rule, in RVO2's order (see the module docstring).

    ``pos`` (n, 2) in m; ``neighbor_dist`` in m; ``max_neighbors_code`` an int, -1 for no
    limit. Returns their indices (int64), nearest first, equal squared distances by index.
    """
    dx = pos[i, 0] - pos[:, 0]
    dy = pos[i, 1] - pos[:, 1]
    dist_sq = dx * dx + dy * dy
    inside = dist_sq < neighbor_dist * neighbor_dist
    inside[i] = False
    near = np.flatnonzero(inside)
    near = near[np.argsort(dist_sq[near], kind="stable")]
    return near if max_neighbors_code < 0 else near[:max_neighbors_code]
