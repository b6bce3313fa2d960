"""What ``lvca analyze`` analyses: the distinct plants of a scenario, or one FMU through ``--ports``.

A :class:`PlantCase` is one plant FMU with its parameters, its port mapping,
the communication step h and the limits of the experiments (v_max, omega
limit); the robots that share all of these share one analysis. Each robot
brings its own radii and transport delay, which only enter its verdict. The
start pose (:func:`robot_start_parameters`, from :mod:`orchestrator.avoidance.measure.start`:
our plants' names, e.g. the Unicycle's x0, y0, theta0, else the parameters the FMU declares
its initial x, y, theta depend on) is no part of a plant's dynamics, so robots that differ only there
share one analysis, driven from the first robot's start.

The ports of ``--fmu FMU --ports TABLE`` go through the scenario loader itself
(a one-robot scenario built as a dict), so the same syntax, the same unit
scales and the same checks apply as for a scenario robot.
"""
from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.avoidance.measure.start import robot_start_parameters, start_parameters
from orchestrator.errors import ScenarioError
from orchestrator.fmu import PlantSpec

from .errors import MISSING_FMU_HINT, AnalysisError

__all__ = ["DEFAULTS", "PlantCase", "RobotCase", "cases_from_fmu", "cases_from_scenario", "parse_ports",
           "robot_start_parameters", "start_parameters"]

#: Settings of a bare FMU (the paper's robot): v_max m/s, omega limit rad/s, h s, radii m.
DEFAULTS = {"v_max": 0.5, "omega_max": 1.0, "h": 0.01, "safety_radius": 0.5, "footprint_radius": 0.3}


@dataclass(frozen=True)
class RobotCase:
    """One robot's settings for its verdict: radii (m), v_max (m/s), the delay in its loop (s).

    ``delay`` is the delay the filter's cut suffers (:func:`analysis.braking.loop_delay`:
    the top-level ``delay``, plus the robot's channels at ``filter.site = "operator"``);
    ``delays`` says how it was made up (``site``, ``delay_s``, ``command_s``, ``feedback_s``,
    ``loss``, ``counted_s``).
    """

    name: str
    safety_radius: float
    footprint_radius: float
    v_max: float
    delay: float = 0.0
    delays: dict = field(default_factory=dict)


@dataclass
class PlantCase:
    """One distinct plant: FMU, parameters, ports, h (s), v_max (m/s), omega limit (rad/s).

    ``spec.robot`` is the first robot that uses it; ``robots`` lists them all.
    ``source`` says where the settings came from (for messages and the report); ``start``
    names the parameters of the start pose (:func:`robot_start_parameters`), which the
    key leaves out.
    """

    spec: PlantSpec
    h: float
    v_max: float
    omega_max: float
    source: str
    robots: list[RobotCase] = field(default_factory=list)
    start: frozenset[str] = frozenset()

    @property
    def name(self) -> str:
        """The first robot's name, which labels the plant's figures."""
        return self.spec.robot

    @property
    def bare(self) -> bool:
        """Whether the case is a bare FMU (``--fmu``), without scenario robots."""
        return self.source.startswith("--ports")

    @property
    def model_name(self) -> str:
        """The FMU's ``modelName`` (its file's stem if the description cannot be read)."""
        return _model_name(Path(self.spec.fmu).resolve())

    @property
    def plant_name(self) -> str:
        """The plant as the report names it: model name and file, e.g. SkidBot (`robot_a.fmu`)."""
        return f"{self.model_name} (`{Path(self.spec.fmu).name}`)"

    @property
    def title(self) -> str:
        """How the report titles the plant: its name, and the robots that share its analysis."""
        if self.bare:
            return self.plant_name
        return f"{self.plant_name} of {', '.join(r.name for r in self.robots)}"

    def key(self) -> tuple:
        """What the analysis depends on: the FMU's content (sha256), the parameters but the start
        pose, the ports, h, v_max and the omega limit (not the radii, the delays or the path)."""
        from .braking import fmu_sha256

        ports = tuple(sorted((r, p.variable, p.scale) for r, p in self.spec.ports.items()))
        fmu = Path(self.spec.fmu).resolve()
        dynamics = tuple(sorted((k, v) for k, v in self.spec.parameters.items() if k not in self.start))
        return (fmu_sha256(fmu), dynamics, ports, self.h, self.v_max, self.omega_max)


