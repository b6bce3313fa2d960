"""Figures of merit of a run, as written to summary.json.

:class:`SummaryBuilder` takes the rows of a run block by block, as the master
computes them, and keeps only running figures, so a run of any length is
summarised in bounded memory: O(robots²) for a fleet of at most
:data:`~orchestrator.proximity.TOP_PAIRS` pairs, whose every pair is listed,
and O(robots) beyond, where only the pairs within range are followed
(:mod:`orchestrator.proximity`). Every step is summarised, also when
only some rows are recorded (``output_interval``), so thinning the output
never hides a collision, and stalls (:mod:`orchestrator.stall`) are timed to
the step. :func:`summarize` is the one-shot form for a
:class:`~orchestrator.master.RunResult` held in memory.
"""
from __future__ import annotations

import math

import numpy as np

from .master import RunResult
from .proximity import TOP_PAIRS, AllPairs, Contacts, FleetPairs
from .scenario import Scenario
from .stall import StallTracker
from .transparency import FilterChange
from .units import COLUMN


def _f(x) -> float | None:
    """JSON-safe float: None for NaN/inf."""
    x = float(x)
    return x if math.isfinite(x) else None


class SummaryBuilder:
    """Running safety, transparency and completion figures of one run.

    Distances in m, speeds in m/s, angular rates in rad/s, forces in N, times in s.
    """

    def __init__(self, scenario: Scenario, warn=None):
        self.scenario = scenario
        self.warn = warn
        n = len(scenario.robots)
        self.n = n
        self.rows = 0
        self.last_time: float | None = None
        footprint = np.array([r.footprint_radius for r in scenario.robots])
        small = n * (n - 1) // 2 <= TOP_PAIRS
        self._pairs = (AllPairs(footprint, scenario.robot_names, warn) if small
                       else FleetPairs(footprint, scenario.robot_names, scenario.h, warn))
        self._goals = np.array([r.goal if r.goal is not None else (np.nan, np.nan) for r in scenario.robots])
        self._reached = np.full(n, np.nan)
        self._final_dist = np.full(n, np.nan)
        self._start: np.ndarray | None = None
        # sums over the active rows (t >= start_delay), per robot
        self._active_rows = 0
        self._gap_sum = np.zeros(n)
        self._gap_sq = 0.0
        self._gap_max = 0.0
        self._dw_sq = 0.0
        self._dw_max = 0.0
        self._force_sum = 0.0
        self._force_max = 0.0
        self._v_excess = -np.inf
        self._w_dev = 0.0
        self._stalls = StallTracker(scenario)
        world = getattr(scenario, "world", None)
        self._obstacles = ObstacleClearance(scenario, world, warn) if world is not None and len(world) else None
        from .haptics.figures import HapticFigures
        from .haptics.layer import extra_columns

        # only where the run has the layer's columns: the paper's summary is unchanged
        self._haptic = HapticFigures(scenario) if extra_columns(scenario) else None
        self._filter = FilterChange(scenario)

    @property
    def start_overlaps(self) -> list[tuple[str, str, float]]:
        """The pairs whose footprints overlap at the first row: (robot, robot, depth in m)."""
        return self._pairs.start_overlaps

    def commands(self, v_ref: np.ndarray, w_ref: np.ndarray) -> None:
        """The operators' commands of every step from step 0, ``v_ref`` (m/s) and ``w_ref``
        (rad/s), each (steps, n_robots), before rows that skip steps (:mod:`orchestrator.transparency`:
        the command each filter received is replayed from them)."""
        self._filter.input.commands(v_ref, w_ref)

    def update(self, times: np.ndarray, rows: np.ndarray) -> None:
        """Take m more rows: ``times`` (m,) s, ``rows`` (m, n_robots, n_signals)."""
        m = len(times)
        if m == 0:
            return
        x, y = rows[:, :, COLUMN["x"]], rows[:, :, COLUMN["y"]]
        if self._start is None:
            self._start = np.column_stack([x[0], y[0]])
        if self.n > 1:
            self._pairs.update(times, x, y)
        dist = np.hypot(x - self._goals[:, 0], y - self._goals[:, 1])
        reached = dist <= self.scenario.goal_tolerance
        first = np.argmax(reached, axis=0)
        new = np.isnan(self._reached) & reached.any(axis=0)
        self._reached[new] = times[first[new]]
        self._final_dist = dist[-1]
        self._stalls.update(times, rows)
        if self._obstacles is not None:
            self._obstacles.update(times, x, y)

        sd = self.scenario.start_delay
        active = times >= sd - 1e-9 * max(1.0, sd)
        v_ref, v_new = rows[:, :, COLUMN["v_ref"]], rows[:, :, COLUMN["v_new"]]
        w_ref, w_new = rows[:, :, COLUMN["omega_ref"]], rows[:, :, COLUMN["omega_new"]]
        with np.errstate(invalid="ignore"):
            self._v_excess = max(self._v_excess, float((np.abs(v_new) - np.abs(v_ref)).max()))
            dw_all = np.abs(w_new - w_ref)
            self._w_dev = max(self._w_dev, float(dw_all.max()))
            if active.any():
                gap = np.abs(v_ref - v_new)[active]
                dw = dw_all[active]
                force = np.abs(rows[active, :, COLUMN["force"]])
                self._active_rows += int(active.sum())
                self._gap_sum += gap.sum(axis=0)
                self._gap_sq += float((gap**2).sum())
                self._gap_max = max(self._gap_max, float(gap.max()))
                self._dw_sq += float((dw**2).sum())
                self._dw_max = max(self._dw_max, float(dw.max()))
                self._force_sum += float(force.sum())
                self._force_max = max(self._force_max, float(force.max()))
        self._filter.update(times, rows, active)
        if self._haptic is not None:
            self._haptic.update(rows, active)
        self.rows += m
        self.last_time = float(times[-1])

    def result(self) -> dict:
        """The figures so far (see the README's description of summary.json)."""
        sc = self.scenario
        names = sc.robot_names
        out: dict = {}
        if self.rows == 0:  # no row, no figure: each is null
            out["robots"] = {name: {"stalled": False, "stall": None} for name in names}
            out["stalled_robots"] = []
            out.update(pairs=[], min_distance=None, min_separation=None, footprint_overlaps=None,
                       max_abs_v_new_minus_abs_v_ref=None, max_abs_omega_new_minus_omega_ref=None,
                       max_abs_omega_filter_minus_omega_in=None, mean_abs_v_ref_minus_v_new=None)
            return out
        close = self._pairs.result()
        overlaps = close.pop("footprint_overlaps")
        listed = overlaps.pop("pairs")
        out.update(close)
        out["footprint_overlaps"] = {**overlaps, "variant": variant(sc), "pairs": listed}
        if self.start_overlaps:
            out["start_overlaps"] = [{"pair": [a, b], "depth": _f(d)} for a, b, d in self.start_overlaps]
        robots = {}
        n_act = self._active_rows
        stalls = self._stalls.longest()
        for i, r in enumerate(sc.robots):
            entry: dict = {
                "start": [float(v) for v in self._start[i]],
                "goal": None if r.goal is None else list(r.goal),
                "safety_radius": r.safety_radius,
                "footprint_radius": r.footprint_radius,
            }
            if r.goal is not None:
                entry["completion_time"] = _f(self._reached[i])
                entry["final_distance_to_goal"] = _f(self._final_dist[i])
            entry["mean_abs_v_ref_minus_v_new"] = _f(self._gap_sum[i] / n_act) if n_act else None
            entry["stalled"] = stalls[i] is not None
            entry["stall"] = None if stalls[i] is None else {
                "start": stalls[i][0], "duration": stalls[i][1], "binding": _binding_name(stalls[i][2], names),
                "binding_kind": None if stalls[i][2] is None else "robot" if isinstance(stalls[i][2], int)
                else "obstacle", "distance": stalls[i][3],
            }
            entry.update(self._pairs.robot(i))
            if self._obstacles is not None:
                entry.update(self._obstacles.robot(i))
            if self._haptic is not None:
                entry["haptic"] = self._haptic.robot(i)
            robots[r.name] = entry
        out["robots"] = robots
        if self._obstacles is not None:
            out.update(self._obstacles.result())
        out["stalled_robots"] = [name for name, s in zip(names, stalls) if s is not None]
        out["stall_time"] = _f(self._stalls.stall_time)
        out["max_abs_v_new_minus_abs_v_ref"] = _f(self._v_excess)
        out["max_abs_omega_new_minus_omega_ref"] = _f(self._w_dev)
        total = n_act * self.n
        out["mean_abs_v_ref_minus_v_new"] = _f(self._gap_sum.sum() / total) if n_act else None
        out["mean_abs_v_ref_minus_v_new_note"] = "over all robots, from start_delay on"
        if n_act:
            out["transparency"] = {
                "omega_rms": _f(math.sqrt(self._dw_sq / total)), "omega_max": _f(self._dw_max),
                "v_rms": _f(math.sqrt(self._gap_sq / total)), "v_max": _f(self._gap_max),
                "note": "|applied - operator| over all robots from start_delay on; rad/s and m/s; end to end: "
                        "the filter's change and the delays' (filter_transparency has the filter's own)",
            }
            out["force"] = {"mean_abs": _f(self._force_sum / total), "peak_abs": _f(self._force_max)}
        out.update(self._filter.result())
        if self._haptic is not None:
            out["haptic_note"] = self._haptic.note()
        return out


