"""``lvca new``: a starting scenario (corners, circle, grid, random) written as commented TOML."""
from __future__ import annotations

import os
import shlex
import sys
from pathlib import Path

from ..scenario.layouts import (DEFAULT_FMU, DEFAULT_SIZE, LAYOUTS, OPERATORS, SIZE_OPTION, LayoutError,
                                min_separation, nearest, place, scenario_text)
from ..scenario.keys import NAME_PATTERN, ROBOT_KEYS
from .commands import HELP

_SIZE_DEST = {"--radius": "radius", "--spacing": "spacing", "--arena": "arena"}


def add_parser(sub) -> None:
    new = sub.add_parser("new", help=HELP["new"],
                         description="Write a commented scenario TOML that loads and runs, with the shared "
                                     "robot keys in [defaults]. Starts are at least 2 * safety_radius + 0.2 m "
                                     "apart; a request that cannot be met is refused, saying what to change.")
    new.add_argument("layout", choices=LAYOUTS,
                     help="corners: 1-4 robots on a square's corners (--arena, default "
                          f"{DEFAULT_SIZE['corners']:g} m, the paper's); circle: on a circle (--radius, default "
                          f"{DEFAULT_SIZE['circle']:g} m); grid: on a grid (--spacing, default "
                          f"{DEFAULT_SIZE['grid']:g} m); random: in a square (--arena, default "
                          f"{DEFAULT_SIZE['random']:g} m, --seed)")
    new.add_argument("--robots", type=int, default=4, metavar="N", help="number of robots (default 4)")
    new.add_argument("--radius", type=float, metavar="M", help="circle: radius in m")
    new.add_argument("--spacing", type=float, metavar="M", help="grid: distance between neighbours in m")
    new.add_argument("--arena", type=float, metavar="M", help="corners, random: side of the square in m")
    new.add_argument("--seed", type=int, default=1, help="random: seed of the placement (default 1)")
    new.add_argument("--safety-radius", type=float, default=ROBOT_KEYS["safety_radius"].default, metavar="M",
                     help=f"m, every robot's safety radius (default {ROBOT_KEYS['safety_radius'].default:g})")
    new.add_argument("--fmu", default=DEFAULT_FMU,
                     help=f"the plant FMU of every robot (default {DEFAULT_FMU}); a path is written relative "
                          "to the output file")
    new.add_argument("--operator", choices=OPERATORS, default="human",
                     help="human: the human-operator model heading for the goal (default); scripted: ramps "
                          "straight at the goal, deterministic")
    new.add_argument("--name", help="the scenario's name (default: the output file's stem, else LAYOUTN)")
    new.add_argument("-o", "--output", metavar="FILE", help="the file to write (default: standard output)")
    new.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    new.set_defaults(func=cmd_new)


def _fail(message: str) -> int:
    print(f"lvca new: {message}", file=sys.stderr)
    return 2


def cmd_new(args) -> int:
    """``lvca new LAYOUT ...``: exit 2 for a request that cannot be met or a file that exists."""
    wanted = SIZE_OPTION[args.layout]
    for option, dest in _SIZE_DEST.items():
        if getattr(args, dest) is not None and option != wanted:
            return _fail(f"{option} is not an option of the {args.layout} layout; it takes {wanted} (m)")
    size = getattr(args, _SIZE_DEST[wanted])
    out = Path(args.output) if args.output else None
    if out is not None and out.exists() and not args.force:
        return _fail(f"{out} exists; give --force to overwrite it, or another -o FILE")
    fmu = args.fmu
    if out is not None and not fmu.startswith("{fmus}"):
        fmu = Path(os.path.relpath(Path(fmu).resolve(), out.resolve().parent)).as_posix()
    name = args.name
    if name is None:
        stem = out.stem if out is not None else ""
        name = stem if NAME_PATTERN.fullmatch(stem) else f"{args.layout}{args.robots}"
    command = ["lvca", "new", args.layout, "--robots", str(args.robots)]
    command += [wanted, f"{size if size is not None else DEFAULT_SIZE[args.layout]:g}"]
    command += ["--seed", str(args.seed)] if args.layout == "random" else []
    command += ["--operator", args.operator]
    command += ["--fmu", args.fmu] if args.fmu != DEFAULT_FMU else []
    plant, unread = _read_plant(args.fmu)
    try:
        placements = place(args.layout, args.robots, size, safety_radius=args.safety_radius, seed=args.seed)
        text = scenario_text(args.layout, placements, name=name, command=shlex.join(command), fmu=fmu,
                             operator=args.operator, safety_radius=args.safety_radius, plant=plant)
    except LayoutError as exc:
        return _fail(str(exc))
    if unread:
        print(f"lvca new: warning: {unread}; the scenario names our plants' variables and x0, y0, theta0",
              file=sys.stderr)
    todo = _to_fill_in(plant)
    if out is None:
        sys.stdout.write(text)
        if todo:
            print(f"lvca new: {todo}", file=sys.stderr)
        return 0
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        return _fail(f"cannot write {out}: {exc.strerror or exc}")
    gap = nearest(placements)
    spread = f", nearest starts {gap:.3g} m apart (>= {min_separation(args.safety_radius):g} m)" \
        if len(placements) > 1 else ""
    then = (f"{todo}, then run it with" if todo else "run it with")
    print(f"wrote {out}: {len(placements)} robots, {args.layout} layout{spread}; "
          f"{then}: lvca run {shlex.quote(str(out))}", file=sys.stderr)
    return 0


def _read_plant(fmu: str):
    """(what ``lvca new`` proposes for the plant FMU ``fmu`` as given on the command line, why it
    could not be read); (None, None) for the project's Unicycle, whose names are the defaults."""
    from ..fmu import read_description
    from ..fmu.onboard import propose
    from ..scenario.fmus import resolve_fmu

    if fmu == DEFAULT_FMU:
        return None, None
    md, problems = read_description(resolve_fmu(fmu, Path.cwd()))
    if md is None:
        return None, problems[0] if problems else f"cannot read {fmu}"
    return propose(md), None


def _to_fill_in(plant) -> str:
    """What the user must fill in (the ``# FILL IN`` comments), '' if nothing."""
    if plant is None:
        return ""
    what = [f"ports.{role}" for role in plant.missing] + (["start_parameters"] if plant.start is None else [])
    return f"fill in {', '.join(what)} (the '# FILL IN' comments say what fits)" if what else ""
