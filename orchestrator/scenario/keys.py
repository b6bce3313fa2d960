"""The keys of a scenario file: type, unit, default and meaning of each.

The loader takes its defaults from these tables and ``docs/scenario.md`` is
generated from them (``python -m orchestrator.scenario_doc``), so the reference
cannot drift from the code. The operator sources' keys live in
:mod:`orchestrator.operators` (``PARAMETERS``, ``COMPONENT_PARAMETERS``).
"""
from __future__ import annotations

import difflib
import re
from typing import NamedTuple

from .plant import INPUT_ROLES, OPTIONAL_ROLES, OUTPUT_ROLES, ROLE_UNITS


class Key(NamedTuple):
    """One scenario key: ``default`` (None: required or computed, see ``doc``), ``unit``
    ("" for none), ``type`` as a TOML reader sees it, and a one-line meaning ``doc``."""

    default: object
    unit: str
    type: str
    doc: str


FILTER_METHODS = ("lvca", "orca", "nh-orca", "none")
OUTPUT_FORMATS = ("csv", "parquet")
ISOLATION_MODES = ("none", "process")
#: Where the avoidance filter runs (docs/delays.md).
FILTER_SITES = ("robot", "operator")
#: LVCA's variants (docs/method.md): "safe" keeps the footprints apart on the plant as it moves,
#: "paper" is the paper's filter exactly.
FILTER_VARIANTS = ("safe", "paper")
#: A scenario name becomes a folder name under runs/: one path component, no surprises.
NAME_PATTERN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+-]{0,127}")
#: A robot name is a column prefix (``robot1.x``), a file name (``commands/robot1.csv``) and a ROS
#: name (``/robot1/cmd_vel``): a letter, then letters, digits and single underscores, at most 64.
ROBOT_NAME_PATTERN = re.compile(r"(?!.*__)[A-Za-z][A-Za-z0-9_]{0,63}")
#: What :data:`ROBOT_NAME_PATTERN` allows, in words, for messages and the docs.
ROBOT_NAME_RULE = "a letter, then letters, digits and '_' (no '__'), at most 64 characters"
#: The name of a scenario given as a dict without ``name``.
DICT_NAME = "scenario"

#: Top-level keys.
TOP_KEYS: dict[str, Key] = {
    "name": Key(None, "", "string", "folder name of the run, runs/<name>/; letters, digits, _ - . + "
                                    "(not starting with . or -); default: the file's stem, "
                                    f"\"{DICT_NAME}\" for a dict"),
    "description": Key("", "", "string", "free text, kept in the run's scenario.toml"),
    "h": Key(0.01, "s", "float", "communication step of the master, > 0"),
    "t_end": Key(40.0, "s", "float", "end time, > 0 and a whole number of steps h"),
    "start_delay": Key(0.0, "s", "float", "the operators' commands are zero before this time, >= 0"),
    "delay": Key(0.0, "s", "float", "transport delay from the filter's output to every plant, >= 0 and a "
                                    "whole number of steps h; per-robot links: delays (docs/delays.md)"),
    "goal_tolerance": Key(0.2, "m", "float", "distance to its goal at which a robot counts as arrived "
                                            "(completion time), > 0"),
    "output_interval": Key(None, "s", "float", "time between recorded rows, a whole number of steps h; "
                                               "default: every step"),
    "output_format": Key("csv", "", "string", "signals file: " + " or ".join(f'"{f}"' for f in OUTPUT_FORMATS)
                         + " (parquet needs pyarrow)"),
    "isolation": Key("none", "", "string", '"none": plants in the master\'s process; "process": each plant '
                                           "FMU in its own worker process"),
    "step_timeout": Key(10.0, "s", "float", "time an FMU call may take before the FMU counts as hung, > 0, "
                                            "may be inf (never)"),
    "stall_time": Key(2.0, "s", "float", "a robot commanded |v_ref| > 0.05 m/s but held at |v_new| < 0.01 m/s "
                                         "for longer than this is stalled, > 0, may be inf (never)"),
    "regress": Key({}, "", "table", "settings of `lvca regress` for this scenario, checked by the regress "
                                    "command, not by the loader"),
    "filter": Key({}, "", "table", "the collision-avoidance filter, see [filter]"),
    "defaults": Key({}, "", "table", "robot keys every [[robots]] table inherits, see [defaults]"),
    "robots": Key(None, "", "array of tables", "the robots, at least one, see [[robots]]"),
    "obstacles": Key([], "", "array of tables", "static obstacles (circles, segments, polygons), see [[obstacles]]"),
    "arena": Key(None, "", "table", "the rectangle the robots move in, optionally walled, see arena; optional"),
    "haptic": Key(None, "", "table", "every robot's passivity layer and haptic device, see [haptic] "
                                   "(docs/haptics.md); optional"),
}

