"""One task: an episode run with one method, as a scenario, into a compact record.

An arena episode is written as a scenario of our Unicycles (or the config's ``fmu``); a
scenario episode is the user's scenario with what the episode drew written over it
(start parameters in the FMU's units, goals, safety radii, operator parameters, the
filter's method, tau and k_v), so every robot keeps its FMU, ports, parameters and
operator. :func:`episode_scenario` gives that TOML text, which ``lvca run`` runs as it is.
"""
from __future__ import annotations

import copy
import time
from pathlib import Path

from ..fmu import START_ROLES, Port
from ..scenario import dumps, toml_value
from ..scenario.toml import toml_key
from .config import EPISODE_PARAMETERS, SweepConfig, method_filter
from .episodes import Episode
from .results import finite


def _filter_lines(config: SweepConfig, method: str) -> list[str]:
    """The [filter] lines that say the method, and LVCA's variant and braking models (written for
    every method, which the others ignore, so that an episode's files differ only in the method)."""
    name, variant = method_filter(method)
    return [f"method = {toml_value(name)}", f"variant = {toml_value(variant or 'safe')}",
            f"braking = {toml_value(str(config.braking))}"]


def _orca_lines(config: SweepConfig) -> list[str]:
    """ORCA's neighbour keys of the config, for every run's [filter], where it sets them."""
    return [f"{k} = {toml_value(v)}" for k, v in _orca_keys(config).items()]


def _orca_keys(config: SweepConfig) -> dict:
    return {k: getattr(config, k) for k in ("orca_neighbor_dist", "orca_max_neighbors")
            if getattr(config, k) is not None}


def scenario_toml(config: SweepConfig, episode: Episode, method: str, fmu: str | Path) -> str:
    """The scenario file of arena ``episode`` run with ``method``; ``fmu`` is the plant FMU's absolute path.
    Each robot's start goes into the config's start parameters (:attr:`SweepConfig.arena_start`)."""
    drawn = episode.filter
    lines = [
        f"# lvca sweep: episode {episode.index} of seed {config.seed}, method {method}",
        f"name = {toml_value(f'sweep_{episode.index:05d}_{method}')}",
        f"h = {toml_value(config.h)}",
        f"t_end = {toml_value(config.t_end)}",
        f"start_delay = {toml_value(config.start_delay)}",
        f"goal_tolerance = {toml_value(config.goal_tolerance)}",
        *([f"step_timeout = {toml_value(config.step_timeout)}"] if config.step_timeout is not None else []),
        "",
        "[filter]",
        *_filter_lines(config, method),
        f"tau = {toml_value(drawn.get('tau', config.tau))}",
        f"k_v = {toml_value(drawn.get('k_v', config.k_v))}",
        *([f"site = {toml_value(config.site)}"] if config.site != "robot" else []),
        *_orca_lines(config),
    ]
    defaults = {k: getattr(config, k) for k in ("delays", "ports", "start_parameters") if getattr(config, k)}
    if defaults:
        lines += ["", "[defaults]", *(f"{k} = {toml_value(v)}" for k, v in defaults.items())]
    start_ports = config.arena_start
    if start_ports is None:  # the config was not validated: the loader names what is wrong
        start_ports = {role: Port(role, name, 1.0) for role, name in zip(START_ROLES, EPISODE_PARAMETERS)}
    for i, (start, goal, heading, op) in enumerate(zip(episode.starts, episode.goals, episode.headings,
                                                        episode.operators)):
        lines += [
            "",
            "[[robots]]",
            f"name = {toml_value(f'robot{i + 1}')}",
            f"fmu = {toml_value(str(fmu))}",
            f"safety_radius = {toml_value(drawn.get('safety_radius', config.safety_radius))}",
            f"footprint_radius = {toml_value(config.footprint_radius)}",
            f"v_max = {toml_value(config.v_max)}",
            f"goal = {toml_value(list(goal))}",
            "[robots.parameters]",
            # in the FMU's units (deg for a heading in deg); our Unicycle's scales are 1
            *(f"{toml_key(start_ports[role].variable)} = {toml_value(value / start_ports[role].scale)}"
              for role, value in zip(START_ROLES, (start[0], start[1], heading))),
            *(f"{k} = {toml_value(float(v))}" for k, v in sorted(config.parameters.items())),
            "[robots.operator]",
            f"type = {toml_value(op.get('type', 'human'))}",
        ]
        lines += [f"{k} = {toml_value(v)}" for k, v in op.items() if k != "type"]
    return "\n".join(lines) + "\n"


