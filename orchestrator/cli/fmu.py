"""``lvca fmu info`` and ``lvca fmu validate``."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ScenarioError
from .commands import HELP
from .common import plant_spec


def add_parser(sub) -> None:
    fmu = sub.add_parser("fmu", help=HELP["fmu"])
    fmu_sub = fmu.add_subparsers(dest="fmu_command", required=True)
    for name, text in (("info", "variables, capabilities and the port mapping check"),
                       ("validate", "fmpy's validation, our plant checks, and a load check: instantiate, "
                                    "set the robot's parameters, initialise")):
        p = fmu_sub.add_parser(name, help=text)
        p.add_argument("fmu", help="the FMU file")
        p.add_argument("--scenario", help="check the mapping of a robot of this scenario")
        p.add_argument("--robot", help="the robot's name (needed when the scenario has several)")
        p.add_argument("--ports", metavar="MAP",
                       help='check this port mapping, without a scenario: TOML inline table text, e.g. '
                            '\'{ v_ref = "u_speed", x = "px", omega = false }\', or a TOML file of role = '
                            '"variable" lines (or a [ports] table); it may hold start_parameters = '
                            '{ x = "...", y = "...", theta = "..." } too. Over --scenario\'s robot\'s mapping')
        p.set_defaults(func=cmd_fmu)


def cmd_fmu(args) -> int:
    """``lvca fmu info`` and ``lvca fmu validate``: exit 1 for a file that is no FMU, or
    (validate) any problem, including those found by loading and initialising it; warnings
    (a variable without a unit taken as SI, a non-conformant ModelStructure) leave it at 0."""
    from ..fmu import describe_fmu, read_description, validate_plant

    try:
        spec = plant_spec(args)
    except ScenarioError as exc:
        print(f"lvca fmu {args.fmu_command}: {exc}", file=sys.stderr)
        return 2
    h = 0.01
    if spec is not None:
        spec, h = spec
        spec.fmu = Path(args.fmu)
    if getattr(args, "ports", None) is not None:
        try:
            spec = port_map_spec(args.ports, Path(args.fmu), spec)
        except ScenarioError as exc:
            print(f"lvca fmu {args.fmu_command}: {exc}", file=sys.stderr)
            return 2
    if args.fmu_command == "info":
        md, problems = read_description(Path(args.fmu))
        if md is None:
            for p in problems:
                print(f"lvca fmu info: {p}", file=sys.stderr)
            return 1
        print(describe_fmu(Path(args.fmu), spec))
        return 0
    found = validate_plant(Path(args.fmu), spec, h=h)
    for p in found.problems:
        print(p)
    for w in found.warnings:
        print(f"warning: {w}")
    verdict = f"{len(found.problems)} problem(s)" if found.problems else "OK"
    if found.warnings:
        verdict += f", {len(found.warnings)} warning(s)"
    print(f"{args.fmu}: {verdict}")
    return 1 if found.problems else 0


def port_map_spec(text: str, fmu: Path, base=None):
    """The PlantSpec of ``--ports MAP`` for ``fmu``: MAP is a file (TOML: role = "variable" lines, or a
    ``[ports]`` table) or TOML inline-table text; it replaces ``base``'s ports (and start parameters
    if it gives them), keeping its parameters. Raises ScenarioError naming MAP and the key."""
    import os
    import tomllib

    from ..errors import Problem
    from ..fmu import PlantSpec
    from ..scenario.load import parse_port_map

    is_file = not text.lstrip().startswith("{") and os.path.isfile(text)
    label = text if is_file else "--ports"
    try:
        source = Path(text).read_text(encoding="utf-8") if is_file else text
    except OSError as exc:
        raise ScenarioError([Problem(label, "<file>", None, f"cannot read the port map: {exc}")]) from exc
    try:
        raw = tomllib.loads(source if is_file or not source.lstrip().startswith("{") else f"ports = {source}")
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([Problem(label, "<syntax>", text if not is_file else None,
                                     f"not valid TOML ({exc}); give an inline table such as "
                                     '\'{ v_ref = "u_speed", x = "px" }\' or a file of role = "variable" '
                                     "lines")]) from exc
    table = raw["ports"] if isinstance(raw.get("ports"), dict) and len(raw) == 1 else \
        ({**raw["ports"], **{k: v for k, v in raw.items() if k != "ports"}} if isinstance(raw.get("ports"), dict)
         else raw)
    ports, start, problems = parse_port_map(table, label)
    if problems:
        raise ScenarioError(problems)
    robot = base.robot if base is not None else "(the --ports mapping)"
    return PlantSpec(robot=robot, fmu=fmu, ports=ports, parameters=dict(base.parameters) if base else {},
                     start=start if start is not None else (base.start if base is not None else None))
