"""Writes ``docs/scenario.md``, the reference of every scenario key, from the code's own key tables.

    python -m orchestrator.scenario_doc            # print it
    python -m orchestrator.scenario_doc --write    # (re)write docs/scenario.md
    python -m orchestrator.scenario_doc --check    # exit 1 if docs/scenario.md is stale

Each application owns its key table: the data model's are in :mod:`orchestrator.scenario.keys`
(top level, ``[filter]``, robots, ports) and beside its parsers (delays, haptic, world), the
operators' in :mod:`orchestrator.operators` (``PARAMETERS``, ``COMPONENT_PARAMETERS``,
``PARAMETER_TYPES``), the regression's in :mod:`orchestrator.regress.tolerances` (``KEYS``). This module, above them
all, gathers them into one page, so the page cannot drift from the code.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import ScenarioError
from .load import load_scenario
from .operators import COMPONENT_PARAMETERS, LIVE_PARAMETERS, PARAMETER_TYPES, PARAMETERS, SHARED_PARAMETERS
from .regress.tolerances import KEYS as REGRESS_KEYS
from .scenario.delays import CHANNEL_KEYS, DELAYS_KEYS
from .scenario.haptic import DEVICE_KEYS, HAPTIC_KEYS
from .scenario.keys import (DICT_NAME, FILTER_KEYS, MERGED_KEYS, PORT_KEYS, ROBOT_KEYS, ROBOT_NAME_PATTERN,
                            ROBOT_NAME_RULE, TOP_KEYS, Key, port_keys, start_keys)
from .scenario.layouts import DEFAULT_FMU, DEFAULT_SIZE, LAYOUTS, MARGIN, OPERATORS, SIZE_OPTION, LayoutError, place
from .scenario.load import ordinal
from .scenario.plant import DEFAULT_PORTS
from .scenario.toml import toml_value
from .scenario.world import ARENA_KEYS, OBSTACLE_KEYS, WALL_NAMES

PROJECT = Path(__file__).resolve().parents[1]
TARGET = PROJECT / "docs" / "scenario.md"

_PY_TYPES = {bool: "bool", int: "int", float: "float", str: "string", dict: "table", list: "array"}


def operator_type(kind: str, key: str, default) -> str:
    """The TOML type of an operator (or component) key: given, or that of its default (a number if none)."""
    if (kind, key) in PARAMETER_TYPES:
        return PARAMETER_TYPES[(kind, key)]
    return "float" if default is None else _PY_TYPES[type(default)]


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _required(doc: str) -> bool:
    return any(part.strip().startswith("required") for part in doc.split(";"))


def _default(key: Key) -> str:
    if key.default is None:
        return "required" if _required(key.doc) else "–"
    return f"`{toml_value(key.default)}`"


def _table(keys: dict[str, Key], prefix: str = "") -> list[str]:
    lines = ["| key | type | unit | default | meaning |", "|---|---|---|---|---|"]
    for name, key in keys.items():
        lines.append(f"| `{prefix}{name}` | {_cell(key.type)} | {_cell(key.unit) or '–'} | {_cell(_default(key))} "
                     f"| {_cell(key.doc)} |")
    return lines


def _operator_keys(kind: str, table: dict) -> dict[str, Key]:
    """The keys of one operator or component type, led by its ``type``."""
    choose = Key(None, "", "string", f'"{kind}"; required')
    return {"type": choose, **{name: Key(default, unit, operator_type(kind, name, default), doc)
                               for name, (default, unit, doc) in table.items()}}


def _example_message() -> str:
    """What the loader says about a robot's bad key (the loader's own words, not a copy)."""
    robot = {"fmu": "plant.fmu", "operator": {"type": "scripted"}}
    return _refusal(lambda: load_scenario({"robots": [{"name": "left", **robot},
                                                      {"name": "right", **robot, "v_max": -1.0}]}, check_fmus=False))


def _new_section() -> list[str]:
    goals = {"corners": "the diagonally opposite corner", "circle": "the antipodal point"}
    lines = ["## Starting from a layout: `lvca new`", "",
             "    lvca new circle --robots 6 --radius 4 -o my.toml", "",
             "writes a commented scenario that loads and runs, with the robots' shared keys in",
             "`[defaults]` and, in each `[[robots]]` table, its name, goal, initial pose (`x0`, `y0`,",
             "`theta0`, facing the goal) and operator seed. Options: `--robots N` (default 4),",
             f"`--operator` {' or '.join(OPERATORS)}, `--fmu` (default `{DEFAULT_FMU}`; a path is",
             "written relative to the output file), `--safety-radius`, `--name`, `-o FILE` (standard",
             "output without it; an existing file is kept unless `--force`).",
             "",
             "With `--fmu` of a plant of your own, `lvca new` reads the FMU and maps each port role to the",
             "variable that fits it by causality, unit and name (`u_speed` in km/h for `v_ref`, `px` for",
             "`x`, `yaw_deg` in deg for `theta`; `omega = false` without an angular-rate output) into",
             "`[defaults.ports]`. It finds the start parameters by name and unit (`init_x`, `x_start`,",
             "`initial_heading`...), writes them as `start_parameters` and each robot's pose in them, in",
             "the FMU's units (a heading of π rad is `init_heading = 180.0` for a parameter in deg). What",
             "it cannot tell (no variable of the role's unit, two that fit equally well, no start",
             "parameters) is a `# FILL IN` comment naming what could fit; `lvca new` lists them. Check a",
             "mapping without a scenario with `lvca fmu validate FMU --ports '{ v_ref = \"u_speed\", ... }'`.",
             "",
             "| layout | size option | default | robots | goal of each robot |", "|---|---|---|---|---|"]
    for layout in LAYOUTS:
        size = f"`{SIZE_OPTION[layout]}`" + (", `--seed`" if layout == "random" else "")
        count = "1 to 4" if layout == "corners" else "any that fit"
        lines.append(f"| `{layout}` | {size} | {DEFAULT_SIZE[layout]:g} m | {count} | "
                     f"{goals.get(layout, 'its start reflected through the centre')} |")
    lines += ["", f"Starts are at least 2·safety_radius + {MARGIN:g} m apart; a request that cannot be met is",
              "refused with exit status 2 and what to change, e.g.", "",
              "    lvca new: " + _refusal(lambda: place("circle", 30, 4.0)), ""]
    return lines


def _validate_section() -> list[str]:
    return ["## Checking a scenario: `lvca validate`", "",
            "    lvca validate my.toml", "",
            "makes every check `lvca run` makes before its first step, without running: it loads the",
            "scenario (every key, value, robot name, path and port mapping), then loads each robot's plant",
            "FMU as a run would (instantiate it, set the robot's parameters, initialise it at t = 0 with",
            "the step h, read its outputs once), all in one child process (an FMU that allows one instance",
            "per process in one of its own, as a run gives it its own worker), so that an FMU that crashes",
            "or hangs is reported for its robot and the command lives on. It prints the warnings of the",
            "port mappings a run prints (a variable without a unit taken as SI). It writes nothing: no",
            "run folder, and the project's own FMUs are not built if missing (`lvca run` builds them).",
            "`--no-load` checks the FMUs' model descriptions and port mappings only; `--fmu-dir DIR` is",
            "that of `lvca run`.", "",
            "| exit | meaning | output |", "|---|---|---|",
            "| 0 | a run would start | one line on stdout: `<file>: OK: <n> robots (<names>), <n> FMUs loaded "
            "(<folder>/<file>, ...), h = <h> s, t_end = <t_end> s (<n> steps), filter <method>`, then the "
            "obstacles and live operators, if any |",
            "| 2 | a problem of the scenario | every problem on stderr, naming the file, the key and the value, "
            "as `lvca run` says them |",
            "| 1 | an FMU fails to load | each problem on stderr, naming the FMU file, the robot, the FMI call "
            "and the FMU's log line, as `lvca fmu validate` |", ""]


def _robot_name_section() -> list[str]:
    robot = {"fmu": "plant.fmu", "operator": {"type": "scripted"}}
    return ["### Robot names", "",
            f"A robot's `name` must be {ROBOT_NAME_RULE} (`{ROBOT_NAME_PATTERN.pattern}`): it is",
            "the prefix of its columns in signals.csv (`robot1.x`), the file of its commands in a run",
            "folder (`commands/robot1.csv`) and a ROS name (`/robot1/cmd_vel`, whose names start with a",
            "letter and hold letters, digits and single underscores). So a name is never a path, e.g.", "",
            "    " + _refusal(lambda: load_scenario({"robots": [{"name": "/home/me/victim", **robot}]},
                                                    check_fmus=False)), ""]


def _refusal(call) -> str:
    """The message with which ``call`` refuses its input: the first problem of a scenario."""
    try:
        call()
    except ScenarioError as exc:
        return str(exc.problems[0])
    except LayoutError as exc:
        return str(exc)
    raise AssertionError("an example of bad input was accepted")


def _world_section() -> list[str]:
    bad = {"robots": [{"name": "a", "fmu": "plant.fmu", "operator": {"type": "scripted"},
                       "parameters": {"x0": 0.0, "y0": 0.1}}],
           "obstacles": [{"name": "pillar", "center": [0.0, 0.0], "radius": 0.4}]}
    return ["## `[[obstacles]]` and `arena`", "",
            "Static obstacles, which never move: each `[[obstacles]]` table is one shape, a circle",
            "(`center`, `radius`), a line segment (`a`, `b`) or a closed polygon (`points`, filled).",
            "`arena = { x = [-4, 4], y = [-4, 4], walls = true }` is the rectangle the robots move in;",
            f"with `walls` its edges are four more obstacles, {', '.join(f'`{w}`' for w in WALL_NAMES)}.",
            "The filters keep the footprints off them (`Scenario.obstacles`, an `lvca.Obstacles`), the",
            "figures draw them, the summary gives each robot's clearance to them.", "",
            *_table(OBSTACLE_KEYS, "obstacles[i]."), "", *_table(ARENA_KEYS, "arena."), "",
            "Refused, naming the entry: a shape with none or two of these key sets, a degenerate",
            "segment, a polygon of fewer than 3 points or whose edges cross, two obstacles of one name,",
            "a robot whose footprint overlaps an obstacle at its start or at its goal, and, with walls,",
            "a robot starting outside the arena, and any coordinate (a start, a goal, an obstacle's point",
            "or radius, the arena's bounds) beyond ±10⁶ m, where squared distances would overflow.",
            "The start is read at load from the robot's start parameters (`start_parameters`, else",
            "our plants' `x0`, `y0` or `start_x`, `start_y`: the robot's value, else the FMU's",
            "default, times the factor of the unit the FMU declares); a plant whose start parameters",
            "are unknown is checked at its first row, t = 0, and an overlap",
            "there is a warning and `start_obstacle_overlaps` in summary.json. E.g.", "",
            "    " + _refusal(lambda: load_scenario(bad, check_fmus=False))]


def _start_section() -> list[str]:
    return ["### `start_parameters`", "",
            "Which FMU parameters hold the robot's start pose, per robot or in `[defaults]`:",
            "`start_parameters = { x = \"init_x\", y = \"init_y\", theta = \"init_heading\" }`, each role",
            "`\"parameter\"` or `{ variable = \"...\", scale = s }` (value_SI = s·value_FMU) as for ports.",
            "Without it, the start is in our plants' parameters: `x0`, `y0`, `theta0` (the Unicycle) or",
            "`start_x`, `start_y`, `start_heading` (KinematicLag), whichever set the FMU has.", "",
            "The pose itself stays in the FMU's parameters, in the FMU's names and units:",
            "`[robots.parameters] init_x = 1.0` and `init_heading = 90.0` for a parameter declared in deg.",
            "The unit the FMU declares for each parameter converts, as for ports (deg to rad by π/180);",
            "a parameter without a unit is taken in SI. The loader (starts in an obstacle or outside",
            "the walls), `lvca sweep` (the starts it draws, unless its config's",
            "`[randomize.start_parameters]` names others) and `lvca analyze` read the start there",
            "(`orchestrator.fmu.start_names(robot)`). A name the FMU lacks is refused with the closest",
            "one it has, naming the robot and the FMU.", "",
            *_table(start_keys(), "start_parameters."), ""]


def _delays_section() -> list[str]:
    return ["### `delays`", "",
            "A robot's network link (docs/delays.md), e.g. `delays = { command = { delay = 0.1, jitter = 0.02,",
            "loss = 0.01 }, feedback = { delay = 0.1 }, seed = 3 }`; in `[defaults]` it is every robot's, and a",
            "robot's `delays` merges with it key by key (`command`, `feedback` and `seed` each whole).", "",
            *_table(DELAYS_KEYS, "delays."), "",
            *_table(CHANNEL_KEYS, "delays.CHANNEL."), ""]


def _haptic_section() -> list[str]:
    return ["## `[haptic]`", "",
            "The passivity layer and the haptic device of every operator station (docs/haptics.md), e.g.",
            "`[haptic] passivity = \"tdpa\"`, `device = \"falcon\"`. A robot's own `[robots.haptic]` (or",
            "`[defaults.haptic]`) merges with it key by key; `device` is replaced whole. Without either the",
            "force is the paper's, bit for bit.", "",
            *_table(HAPTIC_KEYS, "haptic."), "",
            "A `device` given as a table:", "",
            *_table(DEVICE_KEYS, "haptic.device."), ""]


def render() -> str:
    """The whole page, as Markdown."""
    out = [
        "# Scenario files: every key",
        "",
        "<!-- Generated by `python -m orchestrator.scenario_doc --write` from the key tables of",
        "orchestrator/scenario/keys.py and orchestrator/operators/; do not edit by hand. -->",
        "",
        "A scenario is a TOML file (`lvca run my.toml`), or the same content as a Python dict",
        "(`load_scenario({...}, base_dir=...)`). Every problem is reported at once, each naming the",
        "file (`<dict>` for a dict), the key and the value; an unknown key gets a \"did you mean\".",
        "`lvca new` writes a starting scenario (corners, circle, grid, random) to edit; `lvca validate`",
        "checks one without running it (below).",
        "",
        "Units are SI: m, s, rad, m/s, rad/s, N; `inf` is written `inf`. A `fmu` starting with `{fmus}/`",
        "names one of the project's own FMUs (`{fmus}/2.0/Unicycle.fmu`), any other path is relative",
        "to the scenario file (to `base_dir` for a dict).",
        "",
        *_new_section(),
        *_validate_section(),
        "## A scenario as a dict",
        "",
        "```python",
        "from orchestrator import load_scenario",
        "from orchestrator.run import simulate",
        "",
        'scenario = load_scenario({"t_end": 10.0, "defaults": {"fmu": "{fmus}/2.0/Unicycle.fmu",',
        '                                                     "operator": {"type": "human"}},',
        '                          "robots": [{"name": "a", "goal": [2.0, 0.0], "parameters": {"x0": -2.0}},',
        '                                     {"name": "b", "goal": [-2.0, 0.0],',
        '                                      "parameters": {"x0": 2.0, "theta0": 3.14159}}]},',
        '                         base_dir="my_project")  # anchors relative paths; default: the current directory',
        "result = simulate(scenario)",
        "```",
        "",
        "The dict is checked as a file is, with the same messages (the file is `<dict>`). It is written",
        "as TOML (`orchestrator.scenario.dumps`) and that text is what is loaded, so `Scenario.text`, the",
        "run folder's `scenario.toml` and its hashes hold exactly what ran; tuples become lists, and a",
        "value TOML cannot hold (None, an object) is an error naming its key. A dict without `name`",
        f"is named `\"{DICT_NAME}\"`.",
        "",
        "## Top level",
        "",
        *_table(TOP_KEYS),
        "",
        "## `[filter]`",
        "",
        *_table(FILTER_KEYS, "filter."),
        "",
        *_haptic_section(),
        "## `[[robots]]` and `[defaults]`",
        "",
        "Each `[[robots]]` table is one robot. `[defaults]` takes the same keys except `name` and",
        "gives them to every robot:",
        "",
        "- a key a robot leaves out is taken from `[defaults]`; a key it gives wins;",
        f"- the tables {', '.join(f'`{k}`' for k in MERGED_KEYS)} merge key by key: a robot's",
        "  `[robots.parameters] x0 = 1.0` adds `x0` to the default parameters and keeps the others;",
        "  the values inside them (a list, a port table `{ variable = ..., scale = ... }`) are",
        "  replaced whole;",
        "- a robot's `operator` with another `type` than the default's replaces the default operator",
        "  whole (a human operator's `seed` means nothing to a scripted one);",
        "- a problem in a default is reported once, under its `defaults.` key (`defaults.v_max`).",
        "",
        *_table(ROBOT_KEYS, "robots[i]."),
        "",
        "### How messages name a robot",
        "",
        "Keys count the `[[robots]]` tables from 0, as TOML tools and Python do: `robots[0]` is the",
        "first table. Every message about a robot also names it and counts from 1, e.g.",
        "",
        "    " + _example_message(),
        "",
        f"(a robot without a valid name is \"the {ordinal(3)} robot\").",
        "",
        *_robot_name_section(),
        *_delays_section(),
        "### `[robots.ports]`",
        "",
        "Which FMU variable plays each role: `role = \"variable\"`, or `role = { variable = \"...\", "
        "scale = s }`",
        "with value_SI = s·value_FMU. The defaults are the names of the project's own plants "
        f"({', '.join(f'`{r}`' for r in DEFAULT_PORTS)}); the unit is what the role means, in SI, "
        "and an FMU declaring another unit of the same dimension (km/h, deg) is converted.",
        "",
        *_table(port_keys(), "ports."),
        "",
        "A port given as a table:",
        "",
        *_table(PORT_KEYS, "ports.ROLE."),
        "",
        *_start_section(),
        "## `[robots.operator]`",
        "",
        "`type` chooses the source: " + ", ".join(f'`"{k}"`' for k in [*PARAMETERS, "live"]) + ". Each takes its own",
        "keys (docs in orchestrator/operators/) and these:",
        "",
        *_table({name: Key(default, unit, operator_type("any", name, default), doc)
                 for name, (default, unit, doc) in SHARED_PARAMETERS.items()}, "operator."),
    ]
    for kind, table in [*PARAMETERS.items(), ("live", LIVE_PARAMETERS)]:
        out += ["", f"### `type = \"{kind}\"`", "", *_table(_operator_keys(kind, table), "operator.")]
    out += ["", "A live robot is driven by a person at an operator station: run the scenario with `lvca live`",
            "(docs/live.md); `lvca run` and the other commands refuse it."]
    out += ["", "### Scripted components", "",
            "`v_ref` and `omega_ref` of a scripted operator are a number, one component table or a list of",
            "them, summed. A component's values are in its signal's unit (m/s or rad/s)."]
    for kind, table in COMPONENT_PARAMETERS.items():
        out += ["", f"#### `type = \"{kind}\"`", "", *_table(_operator_keys(kind, table))]
    out += ["", *_world_section()]
    out += ["", "## `[regress]`", "",
            "Settings of `lvca regress` for this scenario. The loader keeps the table as written",
            "(`Scenario.regress`); the regress command checks it (see docs/regress.md)."]
    out += ["", *_table(REGRESS_KEYS, "regress.")]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m orchestrator.scenario_doc", description=__doc__.split("\n")[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help="write docs/scenario.md")
    group.add_argument("--check", action="store_true", help="exit 1 if docs/scenario.md is stale")
    args = parser.parse_args(argv)
    text = render()
    if args.write:
        TARGET.write_text(text, encoding="utf-8")
    elif args.check:
        current = TARGET.read_text(encoding="utf-8") if TARGET.exists() else ""
        if current != text:
            print(f"{TARGET} is stale; run python -m orchestrator.scenario_doc --write", file=sys.stderr)
            return 1
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
