"""What a sweep runs: :class:`SweepConfig`, read from flags and a TOML file by :func:`load_config`.

Two kinds of sweep share one config. Without ``scenario`` each episode is a random
square arena of ``robots`` robots (the keys below). With ``scenario`` each episode is
the user's scenario (its robots, FMUs, ports, parameters, operators and filter) with
what ``[randomize]`` declares drawn anew (see :mod:`.randomize` and :mod:`.fleet`).
"""
from __future__ import annotations

import dataclasses
import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import Problem, ProblemsError
from ..scenario import FILTER_METHODS
from ..scenario.delays import link_problems
from ..scenario.load import off_the_steps
from .arena import arena_start, plant_problems, start_problems
from .errors import SweepConfigError
from .fleet import Fleet, load_fleet
from .randomize import (DRAWN_OPERATOR_TYPES, FILTER_RANGES, normalize_randomize, randomize_problems,
                        ranges_problems, to_range, unknown)

#: Human-operator parameters drawn per robot of a random arena: name -> (low, high), in the
#: units of :data:`orchestrator.operators.PARAMETERS` (s, rad, 1/s, m/s).
DEFAULT_OPERATOR_RANGES: dict[str, tuple[float, float]] = {
    "reaction_delay": (0.1, 0.3),
    "veer_max": (0.4, 1.0),
    "k_theta": (1.0, 2.0),
    "noise_v": (0.0, 0.02),
}
#: The methods a sweep compares: the filter methods, and "lvca-paper", LVCA's paper variant
#: ("lvca" is the safe variant, docs/method.md).
SWEEP_METHODS = ("lvca", "lvca-paper") + tuple(m for m in FILTER_METHODS if m != "lvca")


def method_filter(method: str) -> tuple[str, str | None]:
    """(filter.method, filter.variant) of a sweep method: the variant is None for a method but LVCA."""
    if method == "lvca-paper":
        return "lvca", "paper"
    return method, ("safe" if method == "lvca" else None)


#: Config keys that may change between runs on one results file (a sweep can be
#: extended); every other key defines the episodes and must match the header.
EXTENSIBLE_KEYS = ("episodes", "methods")
#: Header keys that say where things were, not what ran (the scenario's hash is what counts).
INFO_KEYS = ("scenario", "step_timeout")
#: Keys of the random arena; with ``scenario`` the scenario gives them and the header leaves them out.
ARENA_KEYS = ("robots", "arena", "safety_radius", "footprint_radius", "v_max", "min_goal_distance",
              "start_delay", "goal_tolerance", "tau", "k_v", "fmu", "parameters", "ports", "start_parameters")
#: Config keys written to the header only when set (added after the first results format).
_OPTIONAL_KEYS = ("fmu", "parameters", "ports", "start_parameters", "scenario", "randomize", "delays",
                  "step_timeout")
#: ORCA's neighbour rule, the [filter] keys of every run when set (docs/baselines.md).
_ORCA_KEYS = ("orca_neighbor_dist", "orca_max_neighbors")
#: Plant parameters each arena episode of our Unicycle sets per robot (another ``fmu``: its
#: start parameters, :mod:`.arena`).
EPISODE_PARAMETERS = ("x0", "y0", "theta0")
_FLOAT_KEYS = ("arena", "t_end", "h", "safety_radius", "footprint_radius", "v_max", "spacing_margin",
               "min_goal_distance", "start_delay", "goal_tolerance", "tau", "k_v", "step_timeout")


