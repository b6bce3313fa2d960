"""A condition applied to the scenario: its ``set`` of dotted keys, and a start layout drawn per trial.

``set = { "filter.k_v" = 0.0, "delays.command.delay" = 0.1 }`` sets keys of the scenario
as tomllib reads it, creating the tables on the way (``"haptic.passivity"`` without a
``[haptic]`` table makes one). A key ``robots.KEY`` sets ``KEY`` in every robot
(``"robots.operator.reaction_delay" = 0.3``), and so does ``delays.KEY``, a robot key that has no
top-level table (``"delays.command.delay" = 0.1`` is ``"robots.delays.command.delay"``). ``layout = "corners" | "circle" | "grid" |
"random"`` (with ``layout_size`` in m, the layout's size as ``lvca new`` takes it) places the
robots anew (:func:`orchestrator.scenario.layouts.place`), each trial from its own seed: the
start poses go into each robot's start parameters, in its FMU's units (:func:`layout_start`:
the robot's or ``[defaults]``' ``start_parameters``, else our plants' names its FMU has,
``x0``, ``y0``, ``theta0`` or ``start_x``, ``start_y``, ``start_heading``) and the goals into
``goal``. The result is loaded with the scenario loader, whose problems are reported as the
protocol's, naming the condition and its key (docs/study.md).
"""
from __future__ import annotations

import copy
from pathlib import Path

from ..errors import Problem, ScenarioError
from ..fmu import START_ROLES, PlantSpec, Port, start_ports
from ..scenario import merge_defaults, resolve_fmu
from ..scenario.keys import ROBOT_KEYS
from ..scenario.layouts import LAYOUTS, LayoutError, place
from ..scenario.load import parse_port_map

#: the ``set`` keys that are no scenario key: the start layout
LAYOUT_KEYS = ("layout", "layout_size")
#: the plant parameters that hold a start pose when the robot's FMU says nothing else (the
#: Unicycle's, docs/plant.md), each in SI (m, m, rad)
START_PARAMETERS = ("x0", "y0", "theta0")


class SetError(ValueError):
    """A ``set`` key that cannot be applied to the scenario; ``key`` is the dotted key."""

    def __init__(self, key: str, value, message: str):
        super().__init__(f"{key} = {value!r}: {message}")
        self.key, self.value, self.message = key, value, message


def set_problems(table: dict, file: str, label: str) -> list[Problem]:
    """Problems of a condition's ``set`` that need no scenario to see; ``label`` names the condition."""
    out = []
    for key, value in table.items():
        parts = key.split(".")
        if any(not part.strip() for part in parts):
            out.append(Problem(file, f"{label} set.{key}", value, "each part of a dotted key must be a name, "
                                                                  "e.g. \"filter.k_v\""))
    if "layout" in table and table["layout"] not in LAYOUTS:
        out.append(Problem(file, f"{label} set.layout", table["layout"], f"must be one of {list(LAYOUTS)}"))
    if "layout_size" in table:
        size = table["layout_size"]
        if "layout" not in table:
            out.append(Problem(file, f"{label} set.layout_size", size, "goes with layout = \"...\"; give the "
                                                                       "layout too, or drop layout_size"))
        elif isinstance(size, bool) or not isinstance(size, (int, float)) or not 0 < size < float("inf"):
            out.append(Problem(file, f"{label} set.layout_size", size, "must be a positive number of m"))
    return out


def _put(table: dict, parts: list[str], value, key: str, where: str) -> None:
    for i, part in enumerate(parts[:-1]):
        nxt = table.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise SetError(key, value, f"{where}{'.'.join(parts[:i + 1])} is {nxt!r} in the scenario, not a "
                                       "table; set a key that the scenario has as a table")
        table = nxt
    table[parts[-1]] = copy.deepcopy(value)


def apply_set(raw: dict, table: dict, seed: int, base_dir: Path | None = None) -> dict:
    """``raw`` (a scenario dict, left as it is) with the condition's ``table`` applied; the layout,
    if any, drawn from ``seed`` (``base_dir`` anchors the robots' relative FMU paths, default the
    working directory). Raises :class:`SetError` or :class:`LayoutError`."""
    out = copy.deepcopy(raw)
    for key, value in table.items():
        if key in LAYOUT_KEYS:
            continue
        parts = key.split(".")
        if parts[0] == "delays" and len(parts) > 1:  # a robot key (no top-level one): in every robot
            parts = ["robots", *parts]
        if parts[0] == "robots" and len(parts) > 1:
            robots = out.get("robots")
            if not isinstance(robots, list) or not all(isinstance(r, dict) for r in robots):
                raise SetError(key, value, "the scenario has no [[robots]] tables to set it in")
            for i, robot in enumerate(robots):
                _put(robot, parts[1:], value, key, f"robots[{i}].")
        else:
            _put(out, parts, value, key, "")
    if "layout" in table:
        apply_layout(out, table["layout"], table.get("layout_size"), seed, base_dir)
    return out


