"""The user's scenario as the template of a sweep's episodes: its robots and where each starts.

A robot's start (x, y in m, theta in rad) lives in FMU parameters. Which ones, and in what
unit, comes from the sweep config's ``[randomize.start_parameters]`` (for one robot, or for
all), else from the scenario's ``start_parameters`` and the names our plants use, as
everywhere (:func:`orchestrator.fmu.start_names`: the Unicycle's x0, y0, theta0 and
KinematicLag's start_x, start_y, start_heading). The factor to SI is
the config's ``scale``, else the one of the unit the FMU declares for the parameter (deg
for start_heading), as for ports (:func:`orchestrator.fmu.resolve_port`).
"""
from __future__ import annotations

import copy
import hashlib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..errors import Problem, ScenarioError
# KNOWN_START_PARAMETERS: re-exported by orchestrator.sweep
from ..fmu import KNOWN_START_PARAMETERS, ROLE_UNITS, Port, read_description, resolve_port, resolve_start  # noqa: F401
from .arena import known_starts
from .errors import SweepConfigError
from .randomize import START_ROLES, start_spec

_SP = "randomize.start_parameters"


@dataclass(frozen=True)
class FleetRobot:
    """One robot of the scenario, as the sweep varies it.

    ``start`` is (x, y, theta) in m, m, rad, or None when its parameters are unknown
    (``start_problem`` says why); ``start_parameters`` gives per role (x, y, theta) the
    FMU parameter and its factor to SI (value_SI = scale * value_FMU).
    """

    name: str
    fmu: str
    safety_radius: float
    footprint_radius: float
    goal: tuple[float, float] | None
    operator: dict
    start: tuple[float, float, float] | None
    start_parameters: tuple[tuple[str, float], ...] | None
    start_problem: str | None

    @property
    def human(self) -> bool:
        return self.operator.get("type") == "human"


@dataclass(frozen=True)
class Fleet:
    """A scenario read for a sweep: its text (and SHA-256), its table, its robots, h and t_end (s)."""

    path: str
    text: str
    sha256: str
    raw: dict
    name: str
    h: float
    t_end: float
    robots: tuple[FleetRobot, ...]
    #: (key, value, message) of the config's [randomize.start_parameters] that this fleet refutes
    start_parameter_problems: tuple = ()

    def problems(self, config, file: str) -> list[Problem]:
        """What ``config`` asks of this fleet that it cannot do (the starts it must set, the
        robots it names, the operators it draws, the radii it draws)."""
        r = config.randomize
        p = [Problem(file, key, value, message) for key, value, message in self.start_parameter_problems]
        names = [rb.name for rb in self.robots]
        for name in r.get("start_parameters", {}):
            if name not in START_ROLES and name not in names:
                p.append(Problem(file, f"{_SP}.{name}", None, f"no robot of this name in {self.path}; "
                                                               f"its robots are {names}"))
        moves = [k for k in ("start_jitter", "start_region", "heading_jitter") if k in r]
        if "safety_radius" in r.get("filter", {}):
            moves.append("filter.safety_radius")  # the starts must be known to check they keep apart
        for rb in self.robots:
            if moves and rb.start is None and rb.start_problem is not None:  # else named above
                p.append(Problem(file, f"randomize.{moves[0]}", _value(r, moves[0]), rb.start_problem))
        radius = r.get("filter", {}).get("safety_radius")
        starts = [rb.start for rb in self.robots]
        if radius is not None and "start_jitter" not in r and "start_region" not in r and None not in starts:
            gaps = [(math.dist(a[:2], b[:2]), i, j) for i, a in enumerate(starts) for j, b in enumerate(starts[:i])]
            gap, i, j = min(gaps, default=(math.inf, 0, 0))
            if gap < 2 * radius[1] + config.spacing_margin:
                p.append(Problem(file, "randomize.filter.safety_radius", list(radius),
                                 f"the scenario's starts of robots {self.robots[j].name!r} and "
                                 f"{self.robots[i].name!r} are {gap:.3g} m apart, less than twice the high end "
                                 f"+ spacing_margin ({config.spacing_margin} m): they would overlap at t = 0"))
        for rb in self.robots:
            if radius is not None and radius[0] < rb.footprint_radius:
                p.append(Problem(file, "randomize.filter.safety_radius", radius[0],
                                 f"is smaller than robot {rb.name!r}'s footprint_radius = {rb.footprint_radius} m; "
                                 "footprints could overlap"))
        if config.operator and not any(rb.human for rb in self.robots):
            p.append(Problem(file, "randomize.operator", sorted(config.operator),
                             f"no robot of {self.path} has a human operator to draw these for"))
        if r.get("operator_seed") and not any(rb.human for rb in self.robots):
            p.append(Problem(file, "randomize.operator_seed", True,
                             f"no robot of {self.path} has a human operator with a noise seed"))
        for key in ("goal_jitter", "goal_region"):
            if key in r and not any(rb.goal is not None for rb in self.robots):
                p.append(Problem(file, f"randomize.{key}", _value(r, key), f"no robot of {self.path} has a goal"))
        drawn = (any(r.get(k) for k in ("start_jitter", "start_region", "heading_jitter", "goal_jitter",
                                         "goal_region", "operator_seed", "operator_type", "filter"))
                 or config.operator)
        if config.episodes > 1 and not drawn:
            p.append(Problem(file, "randomize", _value(r, None),
                             f"draws nothing, so all {config.episodes} episodes would be the same run; "
                             "declare what varies, e.g. [randomize] start_jitter = 0.3"))
        return p


