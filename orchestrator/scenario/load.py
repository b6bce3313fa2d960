"""Reading and validating a scenario (a TOML file or a dict) into a :class:`Scenario`.

A scenario is validated completely before anything runs: every problem is
collected and raised together in one :class:`~orchestrator.errors.ScenarioError`,
each naming the file, the key and the value. The keys are in :mod:`.keys` and
``docs/scenario.md``.

:func:`parse_scenario` checks the scenario as data. The checks that need the plant FMUs
and the operator sources are handed to it (:mod:`.hooks`); ``orchestrator.load_scenario``
hands in both, and is what runs, validates and sweeps load a scenario with.
"""
from __future__ import annotations

import copy
import errno
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import Problem, ScenarioError
from .collect import Collector
from .fmus import resolve_fmu
from .hooks import PlantChecks, SourceBuilder
from .keys import (DICT_NAME, FILTER_KEYS, FILTER_METHODS, FILTER_VARIANTS, ISOLATION_MODES, MERGED_KEYS, NAME_PATTERN,
                   OUTPUT_FORMATS, PORT_KEYS, ROBOT_KEYS, ROBOT_NAME_PATTERN, ROBOT_NAME_RULE, TOP_KEYS)
from .toml import TomlValueError, dumps
from .world import POINT, Arena, World, check_robots, in_range, parse_world
from .delays import DelaysConfig, parse_delays, parse_site
from .haptic import HapticConfig, combine, parse_haptic
from .orca import orca_neighbours, parse_orca_neighbours
from .plant import DEFAULT_PORTS, INPUT_ROLES, OUTPUT_ROLES, START_ROLES, PlantSpec, Port

#: The "file" of a scenario given as a dict, in messages.
DICT_FILE = "<dict>"


@dataclass
class FilterConfig:
    """The avoidance filter: ``method`` lvca | orca | nh-orca | none, ``tau`` (s, may be inf),
    ``k_v`` (N*s/m); ORCA's heading-tracking gain ``k_theta`` (1/s) and ``omega_max`` (rad/s,
    NH-ORCA's too), and its neighbour rule ``orca_neighbor_dist`` (m), ``orca_max_neighbors``;
    NH-ORCA's heading time ``nh_T`` (s) and tracking error ``nh_epsilon`` (m).
    """

    method: str = FILTER_KEYS["method"].default
    tau: float = FILTER_KEYS["tau"].default
    k_v: float = FILTER_KEYS["k_v"].default
    k_theta: float = FILTER_KEYS["k_theta"].default
    omega_max: float = FILTER_KEYS["omega_max"].default
    nh_T: float = FILTER_KEYS["nh_T"].default
    nh_epsilon: float = FILTER_KEYS["nh_epsilon"].default
    #: where the filter runs, "robot" or "operator" (docs/delays.md)
    site: str = FILTER_KEYS["site"].default
    #: LVCA's variant, "safe" or "paper" (docs/method.md)
    variant: str = FILTER_KEYS["variant"].default
    #: "auto", or the analysis.json (a Path) that holds the plants' braking models
    braking: object = FILTER_KEYS["braking"].default
    #: the resolved models (an lvca.Braking), set when the run is prepared; never written out
    braking_model: object = field(default=None, repr=False, compare=False)
    #: ORCA's neighbour range (m, RVO2's neighborDist): None for the default (2 safety_radius + tau v_max,
    #: :meth:`orca_neighbours`), inf for no limit
    orca_neighbor_dist: float | None = None
    #: ORCA's largest number of neighbours (RVO2's maxNeighbors); None for no limit
    orca_max_neighbors: int | None = FILTER_KEYS["orca_max_neighbors"].default

    def orca_neighbours(self, safety_radius, v_max) -> tuple[float, int | None]:
        """(neighbor_dist in m, max_neighbors or None) of ORCA's neighbour rule (docs/baselines.md):
        the default range is 2 max(safety_radius) + tau max(v_max) over the robots' values (m, m/s);
        (inf, None) is every robot that can bind."""
        return orca_neighbours(self, safety_radius, v_max)

    @property
    def enabled(self) -> bool:
        """Whether any avoidance acts (``enabled = false`` in a file is method "none")."""
        return self.method != "none"


