"""What is analysed: one plant FMU with its parameter overrides and its robot's settings.

An :class:`AnalysedPlant` comes either from an FMU file alone (the paper's robot
settings: v_max 0.5 m/s, safety radius 0.5 m, footprint 0.3 m, h = 0.01 s) or
from one robot of a scenario, whose ``[robots.parameters]``, ``[robots.ports]``,
radii, v_max, the scenario's h, transport delay and filter horizon tau are used.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .errors import AnalysisError
from .parameters import PlantParameters, plant_parameters
from .plant_fmu import Ports

__all__ = ["AnalysedPlant", "from_fmu", "from_scenario", "ports_of"]


@dataclass(frozen=True)
class AnalysedPlant:
    """One robot's plant and the settings the lag-distance verdict needs.

    Attributes
    ----------
    fmu : Path
        The plant FMU.
    overrides : dict of str to float
        Parameters set before initialisation (FMU units).
    parameters : PlantParameters
        Start values with the overrides applied.
    ports : Ports
        FMU variable names and scales of the signals.
    robot : str or None
        Robot name in the scenario (None for a bare FMU).
    scenario : Path or None
        The scenario file.
    v_max : float
        Largest commanded speed, m/s.
    safety_radius, footprint_radius : float
        The disc LVCA keeps apart and the robot's real size, m.
    h : float
        Communication step of the co-simulation, s.
    delay : float
        Transport delay operator -> robot, s.
    tau : float
        LVCA time horizon, s.
    """

    fmu: Path
    overrides: dict[str, float]
    parameters: PlantParameters
    ports: Ports = field(default_factory=Ports)
    robot: str | None = None
    scenario: Path | None = None
    v_max: float = 0.5
    safety_radius: float = 0.5
    footprint_radius: float = 0.3
    h: float = 0.01
    delay: float = 0.0
    tau: float = 5.0

    def __post_init__(self):
        bad = [f"{name} = {getattr(self, name)!r}" for name in ("v_max", "safety_radius", "footprint_radius", "h", "tau")
               if not getattr(self, name) > 0]
        if not self.delay >= 0:
            bad.append(f"delay = {self.delay!r}")
        if bad:
            raise AnalysisError(f"cannot analyse {self.fmu.name}: {', '.join(bad)}; v_max, the radii, h and tau "
                                "must be > 0 and the delay >= 0")

    @property
    def margin(self) -> float:
        """Safety margin on top of the footprint, safety_radius - footprint_radius (m)."""
        return self.safety_radius - self.footprint_radius

    @property
    def label(self) -> str:
        """How the report names this plant."""
        if self.robot is None:
            return self.fmu.name
        return f"{self.robot} of {self.scenario.name if self.scenario else '?'} ({self.fmu.name})"


def from_fmu(fmu, overrides: dict[str, float] | None = None, **settings) -> AnalysedPlant:
    """Analyse a bare FMU: its start values with ``overrides``, the paper's robot settings.

    ``settings`` may override any other field of :class:`AnalysedPlant`
    (``v_max`` m/s, ``safety_radius`` m, ``h`` s, ...).
    """
    fmu = Path(fmu).resolve()
    overrides = dict(overrides or {})
    return AnalysedPlant(fmu=fmu, overrides=overrides, parameters=plant_parameters(fmu, overrides), **settings)


def from_scenario(scenario, robot: str | None = None) -> AnalysedPlant:
    """Analyse one robot of a scenario file (the first robot when ``robot`` is None).

    Raises
    ------
    AnalysisError
        If the robot is not in the scenario. An invalid scenario raises the
        orchestrator's ScenarioError, which lists every problem.
    """
    from orchestrator.load import load_scenario  # only this entry point needs the scenario loader

    sc = load_scenario(scenario)
    if robot is None:
        chosen = sc.robots[0]
    else:
        by_name = {r.name: r for r in sc.robots}
        if robot not in by_name:
            raise AnalysisError(f"robot {robot!r} is not in {str(sc.path)!r}; its robots are {sc.robot_names}")
        chosen = by_name[robot]
    spec = chosen.plant
    ports = ports_of(spec)
    overrides = dict(spec.parameters)
    tau = sc.filter.tau if sc.filter.enabled else float("inf")
    return AnalysedPlant(
        fmu=Path(spec.fmu), overrides=overrides, parameters=plant_parameters(spec.fmu, overrides),
        ports=ports, robot=chosen.name, scenario=Path(sc.path), v_max=chosen.v_max,
        safety_radius=chosen.safety_radius, footprint_radius=chosen.footprint_radius,
        h=sc.h, delay=sc.delay, tau=tau,
    )


def ports_of(spec) -> Ports:
    """The white-box :class:`Ports` of a robot's port mapping (an ``orchestrator.fmu.PlantSpec``):
    its variable names, and each port's factor to SI (its scale, else the FMU's declared unit's).
    The torques keep our plant's names, tau_left and tau_right (N·m)."""
    return Ports(names={role: port.variable for role, port in spec.ports.items()}, scales=_scales(spec))


def _scales(spec) -> dict[str, float]:
    """SI factor of each mapped port; a port without one takes the FMU's declared unit."""
    import fmpy

    from orchestrator import fmu as orchestrator_fmu

    scales: dict[str, float] = {}
    md = None
    for role, port in spec.ports.items():
        scale = port.scale
        if scale is None:  # the orchestrator resolves it from the FMU's unit definitions
            resolve = getattr(orchestrator_fmu, "resolve_port", None)
            if resolve is None:
                scale = 1.0
            else:
                md = md or fmpy.read_model_description(str(spec.fmu), validate=False)
                scale = resolve(md, port)[0].scale or 1.0
        scales[role] = float(scale)
    return scales
