"""The plant of a random arena's robots: the config's ``fmu``, its ``ports`` and its ``start_parameters``.

An arena episode writes each robot's start pose (x, y in m, theta in rad) into FMU
parameters, in the FMU's units. Which parameters is the config's ``start_parameters``
(as a scenario's: ``{ x = "init_x", y = "init_y", theta = "init_heading" }``, a role also
as ``{ variable = "...", scale = <factor to SI> }``), else the names our plants use that
the FMU has (x0, y0, theta0, or KinematicLag's start_x, start_y, start_heading in deg;
:func:`orchestrator.fmu.start_ports`). Each parameter's factor to SI (value_SI = scale *
value_FMU) is its ``scale``, else the one of the unit the FMU declares for it (deg:
pi/180). Our Unicycle (no ``fmu``) takes x0, y0, theta0 in SI.

``ports`` maps the orchestrator's roles onto the FMU's variables as a scenario's
``[robots.ports]`` does, for a plant whose variables have other names.
"""
from __future__ import annotations

from pathlib import Path

from ..errors import Problem, ScenarioError
from ..fmu import (KNOWN_START_PARAMETERS, START_ROLES, PlantSpec, Port, read_description, resolve_start,
                   start_ports)
from ..scenario.load import parse_port_map

#: Where an arena episode of our Unicycle writes the start pose: x0, y0 (m), theta0 (rad).
UNICYCLE_START = {role: Port(role, name, 1.0) for role, name in zip(START_ROLES, ("x0", "y0", "theta0"))}


def known_starts() -> str:
    """Our plants' start-parameter sets in words: "x0, y0, theta0 or start_x, start_y, start_heading"."""
    return " or ".join(", ".join(names[role] for role in START_ROLES) for names in KNOWN_START_PARAMETERS)


def arena_start(fmu: str | None, declared: dict | None = None) -> dict[str, Port] | None:
    """role (x, y, theta) -> Port (the FMU parameter, its factor to SI) of an arena robot's start;
    ``fmu`` None is our Unicycle. None when the FMU's start parameters cannot be known
    (:func:`start_problems` says why)."""
    if fmu is None:
        return dict(UNICYCLE_START)
    start = None
    if declared:
        _, start, problems = parse_port_map({"start_parameters": declared}, "<sweep config>")
        if problems:
            return None
    return start_ports(PlantSpec(robot="robot1", fmu=Path(fmu), start=start))


def start_problems(fmu: str | None, declared, file: str) -> list[Problem]:
    """Why the start parameters of an arena on ``fmu`` (with the config's ``start_parameters``
    ``declared``, or {}) cannot be known, as problems at the config's keys."""
    if declared and fmu is None:
        return [Problem(file, "start_parameters", declared, "goes with fmu = \"...\"; our Unicycle's start "
                                                             "parameters are x0, y0, theta0")]
    if fmu is None:
        return []
    if not isinstance(declared, dict):
        return [Problem(file, "start_parameters", declared,
                        'must be a table: start_parameters = { x = "init_x", y = "init_y", theta = "init_heading" }')]
    start = None
    if declared:
        _, start, problems = parse_port_map({"start_parameters": declared}, file)
        if problems:
            return problems
    md, read = read_description(Path(fmu))
    if md is None:
        return [Problem(file, "fmu", fmu, f"cannot read the FMU: {read[0] if read else 'no model description'}")]
    ports, found = resolve_start(md, start, "start_parameters")
    if found:
        return [Problem(file, key, value, f"FMU {fmu!r}: {message}") for key, value, message in found]
    if ports is None:
        names = sorted(v.name for v in md.modelVariables if v.causality == "parameter")
        return [Problem(file, "fmu", fmu, f"has none of our plants' start parameters ({known_starts()}); "
                                          f"its parameters are {names}: give "
                                          'start_parameters = { x = "...", y = "...", theta = "..." } '
                                          "(each role also { variable = \"...\", scale = <factor to m or rad> })")]
    return []


def plant_problems(config, file: str) -> list[Problem]:
    """Problems of an arena's ``fmu`` with its ``ports``, ``parameters`` and start parameters, as
    the scenario loader finds them for one robot, at the config's keys (``ports.v_ref``,
    ``parameters.T_v``, ``start_parameters.theta``, else ``fmu``)."""
    from ..load import load_scenario

    if config.fmu is None and config.ports:
        return [Problem(file, "ports", config.ports, "goes with fmu = \"...\"; our Unicycle's ports are the "
                                                     "orchestrator's own names")]
    if config.fmu is None or not (config.ports or config.start_parameters):
        return []  # our plants' names: checked when each episode loads, as before
    robot = {"name": "robot1", "fmu": config.fmu, "ports": config.ports, "parameters": dict(config.parameters),
             "operator": {"type": "scripted"}}
    if config.start_parameters:
        robot["start_parameters"] = config.start_parameters
    try:
        load_scenario({"name": "arena_plant", "t_end": config.h, "h": config.h, "robots": [robot]},
                      base_dir=Path(config.fmu).parent)
    except ScenarioError as exc:
        out = []
        for p in exc.problems:
            key = p.key.removeprefix("robots[0].")
            head = key.split(".")[0].split("[")[0]
            out.append(Problem(file, key if head in ("ports", "parameters", "start_parameters") else "fmu",
                               p.value if head in ("ports", "parameters", "start_parameters") else config.fmu,
                               p.message if head in ("ports", "parameters", "start_parameters")
                               else f"{p.key} = {p.value!r}: {p.message}"))
        return out
    return []
