"""ORCA's neighbour rule in a scenario: ``filter.orca_neighbor_dist`` and ``filter.orca_max_neighbors``
(RVO2's neighborDist and maxNeighbors, docs/baselines.md), parsed, and the range they mean."""
from __future__ import annotations

import math

from .collect import Collector
from .keys import FILTER_KEYS


def parse_orca_neighbours(table: dict, c: Collector) -> tuple[float | None, int | None]:
    """``filter.orca_neighbor_dist`` (m; None: the default, inf: "all") and ``filter.orca_max_neighbors``
    (None: "all", the default with a range of "all")."""
    key = "orca_neighbor_dist"
    dist = table.get(key)
    if dist == "all":
        dist = math.inf
    elif dist is not None:
        if isinstance(dist, bool) or not isinstance(dist, (int, float)) or not float(dist) > 0.0:
            c.add(f"filter.{key}", dist, 'must be a number of m > 0, or "all" (or inf) for every robot that can '
                                         "bind")
            dist = None
        else:
            dist = float(dist)
    key = "orca_max_neighbors"
    if key not in table:
        count = None if dist == math.inf else FILTER_KEYS[key].default
    else:
        count = table[key]
        if count == "all":
            count = None
        elif isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 2**31 - 1:
            c.add(f"filter.{key}", count, 'must be a whole number >= 1 (at most 2**31 - 1), or "all" for no limit')
            count = FILTER_KEYS[key].default
    return dist, count


def orca_neighbours(filter_config, safety_radius, v_max) -> tuple[float, int | None]:
    """(neighbor_dist in m, max_neighbors or None for no limit) of a ``FilterConfig``'s ORCA
    for robots of these safety radii (m) and speed limits (m/s): the range given, or by default
    2 max(safety_radius) + tau max(v_max), so that no robot sees less than its own
    2 r + tau v_max. (inf, None) is every robot that can bind, the exact mode."""
    if filter_config.orca_neighbor_dist is not None:
        return filter_config.orca_neighbor_dist, filter_config.orca_max_neighbors
    radius, speed = max(safety_radius, default=0.0), max(v_max, default=0.0)
    # a robot at rest reaches nothing within tau, even with tau = inf
    return 2.0 * radius + (filter_config.tau * speed if speed > 0.0 else 0.0), filter_config.orca_max_neighbors