#: Keys of ``[filter]``.
FILTER_KEYS: dict[str, Key] = {
    "enabled": Key(True, "", "bool", 'false is method = "none"'),
    "method": Key("lvca", "", "string", '"lvca" (LVCA: the linear velocity only), "orca" (ORCA: both '
                                        'velocities), "nh-orca" (NH-ORCA for differential drives, '
                                        'docs/baselines.md) or "none" (no avoidance)'),
    "tau": Key(5.0, "s", "float", "time horizon within which no two robots may collide, > 0, may be inf"),
    "variant": Key("safe", "", "string", 'LVCA only: "safe" (the paper\'s cut plus a last-resort stopping bound '
                                         'and a hold, so that footprints never overlap on the real plant) or '
                                         '"paper" (the paper\'s filter exactly), docs/method.md'),
    "braking": Key("auto", "", "string", 'LVCA "safe" only: the plants\' braking models, "auto" (measured at '
                                         'start-up, cached) or the path of an analysis.json written by '
                                         '`lvca analyze`, relative to the scenario file'),
    "k_v": Key(25.0, "N*s/m", "float", "haptic gain: f = -k_v (v_ref - v_new), >= 0"),
    "site": Key("robot", "", "string", '"robot": the filter runs beside the robot, on the fresh state and '
                                       'the delayed command; "operator": at the operator station, on the '
                                       "delayed state, before the command travels (docs/delays.md)"),
    "k_theta": Key(2.0, "1/s", "float", "ORCA only: heading-tracking gain, > 0"),
    "omega_max": Key(1.0, "rad/s", "float", "ORCA and NH-ORCA only: largest |omega| it commands, > 0"),
    "orca_neighbor_dist": Key(None, "m", 'float or "all"', "ORCA only: RVO2's neighborDist, a robot's ORCA takes "
                                                        "the robots nearer than this, > 0; default 2 safety_radius + "
                                                        "tau v_max (the largest of the robots': 3.5 m in the "
                                                        'paper\'s scenario); "all" (or inf) with orca_max_neighbors '
                                                        '"all": every robot that can bind, the exact mode '
                                                        "(docs/baselines.md)"),
    "orca_max_neighbors": Key(10, "", 'int or "all"', "ORCA only: RVO2's maxNeighbors, a robot's ORCA takes at most "
                                                     'this many, the nearest, >= 1; "all": no limit, the default '
                                                     'when orca_neighbor_dist is "all"'),
    "nh_T": Key(0.5, "s", "float", "NH-ORCA only: time in which the robot reaches the heading of its "
                                   "holonomic velocity, > 0"),
    "nh_epsilon": Key(0.1, "m", "float", "NH-ORCA only: largest tracking error of the holonomic "
                                         "velocity; the radii grow by it, > 0"),
}