@dataclass(frozen=True)
class SweepConfig:
    """What a sweep runs. Lengths in m, angles in rad, times in s, speeds in m/s.

    Parameters
    ----------
    episodes : int
        Number of episodes; each runs once per method.
    methods : tuple of str
        Avoidance methods compared, each of ``"lvca"`` (the safe variant), ``"lvca-paper"``
        (the paper's filter exactly), ``"orca"``, ``"nh-orca"``, ``"none"``; by default lvca,
        orca and none (nh-orca is numpy, several times slower per step).
    robots : int
        Robots per arena episode.
    arena : float
        Side of the square arena (m), centred on the origin. Starts and goals
        keep ``safety_radius`` from its walls.
    t_end : float
        Simulated time per run (s), a whole number of steps ``h``; with a
        scenario, the scenario's unless given.
    h : float
        Communication step (s); with a scenario, the scenario's unless given.
    seed : int
        Master seed; episode ``i`` uses ``SeedSequence(seed, spawn_key=(i,))``.
    safety_radius, footprint_radius : float
        Disc kept apart by the filter, and the robot's real size (m).
    v_max : float
        Speed limit of every robot (m/s).
    spacing_margin : float
        Starts (and goals) keep ``safety_radius_i + safety_radius_j + spacing_margin``
        between robots i and j (m), with a scenario too.
    min_goal_distance : float
        Smallest distance from a robot's start to its goal (m).
    start_delay : float
        Commands are zero before this time (s).
    goal_tolerance : float
        A robot has arrived within this distance of its goal (m).
    tau : float
        Time horizon of the filter (s), may be inf.
    k_v : float
        Haptic force gain (N·s/m).
    operator : dict
        Human-operator parameter -> (low, high), drawn uniformly per robot;
        ``low == high`` fixes it. Keys and units are those of the README's
        "Operator sources" table; unlisted ones keep their defaults (with a
        scenario: the scenario's values). In a file: ``[operator]`` or
        ``[randomize.operator]``.
    fmu : str or None
        Plant FMU of every arena robot (an absolute path; relative to the config
        file in a TOML file); None (the default) is our Unicycle. Its variables
        are mapped by ``ports``, its start by ``start_parameters``.
    parameters : dict
        Extra FMU parameters set on every arena robot (name -> number, in the
        FMU's units); the start parameters come from the episode.
    ports : dict
        With ``fmu``: role -> FMU variable (or ``{variable, scale}``, ``omega = false``),
        as a scenario's ``[robots.ports]``; {} (the default): the orchestrator's names.
    start_parameters : dict
        With ``fmu``: the FMU parameters of the start pose, ``{x, y, theta}`` -> name (or
        ``{variable, scale}``), as a scenario's ``start_parameters``; each episode writes
        the start there in the FMU's units (a heading in deg as deg). {} (the default):
        our plants' names the FMU has (x0, y0, theta0 or start_x, start_y, start_heading).
    scenario : str or None
        The user's scenario file (an absolute path): every episode runs its robots.
    randomize : dict
        What each scenario episode draws anew (see :mod:`orchestrator.sweep.randomize`);
        its ``filter`` ranges and its ``operator_type`` apply to arena episodes too.
    delays : dict
        Every robot's network link, a scenario robot's ``delays`` table (docs/delays.md),
        replacing the robots' own; {} (the default) keeps them.
    site : str
        Where the filter runs, ``filter.site`` of every run: "robot" (default) or "operator".
    step_timeout : float or None
        Time an FMU call may take (s) before the run counts as hung, for every run; None
        (the default) keeps the scenario's (10 s for an arena). Not part of what the
        episodes are: a resumed sweep may change it.
    orca_neighbor_dist : float, "all" or None
        ORCA's neighbour range (m, RVO2's neighborDist; ``filter.orca_neighbor_dist`` of
        every run), > 0, or "all" (inf); None (the default) keeps the scenario's (an
        arena's: 2 safety_radius + tau v_max). The header records the range the runs use
        (:meth:`orca_rule`).
    orca_max_neighbors : int, "all" or None
        ORCA's largest number of neighbours (RVO2's maxNeighbors, ``filter.orca_max_neighbors``),
        >= 1, or "all"; None (the default) keeps the scenario's (an arena's: 10, "all" with
        a range of "all").
    """

    episodes: int = 20
    methods: tuple[str, ...] = tuple(m for m in FILTER_METHODS if m != "nh-orca")
    #: "auto" (the plants' braking measured once per plant, cached) or an analysis.json, for "lvca"
    braking: str = "auto"
    robots: int = 4
    arena: float = 8.0
    t_end: float = 40.0
    h: float = 0.01
    seed: int = 0
    safety_radius: float = 0.5
    footprint_radius: float = 0.3
    v_max: float = 0.5
    spacing_margin: float = 0.2
    min_goal_distance: float = 3.0
    start_delay: float = 0.0
    goal_tolerance: float = 0.2
    tau: float = 5.0
    k_v: float = 25.0
    operator: dict = field(default_factory=lambda: dict(DEFAULT_OPERATOR_RANGES))
    fmu: str | None = None
    parameters: dict = field(default_factory=dict)
    ports: dict = field(default_factory=dict)
    start_parameters: dict = field(default_factory=dict)
    scenario: str | None = None
    randomize: dict = field(default_factory=dict)
    delays: dict = field(default_factory=dict)
    site: str = "robot"
    step_timeout: float | None = None
    orca_neighbor_dist: float | str | None = None
    orca_max_neighbors: int | str | None = None

    @property
    def operator_type(self) -> str | None:
        """The operator type every robot gets (``randomize.operator_type``, e.g. ``"adversarial"``),
        None when the arena's robots get human models and a scenario's keep their own."""
        kind = self.randomize.get("operator_type") if isinstance(self.randomize, dict) else None
        return kind if kind in DRAWN_OPERATOR_TYPES else None

    @property
    def spacing(self) -> float:
        """Smallest distance between two arena starts, or two goals (m)."""
        return 2.0 * self.safety_radius + self.spacing_margin

    @functools.cached_property
    def fleet(self) -> Fleet | None:
        """The scenario's robots (:class:`~orchestrator.sweep.fleet.Fleet`), read once; None for an arena.

        Raises :class:`SweepConfigError` for a scenario that does not load, or a robot whose
        start cannot be set while the starts are randomised.
        """
        if self.scenario is None:
            return None
        return load_fleet(self.scenario, self.randomize)

    @functools.cached_property
    def arena_start(self):
        """role (x, y, theta) -> :class:`~orchestrator.fmu.Port` (FMU parameter, factor to SI) where
        an arena episode writes each robot's start; None when it cannot be known (see :meth:`problems`)."""
        return arena_start(self.fmu, self.start_parameters)

    @property
    def n_robots(self) -> int:
        """Robots per episode."""
        return self.robots if self.fleet is None else len(self.fleet.robots)

    def to_dict(self) -> dict:
        """JSON-ready (lists for tuples; inf as the string ``"inf"``). ``fmu``, ``parameters``,
        ``scenario`` and ``randomize`` appear only when set, so headers of older sweeps still
        match; with a scenario, its SHA-256 replaces the arena's keys."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if (f.name in _OPTIONAL_KEYS and not value) or (f.name == "site" and value == "robot"):
                continue  # unset: headers of older sweeps still match
            if f.name in _ORCA_KEYS:
                continue  # recorded as the rule the runs use, below
            if self.scenario is not None and f.name in ARENA_KEYS:
                continue
            if f.name == "operator":
                value = {k: [json_float(lo), json_float(hi)] for k, (lo, hi) in sorted(value.items())}
            else:
                value = jsonable(value)
            out[f.name] = value
        if self.scenario is not None:
            out["scenario_sha256"] = self.fleet.sha256
        # what method "lvca" means (before this key it was the paper's filter): a file written
        # then is not resumed as the safe variant
        own = (self.fleet.raw.get("filter") or {}) if self.scenario is not None else {}
        out["lvca_variant"] = own.get("variant", "safe") if isinstance(own, dict) else "safe"
        if out.get("braking") == "auto":
            out.pop("braking")
        # ORCA's neighbour rule (before these keys every pair: such a file is not resumed)
        out["orca_neighbor_dist"], out["orca_max_neighbors"] = self.orca_rule()
        return out

    def orca_rule(self) -> tuple[object, object]:
        """(orca_neighbor_dist, orca_max_neighbors) of the sweep's ORCA runs, as the header records
        them: the range in m, or "all"; the count, or "all". The config's, else the scenario's,
        else the default 2 safety_radius + tau v_max (the largest over the robots) and 10; the
        range is that formula, as a string, where the episodes draw tau or the safety radii."""
        from ..scenario import FilterConfig, merge_defaults
        from ..scenario.collect import Collector
        from ..scenario.keys import ROBOT_KEYS
        from ..scenario.orca import parse_orca_neighbours

        raw = self.fleet.raw if self.scenario is not None else {}
        own = raw.get("filter") if isinstance(raw.get("filter"), dict) else {}
        table = {k: v for k, v in own.items() if k in _ORCA_KEYS}
        table.update({k: getattr(self, k) for k in _ORCA_KEYS if getattr(self, k) is not None})
        dist, count = parse_orca_neighbours(table, Collector("<sweep config>"))  # problems() reports them
        if dist is None:
            drawn = self.randomize.get("filter", {}) if isinstance(self.randomize, dict) else {}
            if "tau" in drawn or "safety_radius" in drawn:
                dist = "2 safety_radius + tau v_max"
            elif self.scenario is None:
                dist = FilterConfig(tau=self.tau).orca_neighbours([self.safety_radius], [self.v_max])[0]
            else:
                defaults = raw.get("defaults") if isinstance(raw.get("defaults"), dict) else {}
                v_max = [merge_defaults(defaults, t)[0].get("v_max", ROBOT_KEYS["v_max"].default)
                         for t in raw.get("robots", []) if isinstance(t, dict)]
                tau = own.get("tau", FilterConfig.tau)
                dist = FilterConfig(tau=tau).orca_neighbours([r.safety_radius for r in self.fleet.robots], v_max)[0]
        if isinstance(dist, float):
            dist = "all" if math.isinf(dist) else dist
        return dist, "all" if count is None else count

    def problems(self, file: str = "<sweep config>") -> list[Problem]:
        """Every problem of this config, each with the key and the value."""
        p: list[Problem] = []

        def bad(key, value, message):
            p.append(Problem(file, key, value, message))

        for key in ("episodes", "robots"):
            value = getattr(self, key)
            if not is_int(value) or value < (0 if key == "episodes" else 1):
                bad(key, value, f"must be an integer >= {0 if key == 'episodes' else 1}")
        if not is_int(self.seed) or self.seed < 0:
            bad("seed", self.seed, "must be an integer >= 0")
        if not self.methods:
            bad("methods", list(self.methods), f"give at least one of {list(FILTER_METHODS)}")
        for m in self.methods:
            if m not in SWEEP_METHODS:
                bad("methods", m, f"unknown method; the methods are {list(SWEEP_METHODS)}")
        if len(set(self.methods)) != len(self.methods):
            bad("methods", list(self.methods), "lists a method twice")
        positive = ("arena", "t_end", "h", "safety_radius", "footprint_radius", "v_max", "goal_tolerance", "tau")
        for key in positive:
            value = getattr(self, key)
            if not is_number(value) or not value > 0 or (math.isinf(value) and key != "tau"):
                bad(key, value, "must be a positive finite number" + (" (or inf)" if key == "tau" else ""))
        for key in ("spacing_margin", "min_goal_distance", "start_delay", "k_v"):
            value = getattr(self, key)
            if not is_number(value) or not (0 <= value < math.inf):
                bad(key, value, "must be a finite number >= 0")
        if self.fmu is not None and not (isinstance(self.fmu, str) and Path(self.fmu).is_file()):
            bad("fmu", self.fmu, "must be the path of an existing FMU file (relative to the config file)")
        if self.step_timeout is not None and (not is_number(self.step_timeout) or not self.step_timeout > 0):
            bad("step_timeout", self.step_timeout, "must be a positive number of seconds (or inf)")
        p += _orca_problems(self, file)
        starts = [] if not (self.fmu is None or Path(self.fmu).is_file()) else \
            start_problems(self.fmu, self.start_parameters, file)
        p += starts
        written = EPISODE_PARAMETERS if starts or self.arena_start is None else \
            tuple(port.variable for port in self.arena_start.values())
        if not isinstance(self.ports, dict):
            bad("ports", self.ports, 'must be a table: [ports] v_ref = "...", x = "..." (role = FMU variable)')
        if not isinstance(self.parameters, dict):
            bad("parameters", self.parameters, "must be a table: [parameters] name = number")
        else:
            for key, value in self.parameters.items():
                if key in written:
                    bad(f"parameters.{key}", value, "is set by each episode (its start and heading)")
                elif not is_number(value) or not math.isfinite(value):
                    bad(f"parameters.{key}", value, "must be a finite number")
        if self.scenario is not None and not (isinstance(self.scenario, str) and Path(self.scenario).is_file()):
            bad("scenario", self.scenario, "must be the path of an existing scenario file")
        p += _operator_problems(self.operator, file)
        p += link_problems(file, self.delays, self.site)
        p += randomize_problems(self.randomize, file, scenario=self.scenario is not None)
        # a config built in Python keeps the arena's default ranges: those say nothing
        if self.operator_type is not None and self.operator and (
                self.scenario is not None or self.operator != DEFAULT_OPERATOR_RANGES):
            bad("operator", sorted(self.operator),
                f'operator_type = "{self.operator_type}" gives every robot an {self.operator_type} operator, '
                "which has no human-operator parameters to draw; drop these ranges")
        if p:
            return p  # the checks below combine values that must each be fine
        if problem := off_the_steps(self.t_end, self.h):
            bad("t_end", self.t_end, problem)
        if self.scenario is None:
            p += plant_problems(self, file)
        if self.scenario is not None:
            try:
                fleet = self.fleet
            except ProblemsError as exc:
                return p + exc.problems
            return p + fleet.problems(self, file)
        radius = self.randomize.get("filter", {}).get("safety_radius", (self.safety_radius,) * 2)
        if min(radius) < self.footprint_radius:
            key = "randomize.filter.safety_radius" if "safety_radius" in self.randomize.get("filter", {}) \
                else "safety_radius"
            bad(key, min(radius) if key != "safety_radius" else self.safety_radius,
                f"is smaller than footprint_radius = {self.footprint_radius}; footprints could overlap")
        side = self.arena - 2 * max(radius)
        spacing = 2 * max(radius) + self.spacing_margin
        if side <= 0:
            bad("arena", self.arena, f"leaves no room inside the walls for safety_radius = {max(radius)} m")
        elif self.min_goal_distance >= side * math.sqrt(2):
            bad("min_goal_distance", self.min_goal_distance,
                f"cannot fit in the arena: the farthest two points are {side * math.sqrt(2):.3g} m apart")
        elif self.robots * (spacing / 2) ** 2 * math.pi > 0.5 * (side + spacing) ** 2:
            bad("robots", self.robots, f"too many for a {self.arena} m arena with starts {spacing} m apart")
        return p

    def validated(self, file: str = "<sweep config>") -> "SweepConfig":
        """This config, or raise :class:`SweepConfigError` listing every problem."""
        problems = self.problems(file)
        if problems:
            raise SweepConfigError(problems)
        return self


def _orca_problems(config: SweepConfig, file: str) -> list[Problem]:
    """The problems of the config's ORCA neighbour keys, as [filter] would report them."""
    from ..scenario.collect import Collector
    from ..scenario.orca import parse_orca_neighbours

    c = Collector(file)
    parse_orca_neighbours({k: getattr(config, k) for k in _ORCA_KEYS if getattr(config, k) is not None}, c)
    return [dataclasses.replace(q, key=q.key.removeprefix("filter.")) for q in c.problems]