def _safety_radius(raw: dict) -> float:
    """m: the largest safety radius the robots give (the default where one is "auto" or missing)."""
    default = ROBOT_KEYS["safety_radius"].default
    shared = (raw.get("defaults") or {}).get("safety_radius", default)
    radii = []
    for robot in raw.get("robots", []):
        r = robot.get("safety_radius", shared)
        radii.append(float(r) if isinstance(r, (int, float)) and not isinstance(r, bool) and r > 0 else default)
    return max(radii, default=default)


def layout_start(raw: dict, index: int, base_dir: Path | None = None) -> dict[str, Port]:
    """role (x, y, theta) -> Port (the FMU parameter, its factor to SI: value_SI = scale *
    value_FMU) that holds the start pose of robot ``index`` of the scenario dict ``raw``.

    The robot's ``start_parameters`` (over ``[defaults]``'), their factors from the units its
    FMU declares (a theta in deg: pi/180) unless a ``scale`` is given; without them, our plants'
    names that its FMU has (x0, y0, theta0, or KinematicLag's start_x, start_y, start_heading
    in deg). When neither can be known (no FMU, a declaration the FMU refutes), the declared
    names, else x0, y0, theta0, in SI: the scenario loader then says what is wrong.
    ``base_dir`` anchors a relative ``fmu`` (default: the working directory)."""
    defaults = raw.get("defaults") if isinstance(raw.get("defaults"), dict) else {}
    table = raw["robots"][index]
    merged, _ = merge_defaults(defaults, table if isinstance(table, dict) else {})
    declared = None
    if "start_parameters" in merged:
        _, declared, _ = parse_port_map({"start_parameters": merged["start_parameters"]}, "<layout>")
    fmu = merged.get("fmu")
    ports = None
    if isinstance(fmu, str) and fmu and "\0" not in fmu:
        try:
            path = resolve_fmu(fmu, Path.cwd() if base_dir is None else Path(base_dir))
            ports = start_ports(PlantSpec(robot=str(merged.get("name")), fmu=path, start=declared))
        except (OSError, ValueError):
            ports = None  # no usable path: the loader says so
    if ports is not None:
        return ports
    if declared is not None:
        return {role: Port(role, p.variable, 1.0 if p.scale is None else p.scale) for role, p in declared.items()}
    return {role: Port(role, name, 1.0) for role, name in zip(START_ROLES, START_PARAMETERS)}


def apply_layout(raw: dict, layout: str, size, seed: int, base_dir: Path | None = None) -> None:
    """Place ``raw``'s robots (in place) on ``layout`` of ``size`` (m, None: the layout's default), drawn
    from ``seed``: start poses (m, m, rad) into each robot's start parameters in its FMU's units
    (:func:`layout_start`, ``base_dir`` anchoring relative FMU paths), goals into ``goal`` (and into
    a robot's operator ``goal`` when it gives one)."""
    robots = raw.get("robots", [])
    placements = place(layout, len(robots), size, safety_radius=_safety_radius(raw), seed=seed)
    for i, (robot, pl) in enumerate(zip(robots, placements)):
        ports = layout_start(raw, i, base_dir)
        params = robot.setdefault("parameters", {})
        for role, value in zip(START_ROLES, (pl.start[0], pl.start[1], pl.theta)):
            params[ports[role].variable] = value / ports[role].scale  # the FMU's unit (deg for a heading in deg)
        robot["goal"] = list(pl.goal)
        if isinstance(robot.get("operator"), dict) and "goal" in robot["operator"]:
            robot["operator"]["goal"] = list(pl.goal)