@dataclass
class RobotConfig:
    """One robot: its plant FMU, its disc radii (m), v_max (m/s), goal (m) and source."""

    name: str
    plant: PlantSpec
    safety_radius: float
    footprint_radius: float
    v_max: float
    goal: tuple[float, float] | None
    operator: dict
    source: object = None
    #: the robot's network link (docs/delays.md); None: every value arrives at once
    delays: DelaysConfig | None = None
    #: ``safety_radius = "auto"``: the recommendation of its plant's braking model, set when the
    #: run is prepared (orchestrator.avoidance.prepare); until then safety_radius is the footprint's
    safety_auto: bool = False
    #: the robot's [haptic] settings (docs/haptics.md); None: neither [haptic] nor its own, the paper's law
    haptic: HapticConfig | None = None


@dataclass
class Scenario:
    """A validated scenario, as :func:`orchestrator.load_scenario` returns it: read it, do not change it.

    A field for each top-level key of a scenario file, in the units of docs/scenario.md
    (times in s, lengths in m); ``n_steps`` = t_end / h exactly. To change a scenario, edit
    its dict and load it again (docs/api.md, "Changing a scenario"): assigning a field, or
    ``dataclasses.replace``, skips the validation (t_end a whole number of steps,
    safety_radius >= footprint_radius, ...), leaves ``text`` describing the old values, and
    keeps each robot's operator source as it was built at load from its ``operator`` table
    and ``v_max`` (a new ``v_max`` would not clamp the operator's v_ref).

    Attributes
    ----------
    path : Path
        The scenario file; ``<base_dir>/<dict>`` for a dict.
    text : str
        Its TOML text (for a dict, the dict written by ``scenario_to_toml``), which a run
        folder keeps as ``scenario.toml``: ``tomllib.loads(text)`` gives back the dict.
    name : str
        The run's name (its folder ``runs/<name>/``).
    description : str
        Free text.
    h : float
        The communication step (s).
    t_end : float
        The end time (s), a whole number of steps h.
    start_delay : float
        s before which the operators' commands are 0.
    delay : float
        s of transport delay from the filter's output to every plant (per-robot links:
        ``robots[i].delays``, docs/delays.md).
    goal_tolerance : float
        m from its goal at which a robot counts as arrived.
    filter : FilterConfig
        The avoidance filter: ``method`` ("lvca", "orca", "nh-orca" or "none"), ``tau`` (s),
        ``k_v`` (N*s/m), ``k_theta`` (1/s), ``omega_max`` (rad/s), ``variant``, ``site``.
    robots : list of RobotConfig
        One per robot, in the file's order: ``name``, ``plant`` (its FMU path, port mapping
        and parameters), ``safety_radius`` (m), ``footprint_radius`` (m), ``v_max`` (m/s),
        ``goal`` (m, or None) and ``operator`` (its table).
    output_interval : float or None
        s between recorded rows, a whole number of steps; None records every step.
    output_format : str
        "csv" or "parquet".
    isolation : str
        "none" (plants in this process) or "process" (each plant FMU in a worker process).
    step_timeout : float
        s an FMU call may take before the FMU counts as hung.
    stall_time : float
        s a robot may be commanded to move yet held before it counts as stalled; may be inf.
    regress : dict
        The ``[regress]`` table as written; {} without one.
    world : World
        The ``[[obstacles]]`` and the ``arena``, walls included.
    haptic : dict or None
        The top-level ``[haptic]`` table, parsed; each robot's own is ``RobotConfig.haptic``.
    """

    path: Path
    text: str
    name: str
    description: str
    h: float
    t_end: float
    start_delay: float
    delay: float
    goal_tolerance: float
    filter: FilterConfig
    robots: list[RobotConfig] = field(default_factory=list)
    #: s between recorded rows, a whole number of steps; None records every step
    output_interval: float | None = None
    #: "csv" (default, the FMI cross-check convention) or "parquet" (needs pyarrow)
    output_format: str = TOP_KEYS["output_format"].default
    #: "none": plants in this process; "process": each plant FMU in its own worker process
    isolation: str = TOP_KEYS["isolation"].default
    #: s a communication step (or an FMU's start) may take before the FMU is declared hung
    step_timeout: float = TOP_KEYS["step_timeout"].default
    #: s a robot may be commanded to move (|v_ref| > 0.05 m/s) yet held (|v_new| < 0.01 m/s)
    #: before it counts as stalled; may be inf
    stall_time: float = TOP_KEYS["stall_time"].default
    #: the ``[regress]`` table as written (validated by orchestrator.regress), {} when absent
    regress: dict = field(default_factory=dict)
    #: the ``[[obstacles]]`` and the ``arena`` (:mod:`.world`), walls included; empty without them
    world: World = field(default_factory=World)
    #: the top-level ``[haptic]`` table's keys, parsed (orchestrator.scenario.haptic); None without it.
    #: What each robot uses is its ``RobotConfig.haptic``
    haptic: dict | None = None

    @property
    def obstacles(self):
        """The static obstacles the filters see (``lvca.Obstacles``, arena walls included; empty if none)."""
        return self.world.obstacles

    @property
    def arena(self) -> Arena | None:
        """The ``arena`` (m), None without one."""
        return self.world.arena

    @property
    def n_steps(self) -> int:
        """Communication steps from t = 0 to t_end: t_end / h, an integer."""
        return round(self.t_end / self.h)

    @property
    def output_stride(self) -> int:
        """Steps between recorded rows (1 records every step)."""
        return 1 if self.output_interval is None else round(self.output_interval / self.h)

    @property
    def robot_names(self) -> list[str]:
        """The robot names, in the file's order."""
        return [r.name for r in self.robots]