def _value(r: dict, key: str | None):
    if key is None:
        return r or None
    head, _, rest = key.partition(".")
    value = r.get(head)
    return value.get(rest) if rest and isinstance(value, dict) else value


def load_fleet(path: str | Path, randomize: dict) -> Fleet:
    """Read and validate the scenario at ``path`` (FMUs included) for a sweep configured by
    ``randomize`` (its ``start_parameters``).

    Raises
    ------
    SweepConfigError
        The scenario's own problems, naming its file. A start parameter the config names that
        the robot's FMU does not have is kept for :meth:`Fleet.problems`, which knows the config's file.
    """
    from ..load import load_scenario

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        scenario = load_scenario(path, text=text)
    except OSError as exc:
        raise SweepConfigError([Problem(str(path), "<file>", None, f"cannot read the scenario: {exc}")]) from exc
    except ScenarioError as exc:
        raise SweepConfigError(exc.problems) from exc
    mapping = randomize.get("start_parameters", {}) if isinstance(randomize, dict) else {}
    mapping = mapping if isinstance(mapping, dict) else {}
    robots, problems = [], []
    for r in scenario.robots:
        own = mapping.get(r.name) if isinstance(mapping.get(r.name), dict) else {}
        given = {role: own.get(role, mapping.get(role)) for role in START_ROLES}
        start, params, why, found = _start(r, {k: v for k, v in given.items() if v is not None},
                                           f"{_SP}.{r.name}" if own else _SP)
        problems += found
        robots.append(FleetRobot(r.name, str(r.plant.fmu), r.safety_radius, r.footprint_radius, r.goal,
                                 copy.deepcopy(r.operator), start, params, why))
    return Fleet(str(path), text, hashlib.sha256(text.encode("utf-8")).hexdigest(), tomllib.loads(text),
                 scenario.name, scenario.h, scenario.t_end, tuple(robots), tuple(problems))


def _start(robot, given: dict, key: str):
    """(start, parameters, why not, problems) of one robot (see :class:`FleetRobot`); the
    problems are (key, value, message) of a mapping the config gives that cannot work."""
    md, read = read_description(robot.plant.fmu)
    where = f"robot {robot.name!r} (FMU {str(robot.plant.fmu)!r})"
    if md is None:
        return None, None, f"{where}: {read[0]}", []
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    if given:
        missing = [role for role in START_ROLES if role not in given]
        if missing:
            return None, None, None, [(key, None, f"{where}: names no parameter for {missing}; "
                                                  "give all of x, y, theta")]
        specs = {role: start_spec(given[role]) for role in START_ROLES}
        unknown = [(f"{key}.{role}", name, f"{where} has no parameter {name!r}; its parameters are "
                                           f"{sorted(params)}")
                   for role, (name, _) in specs.items() if name not in params]
        if unknown:
            return None, None, None, unknown
    else:  # the scenario's start_parameters, else our plants' names (orchestrator.fmu.start)
        ports, _ = resolve_start(md, robot.plant.start)  # a declaration the FMU refutes does not load
        if ports is None:
            return None, None, (
                f"{where}: its start pose has no known parameters ({known_starts()}); "
                f"its parameters are {sorted(params)}: declare them in the scenario, "
                f"start_parameters = {{ x = \"...\", y = \"...\", theta = \"...\" }} for the robot or in "
                f"[defaults], or in the sweep config, [{_SP}.{robot.name}] x = \"...\", y = \"...\", "
                "theta = \"...\" (or { variable = \"...\", scale = <factor to m or rad> })"), []
        specs = {role: (port.variable, port.scale) for role, port in ports.items()}
    pose, out, problems = [], [], []
    for role in START_ROLES:
        name, scale = specs[role]
        if scale is None:
            port, unit_problem = resolve_port(md, Port(role, name))
            if unit_problem:
                si = ROLE_UNITS[role][0]
                problems.append((f"{key}.{role}", name,
                                 f"{where}: the factor of parameter {name!r} to {si} is not known from its "
                                 f"unit; give {role} = {{ variable = {name!r}, scale = <factor to {si}> }}"))
                continue
            scale = port.scale
        try:
            value = float(robot.plant.parameters.get(name, params[name].start))
        except (TypeError, ValueError):
            return None, None, (f"{where}: parameter {name!r} has no start value; "
                                f"set it in the scenario's [robots.parameters]"), problems
        pose.append(scale * value)
        out.append((name, scale))
    if problems:
        return None, None, None, problems
    return tuple(pose), tuple(out), None, []
