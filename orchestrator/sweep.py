"""Monte-Carlo safety sweeps on Dask: ``lvca sweep``.

A sweep runs many random episodes, each once per avoidance method, and appends
one JSON record per (episode, method) to a results file as soon as it finishes.

- An **episode** (:class:`Episode`) is n robots in a square arena centred on the
  origin, with random starts and goals (rejection sampling: starts, and goals,
  at least ``2*safety_radius + spacing_margin`` apart; each goal at least
  ``min_goal_distance`` from its start), headings toward the goals, and
  human-operator parameters drawn uniformly from ranges. Episode ``i`` draws
  from its own stream ``SeedSequence(seed, spawn_key=(i,))`` (the i-th child of
  ``SeedSequence(seed).spawn``), so it does not depend on how many episodes
  the sweep has nor on the order in which they run.
- A **task** (:func:`run_task`) is one episode with one method. It writes the
  scenario TOML to a temporary file, loads, simulates and summarises it, and
  returns a compact record. The same :class:`Episode` object is sent for every
  method, so the methods are compared on identical episodes.
- The **results file** (JSON Lines) starts with a header holding the config;
  every other line is a record. Each record is flushed and fsync'd when it
  arrives, so an interrupted sweep loses nothing; rerunning the same command
  runs only the (episode, method) pairs not in the file yet. ``episodes`` and
  ``methods`` may grow between runs; any other difference is refused
  (:class:`ResultsMismatch`).

The tasks run on a local ``dask.distributed`` cluster (processes, one thread
each) unless ``scheduler`` names an existing one; its workers must be able to
import this package.

Failures: a run that stops on an error is a record with its ``error``. A run
that kills its worker process (a segfaulting FMU) is too: the local cluster
gives each worker one task at a time and no retries, so the KilledWorker names
the episode, the method and the signal, and the nanny restarts the worker. A
complete line of the results file that is not JSON, or a record without its
keys, is moved to ``<results>.rejected`` with a warning and its task runs
again; a new results file gets its header with its first record, so a sweep
that fails before that leaves no file.
"""
from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime
import difflib
import json
import math
import os
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from .errors import LVCAError, Problem, ProblemsError
from .progress import ProgressBar
from .scenario import FILTER_METHODS, toml_value

#: Results file written when ``--results`` is not given (relative to the working directory).
DEFAULT_RESULTS = Path("runs") / "sweep" / "results.jsonl"
#: Format tag of the header line; bumped when the record layout changes.
RESULTS_FORMAT = "lvca-sweep/1"
#: Human-operator parameters drawn per robot: name -> (low, high), in the units
#: of :data:`orchestrator.operators.PARAMETERS` (s, rad, 1/s, m/s).
DEFAULT_OPERATOR_RANGES: dict[str, tuple[float, float]] = {
    "reaction_delay": (0.1, 0.3),
    "veer_max": (0.4, 1.0),
    "k_theta": (1.0, 2.0),
    "noise_v": (0.0, 0.02),
}
#: Config keys that may change between runs on one results file (a sweep can be
#: extended); every other key defines the episodes and must match the header.
EXTENSIBLE_KEYS = ("episodes", "methods")
#: Two-sided 95 % normal quantile, for the Wilson interval.
Z95 = 1.959963984540054
#: Placement attempts per robot, and whole-episode restarts, before giving up.
_PLACEMENT_TRIES = 1000
_EPISODE_RESTARTS = 100


class SweepConfigError(ProblemsError):
    """A sweep config (flags or TOML file) is invalid; ``problems`` lists every problem."""

    subject = "sweep config"


class ResultsMismatch(LVCAError, ValueError):
    """A results file was written by a sweep with a different config, or is not a results file."""


class ResultsLocked(LVCAError, RuntimeError):
    """Another sweep is appending to the same results file."""


class SchedulerError(LVCAError, OSError):
    """``--scheduler`` is malformed (``malformed`` True) or no Dask scheduler answers there."""

    def __init__(self, message: str, malformed: bool = False):
        super().__init__(message)
        self.malformed = malformed