def off_the_steps(value: float, h: float, at_least_one: bool = False) -> str | None:
    """Why the time ``value`` (s) is not a whole number of steps ``h`` (s), at least one if
    asked, with the nearest one that is; None if it is."""
    ratio = value / h
    if not math.isfinite(ratio):
        return f"must be a whole number of steps h = {h!r} s; {value!r} / {h!r} is not a finite number of steps"
    m = round(ratio)
    if (at_least_one and m < 1) or abs(m * h - value) > 1e-9 * max(1.0, value):
        return f"must be a whole number of steps h = {h!r} s; try {(max(1, m) if at_least_one else m) * h!r}"
    return None


def parse_scenario(source, *, base_dir=None, h: float | None = None, t_end: float | None = None,
                   text: str | None = None, plants: PlantChecks | None = None,
                   sources: SourceBuilder | None = None, **overrides) -> Scenario:
    """Read and validate a scenario; raise ScenarioError listing every problem.

    ``source`` is a TOML file's path, or a dict as ``tomllib`` would read one (the
    problems then name the file ``<dict>``, relative paths are anchored at ``base_dir``,
    default the current directory, and :attr:`Scenario.text` is the dict written as
    TOML). ``h`` (s) and ``t_end`` (s) override the scenario's values, and so does
    any other top-level key given in ``overrides`` (``output_interval=0.1``,
    ``isolation="process"``...) unless it is None. ``text`` is read instead of the
    file (whose folder still anchors relative paths); it and ``base_dir`` are for a
    file and for a dict only, respectively.

    ``plants`` checks each robot's plant FMU (its ports, parameters and start pose); None
    checks none and takes a start pose from our plants' parameter names the robot gives.
    ``sources`` builds each robot's operator source (``RobotConfig.source``); None keeps the
    operator tables as written, with no source. ``orchestrator.load_scenario`` gives both.
    """
    if isinstance(source, dict):
        if text is not None:
            raise TypeError("parse_scenario: text is for a file; a dict is its own text")
        base = Path.cwd() if base_dir is None else Path(base_dir)
        path, label = base / DICT_FILE, DICT_FILE
        try:
            text = dumps(source)
        except TomlValueError as exc:
            raise ScenarioError([Problem(label, exc.key or "<dict>", exc.value, exc.reason)]) from exc
        default_name = DICT_NAME
    else:
        path = Path(source)
        label = str(path)
        if text is None:
            text = _read_text(path, label)
        default_name = DICT_NAME if path.name == DICT_FILE else path.stem  # a dict's run folder, re-read
    try:
        raw = tomllib.loads(text)  # for a dict too: what runs is what scenario.toml holds
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([Problem(label, "<syntax>", None, f"not valid TOML: {exc}")]) from exc
    c = Collector(label)
    if h is not None:
        raw["h"] = h
    if t_end is not None:
        raw["t_end"] = t_end
    raw.update({k: v for k, v in overrides.items() if v is not None})

    c.unknown(raw, TOP_KEYS, "")
    step = c.key(raw, "h", TOP_KEYS, "", minimum=0.0, strict=True)
    end = c.key(raw, "t_end", TOP_KEYS, "", minimum=0.0, strict=True)
    start_delay = c.key(raw, "start_delay", TOP_KEYS, "", minimum=0.0)
    delay = c.key(raw, "delay", TOP_KEYS, "", minimum=0.0)
    goal_tol = c.key(raw, "goal_tolerance", TOP_KEYS, "", minimum=0.0, strict=True)
    if math.isfinite(step) and math.isfinite(end) and (problem := off_the_steps(end, step)):
        c.add("t_end", end, problem)
    if math.isfinite(step) and math.isfinite(delay) and delay > 0 and (problem := off_the_steps(delay, step)):
        c.add("delay", delay, problem)

    interval = None
    if "output_interval" in raw:
        interval = c.key(raw, "output_interval", TOP_KEYS, "", minimum=0.0, strict=True)
        if math.isfinite(interval) and math.isfinite(step) and (problem := off_the_steps(interval, step, True)):
            c.add("output_interval", interval, problem)
    fmt = _choice(raw, "output_format", OUTPUT_FORMATS, c)
    isolation = _choice(raw, "isolation", ISOLATION_MODES, c)
    step_timeout = c.key(raw, "step_timeout", TOP_KEYS, "", minimum=0.0, strict=True, allow_inf=True)
    stall_time = c.key(raw, "stall_time", TOP_KEYS, "", minimum=0.0, strict=True, allow_inf=True)
    name = raw.get("name", default_name)
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        c.add("name", name, "must be a plain folder name (letters, digits, '_', '-', '.', '+'; "
                            "not starting with '.' or '-'), since the run goes to runs/<name>/")
    description = raw.get("description", TOP_KEYS["description"].default)
    if not isinstance(description, str):
        c.add("description", description, "must be a string")
    regress = raw.get("regress", {})
    if not isinstance(regress, dict):
        c.add("regress", regress, "must be a table: [regress]")
        regress = {}

    filt = _filter(raw.get("filter", {}), c)
    defaults = _defaults(raw.get("defaults", {}), c)
    robots = _robots(raw.get("robots"), defaults, path, c, plants, sources)
    haptic = parse_haptic(raw.get("haptic"), "haptic.", c)
    for robot in robots:  # a robot's own keys (parsed by _robot) over the scenario's
        robot.haptic = combine(haptic, robot.haptic)
    world = parse_world(raw, c)
    check_robots(world, robots, raw.get("robots"), c, plants)
    if filt.method != "lvca" and any(r.safety_auto for r in robots):
        r = next(r for r in robots if r.safety_auto)
        c.add(f"robots[{robots.index(r)}].safety_radius", "auto",
              'is the recommendation of LVCA\'s braking models: only with filter.method = "lvca"; give a number '
              "of m otherwise")
    if c.problems:
        raise ScenarioError(c.problems)
    return Scenario(
        path=path, text=text, name=name, description=description, h=step, t_end=end,
        start_delay=start_delay, delay=delay, goal_tolerance=goal_tol, filter=filt, robots=robots,
        output_interval=interval, output_format=fmt, isolation=isolation, step_timeout=step_timeout,
        stall_time=stall_time, regress=regress, world=world, haptic=haptic,
    )