#: Keys of a ``[[robots]]`` table (and of ``[defaults]``, except ``name``).
ROBOT_KEYS: dict[str, Key] = {
    "name": Key(None, "", "string", "unique; " + ROBOT_NAME_RULE + "; required (not in [defaults])"),
    "fmu": Key(None, "", "string", "the plant FMU: a path relative to the scenario file, or "
                                   '"{fmus}/2.0/Unicycle.fmu" for one of the project\'s own FMUs; required'),
    "parameters": Key({}, "", "table", "FMU parameters, name = number, set before initialisation"),
    "ports": Key({}, "", "table", "which FMU variable plays each role, see ports"),
    "start_parameters": Key(None, "", "table", "which FMU parameters hold the start pose, "
                                               '{ x = "init_x", y = "init_y", theta = "init_heading" }, '
                                               "see start_parameters; default: x0, y0, theta0 or start_x, "
                                               "start_y, start_heading if the FMU has them"),
    "safety_radius": Key(0.5, "m", "float or \"auto\"", "radius of the disc the filter keeps apart, > 0, "
                                           ">= footprint_radius; \"auto\" (LVCA): the radius its plant's "
                                           "braking model recommends (filter.braking)"),
    "footprint_radius": Key(0.3, "m", "float", "the robot's real radius (overlaps are reported), > 0"),
    "v_max": Key(0.5, "m/s", "float", "largest linear speed, >= 0"),
    "goal": Key(None, "m", "[x, y]", "the robot's goal, for the completion time and a human operator's "
                                     "default goal; optional"),
    "operator": Key(None, "", "table", "the operator source, see operators; required"),
    "delays": Key(None, "", "table", "the robot's network link: delays.command and delays.feedback "
                                     "(each { delay, jitter, loss }) and delays.seed, see docs/delays.md; "
                                     "optional"),
    "haptic": Key(None, "", "table", "the robot's own [haptic] keys, over those of the top-level [haptic] "
                                     "(docs/haptics.md); optional"),
}
#: Robot keys whose tables a robot merges key by key with those of ``[defaults]``.
MERGED_KEYS = ("parameters", "ports", "start_parameters", "operator", "delays", "haptic")

#: Meaning of each port role (the unit is the role's SI unit, plant.ROLE_UNITS).
ROLE_DOCS = {
    "v_ref": "input: the commanded linear velocity (after the filter: v_new)",
    "omega_ref": "input: the commanded angular velocity",
    "x": "output: position x",
    "y": "output: position y",
    "theta": "output: heading",
    "v": "output: linear velocity",
    "omega": "output: angular velocity; false estimates it from theta",
}
#: Keys of a port given as a table instead of a variable name.
PORT_KEYS: dict[str, Key] = {
    "variable": Key(None, "", "string", "the FMU variable; required"),
    "scale": Key(None, "", "float", "value_SI = scale * value_FMU; default: from the unit the FMU "
                                    "declares, 1 if none"),
}


#: Meaning of each start-pose role, and its SI unit (``start_parameters``).
START_DOCS = {
    "x": ("m", "the parameter of the start position x"),
    "y": ("m", "the parameter of the start position y"),
    "theta": ("rad", "the parameter of the start heading"),
}


def start_keys() -> dict[str, Key]:
    """Every start-pose role as a key of ``start_parameters``: SI unit, type and meaning."""
    return {role: Key(None, unit, "string or {variable, scale}", doc + "; required")
            for role, (unit, doc) in START_DOCS.items()}


def port_keys() -> dict[str, Key]:
    """Every port role as a key: default variable, SI unit, type and meaning."""
    out = {}
    for role in INPUT_ROLES + OUTPUT_ROLES:
        kind = 'string, {variable, scale}' + (" or false" if role in OPTIONAL_ROLES else "")
        out[role] = Key(role, ROLE_UNITS[role][0], kind, ROLE_DOCS[role])
    return out


def did_you_mean(name: str, known, otherwise: str) -> str:
    """``did you mean 'X'?`` for the known name closest to ``name``, else ``otherwise``
    (the hint of every unknown-key message: scenario, sweep config, ``[regress]``)."""
    close = difflib.get_close_matches(str(name), list(known), n=1)
    return f"did you mean {close[0]!r}?" if close else otherwise