def human_checks() -> dict[str, Callable[[object], str | None]]:
    """Human-operator parameter -> its check (a message, or None when the value is fine)."""
    from ..operators import HumanParameters

    return {f.name: f.metadata["check"] for f in dataclasses.fields(HumanParameters)}


def rangeable_operator_parameters() -> list[str]:
    """The numeric human-operator parameters a sweep can draw."""
    from ..operators import PARAMETERS

    return sorted(k for k, (default, _, _) in PARAMETERS["human"].items()
                  if isinstance(default, float) and not isinstance(default, bool))


def _operator_problems(ranges: dict, file: str) -> list[Problem]:
    checks = human_checks()
    return ranges_problems(ranges, file, "operator", rangeable_operator_parameters(),
                           "not a numeric human-operator parameter", lambda name, b: checks[name](b))


def is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)


def json_float(x: float):
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def jsonable(value):
    """JSON-ready copy of a config value: lists for tuples, ``"inf"`` for inf, sorted tables."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, float):
        return json_float(value)
    return value


def load_config(path: str | Path | None = None, operator_type: str | None = None, **overrides) -> SweepConfig:
    """A validated config: the defaults, then the TOML file ``path``, then ``overrides``.

    ``operator_type`` (``lvca sweep --operator``) sets ``[randomize] operator_type``, over the
    file's: e.g. ``"adversarial"`` gives every robot of every episode an adversarial operator.

    The file holds the keys of :class:`SweepConfig` at the top level, with the
    operator ranges in an ``[operator]`` (or ``[randomize.operator]``) table of
    ``name = [low, high]`` (or one number for a fixed value), and what a scenario
    sweep draws in ``[randomize]``. An override of None is ignored, so CLI flags
    that were not given leave the file's value. ``scenario`` (a flag or a key,
    relative to the file) sweeps that scenario: its ``h`` and ``t_end`` are the
    defaults, and the arena's keys (:data:`ARENA_KEYS`) are refused.

    Raises
    ------
    SweepConfigError
        Every problem of the file and the overrides, each with the key and value.
    """
    names = {f.name for f in dataclasses.fields(SweepConfig)}
    values: dict = {}
    file = "<command line>"
    problems: list[Problem] = []
    if path is not None:
        file = str(path)
        try:
            raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
        except OSError as exc:
            raise SweepConfigError([Problem(file, "<file>", None, f"cannot read the sweep config: {exc}")]) from exc
        except tomllib.TOMLDecodeError as exc:
            raise SweepConfigError([Problem(file, "<syntax>", None, f"not valid TOML: {exc}")]) from exc
        for key, value in raw.items():
            if key not in names:
                problems.append(unknown(file, key, value, names, "unknown key", "the keys"))
            else:
                values[key] = value
        for key in ("fmu", "scenario"):
            if isinstance(values.get(key), str):
                values[key] = str((Path(path).parent / values[key]).resolve())
    for key, value in overrides.items():
        if key not in names:
            raise TypeError(f"load_config() got an unknown setting {key!r}")
        if value is not None:
            values[key] = str(Path(value).resolve()) if key in ("fmu", "scenario") else value
    if operator_type is not None:
        table = values.get("randomize", {})
        if isinstance(table, dict):  # else its problem is reported as it is
            values["randomize"] = {**table, "operator_type": operator_type}
    scenario = values.get("scenario") is not None
    operator_table = "operator"
    if "methods" in values:
        m = values["methods"]
        values["methods"] = tuple(s.strip() for s in m.split(",") if s.strip()) if isinstance(m, str) else tuple(m)
    if "randomize" in values:
        randomize, operator = normalize_randomize(values["randomize"])
        values["randomize"] = randomize
        if operator is not None:
            if "operator" in values:
                problems.append(Problem(file, "randomize.operator", operator,
                                        "the operator ranges are also in [operator]; give them in one table"))
            values["operator"] = operator
            operator_table = "randomize.operator"
    adversarial = isinstance(values.get("randomize"), dict) and \
        values["randomize"].get("operator_type") in DRAWN_OPERATOR_TYPES
    if "operator" in values:
        table = values["operator"]
        if not isinstance(table, dict):
            problems.append(Problem(file, "operator", table, "must be a table: [operator] name = [low, high]"))
            del values["operator"]
        else:
            # an arena's ranges replace the defaults key by key; a scenario keeps what is not listed
            merged = {} if scenario or adversarial else dict(DEFAULT_OPERATOR_RANGES)
            merged.update({k: to_range(v) for k, v in table.items()})
            values["operator"] = merged
    elif scenario or adversarial:
        values["operator"] = {}  # an adversarial arena draws no human-operator parameters
    if scenario:
        for key in ARENA_KEYS:
            if key in values:
                also = " or draw it in [randomize.filter]" if key in FILTER_RANGES else ""
                problems.append(Problem(file, key, values.pop(key),
                                        f"is the scenario's with --scenario; set it in the scenario{also}"))
    for key in _FLOAT_KEYS:
        if key in values and is_int(values[key]):
            values[key] = float(values[key])  # TOML gives 8 for 8.0: keep headers comparable
    for key in ("tau", "step_timeout"):
        if values.get(key) == "inf":
            values[key] = math.inf
    if isinstance(values.get("parameters"), dict):
        values["parameters"] = {k: float(v) if is_int(v) else v for k, v in values["parameters"].items()}
    config = SweepConfig(**values)
    if scenario and not problems:
        config = _with_scenario_timing(config, values, file)
    found = config.problems(file)
    if operator_table == "randomize.operator":  # name the table the file has
        found = [dataclasses.replace(q, key="randomize." + q.key) if q.key.startswith("operator") else q
                 for q in found]
    problems += found
    if problems:
        raise SweepConfigError(problems)
    return config


def _with_scenario_timing(config: SweepConfig, given: dict, file: str) -> SweepConfig:
    """``config`` with the scenario's h and t_end (s) where the config gives none."""
    if not Path(config.scenario).is_file():
        return config  # problems() says so
    try:
        fleet = config.fleet
    except ProblemsError:
        return config  # problems() reports it
    timing = {k: getattr(fleet, k) for k in ("h", "t_end") if k not in given}
    if not timing:
        return config
    out = dataclasses.replace(config, **timing)
    out.__dict__["fleet"] = fleet  # already read: the same text and hash
    return out