# --------------------------------------------------------------------------
# Config
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepConfig:
    """What a sweep runs. Lengths in m, times in s, speeds in m/s.

    Parameters
    ----------
    episodes : int
        Number of episodes; each runs once per method.
    methods : tuple of str
        Avoidance methods compared, each of ``"lvca"``, ``"orca"``, ``"none"``.
    robots : int
        Robots per episode.
    arena : float
        Side of the square arena (m), centred on the origin. Starts and goals
        keep ``safety_radius`` from its walls.
    t_end : float
        Simulated time per run (s), a whole number of steps ``h``.
    h : float
        Communication step (s).
    seed : int
        Master seed; episode ``i`` uses ``SeedSequence(seed, spawn_key=(i,))``.
    safety_radius, footprint_radius : float
        Disc kept apart by the filter, and the robot's real size (m).
    v_max : float
        Speed limit of every robot (m/s).
    spacing_margin : float
        Starts (and goals) are at least ``2*safety_radius + spacing_margin`` apart (m).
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
        "Operator sources" table; unlisted ones keep their defaults.
    fmu : str or None
        Plant FMU of every robot (an absolute path; relative to the config
        file in a TOML file); None (the default) is our Unicycle. It must have
        our plant's port names and the parameters x0, y0, theta0.
    parameters : dict
        Extra FMU parameters set on every robot (name -> number, in the FMU's
        units); x0, y0 and theta0 come from the episode.
    """

    episodes: int = 20
    methods: tuple[str, ...] = FILTER_METHODS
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

    @property
    def spacing(self) -> float:
        """Smallest distance between two starts, or two goals (m)."""
        return 2.0 * self.safety_radius + self.spacing_margin

    def to_dict(self) -> dict:
        """JSON-ready (lists for tuples; inf as the string ``"inf"``). ``fmu`` and
        ``parameters`` appear only when set, so headers of older sweeps still match."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name in _OPTIONAL_KEYS and not value:
                continue
            if f.name == "parameters":
                value = {k: _json_float(v) if _is_number(v) else v for k, v in sorted(value.items())}
            elif f.name == "methods":
                value = list(value)
            elif f.name == "operator":
                value = {k: [_json_float(lo), _json_float(hi)] for k, (lo, hi) in sorted(value.items())}
            elif isinstance(value, float):
                value = _json_float(value)
            out[f.name] = value
        return out

    def problems(self, file: str = "<sweep config>") -> list[Problem]:
        """Every problem of this config, each with the key and the value."""
        from .operators import PARAMETERS

        p: list[Problem] = []

        def bad(key, value, message):
            p.append(Problem(file, key, value, message))

        for key in ("episodes", "robots"):
            value = getattr(self, key)
            if not _is_int(value) or value < (0 if key == "episodes" else 1):
                bad(key, value, f"must be an integer >= {0 if key == 'episodes' else 1}")
        if not _is_int(self.seed) or self.seed < 0:
            bad("seed", self.seed, "must be an integer >= 0")
        if not self.methods:
            bad("methods", list(self.methods), f"give at least one of {list(FILTER_METHODS)}")
        for m in self.methods:
            if m not in FILTER_METHODS:
                bad("methods", m, f"unknown method; the methods are {list(FILTER_METHODS)}")
        if len(set(self.methods)) != len(self.methods):
            bad("methods", list(self.methods), "lists a method twice")
        positive = ("arena", "t_end", "h", "safety_radius", "footprint_radius", "v_max", "goal_tolerance", "tau")
        for key in positive:
            value = getattr(self, key)
            if not _is_number(value) or not value > 0 or (math.isinf(value) and key != "tau"):
                bad(key, value, "must be a positive finite number" + (" (or inf)" if key == "tau" else ""))
        for key in ("spacing_margin", "min_goal_distance", "start_delay", "k_v"):
            value = getattr(self, key)
            if not _is_number(value) or not (0 <= value < math.inf):
                bad(key, value, "must be a finite number >= 0")
        if self.fmu is not None and not (isinstance(self.fmu, str) and Path(self.fmu).is_file()):
            bad("fmu", self.fmu, "must be the path of an existing FMU file (relative to the config file)")
        if not isinstance(self.parameters, dict):
            bad("parameters", self.parameters, "must be a table: [parameters] name = number")
        else:
            for key, value in self.parameters.items():
                if key in _EPISODE_PARAMETERS:
                    bad(f"parameters.{key}", value, "is set by each episode (its start and heading)")
                elif not _is_number(value) or not math.isfinite(value):
                    bad(f"parameters.{key}", value, "must be a finite number")
        basic_ok = not p
        human = PARAMETERS["human"]
        rangeable = sorted(k for k, (default, _, _) in human.items()
                           if isinstance(default, float) and not isinstance(default, bool))
        checks = _human_checks()
        for key, bounds in self.operator.items():
            if key not in rangeable:
                close = difflib.get_close_matches(key, rangeable, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; the parameters are {rangeable}"
                bad(f"operator.{key}", bounds, "not a numeric human-operator parameter" + hint)
                continue
            if (not isinstance(bounds, (tuple, list)) or len(bounds) != 2
                    or not all(_is_number(b) and math.isfinite(b) for b in bounds)):
                bad(f"operator.{key}", bounds, "must be [low, high] (finite numbers) or one number")
                continue
            low, high = bounds
            if low > high:
                bad(f"operator.{key}", list(bounds), "low is above high")
            for b in (low, high):
                message = checks[key](float(b))
                if message:
                    bad(f"operator.{key}", b, message)
        if not basic_ok:
            return p  # the checks below combine values that must each be fine
        n = round(self.t_end / self.h)
        if abs(n * self.h - self.t_end) > 1e-9 * max(1.0, self.t_end):
            bad("t_end", self.t_end, f"must be a whole number of steps h = {self.h!r} s; try {n * self.h!r}")
        if self.safety_radius < self.footprint_radius:
            bad("safety_radius", self.safety_radius,
                f"is smaller than footprint_radius = {self.footprint_radius}; footprints could overlap")
        side = self.arena - 2 * self.safety_radius
        if side <= 0:
            bad("arena", self.arena, f"leaves no room inside the walls for safety_radius = {self.safety_radius} m")
        elif self.min_goal_distance >= side * math.sqrt(2):
            bad("min_goal_distance", self.min_goal_distance,
                f"cannot fit in the arena: the farthest two points are {side * math.sqrt(2):.3g} m apart")
        elif self.robots * (self.spacing / 2) ** 2 * math.pi > 0.5 * (side + self.spacing) ** 2:
            bad("robots", self.robots, f"too many for a {self.arena} m arena with starts {self.spacing} m apart")
        return p

    def validated(self, file: str = "<sweep config>") -> "SweepConfig":
        """This config, or raise :class:`SweepConfigError` listing every problem."""
        problems = self.problems(file)
        if problems:
            raise SweepConfigError(problems)
        return self


#: Config keys written to the header only when set (added after the first results format).
_OPTIONAL_KEYS = ("fmu", "parameters")
#: Plant parameters each episode sets per robot.
_EPISODE_PARAMETERS = ("x0", "y0", "theta0")


def _human_checks() -> dict[str, Callable[[object], str | None]]:
    from .operators import HumanParameters

    return {f.name: f.metadata["check"] for f in dataclasses.fields(HumanParameters)}


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)


def _json_float(x: float):
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def load_config(path: str | Path | None = None, **overrides) -> SweepConfig:
    """A validated config: the defaults, then the TOML file ``path``, then ``overrides``.

    The file holds the keys of :class:`SweepConfig` at the top level, with the
    operator ranges in an ``[operator]`` table of ``name = [low, high]`` (or
    one number for a fixed value). An override of None is ignored, so CLI
    flags that were not given leave the file's value.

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
                close = difflib.get_close_matches(key, sorted(names), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else f"; known keys: {sorted(names)}"
                problems.append(Problem(file, key, value, "unknown key" + hint))
            else:
                values[key] = value
    for key, value in overrides.items():
        if key not in names:
            raise TypeError(f"load_config() got an unknown setting {key!r}")
        if value is not None:
            values[key] = value
    if "methods" in values:
        m = values["methods"]
        values["methods"] = tuple(s.strip() for s in m.split(",") if s.strip()) if isinstance(m, str) else tuple(m)
    if "operator" in values:
        table = values["operator"]
        if not isinstance(table, dict):
            problems.append(Problem(file, "operator", table, "must be a table: [operator] name = [low, high]"))
            del values["operator"]
        else:
            # the file's ranges replace the defaults key by key
            merged = dict(DEFAULT_OPERATOR_RANGES)
            for k, v in table.items():
                merged[k] = (v, v) if _is_number(v) else (tuple(v) if isinstance(v, list) else v)
            values["operator"] = merged
    for key in ("arena", "t_end", "h", "safety_radius", "footprint_radius", "v_max", "spacing_margin",
                "min_goal_distance", "start_delay", "goal_tolerance", "tau", "k_v"):
        if key in values and _is_int(values[key]):
            values[key] = float(values[key])  # TOML gives 8 for 8.0: keep headers comparable
    if "tau" in values and values["tau"] == "inf":
        values["tau"] = math.inf
    if isinstance(values.get("fmu"), str) and path is not None:
        values["fmu"] = str((Path(path).parent / values["fmu"]).resolve())
    elif isinstance(values.get("fmu"), (str, Path)):
        values["fmu"] = str(Path(values["fmu"]).resolve())
    if isinstance(values.get("parameters"), dict):
        values["parameters"] = {k: float(v) if _is_int(v) else v for k, v in values["parameters"].items()}
    config = SweepConfig(**values)
    problems += config.problems(file)
    if problems:
        raise SweepConfigError(problems)
    return config


# --------------------------------------------------------------------------
# Episodes
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Episode:
    """One random episode: where each robot starts, where it goes, who drives it.

    Parameters
    ----------
    index : int
        Episode number in the sweep.
    starts, goals : tuple of (float, float)
        Start and goal per robot (m).
    headings : tuple of float
        Initial heading per robot (rad), toward its goal.
    operators : tuple of dict
        Human-operator parameters per robot (the drawn ones and ``seed``).
    """

    index: int
    starts: tuple[tuple[float, float], ...]
    goals: tuple[tuple[float, float], ...]
    headings: tuple[float, ...]
    operators: tuple[dict, ...]

    def to_dict(self) -> dict:
        """JSON-ready parameters of the episode (as stored in each record)."""
        return {
            "starts": [list(s) for s in self.starts],
            "goals": [list(g) for g in self.goals],
            "headings": list(self.headings),
            "operators": [dict(o) for o in self.operators],
        }


def episode_rng(config: SweepConfig, index: int) -> np.random.Generator:
    """The random stream of episode ``index``: child ``index`` of ``SeedSequence(seed)``."""
    return np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=(index,)))