def _read_text(path: Path, label: str) -> str:
    """The scenario file's text; a ScenarioError naming the first byte that is not UTF-8 (its
    offset from 0, its line and column from 1), or why the file cannot be read."""
    try:
        data = path.read_bytes()
    except (OSError, ValueError) as exc:  # ValueError: a NUL in the path
        raise ScenarioError([Problem(label, "<file>", None, f"cannot read the scenario: {exc}")]) from exc
    try:
        return data.decode("utf-8-sig")  # a BOM (Windows editors) is no part of the TOML
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ScenarioError([Problem(label, "<file>", data[exc.start:exc.start + 1],
                                     f"not UTF-8: byte offset {exc.start} (line {line}, column {column}) "
                                     f"is {exc.reason}; TOML files are UTF-8: save the file as UTF-8")]) from exc


def _choice(raw: dict, key: str, choices: tuple[str, ...], c: Collector) -> str:
    value = raw.get(key, choices[0])
    if value not in choices:
        c.add(key, value, f"must be one of {list(choices)}")
        return choices[0]
    return value


def _filter(table, c: Collector) -> FilterConfig:
    if not isinstance(table, dict):
        c.add("filter", table, "must be a table: [filter]")
        return FilterConfig()
    c.unknown(table, FILTER_KEYS, "filter.")
    enabled = table.get("enabled", FILTER_KEYS["enabled"].default)
    if not isinstance(enabled, bool):
        c.add("filter.enabled", enabled, "must be true or false")
    method = table.get("method", FILTER_KEYS["method"].default)
    if method not in FILTER_METHODS:
        c.add("filter.method", method, f"must be one of {list(FILTER_METHODS)}")
    tau = c.key(table, "tau", FILTER_KEYS, "filter.", minimum=0.0, strict=True, allow_inf=True)
    k_v = c.key(table, "k_v", FILTER_KEYS, "filter.", minimum=0.0)
    k_theta = c.key(table, "k_theta", FILTER_KEYS, "filter.", minimum=0.0, strict=True)
    omega_max = c.key(table, "omega_max", FILTER_KEYS, "filter.", minimum=0.0, strict=True)
    nh_T = c.key(table, "nh_T", FILTER_KEYS, "filter.", minimum=0.0, strict=True)
    nh_epsilon = c.key(table, "nh_epsilon", FILTER_KEYS, "filter.", minimum=0.0, strict=True)
    if not enabled:
        method = "none"
    variant = table.get("variant", FILTER_KEYS["variant"].default)
    if variant not in FILTER_VARIANTS:
        c.add("filter.variant", variant, f"must be one of {list(FILTER_VARIANTS)}")
        variant = FILTER_KEYS["variant"].default
    braking = table.get("braking", FILTER_KEYS["braking"].default)
    if not isinstance(braking, str) or not braking or "\0" in braking or len(braking) > 4096:
        c.add("filter.braking", braking, 'must be "auto" or the path of an analysis.json written by lvca analyze')
        braking = "auto"
    elif braking != "auto":
        base = Path(c.file).parent if c.file != DICT_FILE else Path.cwd()
        braking = base / braking
        if not braking.is_file():
            c.add("filter.braking", str(braking), 'no such file: run `lvca analyze SCENARIO --out DIR` and give '
                                                  'DIR/analysis.json, or say "auto"')
    neighbor_dist, max_neighbors = parse_orca_neighbours(table, c)
    return FilterConfig(method=str(method), tau=tau, k_v=k_v,
                        k_theta=k_theta, omega_max=omega_max, nh_T=nh_T, nh_epsilon=nh_epsilon,
                        site=parse_site(table, c), variant=str(variant), braking=braking,
                        orca_neighbor_dist=neighbor_dist, orca_max_neighbors=max_neighbors)