def robot_min_separation(summary: dict, robot: str) -> float | None:
    """``robot``'s smallest footprint separation to another robot over the run (m, negative: an
    overlap) from a summary.json: its own entry in a large fleet, else the smallest of its pairs
    (every pair is listed); None for a robot alone, or without rows."""
    entry = (summary.get("robots") or {}).get(robot) or {}
    if "min_separation" in entry:
        return entry["min_separation"]
    seps = [p["min_separation"] for p in summary.get("pairs") or []
            if robot in p["pair"] and p.get("min_separation") is not None]
    return min(seps) if seps else None


def robot_contact_events(summary: dict, robot: str) -> int:
    """``robot``'s footprint contact events with other robots from a summary.json: its own entry
    in a large fleet (whose list of contacts is cut), else the sum over the listed contacts."""
    entry = (summary.get("robots") or {}).get(robot) or {}
    if "contact_events" in entry:
        return int(entry["contact_events"])
    overlaps = (summary.get("footprint_overlaps") or {}).get("pairs") or []
    return sum(int(o["events"]) for o in overlaps if robot in o["pair"])


def _move_start(robot) -> str:
    """How to move a robot's start: its start parameters by name (orchestrator.fmu.start_names),
    or, if they are unknown (so the loader could not check the start), how to declare them."""
    from .fmu import start_names

    names = start_names(robot)
    if names is None:
        return ("move its start (its plant's start parameters); declare them with start_parameters = "
                '{ x = "...", y = "...", theta = "..." } so that the loader checks the start before a run')
    return f"move its start ({names['x']}, {names['y']} in its [robots.parameters], in the FMU's units)"