def fleet_toml(config: SweepConfig, episode: Episode, method: str) -> str:
    """The scenario file of a scenario ``episode`` run with ``method``: the user's scenario with
    the drawn values written over it (only those; relative paths stay relative to its folder)."""
    fleet, r = config.fleet, config.randomize
    raw = copy.deepcopy(fleet.raw)
    raw["name"] = f"sweep_{episode.index:05d}_{method}"
    raw["h"], raw["t_end"] = config.h, config.t_end
    if config.step_timeout is not None:
        raw["step_timeout"] = config.step_timeout
    filt = raw.setdefault("filter", {})
    filt.pop("enabled", None)  # enabled = false would make every method "none"
    # "lvca" is the scenario's own LVCA (its variant, safe by default); "lvca-paper" the paper's filter
    filt["method"], variant = method_filter(method)
    if method == "lvca-paper":
        filt["variant"] = variant
    elif variant is None:
        filt.pop("variant", None)
    if config.site != "robot":
        filt["site"] = config.site
    filt.update(_orca_keys(config))
    if config.delays:  # the sweep's link replaces every robot's, defaults included
        raw.get("defaults", {}).pop("delays", None)
    filt.update({k: v for k, v in episode.filter.items() if k != "safety_radius"})
    moved = any(k in r for k in ("start_jitter", "start_region"))
    turned = any(k in r for k in ("heading_jitter", "start_region"))
    for table, rb, start, goal, heading, op in zip(raw["robots"], fleet.robots, episode.starts, episode.goals,
                                                    episode.headings, episode.operators):
        if start is not None and (moved or turned):
            params = table.setdefault("parameters", {})
            for (name, scale), value, drawn in zip(rb.start_parameters, (*start, heading), (moved, moved, turned)):
                if drawn:
                    params[name] = value / scale  # the FMU's unit (deg for start_heading)
        operator = {k: v for k, v in op.items()}
        if "type" in operator:  # an operator_type sweep: the drawn operator replaces the robot's
            table["operator"] = operator
            operator = {}
        if goal is not None and goal != rb.goal:
            table["goal"] = list(goal)
            own = rb.operator.get("goal")
            if own is not None and "type" not in op:  # the operator's own goal moves with the robot's
                operator["goal"] = [own[0] + goal[0] - rb.goal[0], own[1] + goal[1] - rb.goal[1]]
        if "safety_radius" in episode.filter:
            table["safety_radius"] = episode.filter["safety_radius"]
        if config.delays:
            table["delays"] = copy.deepcopy(config.delays)
        if operator:
            table.setdefault("operator", {}).update(operator)
    head = (f"# lvca sweep: episode {episode.index} of seed {config.seed}, method {method}, "
            f"drawn over {fleet.path} (sha256 {fleet.sha256[:12]})\n")
    return head + dumps(raw)


def episode_scenario(config: SweepConfig, episode: Episode, method: str) -> tuple[Path, str]:
    """The scenario of ``episode`` run with ``method``: the path that anchors its relative
    paths (the user's scenario file, or our Unicycle's folder for an arena) and its TOML text."""
    if config.fleet is not None:
        return Path(config.fleet.path), fleet_toml(config, episode, method)
    from models import build

    # the worker's own copy of our FMU, so that a remote cluster needs no shared paths
    fmu = Path(config.fmu) if config.fmu else build.fmu_path("Unicycle", 2)
    return Path(fmu).parent / f"sweep_{episode.index:05d}_{method}.toml", scenario_toml(config, episode, method, fmu)