def _ports(table, prefix: str, c: Collector) -> dict[str, Port]:
    ports = {role: Port(role, var) for role, var in DEFAULT_PORTS.items()}
    if not isinstance(table, dict):
        c.add(prefix.rstrip("."), table, "must be a table of role = \"variable\"")
        return ports
    c.unknown(table, INPUT_ROLES + OUTPUT_ROLES, prefix)
    for role, value in table.items():
        if role not in DEFAULT_PORTS:
            continue
        if isinstance(value, str):
            ports[role] = Port(role, value)
        elif isinstance(value, dict) and isinstance(value.get("variable"), str):
            c.unknown(value, PORT_KEYS, f"{prefix}{role}.")
            scale = c.number(value, "scale", 1.0, f"{prefix}{role}.") if "scale" in value else None
            ports[role] = Port(role, value["variable"], scale)
        elif value is False and role == "omega":
            del ports[role]  # the FMU has no omega output; it is estimated from theta
        else:
            c.add(f"{prefix}{role}", value, 'must be "variable" or { variable = "...", scale = 1.0 }')
    return ports


def _start_parameters(table, prefix: str, c: Collector) -> dict[str, Port] | None:
    """``start_parameters``: role (x, y, theta) -> Port naming the parameter; None if not given
    (our plants' names apply). Whether the FMU has them is checked with the FMU."""
    if table is None:
        return None
    key = prefix.rstrip(".")
    if not isinstance(table, dict):
        c.add(key, table, 'must be a table: start_parameters = { x = "init_x", y = "init_y", theta = "init_heading" }')
        return None
    c.unknown(table, START_ROLES, prefix)
    out: dict[str, Port] = {}
    for role in START_ROLES:
        value = table.get(role)
        if isinstance(value, str) and value:
            out[role] = Port(role, value)
        elif isinstance(value, dict) and isinstance(value.get("variable"), str):
            c.unknown(value, PORT_KEYS, f"{prefix}{role}.")
            scale = c.number(value, "scale", 1.0, f"{prefix}{role}.") if "scale" in value else None
            if scale is not None and not (math.isfinite(scale) and scale != 0.0):
                c.add(f"{prefix}{role}.scale", scale, "must be finite and non-zero (value_SI = scale * value_FMU)")
                continue
            out[role] = Port(role, value["variable"], scale)
        elif value is None:
            c.add(f"{prefix}{role}", None, f"missing; give the FMU parameter that holds the start's {role} "
                                           f"({'m' if role != 'theta' else 'rad'} after its unit's factor): all of "
                                           "x, y and theta are needed")
        else:
            c.add(f"{prefix}{role}", value, 'must be "parameter" or { variable = "parameter", scale = 1.0 }')
    return out if len(out) == len(START_ROLES) else None