def _binding_name(binding, names) -> str | None:
    """A stall's binding: a robot's index, or an obstacle's name (already a string)."""
    return names[binding] if isinstance(binding, int) else binding


class ObstacleClearance:
    """Running footprint clearances of every robot to the static obstacles (m).

    A robot's clearance to an obstacle is the distance from its centre to the shape minus
    its footprint radius (negative inside a circle or a polygon); below 0 the footprint
    touches the obstacle, a *contact*; an *event* is one contiguous stretch of contact.
    """

    def __init__(self, scenario: Scenario, world, warn=None):
        self.world, self.warn = world, warn
        self.names = scenario.robot_names
        self.robots = scenario.robots
        n = len(self.names)
        self._footprint = np.array([r.footprint_radius for r in scenario.robots])
        self._min = np.full(n, np.inf)
        self._min_t = np.full(n, np.nan)
        self._min_k = np.zeros(n, dtype=np.int64)
        self._contacts = Contacts(n)
        self._rows = 0
        self.start_overlaps: list[tuple[str, str, float]] = []

    def update(self, times: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        """Take m rows of centre positions ``x``, ``y`` (m, n_robots) m at ``times`` (m,) s."""
        m, n = x.shape
        d = self.world.distances(np.column_stack([x.ravel(), y.ravel()])).reshape(m, n, -1)
        d -= self._footprint[None, :, None]
        k = d.argmin(axis=2)
        clear = np.take_along_axis(d, k[..., None], axis=2)[..., 0]
        if self._rows == 0:
            for j in np.flatnonzero(clear[0] < 0):
                name, obstacle = self.names[j], self.world.names[k[0, j]]
                self.start_overlaps.append((name, obstacle, float(-clear[0, j])))
                if self.warn is not None:
                    self.warn(f"robot {name!r} starts with its footprint overlapping obstacle {obstacle!r} by "
                              f"{-clear[0, j]:.3g} m; {_move_start(self.robots[j])}")
        row = clear.argmin(axis=0)
        best = clear[row, np.arange(n)]
        better = best < self._min
        self._min[better] = best[better]
        self._min_t[better] = times[row[better]]
        self._min_k[better] = k[row[better], np.flatnonzero(better)]
        self._contacts.update(times, clear < 0)
        self._rows += m

    def robot(self, i: int) -> dict:
        """Robot i's entries of summary.json."""
        c = self._contacts
        return {
            "obstacle_clearance": {"min": _f(self._min[i]), "time": _f(self._min_t[i]),
                                   "obstacle": self.world.names[self._min_k[i]]},
            "obstacle_contacts": {"events": int(c.events[i]), "steps": int(c.steps[i]),
                                  "first_time": _f(c.first[i]), "max_depth": max(0.0, float(-self._min[i]))},
        }

    def result(self) -> dict:
        """The top-level entries of summary.json."""
        i = int(np.argmin(self._min))
        c = self._contacts
        out = {"obstacles": {
            "names": self.world.names,
            "min_clearance": _f(self._min[i]), "robot": self.names[i], "obstacle": self.world.names[self._min_k[i]],
            "time": _f(self._min_t[i]),
            "contacts": {"events": int(c.events.sum()), "steps": int(c.steps.sum()),
                         "max_depth": max(0.0, float(-self._min[i])),
                         "robots": [n for n, e in zip(self.names, c.events) if e]},
            "note": "footprint clearance: centre distance to the obstacle minus footprint_radius, m; "
                    "a contact is a clearance below 0",
        }}
        if self.start_overlaps:
            out["start_obstacle_overlaps"] = [{"robot": r, "obstacle": o, "depth": _f(d)}
                                              for r, o, d in self.start_overlaps]
        return out


def obstacle_report(s: dict) -> list[str]:
    """Lines of the run report on the obstacles (none without obstacles)."""
    o = s.get("obstacles")
    if not o:
        return []
    c = o["contacts"]
    lines = [f"closest to an obstacle: {o['robot']} to {o['obstacle']}, footprint clearance "
             f"{o['min_clearance']:.3f} m at {o['time']:.2f} s; obstacle contacts: {c['events']} event(s), "
             f"{c['steps']} step(s), deepest {c['max_depth']:.3g} m"]
    for name in c["robots"]:
        r = s["robots"][name]["obstacle_contacts"]
        lines.append(f"  {name}: {r['events']} obstacle contact(s) from {r['first_time']:.2f} s, "
                     f"deepest {r['max_depth']:.3g} m")
    return lines


def variant(scenario: Scenario) -> str | None:
    """LVCA's variant ("safe" or "paper", docs/method.md), None for another method."""
    return scenario.filter.variant if scenario.filter.method == "lvca" else None


def contact_report(s: dict) -> list[str]:
    """One line per robot pair whose footprints overlapped: the robots, when, how deep, the variant."""
    o = s.get("footprint_overlaps") or {}
    v = o.get("variant")
    lines = []
    for p in o.get("pairs", []):
        lines.append(f"  CONTACT {p['pair'][0]} and {p['pair'][1]}: footprints overlapped from {p['first_time']:.2f} s "
                     f"({p['events']} event(s), {p['steps']} step(s)), {p['max_depth']:.3g} m deep at "
                     f"{p['deepest_time']:.2f} s" + (f", LVCA variant {v!r}" if v else f", method {s.get('method')!r}"))
    return lines


def header(scenario: Scenario, n_steps: int) -> dict:
    """The part of summary.json known before a run starts."""
    return {"scenario": scenario.name, "h": scenario.h, "t_end": scenario.t_end, "steps_planned": n_steps,
            "method": scenario.filter.method, "variant": variant(scenario)}


def finish(builder: SummaryBuilder, n_steps: int, wall_time: float, error: BaseException | None) -> dict:
    """summary.json's figures of a (possibly partial) run."""
    sc = builder.scenario
    rows = builder.rows
    out = header(sc, n_steps)
    out.update({
        "rows_computed": rows,
        "completed": error is None and rows == n_steps + 1,
        "error": None if error is None else {
            "type": type(error).__name__, "message": str(error), "time": builder.last_time,
        },
    })
    out.update(builder.result())
    out["wall_time"] = wall_time
    simulated = (rows - 1) * sc.h if rows else 0.0
    out["real_time_factor"] = _f(simulated / wall_time) if rows and wall_time else None
    return out


def summarize(result: RunResult, scenario: Scenario) -> dict:
    """Safety, transparency and timing figures of a run held in memory."""
    builder = SummaryBuilder(scenario)
    builder.update(result.times, result.signals)
    return finish(builder, result.n_steps, result.wall_time, result.error)