@functools.lru_cache(maxsize=None)
def _model_name(fmu: Path) -> str:
    from orchestrator.fmu import read_description

    md, _ = read_description(fmu)
    return md.modelName if md is not None and md.modelName else fmu.stem


def _positive(name: str, value: float, unit: str) -> float:
    if not (isinstance(value, float | int) and math.isfinite(value) and value > 0):
        raise AnalysisError(f"{name} = {value!r} {unit} must be a finite number > 0")
    return float(value)


def _group(cases: list[PlantCase]) -> list[PlantCase]:
    """One case per distinct key, holding every robot that uses it, in scenario order."""
    merged: dict[tuple, PlantCase] = {}
    for case in cases:
        key = case.key()
        if key in merged:
            merged[key].robots.extend(case.robots)
        else:
            merged[key] = case
    return list(merged.values())


def cases_from_scenario(path, robot: str | None = None, *, h: float | None = None,
                        v_max: float | None = None, omega_max: float | None = None) -> list[PlantCase]:
    """The distinct plants of a scenario (or of its robot ``robot``), with the robots of each.

    The scenario's h is used unless ``h`` (s) is given; each robot's v_max unless ``v_max``
    (m/s) is; the omega limit is the robot's operator ``omega_max`` (human operators), else
    the filter's ``omega_max`` (1 rad/s by default), unless ``omega_max`` (rad/s) is given.
    An invalid scenario raises the orchestrator's ScenarioError, which lists every problem.
    """
    from orchestrator.load import load_scenario

    from .braking import loop_delay

    sc = load_scenario(path)
    robots = sc.robots
    if robot is not None:
        robots = [r for r in robots if r.name == robot]
        if not robots:
            raise AnalysisError(f"robot {robot!r} is not in {str(sc.path)!r}; its robots are {sc.robot_names}")
    step = _positive("--step", h, "s") if h is not None else sc.h
    cases = []
    for r in robots:
        w = omega_max if omega_max is not None else r.operator.get("omega_max", sc.filter.omega_max)
        v = v_max if v_max is not None else r.v_max
        where = f"robot {r.name!r} of {str(sc.path)!r}"
        cases.append(PlantCase(spec=r.plant, h=step, v_max=_positive(f"{where}: v_max", v, "m/s"),
                               omega_max=_positive(f"{where}: the omega limit", w, "rad/s"), source=where,
                               robots=[RobotCase(r.name, r.safety_radius, r.footprint_radius, v,
                                                 (d := loop_delay(sc, r))["counted_s"], d)],
                               start=robot_start_parameters(r)))
    return _group(cases)


def parse_ports(text: str | None) -> tuple[dict, str]:
    """The ``[ports]`` table of ``--ports``: a TOML inline table, or a TOML file holding ``[ports]``.

    Returns the table and how to name it in messages. None gives the default mapping (our
    plant's variable names).
    """
    if text is None:
        return {}, "--ports (default: the Unicycle's variable names)"
    path = Path(text)
    if not text.lstrip().startswith("{") and path.suffix == ".toml":
        try:
            raw = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise AnalysisError(f"--ports {text!r}: cannot read the file ({exc}); give an inline table "
                                "like '{ v_ref = \"speed_cmd\", omega = false }' or a TOML file with [ports]") from exc
        except tomllib.TOMLDecodeError as exc:
            raise AnalysisError(f"--ports file {text!r} is not valid TOML: {exc}") from exc
        if not isinstance(raw.get("ports"), dict):
            raise AnalysisError(f"--ports file {text!r} has no [ports] table; write the mapping as in a "
                                "scenario robot: [ports] v_ref = \"speed_cmd\" ...")
        return raw["ports"], f"--ports file {text!r}"
    try:
        table = tomllib.loads(f"ports = {text}")["ports"]
    except tomllib.TOMLDecodeError as exc:
        raise AnalysisError(f"--ports {text!r} is not a TOML inline table ({exc}); write it like "
                            "'{ v_ref = \"speed_cmd\", v = { variable = \"speed\", scale = 0.2777 }, omega = false }' "
                            "or give a .toml file with a [ports] table") from exc
    if not isinstance(table, dict):
        raise AnalysisError(f"--ports {text!r} must be a TOML inline table {{ role = \"variable\", ... }}")
    return table, f"--ports {text!r}"