def parse_port_map(table, file: str) -> tuple[dict[str, Port], dict[str, Port] | None, list[Problem]]:
    """A robot's port mapping given apart from a scenario (``lvca fmu validate --ports MAP``):
    ``table`` holds ``role = "variable"`` or ``{ variable, scale }`` as ``[robots.ports]`` does, and
    optionally ``start_parameters``. Returns (ports, start parameters or None, problems naming ``file``)."""
    c = Collector(file)
    if not isinstance(table, dict):
        c.add("ports", table, 'must be a table: { v_ref = "...", x = "...", ... }')
        return dict((r, Port(r, v)) for r, v in DEFAULT_PORTS.items()), None, c.problems
    rest = {k: v for k, v in table.items() if k != "start_parameters"}
    c.unknown(rest, INPUT_ROLES + OUTPUT_ROLES + ("start_parameters",), "")
    ports = _ports({k: v for k, v in rest.items() if k in DEFAULT_PORTS}, "", c)
    start = _start_parameters(table.get("start_parameters"), "start_parameters.", c)
    return ports, start, c.problems


def ordinal(n: int) -> str:
    """1st, 2nd, 3rd, 4th, ..., 11th, ..., 21st."""
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def robot_label(i: int, name=None) -> str:
    """How messages name the robot of ``robots[i]`` (indices start at 0): by name and by position
    from 1; by position only if the name is not a valid one."""
    where = f"the {ordinal(i + 1)} robot"
    return f"robot {name!r} ({where})" if isinstance(name, str) and ROBOT_NAME_PATTERN.fullmatch(name) else where


def merge_defaults(defaults: dict, table: dict) -> tuple[dict, set[str]]:
    """A robot's table with ``[defaults]`` under it, and the keys the robot itself wrote.

    The tables of :data:`MERGED_KEYS` merge key by key (``parameters.x0``), every other key
    and every value inside those tables (a list, a port table) is the robot's or the default's
    whole. An ``operator`` of another ``type`` than the default's replaces it whole.
    """
    merged = {k: copy.deepcopy(v) for k, v in defaults.items()}
    own = set(table)
    for key, value in table.items():
        base = merged.get(key)
        if (key in MERGED_KEYS and isinstance(base, dict) and isinstance(value, dict)
                and not (key == "operator" and "type" in value and "type" in base and value["type"] != base["type"])):
            merged[key] = {**base, **value}
            own.discard(key)
            own.update(f"{key}.{k}" for k in value)
        else:
            merged[key] = value
    return merged, own


def _from_defaults(key: str, own: set[str], defaults: dict) -> bool:
    """Whether the value at ``key`` (relative to the robot, ``operator.v_ref[0].t``) came from [defaults]."""
    head, _, rest = key.partition(".")
    head = head.split("[", 1)[0]
    if head in own or head not in defaults:
        return False
    if head in MERGED_KEYS and rest:
        sub = rest.split(".", 1)[0].split("[", 1)[0]
        return f"{head}.{sub}" not in own and sub in defaults[head]
    return True


def _defaults(table, c: Collector) -> dict:
    """Check ``[defaults]`` as far as it can be checked without a robot; return it ({} if unusable)."""
    if not isinstance(table, dict):
        c.add("defaults", table, "must be a table: [defaults] with robot keys every robot inherits")
        return {}
    known = {k: v for k, v in ROBOT_KEYS.items() if k != "name"}
    if "name" in table:
        c.add("defaults.name", table["name"], "cannot be a default: robot names are unique; "
                                              "give each [[robots]] table its name")
    c.unknown({k: v for k, v in table.items() if k != "name"}, known, "defaults.")
    clean = {k: v for k, v in table.items() if k in known}
    for key in MERGED_KEYS:
        if key in clean and not isinstance(clean[key], dict):
            c.add(f"defaults.{key}", clean[key], f"must be a table: [defaults.{key}]")
            del clean[key]
    return clean