def run_task(config: SweepConfig, episode: Episode, method: str) -> dict:
    """Run one episode with one method and return its record (runs in a Dask worker).

    The run goes on in a forked process of the task's own (:func:`.watch.run_watched`),
    so an FMU call that does not return within the scenario's ``step_timeout`` (s) stops
    only that run, as ``status = "hung"``, and a crashing FMU fails only its run. Never
    raises for a failing run: ``error`` holds ``"Type: message"``. A run stopped by
    Ctrl-C is marked ``"interrupted": true`` and is never written.

    Returns
    -------
    dict
        JSON-ready: ``episode``, ``method``, ``seed`` (the master seed),
        ``params`` (:meth:`Episode.to_dict`), ``status`` (``"ok"``, ``"error"``
        or ``"hung"``), ``hung`` (for a hung run ``robot``, ``fmu``, ``call``,
        ``t`` in s, ``step_timeout`` in s; else None), ``collided`` (any
        footprint overlap between robots), ``overlap_events``,
        ``overlap_pairs``, ``max_depth`` (m), ``obstacle_contacts`` (as
        summary.json's ``obstacles.contacts``: ``events``, ``steps``,
        ``max_depth`` in m, ``robots``; None without obstacles),
        ``obstacle_clearance`` (the smallest footprint clearance to an
        obstacle: ``min`` in m, ``robot``, ``obstacle``, ``time`` in s; None
        without obstacles), ``min_separation`` and
        ``min_distance`` (m), ``transparency`` (``omega_rms``, ``omega_max`` in
        rad/s, ``v_rms``, ``v_max`` in m/s: applied against commanded, so with
        the delays' part, summary.json's ``transparency``),
        ``filter_transparency`` (the same keys and units for the filter's own
        change against the command it received, summary.json's
        ``filter_transparency``: 0 for LVCA's ω whatever the delays; None
        each when the summary cannot say), ``force`` (``mean_abs``,
        ``peak_abs`` in N), ``completion_times`` (s per robot, None if not
        reached), ``final_distances`` (m per robot, to its goal at the end),
        ``completion_rate`` (fraction of robots that reached their goal),
        ``mean_completion_time`` (s, over those that did), ``stalled_robots``
        (names of the robots the run summary calls stalled; None when it does
        not say), ``completed`` (the run reached t_end), ``error``,
        ``wall_time`` (s, the task's, including loading).
    """
    wall0 = time.perf_counter()
    record: dict = {"type": "record", "episode": episode.index, "method": method, "seed": config.seed,
                    "params": episode.to_dict()}
    try:
        from ..load import load_scenario
        from .watch import run_watched

        anchor, text = episode_scenario(config, episode, method)
        scenario = load_scenario(anchor, text=text)
        outcome = run_watched(scenario, _figures)
        record.update(outcome.pop("figures") or metrics({}))
        record.update(outcome)
    except KeyboardInterrupt:
        record.update(error="Interrupted: Ctrl-C", interrupted=True)
    except Exception as exc:  # a scenario or FMU problem: recorded, the sweep goes on
        record.update(metrics({}))
        record["error"] = f"{type(exc).__name__}: {exc}"
        record["status"] = "error"
    if not record.get("interrupted"):
        record.pop("interrupted", None)
    record["wall_time"] = time.perf_counter() - wall0
    return finite(record)


def _figures(result, scenario) -> dict:
    """The record's figures of a finished run (in the run's own process, :mod:`.watch`)."""
    from ..summary import summarize

    return metrics(summarize(result, scenario))


def status(record: dict) -> str:
    """``"ok"``, ``"error"`` or ``"hung"`` of a record (one written before statuses: from its error)."""
    return record.get("status") or ("ok" if record.get("error") is None else "error")


def metrics(s: dict) -> dict:
    """The compact figures of a run summary (see :func:`run_task`)."""
    overlaps = s.get("footprint_overlaps")
    robots = s.get("robots", {})
    times = [r.get("completion_time") for r in robots.values()]
    reached = [t for t in times if t is not None]
    transparency = s.get("transparency") or {}
    own = s.get("filter_transparency") or {}  # the filter against the command it received
    force = s.get("force") or {}
    if s.get("stalled_robots") is not None:
        stalled = list(s["stalled_robots"])
    elif any("stalled" in r for r in robots.values()):
        stalled = [name for name, r in robots.items() if r.get("stalled")]
    else:
        stalled = None  # a summary from before stalls were detected
    obstacles = s.get("obstacles")  # only a scenario with obstacles has them
    contacts = None if not obstacles else obstacles["contacts"]
    return {
        "collided": None if overlaps is None else overlaps["count"] > 0,
        "overlap_events": None if overlaps is None else overlaps["events"],
        "overlap_pairs": None if overlaps is None else overlaps["count"],
        "max_depth": None if overlaps is None else overlaps["max_depth"],
        "obstacle_contacts": None if contacts is None else
        {k: contacts[k] for k in ("events", "steps", "max_depth", "robots")},
        "obstacle_clearance": None if not obstacles else
        {"min": obstacles["min_clearance"], "robot": obstacles["robot"], "obstacle": obstacles["obstacle"],
         "time": obstacles["time"]},
        "min_separation": s.get("min_separation"),
        "min_distance": s.get("min_distance"),
        "transparency": {k: transparency.get(k) for k in ("omega_rms", "omega_max", "v_rms", "v_max")},
        "filter_transparency": {k: own.get(k) for k in ("omega_rms", "omega_max", "v_rms", "v_max")},
        "force": {k: force.get(k) for k in ("mean_abs", "peak_abs")},
        "completion_times": times,
        "final_distances": [r.get("final_distance_to_goal") for r in robots.values()],
        "completion_rate": len(reached) / len(times) if times else None,
        "mean_completion_time": sum(reached) / len(reached) if reached else None,
        "stalled_robots": stalled,
        "completed": bool(s.get("completed", False)),
        "status": "ok",
        "hung": None,
        "error": None,
    }