#: How the one-robot scenario's keys are named on the command line.
_OPTIONS = {"robots[0].ports.": "--ports ", "robots[0].parameters.": "--param ", "robots[0].v_max": "--v-max",
            "robots[0].fmu": "--fmu", "robots[0].safety_radius": "--safety-radius",
            "robots[0].footprint_radius": "--footprint-radius", "h": "--step"}


def _fmu_file(fmu) -> Path:
    """The file ``--fmu`` names, as a scenario's ``fmu`` relative to the current directory
    (``{fmus}/...`` for the project's own FMUs, built on first use)."""
    from orchestrator.scenario import resolve_fmu
    from orchestrator.load import ensure_project_fmu

    path = resolve_fmu(str(fmu), Path.cwd())
    ensure_project_fmu(path)
    if not path.is_file():
        raise AnalysisError(f"--fmu {str(fmu)!r}: the FMU {str(path)!r} does not exist; {MISSING_FMU_HINT}")
    return path


def cases_from_fmu(fmu, ports: str | None = None, parameters: dict[str, float] | None = None, *,
                   h: float | None = None, v_max: float | None = None, omega_max: float | None = None,
                   safety_radius: float | None = None, footprint_radius: float | None = None) -> list[PlantCase]:
    """One plant case for a bare FMU, its ports given as for :func:`parse_ports`.

    ``fmu`` is read as a scenario's ``fmu`` relative to the current directory:
    ``{fmus}/2.0/Unicycle.fmu`` names the project's own FMU (built on first use).

    Unset settings take :data:`DEFAULTS`. Every problem of the mapping (a missing variable,
    a wrong causality, a unit without a factor, a parameter the FMU lacks) raises one
    AnalysisError that names the option, the variable and the value.
    """
    from orchestrator.load import load_scenario

    settings = {"h": h, "v_max": v_max, "omega_max": omega_max, "safety_radius": safety_radius,
                "footprint_radius": footprint_radius}
    settings = {k: DEFAULTS[k] if v is None else v for k, v in settings.items()}
    for name, unit in (("omega_max", "rad/s"),):
        _positive(f"--{name.replace('_', '-')}", settings[name], unit)
    table, where = parse_ports(ports)
    fmu = _fmu_file(fmu)
    robot = {"name": "plant", "fmu": str(fmu), "ports": table, "parameters": dict(parameters or {}),
             "v_max": settings["v_max"], "safety_radius": settings["safety_radius"],
             "footprint_radius": settings["footprint_radius"],
             "operator": {"type": "scripted", "v_ref": 0.0, "omega_ref": 0.0}}
    try:
        sc = load_scenario({"name": "analyze", "h": settings["h"], "t_end": settings["h"], "robots": [robot]})
    except ScenarioError as exc:
        lines = []
        for p in exc.problems:
            message = p.message.replace("robot 'plant' (the 1st robot): ", "")
            key = next((option + p.key[len(prefix):] for prefix, option in _OPTIONS.items()
                        if p.key.startswith(prefix)), p.key)
            lines.append(message if key == "--fmu" else f"{key} = {p.value!r}: {message}")
        raise AnalysisError(f"cannot analyse {str(fmu)!r} ({where}):\n  " + "\n  ".join(lines)) from exc
    r = sc.robots[0]
    _positive("--v-max", r.v_max, "m/s")
    return [PlantCase(spec=r.plant, h=sc.h, v_max=r.v_max, omega_max=float(settings["omega_max"]),
                      source=where, start=robot_start_parameters(r),
                      robots=[RobotCase(r.name, r.safety_radius, r.footprint_radius, r.v_max, 0.0,
                                        {"site": "robot", "delay_s": 0.0, "command_s": 0.0, "feedback_s": 0.0,
                                         "loss": 0.0, "counted_s": 0.0})])]
