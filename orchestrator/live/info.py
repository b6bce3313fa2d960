"""What a station needs to know of a run before its first state: robots, limits and world.

:func:`run_info` is JSON-ready (no NaN or infinity: an infinite horizon is ``null``), and is
the same for a live run's ``welcome`` message and for ``lvca view``'s playback of a folder.
"""
from __future__ import annotations

import math

from ..plots.colors import color_map  # no matplotlib: orchestrator/plots/colors.py
from ..scenario.keys import TOP_KEYS


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _hex(rgb) -> str:
    return "#" + "".join(f"{round(255 * c):02x}" for c in rgb)


def force_limits(scenario) -> list[float]:
    """N, per robot: the largest |f| = k_v |v_ref - v_new| its filter can give, the stations' force
    scale. The paper's cut keeps v_new between 0 and v_ref: k_v v_max. The safe variant's hold may
    command against the motion (docs/method.md, "The hold"): k_v (v_max + the hold's largest
    reverse command)."""
    from lvca.safe_reference import HOLD_KD_MAX

    f = scenario.filter
    n = len(scenario.robots)
    # a run folder's scenario read without the loader (lvca view) may have no variant: the paper's
    safe = f.method == "lvca" and getattr(f, "variant", "paper") == "safe"
    model = getattr(f, "braking_model", None)
    creep = model.arrays(n)[3] if model is not None else [0.0] * n
    out = []
    for r, c in zip(scenario.robots, creep):
        back = max(min(HOLD_KD_MAX, 1.0) * r.v_max, 4.0 * float(c), 0.05 * r.v_max) if safe \
            else 0.0
        out.append(float(f.k_v) * (r.v_max + back))
    return out


def device_limits(scenario) -> list[float | None]:
    """N, per robot: the largest force its operator's haptic device renders (``[haptic] device``,
    docs/haptics.md), None for a device without a limit (and for a scenario without ``[haptic]``)."""
    from ..haptics import device_for

    out = []
    for r in scenario.robots:
        f_max = float(device_for(scenario, r.name).f_max)
        out.append(f_max if math.isfinite(f_max) else None)
    return out


def run_info(scenario) -> dict:
    """The scenario's static facts for a station (lengths in m, times in s, speeds in m/s).

    Keys: ``scenario``, ``h``, ``t_end``, ``start_delay``, ``goal_tolerance`` (m: a robot within
    it of its goal has arrived), ``filter`` (``method``, ``tau``
    (s, null for infinity), ``k_v`` (N*s/m)), ``robots`` (per robot in bus order: ``name``,
    ``footprint_radius``, ``safety_radius``, ``v_max``, ``goal`` ([x, y] or null), ``color``
    ("#rrggbb", the figures' colour), ``live`` (driven by a person), ``f_max`` (N, the largest
    force its filter can give: :func:`force_limits`) and ``device_f_max`` (N, its haptic
    device's limit, null for none: :func:`device_limits`)) and ``world``
    (``arena``: {``x``, ``y``, ``walls``} or null; ``shapes``: [{``name``, ``kind`` circle |
    segment | polygon | wall, ``points``, ``radius``}]).
    """
    colors = color_map(scenario.robot_names)
    robots = []
    for r, f_max, device in zip(scenario.robots, force_limits(scenario), device_limits(scenario)):
        robots.append({
            "name": r.name, "footprint_radius": float(r.footprint_radius), "safety_radius": float(r.safety_radius),
            "v_max": float(r.v_max), "goal": None if r.goal is None else [float(c) for c in r.goal],
            "color": _hex(colors[r.name]), "live": (r.operator or {}).get("type") == "live", "f_max": f_max,
            "device_f_max": device,
        })
    world = scenario.world
    arena = None if world.arena is None else {
        "x": list(world.arena.x), "y": list(world.arena.y), "walls": bool(world.arena.walls)}
    shapes = [{"name": s.name, "kind": s.kind, "points": [list(p) for p in s.points], "radius": float(s.radius)}
              for s in world.shapes]
    f = scenario.filter
    return {
        "scenario": scenario.name, "h": float(scenario.h), "t_end": float(scenario.t_end),
        "start_delay": float(scenario.start_delay),
        "goal_tolerance": float(getattr(scenario, "goal_tolerance", TOP_KEYS["goal_tolerance"].default)),
        "filter": {"method": f.method, "tau": _finite(f.tau), "k_v": float(f.k_v),
                   "variant": getattr(f, "variant", None) if f.method == "lvca" else None},
        "robots": robots, "world": {"arena": arena, "shapes": shapes},
    }
