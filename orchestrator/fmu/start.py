"""A robot's start pose: which FMU parameters hold it, in what unit, and its value.

A plant FMU starts where its start parameters say. Which parameters those are is the
scenario's ``start_parameters = { x = "init_x", y = "init_y", theta = "init_heading" }``
(per robot or in ``[defaults]``), else the names our own plants use
(:data:`~orchestrator.scenario.plant.KNOWN_START_PARAMETERS`: x0, y0, theta0, then start_x,
start_y, start_heading). Each parameter's factor to SI (value_SI = scale * value_FMU, m
for x and y, rad for theta) is the declared ``scale``, else the one of the unit the FMU
declares for it, as for ports (a theta in deg gets scale pi/180); a parameter without a
unit is taken in SI. The values stay in the FMU's own names and units: a robot sets
``[robots.parameters] init_heading = 90.0`` (deg), never a pose in SI beside them.

:func:`start_names` is the one answer to "which parameters are this robot's start", for
the loader, ``lvca new``, sweeps and the analysis alike.
"""
from __future__ import annotations

import difflib
import functools
import math
import os
from pathlib import Path

from fmpy.model_description import ModelDescription

from .description import REAL_TYPES, dimension_name, is_scalar, read_description
from ..scenario.plant import START_ROLES  # noqa: F401  (re-exported by orchestrator.fmu)
from .ports import KNOWN_START_PARAMETERS, ROLE_UNITS, PlantSpec, Port, _fit


def _parameters(md: ModelDescription) -> dict:
    return {v.name: v for v in md.modelVariables if v.causality == "parameter"}


def known_start(md: ModelDescription) -> dict[str, str] | None:
    """The first of our plants' start-parameter sets the FMU has all of, role -> name; None if none."""
    params = _parameters(md)
    return next((dict(k) for k in KNOWN_START_PARAMETERS if all(n in params for n in k.values())), None)


def guess_start(md: ModelDescription) -> dict[str, str]:
    """Start parameters the FMU probably has, role -> name, for ``lvca new --fmu``: ours if it has
    them, else per role a scalar Real parameter in the role's unit whose name says start or
    initial and ends in the role (``init_x``, ``x_start``, ``initial_heading``...). Roles it
    cannot tell are left out."""
    known = known_start(md)
    if known is not None:
        return known
    words = {"x": ("x",), "y": ("y",), "theta": ("theta", "heading", "yaw", "psi", "phi", "angle")}
    found: dict[str, str] = {}
    for role in START_ROLES:
        fits = [v.name for v in _parameters(md).values() if v.type in REAL_TYPES and is_scalar(v)
                and _fit(md, v, role)[0] in ("ok", "none")]
        for name in fits:
            parts = [p for p in name.lower().replace("-", "_").split("_") if p]
            start_word = any(p.startswith(("init", "start")) or p in ("0", "ini") for p in parts) \
                or name.lower().endswith("0")
            role_word = any(p.rstrip("0") in words[role] for p in parts) \
                or name.lower().rstrip("0") in words[role]
            if start_word and role_word:
                found[role] = name
                break
    return found