def make_episode(config: SweepConfig, index: int) -> Episode:
    """Draw episode ``index`` of a sweep; the same config and index give the same episode.

    Starts and goals are drawn uniformly in the arena shrunk by
    ``safety_radius`` (so every safety disc starts and ends inside the walls),
    one robot at a time: a start is redrawn while it is closer than
    :attr:`SweepConfig.spacing` to an earlier start; then its goal is redrawn
    while it is closer than ``min_goal_distance`` to the start or than the
    spacing to an earlier goal. If a robot cannot be placed the whole episode
    is redrawn from where the stream is.

    Raises
    ------
    SweepConfigError
        When the robots cannot be placed (the arena is too crowded).
    """
    rng = episode_rng(config, index)
    half = config.arena / 2 - config.safety_radius
    for _ in range(_EPISODE_RESTARTS):
        placed = _place(rng, config.robots, half, config.spacing, config.min_goal_distance)
        if placed is not None:
            break
    else:
        raise SweepConfigError([Problem("<sweep config>", "robots", config.robots,
                                        f"cannot place {config.robots} robots {config.spacing} m apart with goals "
                                        f">= {config.min_goal_distance} m away in a {config.arena} m arena")])
    starts, goals = placed
    headings = tuple(float(math.atan2(g[1] - s[1], g[0] - s[0])) for s, g in zip(starts, goals))
    # the noise seeds come before the parameters, so they do not depend on the ranges
    seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=config.robots)]
    operators = []
    for seed in seeds:
        params = {k: float(rng.uniform(lo, hi)) if hi > lo else float(lo)
                  for k, (lo, hi) in sorted(config.operator.items())}
        params["seed"] = seed
        operators.append(params)
    return Episode(index, starts, goals, headings, tuple(operators))


def _place(rng: np.random.Generator, n: int, half: float, spacing: float, min_goal: float):
    """Rejection sampling of n (start, goal) pairs in [-half, half]^2, or None."""
    starts: list[tuple[float, float]] = []
    goals: list[tuple[float, float]] = []
    for _ in range(n):
        start = _draw(rng, half, lambda p: all(math.dist(p, q) >= spacing for q in starts))
        if start is None:
            return None
        goal = _draw(rng, half, lambda p: math.dist(p, start) >= min_goal
                     and all(math.dist(p, q) >= spacing for q in goals))
        if goal is None:
            return None
        starts.append(start)
        goals.append(goal)
    return tuple(starts), tuple(goals)


def _draw(rng: np.random.Generator, half: float, ok: Callable[[tuple], bool]):
    for _ in range(_PLACEMENT_TRIES):
        p = tuple(float(c) for c in rng.uniform(-half, half, 2))
        if ok(p):
            return p
    return None


# --------------------------------------------------------------------------
# One task: an episode with a method
# --------------------------------------------------------------------------

def scenario_toml(config: SweepConfig, episode: Episode, method: str, fmu: str | Path) -> str:
    """The scenario file of ``episode`` run with ``method``; ``fmu`` is the plant FMU's absolute path."""
    lines = [
        f"# lvca sweep: episode {episode.index} of seed {config.seed}, method {method}",
        f"name = {toml_value(f'sweep_{episode.index:05d}_{method}')}",
        f"h = {toml_value(config.h)}",
        f"t_end = {toml_value(config.t_end)}",
        f"start_delay = {toml_value(config.start_delay)}",
        f"goal_tolerance = {toml_value(config.goal_tolerance)}",
        "",
        "[filter]",
        f"method = {toml_value(method)}",
        f"tau = {toml_value(config.tau)}",
        f"k_v = {toml_value(config.k_v)}",
    ]
    for i, (start, goal, heading, op) in enumerate(zip(episode.starts, episode.goals, episode.headings,
                                                        episode.operators)):
        lines += [
            "",
            "[[robots]]",
            f"name = {toml_value(f'robot{i + 1}')}",
            f"fmu = {toml_value(str(fmu))}",
            f"safety_radius = {toml_value(config.safety_radius)}",
            f"footprint_radius = {toml_value(config.footprint_radius)}",
            f"v_max = {toml_value(config.v_max)}",
            f"goal = {toml_value(list(goal))}",
            "[robots.parameters]",
            f"x0 = {toml_value(start[0])}",
            f"y0 = {toml_value(start[1])}",
            f"theta0 = {toml_value(heading)}",
            *(f"{k} = {toml_value(float(v))}" for k, v in sorted(config.parameters.items())),
            "[robots.operator]",
            'type = "human"',
        ]
        lines += [f"{k} = {toml_value(v)}" for k, v in op.items()]
    return "\n".join(lines) + "\n"


