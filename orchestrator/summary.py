"""Figures of merit of a run, as written to summary.json."""
from __future__ import annotations

import math

import numpy as np

from .master import RunResult
from .scenario import Scenario


def _f(x) -> float | None:
    """JSON-safe float: None for NaN/inf."""
    x = float(x)
    return x if math.isfinite(x) else None


def summarize(result: RunResult, scenario: Scenario) -> dict:
    """Safety, transparency and timing figures of a (possibly partial) run.

    Distances in m, speeds in m/s, angular rates in rad/s, times in s.
    """
    names = result.robot_names
    t = result.times
    out: dict = {
        "scenario": scenario.name,
        "h": result.h,
        "t_end": scenario.t_end,
        "steps_planned": result.n_steps,
        "rows_recorded": int(len(t)),
        "completed": result.completed,
        "error": None if result.error is None else {
            "type": type(result.error).__name__,
            "message": str(result.error),
            "time": _f(t[-1]) if len(t) else None,
        },
    }
    if len(t) == 0:
        out.update(robots={r.name: {} for r in scenario.robots}, wall_time=result.wall_time, real_time_factor=None)
        return out

    x, y = result.signal("x"), result.signal("y")
    footprint = np.array([r.footprint_radius for r in scenario.robots])
    pairs, overlaps = [], []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            d = np.hypot(x[:, j] - x[:, i], y[:, j] - y[:, i])
            k = int(np.argmin(d))
            pairs.append({"pair": [names[i], names[j]], "min_distance": _f(d[k]), "time": _f(t[k])})
            depth = footprint[i] + footprint[j] - d
            pairs[-1]["min_separation"] = _f(-depth.max())
            hit = depth > 0
            if hit.any():
                # an event is one contiguous stretch of overlap
                events = int(np.count_nonzero(np.diff(hit.astype(np.int8)) == 1) + hit[0])
                overlaps.append({
                    "pair": [names[i], names[j]],
                    "events": events,
                    "steps": int(hit.sum()),
                    "first_time": _f(t[np.argmax(hit)]),
                    "max_depth": _f(depth.max()),
                })
    out["pairs"] = pairs
    out["min_distance"] = min((p["min_distance"] for p in pairs), default=None)
    out["min_separation"] = min((p["min_separation"] for p in pairs), default=None)
    out["footprint_overlaps"] = {
        "count": len(overlaps),
        "events": sum(o["events"] for o in overlaps),
        "max_depth": max((o["max_depth"] for o in overlaps), default=0.0),
        "pairs": overlaps,
    }

    robots = {}
    for i, r in enumerate(scenario.robots):
        entry: dict = {
            "start": [float(x[0, i]), float(y[0, i])],
            "goal": None if r.goal is None else list(r.goal),
            "safety_radius": r.safety_radius,
            "footprint_radius": r.footprint_radius,
        }
        if r.goal is not None:
            dist = np.hypot(x[:, i] - r.goal[0], y[:, i] - r.goal[1])
            reached = dist <= scenario.goal_tolerance
            entry["completion_time"] = _f(t[np.argmax(reached)]) if reached.any() else None
            entry["final_distance_to_goal"] = _f(dist[-1])
        robots[r.name] = entry

    v_ref, v_new = result.signal("v_ref"), result.signal("v_new")
    w_ref, w_new = result.signal("omega_ref"), result.signal("omega_new")
    active = t >= scenario.start_delay - 1e-9 * max(1.0, scenario.start_delay)
    gap = np.abs(v_ref - v_new)
    for i, r in enumerate(scenario.robots):
        robots[r.name]["mean_abs_v_ref_minus_v_new"] = _f(gap[active, i].mean()) if active.any() else None
    out["robots"] = robots
    out["max_abs_v_new_minus_abs_v_ref"] = _f((np.abs(v_new) - np.abs(v_ref)).max())
    out["max_abs_omega_new_minus_omega_ref"] = _f(np.abs(w_new - w_ref).max())
    out["mean_abs_v_ref_minus_v_new"] = _f(gap[active].mean()) if active.any() else None
    out["mean_abs_v_ref_minus_v_new_note"] = "over all robots, from start_delay on"
    dw = np.abs(w_new - w_ref)[active]
    dv = gap[active]
    force = np.abs(result.signal("force"))[active]
    if active.any():
        out["transparency"] = {
            "omega_rms": _f(np.sqrt(np.mean(dw**2))), "omega_max": _f(dw.max()),
            "v_rms": _f(np.sqrt(np.mean(dv**2))), "v_max": _f(dv.max()),
            "note": "|applied - operator| over all robots from start_delay on; rad/s and m/s",
        }
        out["force"] = {"mean_abs": _f(force.mean()), "peak_abs": _f(force.max())}
    out["method"] = scenario.filter.method
    out["wall_time"] = result.wall_time
    out["real_time_factor"] = _f(result.simulated_time / result.wall_time) if result.wall_time > 0 else None
    return out
