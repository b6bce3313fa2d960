"""The avoidance blocks, one module per method, and the one place that picks a scenario's.

Each block is a zero-time :class:`~orchestrator.units.Unit` that reads the frozen snapshot
and the operators' (v_ref, omega_ref) from the bus and writes (v_filter, omega_filter).
"""
from __future__ import annotations

import inspect

from ..units import Unit
from .braking import prepare
from .lvca import LVCABlock
from .nhorca import NHORCABlock
from .orca import ORCABlock

__all__ = ["LVCABlock", "NHORCABlock", "ORCABlock", "make_avoidance", "prepare"]


def make_avoidance(scenario) -> Unit:
    """The avoidance block of a scenario's ``[filter]`` (method lvca, orca or none)."""
    f = scenario.filter
    radius = [r.safety_radius for r in scenario.robots]
    v_max = [r.v_max for r in scenario.robots]
    if f.method == "nh-orca":
        return NHORCABlock(radius, v_max, f.tau, T=f.nh_T, epsilon=f.nh_epsilon, omega_max=f.omega_max,
                           **_obstacles(NHORCABlock, scenario))
    if f.method == "orca":
        neighbor_dist, max_neighbors = f.orca_neighbours(radius, v_max)
        return ORCABlock(radius, v_max, f.tau, k_theta=f.k_theta, omega_max=f.omega_max,
                         neighbor_dist=neighbor_dist, max_neighbors=max_neighbors,
                         **_obstacles(ORCABlock, scenario))
    enabled = f.method == "lvca"
    if not enabled:
        return LVCABlock(radius, v_max, f.tau, enabled=False)
    safe = {}
    if f.variant == "safe":
        prepare(scenario)
        safe = {"variant": "safe", "footprint": [r.footprint_radius for r in scenario.robots],
                "braking": scenario.filter.braking_model}
    return LVCABlock(radius, v_max, f.tau, **_obstacles(LVCABlock, scenario), **safe)


def _obstacles(block: type, scenario) -> dict:
    """``obstacles=`` for a block that takes static obstacles, when the scenario has some."""
    obstacles = getattr(scenario, "obstacles", None)
    if obstacles is None or not len(obstacles):
        return {}
    if "obstacles" not in inspect.signature(block.__init__).parameters:
        raise NotImplementedError(f"the {block.name} block does not take static obstacles yet; "
                                  "remove [[obstacles]] and arena.walls from the scenario")
    return {"obstacles": obstacles}