def run_task(config: SweepConfig, episode: Episode, method: str) -> dict:
    """Run one episode with one method and return its record (runs in a Dask worker).

    Never raises for a failing run: ``error`` holds ``"Type: message"``. A run
    stopped by Ctrl-C is marked ``"interrupted": true`` and is never written.

    Returns
    -------
    dict
        JSON-ready: ``episode``, ``method``, ``seed`` (the master seed),
        ``params`` (:meth:`Episode.to_dict`), ``collided`` (any footprint
        overlap), ``overlap_events``, ``overlap_pairs``, ``max_depth`` (m),
        ``min_separation`` and ``min_distance`` (m), ``transparency``
        (``omega_rms``, ``omega_max`` in rad/s, ``v_rms``, ``v_max`` in m/s),
        ``force`` (``mean_abs``, ``peak_abs`` in N), ``completion_times`` (s
        per robot, None if not reached), ``final_distances`` (m per robot,
        to its goal at the end), ``completion_rate`` (fraction of
        robots that reached their goal), ``mean_completion_time`` (s, over
        those that did), ``completed`` (the run reached t_end), ``error``,
        ``wall_time`` (s, the task's, including loading).
    """
    wall0 = time.perf_counter()
    record: dict = {"type": "record", "episode": episode.index, "method": method, "seed": config.seed,
                    "params": episode.to_dict()}
    try:
        from models import build

        from .master import Interrupted
        from .run import simulate
        from .scenario import load_scenario
        from .summary import summarize

        # the worker's own copy of our FMU, so that a remote cluster needs no shared paths
        fmu = Path(config.fmu) if config.fmu else build.fmu_path("Unicycle", 2)
        with tempfile.TemporaryDirectory(prefix="lvca-sweep-") as tmp:
            path = Path(tmp) / f"episode{episode.index:05d}_{method}.toml"
            path.write_text(scenario_toml(config, episode, method, fmu), encoding="utf-8")
            scenario = load_scenario(path)
            result = simulate(scenario)
            summary = summarize(result, scenario)
        record.update(_metrics(summary))
        if result.error is not None:
            record["error"] = f"{type(result.error).__name__}: {result.error}"
            record["interrupted"] = isinstance(result.error, Interrupted)
    except KeyboardInterrupt:
        record.update(error="Interrupted: Ctrl-C", interrupted=True)
    except Exception as exc:  # a scenario or FMU problem: recorded, the sweep goes on
        record.update(_metrics({}))
        record["error"] = f"{type(exc).__name__}: {exc}"
    record["wall_time"] = time.perf_counter() - wall0
    return _finite(record)


def _metrics(s: dict) -> dict:
    """The compact figures of a summary (see :func:`run_task`)."""
    overlaps = s.get("footprint_overlaps")
    times = [r.get("completion_time") for r in s.get("robots", {}).values()]
    reached = [t for t in times if t is not None]
    transparency = s.get("transparency") or {}
    force = s.get("force") or {}
    return {
        "collided": None if overlaps is None else overlaps["count"] > 0,
        "overlap_events": None if overlaps is None else overlaps["events"],
        "overlap_pairs": None if overlaps is None else overlaps["count"],
        "max_depth": None if overlaps is None else overlaps["max_depth"],
        "min_separation": s.get("min_separation"),
        "min_distance": s.get("min_distance"),
        "transparency": {k: transparency.get(k) for k in ("omega_rms", "omega_max", "v_rms", "v_max")},
        "force": {k: force.get(k) for k in ("mean_abs", "peak_abs")},
        "completion_times": times,
        "final_distances": [r.get("final_distance_to_goal") for r in s.get("robots", {}).values()],
        "completion_rate": len(reached) / len(times) if times else None,
        "mean_completion_time": sum(reached) / len(reached) if reached else None,
        "completed": bool(s.get("completed", False)),
        "error": None,
    }


def _finite(value):
    """JSON-safe copy: non-finite floats become None, numpy scalars Python ones."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


# --------------------------------------------------------------------------
# The results file
# --------------------------------------------------------------------------

def header(config: SweepConfig) -> dict:
    """The first line of a results file."""
    from importlib import metadata

    try:
        version = metadata.version("lvca-cosim")
    except metadata.PackageNotFoundError:
        version = None
    return {"type": "header", "format": RESULTS_FORMAT, "config": config.to_dict(),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "version": version}


def read_results(path: str | Path) -> tuple[dict | None, list[dict]]:
    """The header and valid records of a results file (``(None, [])`` if it is missing or empty).

    A last line without its newline (a sweep killed while writing) is ignored, and
    so are rejected lines (see :func:`record_problem`); :class:`ResultsFile` moves
    those aside.

    Raises
    ------
    ResultsMismatch
        The file is not a results file: its first line is not our header.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, []
    head, records, _ = _parse(path, text)
    return head, records


#: Keys every record has (see :func:`run_task`); a line without them is rejected.
RECORD_KEYS = ("episode", "method", "collided", "overlap_events", "max_depth", "min_separation",
               "transparency", "force", "completion_times", "error")


def record_problem(row) -> str | None:
    """Why a parsed line after the header is not a usable record, or None."""
    if not isinstance(row, dict) or row.get("type") != "record":
        return "not a record (no \"type\": \"record\")"
    missing = [k for k in RECORD_KEYS if k not in row]
    if missing:
        return f"a record without the key(s) {missing}"
    if not _is_int(row["episode"]) or row["episode"] < 0 or not isinstance(row["method"], str):
        return f"episode {row['episode']!r} / method {row['method']!r} are not an integer >= 0 and a name"
    if (not isinstance(row["transparency"], dict) or not isinstance(row["force"], dict)
            or not isinstance(row["completion_times"], list)):
        return "transparency, force or completion_times has the wrong type"
    missing = [f"transparency.{k}" for k in ("omega_rms", "omega_max", "v_rms") if k not in row["transparency"]]
    missing += ["force.mean_abs"] if "mean_abs" not in row["force"] else []
    return f"a record without the key(s) {missing}" if missing else None


def _parse(path: Path, text: str) -> tuple[dict | None, list[dict], list[tuple[int, str, str]]]:
    """The header, the valid records and the rejected lines ``(line number, text, why)``."""
    lines = text.split("\n")
    lines.pop()  # the text after the last newline: "" or a torn write
    if not lines:
        return None, [], []
    try:
        head = json.loads(lines[0])
    except json.JSONDecodeError as exc:
        raise ResultsMismatch(f"{path}:1: not a JSON line ({exc}); this is not a results file "
                              "of lvca sweep, or it was edited; give another --results file") from None
    if not isinstance(head, dict) or head.get("type") != "header" or head.get("format") != RESULTS_FORMAT:
        raise ResultsMismatch(f"{path}: the first line is not a {RESULTS_FORMAT} header; "
                              "give another --results file")
    records, rejected = [], []
    for n, line in enumerate(lines[1:], 2):
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            rejected.append((n, line, f"not a JSON line ({exc})"))
            continue
        problem = record_problem(row)
        if problem:
            rejected.append((n, line, problem))
        else:
            records.append(row)
    return head, records, rejected


def config_differences(old: dict, new: dict) -> list[str]:
    """``"key: file has A, this sweep has B"`` for each key that defines the episodes and differs."""
    keys = sorted((set(old) | set(new)) - set(EXTENSIBLE_KEYS))
    return [f"{k}: file has {json.dumps(old.get(k))}, this sweep has {json.dumps(new.get(k))}"
            for k in keys if old.get(k) != new.get(k)]


