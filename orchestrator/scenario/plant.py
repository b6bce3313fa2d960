"""What a scenario says of a robot's plant FMU, as plain data: the roles, a port, the plant's spec.

The FMU layer (:mod:`orchestrator.fmu`) checks these against an FMU's model description
and steps the FMU; it re-exports every name here, so callers may take them from either.
Units: each role's SI unit is :data:`ROLE_UNITS` (m, rad, m/s, rad/s); a port's ``scale``
converts the FMU's unit to it (docs/scenario.md, ``[robots.ports]``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

#: Roles a plant FMU plays, and the variable names of our own plant.
INPUT_ROLES = ("v_ref", "omega_ref")
OUTPUT_ROLES = ("x", "y", "theta", "v", "omega")
OPTIONAL_ROLES = ("omega",)
DEFAULT_PORTS = {role: role for role in INPUT_ROLES + OUTPUT_ROLES}
#: The roles of a start pose: x, y (m) and theta (rad).
START_ROLES = ("x", "y", "theta")
#: Start-pose parameters (x, y, theta) of our plants, tried in order: the first set an FMU has
#: all of is its start (the Unicycle's, then KinematicLag's, whose start_heading is in deg).
KNOWN_START_PARAMETERS = ({"x": "x0", "y": "y0", "theta": "theta0"},
                          {"x": "start_x", "y": "start_y", "theta": "start_heading"})

#: SI unit and base-unit exponents of each role (rad may be absent for angles).
ROLE_UNITS = {
    "x": ("m", {"m": 1}), "y": ("m", {"m": 1}), "theta": ("rad", {"rad": 1}),
    "v": ("m/s", {"m": 1, "s": -1}), "omega": ("rad/s", {"rad": 1, "s": -1}),
    "v_ref": ("m/s", {"m": 1, "s": -1}), "omega_ref": ("rad/s", {"rad": 1, "s": -1}),
}


@dataclass(frozen=True)
class Port:
    """A role mapped onto an FMU variable.

    ``scale`` converts the FMU's unit to SI: value_SI = scale * value_FMU, for
    inputs and outputs alike (for an FMU speed in km/h, scale = 1/3.6). None
    means: take it from the unit the FMU declares for the variable (its
    UnitDefinitions factor), or 1 if it declares none (SI assumed, with a warning).
    """

    role: str
    variable: str
    scale: float | None = None


@dataclass
class PlantSpec:
    """What the master needs to load one robot's plant FMU."""

    robot: str
    fmu: Path
    ports: dict[str, Port] = field(default_factory=dict)
    parameters: dict[str, float] = field(default_factory=dict)
    #: the scenario's ``start_parameters``: role (x, y, theta) -> Port whose variable is the
    #: parameter (scale None: the FMU's unit); None: our plants' names (orchestrator.fmu.start)
    start: dict[str, Port] | None = None