def _robots(items, defaults, path: Path, c: Collector, plants: PlantChecks | None,
            sources: SourceBuilder | None) -> list[RobotConfig]:
    if not isinstance(items, list) or not items:
        c.add("robots", items, "give at least one [[robots]] table")
        return []
    robots: list[RobotConfig] = []
    seen: set[str] = set()
    # by text: a value may be a table, which does not hash
    reported = {(q.file, q.key, repr(q.value), q.message) for q in c.problems}
    inherited: dict[tuple, tuple[int, list[str]]] = {}  # a default parameter's problem: where, which robots
    fmus: dict = {}  # the FMU paths resolved, once per distinct text
    for i, table in enumerate(items):
        p = f"robots[{i}]."
        if not isinstance(table, dict):
            c.add(p.rstrip("."), table, "must be a [[robots]] table")
            continue
        merged, own = merge_defaults(defaults, table)
        rc = Collector(c.file)  # a robot's problems apart
        robot = _robot(merged, i, seen, path, rc, plants, sources, fmus)
        name = table.get("name")
        for problem in rc.problems:
            rel = problem.key[len(p):]
            if problem.key.startswith(p) and _from_defaults(rel, own, defaults):
                problem = Problem(problem.file, "defaults." + rel, problem.value, problem.message)
                if rel.startswith(("parameters.", "start_parameters.")):  # whether it fits depends on each robot's FMU
                    _inherited(problem, i, name, inherited, c.problems)
                    continue
            else:
                problem = Problem(problem.file, problem.key, problem.value,
                                  f"{robot_label(i, name)}: {problem.message}")
            seen_as = (problem.file, problem.key, repr(problem.value), problem.message)
            if seen_as not in reported:  # a bad default is reported once, not once per robot
                reported.add(seen_as)
                c.problems.append(problem)
        if robot is not None:
            robots.append(robot)
    return robots


def _inherited(problem: Problem, i: int, name, inherited: dict, problems: list[Problem]) -> None:
    """Report a problem of a ``[defaults.parameters]`` value once, naming every robot that inherits
    it (``robots[1] ('r2')``): the first robot's report is rewritten as the others come."""
    seen_as = (problem.file, problem.key, repr(problem.value), problem.message)
    label = f"robots[{i}]" + (f" ({name!r})" if isinstance(name, str) and ROBOT_NAME_PATTERN.fullmatch(name) else "")
    if seen_as not in inherited:
        inherited[seen_as] = (len(problems), [])
        problems.append(problem)
    at, labels = inherited[seen_as]
    labels.append(label)
    shown = labels if len(labels) <= 4 else labels[:3] + [f"{len(labels) - 3} more robots"]
    heirs = ", ".join(shown[:-1]) + " and " + shown[-1] if len(shown) > 1 else shown[0]
    problems[at] = Problem(problem.file, problem.key, problem.value, f"inherited by {heirs}: {problem.message}")


def robot_name_hint(name, i: int) -> str:
    """A valid robot name close to ``name`` (its letters, digits and single '_'), else ``robot<i+1>``."""
    text = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]+", "_", name if isinstance(name, str) else "")).strip("_")
    text = text[:64].rstrip("_")
    if text and not text[0].isalpha():
        text = ("r" + text)[:64].rstrip("_")
    return text if ROBOT_NAME_PATTERN.fullmatch(text) else f"robot{i + 1}"