class ResultsFile:
    """The append-only results file of one sweep, locked while it is open.

    Opening it checks the header against ``config`` (writing the header to a
    new or empty file) and drops a torn last line; :meth:`append` writes one
    record, flushed and fsync'd.
    """

    def __init__(self, path: str | Path, config: SweepConfig):
        self.path = Path(path)
        self.config = config
        # what this sweep creates, it removes again if it writes no record
        self._new_dir = not self.path.parent.exists()
        self._new_file = not self.path.exists()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "a+", encoding="utf-8")
        try:
            self._lock()
            self._f.seek(0)
            text = self._f.read()
            if text and not text.endswith("\n"):
                # a sweep killed mid-write left half a line; drop it so appends stay valid
                keep = len(text[: text.rfind("\n") + 1].encode("utf-8"))
                print(f"lvca sweep: {self.path}: dropping a torn last line ({len(text.encode()) - keep} bytes)",
                      file=sys.stderr)
                self._f.truncate(keep)
                text = text[: text.rfind("\n") + 1]
            self.header, self.records, rejected = _parse(self.path, text)
            if rejected:
                self._move_aside(text, rejected)
            # the header of a new file is written with its first record, so that a sweep
            # that fails before any record leaves no header-only file behind
            self._header_written = self.header is not None
            if self.header is None:
                self.header = header(config)
            else:
                diff = config_differences(self.header.get("config", {}), config.to_dict())
                if diff:
                    raise ResultsMismatch(
                        f"{self.path} holds a sweep with a different config:\n  " + "\n  ".join(diff)
                        + "\nrerun with the file's settings to resume it, or give another --results file")
        except BaseException:
            self._f.close()
            raise

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock, as before
            return
        try:
            fcntl.flock(self._f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ResultsLocked(f"{self.path}: another lvca sweep is writing this file; "
                                "wait for it or give another --results file") from None

    def done(self) -> set[tuple[int, str]]:
        """The (episode, method) pairs already in the file."""
        return {(r["episode"], r["method"]) for r in self.records}

    def _move_aside(self, text: str, rejected: list[tuple[int, str, str]]) -> None:
        """Append the rejected lines to ``<results>.rejected``, then drop them from the file."""
        aside = self.path.with_name(self.path.name + ".rejected")
        with open(aside, "a", encoding="utf-8") as f:
            f.writelines(line + "\n" for _, line, _ in rejected)
            f.flush()
            os.fsync(f.fileno())  # saved before the results file loses them
        for n, _, why in rejected:
            print(f"lvca sweep: warning: {self.path}:{n}: {why}; moved to {aside}", file=sys.stderr)
        drop = {n for n, _, _ in rejected}
        keep = [line + "\n" for n, line in enumerate(text.split("\n")[:-1], 1) if n not in drop]
        self._f.seek(0)
        self._f.truncate()
        self._f.writelines(keep)
        self._f.flush()
        os.fsync(self._f.fileno())

    def append(self, record: dict) -> None:
        if not self._header_written:
            self._write(self.header)
            self._header_written = True
        self._write(record)
        self.records.append(record)

    def _write(self, row: dict) -> None:
        self._f.seek(0, os.SEEK_END)
        self._f.write(json.dumps(row, separators=(",", ":"), allow_nan=False) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())  # an interrupted sweep keeps every record it reported

    def close(self) -> None:
        if self._new_file and not self._header_written:
            with contextlib.suppress(OSError):
                self.path.unlink()  # still locked by us: nobody else has written to it
            if self._new_dir:
                with contextlib.suppress(OSError):
                    self.path.parent.rmdir()
        self._f.close()

    def __enter__(self) -> "ResultsFile":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# --------------------------------------------------------------------------
# Running a sweep
# --------------------------------------------------------------------------

class SweepProgress:
    """done/total of a sweep on stderr (see :class:`orchestrator.progress.ProgressBar`)."""

    def __init__(self, total: int, already: int = 0, stream=None):
        self.total, self.already = total, already
        self.bar = ProgressBar(stream)
        self.t0 = time.perf_counter()

    def __call__(self, done: int, failed: int = 0) -> None:
        if done + failed == 0:
            self.t0 = time.perf_counter()  # the clock starts when the tasks do, not the cluster
        n = self.already + done + failed
        frac = n / self.total if self.total else 1.0
        wall = time.perf_counter() - self.t0
        eta = wall / (done + failed) * (self.total - n) if done + failed else math.nan
        self.bar.show(frac, f"{n:5d} / {self.total} tasks  {100 * frac:5.1f} %  {_clock(wall)} elapsed"
                            f"{'' if math.isnan(eta) else f', {_clock(eta)} left'}"
                            f"{f'  {failed} failed' if failed else ''}")

    def close(self) -> None:
        """End an unfinished bar's line (after Ctrl-C or a failure)."""
        self.bar.close()


def _clock(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m // 60:d}:{m % 60:02d}:{s:02d}" if m >= 60 else f"{m:d}:{s:02d}"


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    ``ran`` tasks finished now (their records appended), ``skipped`` were in
    the file already, ``failed`` lists ``(episode, method, message)`` of tasks
    whose worker failed (not written, so a rerun retries them); ``errored`` those
    written now with an error (a run that failed, or killed its worker process); ``records``
    are the file's records of the requested tasks; ``interrupted`` after Ctrl-C.
    """

    path: Path
    total: int
    ran: int = 0
    skipped: int = 0
    failed: list[tuple[int, str, str]] = field(default_factory=list)
    #: (episode, method, error) of the records written now with an error (a crash included)
    errored: list[tuple[int, str, str]] = field(default_factory=list)
    interrupted: bool = False
    records: list[dict] = field(default_factory=list)


def run_sweep(config: SweepConfig, results: str | Path = DEFAULT_RESULTS, *, client=None,
              scheduler: str | None = None, workers: int = 2,
              progress: Callable[[int, int], None] | None = None, log=None) -> SweepOutcome:
    """Run the tasks of ``config`` not yet in ``results``, appending each record as it finishes.

    Parameters
    ----------
    config : SweepConfig
        The sweep (validated here).
    results : path
        JSON Lines results file; created with its header, or resumed.
    client : distributed.Client, optional
        Use this client (left open); else connect to ``scheduler``, else start a
        ``LocalCluster`` of ``workers`` processes with one thread each. What is
        opened here is closed here.
    progress : callable, optional
        Called as ``progress(done, failed)`` after each finished task (and once
        before the first); a KeyboardInterrupt from it stops the sweep like Ctrl-C.
    log : stream, optional
        Where to say what runs (default stderr).

    Raises
    ------
    SweepConfigError, ResultsMismatch, ResultsLocked
        Before anything runs.
    """
    log = sys.stderr if log is None else log
    config.validated()
    wanted = [(i, m) for i in range(config.episodes) for m in config.methods]
    outcome = SweepOutcome(Path(results), len(wanted))
    with ResultsFile(results, config) as out:
        done = out.done()
        todo = [(i, m) for i, m in wanted if (i, m) not in done]
        outcome.skipped = len(wanted) - len(todo)
        if todo:
            _dispatch(config, todo, out, outcome, client, scheduler, workers, progress, log)
        wanted_set = set(wanted)
        seen: set = set()
        for r in out.records:
            key = (r["episode"], r["method"])
            if key in wanted_set and key not in seen:
                seen.add(key)
                outcome.records.append(r)
    return outcome


def _dispatch(config, todo, out: ResultsFile, outcome: SweepOutcome, client, scheduler, workers,
              progress, log) -> None:
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    from models import build

    build.ensure_built()  # once here, rather than racing in every worker
    episodes = {i: make_episode(config, i) for i in sorted({i for i, _ in todo})}
    deaths = _WorkerDeaths()
    local = False
    with contextlib.ExitStack() as stack:
        if client is None:
            if scheduler:
                client = stack.enter_context(connect(scheduler))
                where = f"the cluster at {scheduler}"
            else:
                client = _local_cluster(stack, workers, deaths)
                local = True
                where = f"a local cluster of {workers} worker process(es)"
        else:
            where = f"the cluster at {client.scheduler.address}"
        print(f"lvca sweep: {outcome.total} tasks ({config.episodes} episodes x {len(config.methods)} methods, "
              f"{config.robots} robots, {config.t_end} s), {outcome.skipped} already in {out.path}, "
              f"{len(todo)} to run on {where}", file=log, flush=True)
        futures = {}
        queue = list(reversed(todo))

        def submit() -> None:
            i, m = queue.pop()
            # pure=False: every submission runs; the key names the task in the dashboard
            f = client.submit(run_task, config, episodes[i], m, pure=False, key=f"sweep-e{i}-{m}-{os.urandom(4).hex()}")
            futures[f] = (i, m)
            running.add(f)

        running = as_completed()
        # the local cluster gets one task per idle worker thread, so that a worker that dies
        # takes only the task it ran with it (a queued task would be charged its death too)
        throttle = local
        while queue and (not throttle or len(running.futures) < max(1, _threads(client))):
            submit()
        if progress is not None:
            progress(0, 0)
        try:
            for future in running:
                if throttle and queue:
                    if _threads(client) == 0:
                        client.wait_for_workers(1, timeout=60)  # the nannies restart dead workers
                    while queue and len(running.futures) < max(1, _threads(client)):
                        submit()
                i, m = futures[future]
                if future.status != "finished":
                    exc = future.exception()
                    if isinstance(exc, KilledWorker):
                        # the run took its worker process down (a crashing FMU): a failed record
                        record = _killed_record(config, episodes[i], m, exc, deaths)
                        out.append(record)
                        outcome.ran += 1
                        outcome.errored.append((i, m, record["error"]))
                    else:
                        outcome.failed.append((i, m, f"{type(exc).__name__}: {exc}"))
                else:
                    record = future.result()
                    if record.get("interrupted"):
                        outcome.interrupted = True  # a worker got the Ctrl-C first
                        break
                    record.pop("interrupted", None)
                    out.append(record)
                    outcome.ran += 1
                    if record.get("error"):
                        outcome.errored.append((i, m, record["error"]))
                if progress is not None:
                    progress(outcome.ran, len(outcome.failed))
        except KeyboardInterrupt:
            outcome.interrupted = True
        finally:
            pending = [f for f in futures if not f.done()]
            if pending:
                with contextlib.suppress(Exception):
                    client.cancel(pending)


def _threads(client) -> int:
    """Worker threads the cluster has now (0 while its workers restart)."""
    return sum(client.nthreads().values())


def connect(scheduler: str, timeout: float = 3.0):
    """A ``distributed.Client`` of the scheduler at ``scheduler``, or :class:`SchedulerError`
    within about ``timeout`` s (a malformed address at once, with what is wrong).

    The scheduler is asked who it is before the Client is made: a Client waits for
    good on a port that accepts connections but never answers.
    """
    import asyncio
    import gc
    import socket

    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import backends
    from distributed.core import rpc

    def malformed(why: str) -> SchedulerError:
        return SchedulerError(f"--scheduler {scheduler!r} is not a Dask scheduler address ({why}); "
                              "give it as tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786", malformed=True)

    try:
        scheme, location = parse_address(scheduler)
        if scheme not in backends:
            raise ValueError(f"unknown address scheme {scheme!r}; the schemes are {sorted(backends)}")
        if scheme in ("tcp", "tls", "ws", "wss"):
            host, port = parse_host_port(location)
            if not 0 < int(port) < 65536:
                raise ValueError(f"port {port} is not in 1-65535")
    except (ValueError, TypeError) as exc:
        raise malformed(str(exc)) from None
    where = f"the Dask scheduler at {scheduler}"
    hint = "check that it runs (`dask scheduler` prints its address) and that this machine can reach it"
    deadline = time.monotonic() + timeout
    if scheme in ("tcp", "tls", "ws", "wss"):
        # a plain TCP connection fails at once when refused, where Dask would retry until the timeout
        try:
            socket.create_connection((host, int(port)), timeout=timeout).close()
        except OSError as exc:
            raise SchedulerError(f"cannot reach {where} ({exc or type(exc).__name__}); {hint}") from None

    async def identity():
        async with rpc(scheduler) as remote:
            return await remote.identity()

    try:
        who = asyncio.run(asyncio.wait_for(identity(), max(0.5, deadline - time.monotonic())))
        if not (isinstance(who, dict) and who.get("type") == "Scheduler"):
            raise TypeError(f"it answered as {who.get('type') if isinstance(who, dict) else who!r}")
        return Client(scheduler, timeout=f"{timeout}s")
    except Exception as exc:
        previous, sys.unraisablehook = sys.unraisablehook, lambda *_: None
        try:
            gc.collect()  # a half-built Client's __del__ would print a second traceback
        finally:
            sys.unraisablehook = previous
        why = "no answer" if isinstance(exc, (asyncio.TimeoutError, TimeoutError)) else f"{type(exc).__name__}: {exc}"
        raise SchedulerError(f"cannot connect to {where} within {timeout:g} s ({why}); {hint}") from None


class _WorkerDeaths:
    """What the local cluster's nannies say when a worker process dies: pid -> message
    ("Worker process 123 was killed by signal 11"), kept out of the terminal since the
    sweep reports each death in the record of the task that caused it."""

    #: distributed's own log lines that a KilledWorker record says better
    QUIET = ("was killed by signal", "exited with status", "marked as failed because",
             "Restarting worker")

    def __init__(self):
        import re

        self.by_pid: dict[int, str] = {}
        self._pid = re.compile(r"Worker process (\d+) ")

    def filter(self, record) -> bool:
        message = record.getMessage()
        match = self._pid.search(message)
        if match and ("killed by signal" in message or "exited with status" in message):
            self.by_pid[int(match.group(1))] = message
        return not any(q in message for q in self.QUIET) and record.levelno >= _DASK_LOG_LEVEL

    def describe(self, pid: int | None) -> str:
        """``exit signal 11, SIGSEGV`` for the worker process ``pid``, if a nanny said so."""
        import re
        import signal

        message = self.by_pid.get(pid or -1, "")
        match = re.search(r"killed by signal (\d+)", message)
        if match:
            number = int(match.group(1))
            try:
                return f"exit signal {number}, {signal.Signals(number).name}"
            except ValueError:
                return f"exit signal {number}"
        match = re.search(r"exited with status (-?\d+)", message)
        if match:
            return f"exit status {match.group(1)}"
        return "exit signal unknown: see the worker's log"


#: The level at which distributed's log lines reach the terminal during a local sweep.
_DASK_LOG_LEVEL = 40  # logging.ERROR


def _local_cluster(stack: contextlib.ExitStack, workers: int, deaths: _WorkerDeaths):
    """Start a LocalCluster of ``workers`` one-thread processes on ``stack``; return its Client.

    A task whose run kills its worker process (a segfaulting FMU) fails at once with
    KilledWorker instead of being retried on the next worker (allowed-failures 0), and
    a worker holds only the task it runs (worker-saturation 1.0), so a death charges
    no innocent queued task. On exit the workers are closed before the scheduler: a
    worker whose heartbeat meets a closed scheduler logs a traceback.
    """
    import logging
    import signal

    import dask
    from distributed import Client, LocalCluster

    stack.enter_context(dask.config.set({"distributed.scheduler.allowed-failures": 0,
                                         "distributed.scheduler.worker-saturation": 1.0}))
    for name in ("distributed.nanny", "distributed.scheduler"):
        logger = logging.getLogger(name)
        level = logger.level
        logger.addFilter(deaths.filter)
        stack.callback(logger.removeFilter, deaths.filter)
        stack.callback(logger.setLevel, level)
    # the worker processes inherit an ignored SIGINT, so a Ctrl-C at the
    # terminal reaches only this process, which then stops them cleanly
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = stack.enter_context(LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True,
            dashboard_address=":0", silence_logs=logging.ERROR))
    finally:
        signal.signal(signal.SIGINT, previous)
    # the nannies' death notices are INFO: let them reach the filter, which drops them
    logging.getLogger("distributed.nanny").setLevel(logging.INFO)
    client = Client(cluster)
    stack.callback(_close_workers_first, client, cluster)
    return client


def _close_workers_first(client, cluster, timeout: float = 10.0) -> None:
    """Let every worker close itself (it stops its heartbeat first) while the scheduler
    still answers, then close the client; ``timeout`` in s."""
    with contextlib.suppress(Exception):
        cluster.scale(0)
        deadline = time.monotonic() + timeout
        while client.scheduler_info()["workers"] and time.monotonic() < deadline:
            time.sleep(0.05)
    with contextlib.suppress(Exception):
        client.close()


def _killed_record(config: SweepConfig, episode: Episode, method: str, exc, deaths: _WorkerDeaths) -> dict:
    """The failed record of a task that killed its worker process (KilledWorker)."""
    pid = getattr(getattr(exc, "last_worker", None), "pid", None)
    record = {"type": "record", "episode": episode.index, "method": method, "seed": config.seed,
              "params": episode.to_dict(), **_metrics({})}
    record["error"] = (f"KilledWorker: episode {episode.index}, method {method}: the worker process died "
                       f"({deaths.describe(pid)}) while running it; most likely the plant FMU "
                       f"{config.fmu or 'Unicycle'} crashed (its own output, if any, is in the "
                       "worker's stderr)")
    record["wall_time"] = None
    return _finite(record)


# --------------------------------------------------------------------------
# Aggregation
# --------------------------------------------------------------------------

def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % for the default z).

    ``(centre ∓ half)`` with centre = (p + z²/2n)/(1 + z²/n) and
    half = z/(1 + z²/n)·√(p(1−p)/n + z²/4n²), p = successes/n. Unlike the
    normal interval it stays inside [0, 1] and is not empty at p = 0 or 1.
    ``(nan, nan)`` for n = 0.
    """
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z / d * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _mean(values: Iterable) -> float | None:
    v = [x for x in values if x is not None]
    return sum(v) / len(v) if v else None


def aggregate(records: Iterable[dict]) -> list[dict]:
    """One row per method over the records (duplicates of an (episode, method) count once).

    Runs that stopped on an error are counted in ``errors`` and left out of
    every other figure. Rows come in the order lvca, orca, none, then others.

    Returns
    -------
    list of dict
        ``method``; ``episodes`` (runs without error); ``errors``;
        ``collisions`` (runs with a footprint overlap), ``collision_rate`` and
        ``collision_ci`` (95 % Wilson interval); ``overlap_events`` (total);
        ``max_depth`` (m, deepest overlap); ``min_separation_mean`` and
        ``min_separation_worst`` (m, per-run minimum gap between footprints,
        negative = overlap); ``omega_rms_mean``, ``omega_max_worst`` (rad/s)
        and ``v_rms_mean`` (m/s) of |applied − operator|; ``completion_rate``
        (fraction of all robots that reached their goal);
        ``completion_time_mean`` (s, over the robots that did);
        ``force_mean`` (N, mean over runs of the mean |force|). A figure with
        no data is None.
    """
    by_method: dict[str, list[dict]] = {}
    seen: set = set()
    for r in records:
        key = (r["episode"], r["method"])
        if key in seen:
            continue
        seen.add(key)
        by_method.setdefault(r["method"], []).append(r)
    order = [m for m in FILTER_METHODS if m in by_method] + sorted(set(by_method) - set(FILTER_METHODS))
    rows = []
    for method in order:
        all_runs = by_method[method]
        runs = [r for r in all_runs if r.get("error") is None]
        n = len(runs)
        hits = sum(bool(r["collided"]) for r in runs)
        robot_times = [t for r in runs for t in r["completion_times"]]
        reached = [t for t in robot_times if t is not None]
        separations = [r["min_separation"] for r in runs if r["min_separation"] is not None]
        omega_max = [r["transparency"]["omega_max"] for r in runs if r["transparency"]["omega_max"] is not None]
        rows.append({
            "method": method,
            "episodes": n,
            "errors": len(all_runs) - n,
            "collisions": hits,
            "collision_rate": hits / n if n else None,
            "collision_ci": list(wilson_interval(hits, n)) if n else None,
            "overlap_events": sum(r["overlap_events"] or 0 for r in runs),
            "max_depth": max((r["max_depth"] or 0.0 for r in runs), default=None),
            "min_separation_mean": _mean(separations),
            "min_separation_worst": min(separations, default=None),
            "omega_rms_mean": _mean(r["transparency"]["omega_rms"] for r in runs),
            "omega_max_worst": max(omega_max, default=None),
            "v_rms_mean": _mean(r["transparency"]["v_rms"] for r in runs),
            "completion_rate": len(reached) / len(robot_times) if robot_times else None,
            "completion_time_mean": _mean(reached),
            "force_mean": _mean(r["force"]["mean_abs"] for r in runs),
        })
    return rows


#: Columns of :func:`format_table`: heading, row key, format.
TABLE_COLUMNS = (
    ("method", "method", "{}"),
    ("episodes", "episodes", "{}"),
    ("collisions", "collisions", "{}"),
    ("collision rate [95 % CI]", None, None),
    ("min sep. mean (m)", "min_separation_mean", "{:.3f}"),
    ("min sep. worst (m)", "min_separation_worst", "{:.3f}"),
    ("ω RMS mean (rad/s)", "omega_rms_mean", "{:.4f}"),
    ("ω max worst (rad/s)", "omega_max_worst", "{:.3f}"),
    ("v RMS mean (m/s)", "v_rms_mean", "{:.4f}"),
    ("completion", "completion_rate", "{:.1%}"),
    ("completion time (s)", "completion_time_mean", "{:.1f}"),
    ("force mean (N)", "force_mean", "{:.3f}"),
    ("errors", "errors", "{}"),
)


def format_table(rows: list[dict]) -> str:
    """The rows of :func:`aggregate` as a Markdown table (readable in a terminal too)."""
    cells = []
    for row in rows:
        line = []
        for _, key, fmt in TABLE_COLUMNS:
            if key is None:
                rate, ci = row["collision_rate"], row["collision_ci"]
                line.append("–" if rate is None else f"{rate:.1%} [{ci[0]:.1%}, {ci[1]:.1%}]")
            else:
                value = row[key]
                line.append("–" if value is None else fmt.format(value))
        cells.append(line)
    heads = [h for h, _, _ in TABLE_COLUMNS]
    widths = [max(len(h), *(len(c[j]) for c in cells)) if cells else len(h) for j, h in enumerate(heads)]

    def fmt_line(values):
        return "| " + " | ".join(v.ljust(w) if j == 0 else v.rjust(w)
                                 for j, (v, w) in enumerate(zip(values, widths))) + " |"

    sep = "|" + "|".join("-" * (w + 1) + ":" if j else ":" + "-" * (w + 1) for j, w in enumerate(widths)) + "|"
    return "\n".join([fmt_line(heads), sep, *(fmt_line(c) for c in cells)])


# --------------------------------------------------------------------------
# Command line: lvca sweep
# --------------------------------------------------------------------------

def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``sweep`` on an argparse subparsers object; ``func`` is :func:`cmd_sweep`."""
    p = subparsers.add_parser(
        "sweep", help="Monte-Carlo sweep of random episodes per method on Dask, resumable",
        description="Run random episodes (starts, goals, human-operator parameters) once per method on a "
                    "Dask cluster, append each result to a JSON Lines file as it finishes (rerunning the "
                    "command resumes), and print an aggregate table per method.")
    p.add_argument("--episodes", type=int, help=f"number of episodes (default {SweepConfig.episodes})")
    p.add_argument("--methods", help="comma-separated methods (default lvca,orca,none)")
    p.add_argument("--robots", type=int, help=f"robots per episode (default {SweepConfig.robots})")
    p.add_argument("--arena", type=float, help=f"side of the square arena in m (default {SweepConfig.arena})")
    p.add_argument("--t-end", type=float, help=f"simulated time per run in s (default {SweepConfig.t_end})")
    p.add_argument("--seed", type=int, help=f"master seed (default {SweepConfig.seed})")
    p.add_argument("--config", help="sweep config TOML (keys of SweepConfig, [operator] ranges, the plant "
                                    "fmu and its [parameters]); flags override it")
    p.add_argument("--results", default=str(DEFAULT_RESULTS),
                   help=f"JSON Lines results file, resumed if it exists (default {DEFAULT_RESULTS})")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, default=2, help="worker processes of the local cluster (default 2)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_sweep(args) -> int:
    """``lvca sweep``. Exit status: 0 when every task is in the file, 1 if some failed
    (rerun to retry them), 2 for an invalid config or a mismatched results file, 130 after Ctrl-C."""
    try:
        config = load_config(args.config, episodes=args.episodes, methods=args.methods, robots=args.robots,
                             arena=args.arena, t_end=args.t_end, seed=args.seed)
    except SweepConfigError as exc:
        print(f"lvca sweep: {exc}", file=sys.stderr)
        return 2
    if args.workers < 1:
        print(f"lvca sweep: --workers = {args.workers}: give at least 1", file=sys.stderr)
        return 2
    wanted = config.episodes * len(config.methods)
    try:
        head, records = read_results(args.results)
    except ResultsMismatch as exc:
        print(f"lvca sweep: {exc}", file=sys.stderr)
        return 2
    done = {(r["episode"], r["method"]) for r in records}
    already = sum((i, m) in done for i in range(config.episodes) for m in config.methods)
    progress = None if args.quiet else SweepProgress(wanted, already)
    try:
        outcome = run_sweep(config, args.results, scheduler=args.scheduler, workers=args.workers,
                            progress=progress)
    except (SweepConfigError, ResultsMismatch, ResultsLocked) as exc:
        print(f"lvca sweep: {exc}", file=sys.stderr)
        return 2
    except SchedulerError as exc:
        print(f"lvca sweep: {exc}", file=sys.stderr)
        return 2 if exc.malformed else 1
    except OSError as exc:  # the local cluster could not start
        print(f"lvca sweep: cannot run on {args.scheduler or 'a local cluster'}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C while the cluster closed: the file is intact
        print(f"\nlvca sweep: interrupted; {args.results} keeps every finished task; "
              "rerun the same command to resume", file=sys.stderr)
        return 130
    finally:
        if progress is not None:
            progress.close()
    have = len(outcome.records)
    print(f"{have} of {outcome.total} tasks in {outcome.path} ({outcome.ran} run now, "
          f"{outcome.skipped} from before)", file=sys.stderr)
    for i, m, message in outcome.failed:
        print(f"lvca sweep: episode {i} / {m}: the worker failed: {message}", file=sys.stderr)
    for i, m, message in outcome.errored:
        print(f"lvca sweep: episode {i} / {m}: the run failed (recorded, in the errors column): {message}",
              file=sys.stderr)
    if outcome.records:
        print(format_table(aggregate(outcome.records)))
    if outcome.interrupted:
        print(f"lvca sweep: interrupted; {have} of {outcome.total} tasks kept in {outcome.path}; "
              "rerun the same command to resume", file=sys.stderr)
        return 130
    if outcome.failed:
        print(f"lvca sweep: {len(outcome.failed)} task(s) failed and were not written; rerun to retry them",
              file=sys.stderr)
        return 1
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m orchestrator.sweep ...``, the same as ``lvca sweep ...``."""
    parser = argparse.ArgumentParser(prog="lvca")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["sweep", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