def resolve_start(md: ModelDescription, declared: dict[str, Port] | None,
                  key: str = "start_parameters") -> tuple[dict[str, Port] | None, list[tuple[str, str, str]]]:
    """The start parameters of a plant FMU with their scales settled, and the problems.

    ``declared`` is role -> :class:`Port` (its ``variable`` a parameter name, ``scale``
    None for the FMU's unit), or None for our plants' names. Returns (role -> Port, or None
    when no start parameters are known, and a list of (key, value, message) at ``key``.role).
    """
    params = _parameters(md)
    if declared is None:
        known = known_start(md)
        if known is None:
            return None, []
        declared = {role: Port(role, name) for role, name in known.items()}
    out: dict[str, Port] = {}
    problems: list[tuple[str, str, str]] = []
    for role in START_ROLES:
        port = declared.get(role)
        if port is None:
            problems.append((key, None, f"names no parameter for {role!r}; give all of x, y and theta "
                                        f"(x, y in m, theta in rad: {_listing(md, role)})"))
            continue
        name, si = port.variable, ROLE_UNITS[role][0]
        var = params.get(name)
        if var is None:
            close = difflib.get_close_matches(name, list(params), n=1) \
                or [n for n in params if n.lower() == name.lower()]
            guess = f"did you mean {close[0]!r}? " if close else ""
            problems.append((f"{key}.{role}", name, f"the FMU has no parameter {name!r}; {guess}"
                                                    f"{_listing(md, role)}"))
            continue
        if var.type not in REAL_TYPES or not is_scalar(var):
            problems.append((f"{key}.{role}", name, f"parameter {name!r} is of type {var.type}"
                                                    f"{'' if is_scalar(var) else ' (an array)'}; a start "
                                                    f"is a scalar Real/Float64 parameter: {_listing(md, role)}"))
            continue
        if port.scale is not None:
            if not (math.isfinite(port.scale) and port.scale != 0.0):
                problems.append((f"{key}.{role}.scale", port.scale, "must be finite and non-zero "
                                                                    "(value_SI = scale * value_FMU)"))
                continue
            out[role] = port
            continue
        verdict, factor, unit, got = _fit(md, var, role)
        if verdict in ("ok", "none"):
            out[role] = Port(role, name, factor)
            continue
        why = (f"has unit {unit!r} without a unit definition, so its factor to {si} is unknown"
               if verdict == "unknown" else
               f"has unit {unit!r}, whose offset no factor converts to {si}" if verdict == "offset" else
               f"has unit {unit!r}, which is {dimension_name(got)}, not convertible to {si}")
        problems.append((f"{key}.{role}", name, f"parameter {name!r} {why}; give {role} = "
                                                f"{{ variable = {name!r}, scale = <factor to {si}> }}, "
                                                f"or name another parameter ({_listing(md, role)})"))
    return (out if not problems else None), problems


def _listing(md: ModelDescription, role: str) -> str:
    fits = [v.name for v in _parameters(md).values() if v.type in REAL_TYPES and is_scalar(v)
            and _fit(md, v, role)[0] in ("ok", "none")]
    what = "a length" if role != "theta" else "an angle"
    return f"its scalar parameters that could be {what} are {fits}" if fits else \
        f"the FMU has no scalar Real/Float64 parameter that could be {what}"


def _spec(robot) -> PlantSpec:
    return robot if isinstance(robot, PlantSpec) else robot.plant


def _description(fmu) -> ModelDescription | None:
    """The FMU's model description, read once per file version (a fleet shares one FMU)."""
    try:
        st = os.stat(fmu)
    except OSError:
        return None
    return _read(str(Path(fmu).resolve()), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=64)
def _read(path: str, mtime_ns: int, size: int) -> ModelDescription | None:
    return read_description(Path(path))[0]


def start_ports(robot, md: ModelDescription | None = None) -> dict[str, Port] | None:
    """role -> Port (parameter name, factor to SI) of a robot's start pose; None if unknown
    (no declaration and none of our plants' names, or a declaration the FMU refutes, which
    the loader reports). ``robot`` is a :class:`PlantSpec` or has one as ``.plant`` (a
    scenario's RobotConfig); ``md`` its FMU's description, read if not given."""
    spec = _spec(robot)
    if md is None:
        md = _description(spec.fmu) if spec.fmu is not None else None
        if md is None:
            return None
    ports, _ = resolve_start(md, spec.start)
    return ports


def start_names(robot, md: ModelDescription | None = None) -> dict[str, str] | None:
    """role (x, y, theta) -> FMU parameter name of a robot's start pose, None if unknown.

    The one function that says which parameters are a robot's start: the scenario's
    ``start_parameters``, else our plants' x0, y0, theta0 or start_x, start_y, start_heading.
    """
    ports = start_ports(robot, md)
    return None if ports is None else {role: p.variable for role, p in ports.items()}


def start_pose(robot, md: ModelDescription | None = None) -> tuple[float, float, float] | None:
    """The robot's start (x, y in m, theta in rad): its parameters' values, else the FMU's start
    values, times their factors to SI; None if its start parameters or a value are unknown."""
    spec = _spec(robot)
    if md is None:
        md = _description(spec.fmu) if spec.fmu is not None else None
        if md is None:
            return None
    ports = start_ports(spec, md)
    if ports is None:
        return None
    params = _parameters(md)
    pose = []
    for role in START_ROLES:
        port = ports[role]
        try:
            value = float(spec.parameters[port.variable] if port.variable in spec.parameters
                          else params[port.variable].start)
        except (KeyError, TypeError, ValueError):
            return None
        pose.append(port.scale * value)
    return pose[0], pose[1], pose[2]