def _where(problem_key: str, table: dict, start_names: frozenset = frozenset(START_PARAMETERS)) -> str | None:
    """The ``set`` key a scenario problem's key comes from, or None; ``start_names`` are the
    parameters a layout writes."""
    import re

    plain = re.sub(r"^robots\[\d+\]", "robots", problem_key)
    bare = re.sub(r"^robots\[\d+\]\.", "", problem_key)  # "delays.command.delay" set in every robot
    for key in sorted(table, key=len, reverse=True):
        for k in (problem_key, plain, bare):
            if k == key or k.startswith(key + "."):
                return key
    if any(k in table for k in LAYOUT_KEYS):
        parameter = re.match(r"^robots\[\d+\]\.parameters\.([^.\[]+)", problem_key)
        if re.match(r"^robots\[\d+\]\.goal", problem_key) or (parameter and parameter.group(1) in start_names):
            return "layout"
    return None


def scenario_problems(exc: ScenarioError, file: str, label: str, table: dict, scenario_path: Path,
                      applied: dict | None = None) -> list[Problem]:
    """The scenario's problems with a condition's ``set`` applied, as the protocol's: each names
    the condition's key that caused it, or the scenario when none did. ``applied`` (the scenario
    dict with the set applied) tells which start parameters a layout wrote."""
    import re

    names = set(START_PARAMETERS)
    if applied is not None and "layout" in table and isinstance(applied.get("robots"), list):
        for i in range(len(applied["robots"])):
            names.update(p.variable for p in layout_start(applied, i, scenario_path.parent).values())
    out, same = [], {}
    for pr in exc.problems:
        key = _where(pr.key, table, frozenset(names))
        if key is not None:
            # a key set in every robot fails in every robot alike: said once, with how many more
            shape = (key, re.sub(r"robots\[\d+\]", "robots[]", pr.key), re.sub(r"^robot '[^']*' \([^)]*\): ", "",
                                                                             pr.message))
            if shape in same:
                same[shape][1] += 1
                continue
            message = pr.message if pr.key == key else f"{pr.key} = {pr.value!r}: {pr.message}"
            same[shape] = [len(out), 0]
            out.append(Problem(file, f"{label} set.{key}", table[key], message))
        else:
            out.append(Problem(file, f"{label} set", table, f"the scenario {scenario_path} with this set: "
                                                            f"{pr.key} = {pr.value!r}: {pr.message}"))
    for index, more in same.values():
        if more:
            p = out[index]
            out[index] = Problem(p.file, p.key, p.value, f"{p.message}; the same in {more} more robot(s)")
    return out


def condition_scenario(raw: dict, table: dict, seed: int, scenario_path: Path, file: str, label: str):
    """The Scenario of ``raw`` with ``table`` applied (layout from ``seed``), loaded as a dict anchored at
    the scenario's folder. Returns (Scenario or None, problems as the protocol's)."""
    try:
        applied = apply_set(raw, table, seed, scenario_path.parent)
    except SetError as exc:
        return None, [Problem(file, f"{label} set.{exc.key}", exc.value, exc.message)]
    except LayoutError as exc:
        return None, [Problem(file, f"{label} set.layout", table.get("layout"), f"{exc} (layout_size sets the "
                                                                                 "size in m)")]
    return load_applied(applied, table, scenario_path, file, label)


def load_applied(applied: dict, table: dict, scenario_path: Path, file: str, label: str):
    """(Scenario or None, problems): ``applied`` loaded, its problems named as the condition's."""
    from ..load import load_scenario

    try:
        return load_scenario(applied, base_dir=scenario_path.parent), []
    except ScenarioError as exc:
        return None, scenario_problems(exc, file, label, table, scenario_path, applied)


def label(index: int, name: str) -> str:
    """How messages name a condition: ``conditions[2] (none)``."""
    return f"conditions[{index}] ({name})"


def dry_load(scenario_raw: dict, scenario_path: Path, conditions, seed: int, file: str) -> list[Problem]:
    """Every problem of the scenario and of each condition applied to it (the layout drawn from the
    study's ``seed``), before any trial runs; ``file`` is the protocol, as messages name it."""
    from ..load import load_scenario

    try:
        load_scenario(scenario_raw, base_dir=scenario_path.parent)
    except ScenarioError as exc:
        return [Problem(file, "study.scenario", str(scenario_path),
                        f"the scenario has problems of its own; fix them first: {pr}") for pr in exc.problems]
    problems = []
    for c in conditions:
        if set_problems(c.set, file, ""):
            continue  # reported by the protocol's reader already
        problems += condition_scenario(scenario_raw, c.set, seed, scenario_path, file, label(c.index, c.name))[1]
    return problems