def _fmu_path(fmu, key: str, base: Path, c: Collector, known: dict | None = None) -> Path | None:
    """The FMU file ``fmu`` names, None (with a problem at ``key``) if it is no usable path.
    A file that does not exist is left to the description's reader, which says so. ``known``
    keeps the paths found during one load, so that a fleet's robots resolve their shared FMU once."""
    if not isinstance(fmu, str) or not fmu:
        c.add(key, fmu, "must be the path of the plant FMU, relative to the scenario file, "
                        'or "{fmus}/2.0/Unicycle.fmu" for one of the project\'s own FMUs')
        return None
    if "\0" in fmu:
        c.add(key, fmu, "contains a NUL character, which no file name can hold; give the FMU's path")
        return None
    if known is not None and (fmu, base) in known:
        return known[fmu, base]
    try:
        fmu_path = resolve_fmu(fmu, base)
        os.stat(fmu_path)
    except (FileNotFoundError, NotADirectoryError):
        pass
    except (OSError, ValueError) as exc:  # ENAMETOOLONG, ELOOP, EACCES...
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        if isinstance(exc, OSError) and exc.errno == errno.ENAMETOOLONG:
            why += f" ({len(fmu)} characters)"
        c.add(key, fmu, f"cannot be used as the FMU's path: {why}; give the path of the plant FMU")
        return None
    if known is not None:
        known[fmu, base] = fmu_path
    return fmu_path


def _robot(table: dict, i: int, seen: set[str], path: Path, c: Collector, plants: PlantChecks | None,
           sources: SourceBuilder | None, fmus: dict | None = None) -> RobotConfig:
    p = f"robots[{i}]."
    c.unknown(table, ROBOT_KEYS, p)
    name = table.get("name")
    if not isinstance(name, str) or not ROBOT_NAME_PATTERN.fullmatch(name):
        c.add(p + "name", name, f"must be {ROBOT_NAME_RULE}, since it names the robot's files "
                                f"(commands/<name>.csv) and ROS topics (/<name>/cmd_vel); "
                                f"e.g. {robot_name_hint(name, i)!r}")
        name = f"robot{i}"
    elif name in seen:
        c.add(p + "name", name, "is used by another robot; robot names must be unique")
    seen.add(name)
    fmu = table.get("fmu")
    fmu_path = _fmu_path(fmu, p + "fmu", path.parent, c, fmus)
    params = table.get("parameters", {})
    clean: dict[str, float] = {}
    if not isinstance(params, dict):
        c.add(p + "parameters", params, "must be a table of name = number")
    else:
        for key in params:
            value = c.number(params, key, None, p + "parameters.")
            if math.isfinite(value):
                clean[key] = value
    ports = _ports(table.get("ports", {}), p + "ports.", c)
    start = _start_parameters(table.get("start_parameters"), p + "start_parameters.", c)
    safety_auto = table.get("safety_radius") == "auto"
    safety = ROBOT_KEYS["safety_radius"].default if safety_auto else c.key(table, "safety_radius", ROBOT_KEYS, p,
                                                                            minimum=0.0, strict=True)
    footprint = c.key(table, "footprint_radius", ROBOT_KEYS, p, minimum=0.0, strict=True)
    if safety_auto:
        safety = footprint
    elif safety < footprint:
        c.add(p + "safety_radius", safety, f"is smaller than footprint_radius = {footprint}; "
                                           "the filter would let footprints overlap")
    v_max = c.key(table, "v_max", ROBOT_KEYS, p, minimum=0.0)
    goal = table.get("goal")
    if goal is not None:
        if (not isinstance(goal, list) or len(goal) != 2
                or not all(in_range(g) for g in goal)):
            c.add(p + "goal", goal, POINT)
            goal = None
        else:
            goal = (float(goal[0]), float(goal[1]))
    operator = table.get("operator")
    source = None
    if not isinstance(operator, dict):
        c.add(p + "operator", operator, 'give an operator table, e.g. [robots.operator] type = "human"')
        operator = {}
    elif sources is not None and math.isfinite(v_max):
        source, problems = sources(operator, scenario_file=path, key=p + "operator",
                                        v_max=v_max, goal_default=goal)
        for problem in problems:  # a dict's problems name <dict>, not the folder anchoring its paths
            c.add(problem.key, problem.value, problem.message) if problem.file == str(path) \
                else c.problems.append(problem)
    spec = PlantSpec(robot=name, fmu=fmu_path, ports=ports, parameters=clean, start=start)
    if plants is not None and fmu_path is not None:
        for key, value, message in plants.problems(spec, fmu, p):
            c.add(key, value, message)
    delays = parse_delays(table.get("delays"), p + "delays.", c)
    robot = RobotConfig(name, spec, safety, footprint, v_max, goal, operator, source, delays, safety_auto)
    robot.haptic = parse_haptic(table.get("haptic"), p + "haptic.", c)  # its own keys; parse_scenario combines
    return robot
