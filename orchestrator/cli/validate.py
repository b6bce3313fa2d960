"""``lvca validate``: every check of a scenario a run makes before its first step, without running it.

It loads the scenario as ``lvca run`` does (every key, value, name, path and FMU mapping),
then loads each robot's plant FMU as a run would: instantiate it, set the robot's
parameters, initialise it at t = 0 with the scenario's step and read its outputs once, in
one child process for all of them (``lvca fmu validate``'s load check; an FMU allowing one
instance per process in one of its own), so that a crashing FMU is reported rather than
ending the command; and it prints the port mappings' warnings a run prints. It writes nothing: no run folder, and the
project's own FMUs are not built when missing.

Exit status: 0 when a run would start (one line on stdout: robots, FMUs, h, t_end), 2 for a
problem of the scenario (each on stderr, naming the file, the key and the value), 1 for an FMU
that fails to load (each problem on stderr, as ``lvca fmu validate``).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from ..errors import ScenarioError
from .commands import HELP
from .common import DEFAULT_SCENARIO

#: load checks done in this process: (file, size, mtime, robot's spec, h) -> problems; an
#: in-process caller (a test looping over scenarios) loads each FMU configuration once
_LOADED: dict[tuple, list[str]] = {}
_LOADED_MAX = 1024


def add_parser(sub) -> None:
    p = sub.add_parser("validate", help=HELP["validate"],
                       description="Check a scenario as `lvca run` would before its first step, and load "
                                   "each robot's plant FMU (instantiate, set its parameters, initialise), "
                                   "without running it or writing anything. Exit 0: a run would start; "
                                   "2: a problem of the scenario; 1: an FMU that fails to load.")
    p.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO),
                   help="scenario TOML file (default: the paper's four robots)")
    p.add_argument("--no-load", action="store_true",
                   help="check the FMUs' model descriptions and port mappings only, without loading their "
                        "binaries")
    p.add_argument("--fmu-dir", metavar="DIR",
                   help="folder of the project's own FMUs ({fmus} in a scenario), as for `lvca run`")
    p.set_defaults(func=cmd_validate)


def cmd_validate(args) -> int:
    from ..load import load_scenario

    if args.fmu_dir:
        os.environ["LVCA_FMU_DIR"] = str(Path(args.fmu_dir).expanduser().resolve())
    path = Path(args.scenario)
    try:
        scenario = load_scenario(path, build_fmus=False)
    except ScenarioError as exc:
        print(f"lvca validate: {exc}", file=sys.stderr)
        return 2
    for text in warnings(scenario):
        print(f"lvca validate: warning: {text}", file=sys.stderr)
    problems = [] if args.no_load else load_problems(scenario)
    if problems:
        for problem in problems:
            print(f"lvca validate: {problem}", file=sys.stderr)
        print(f"lvca validate: {path}: {len(problems)} FMU problem(s); a run would stop before its first step",
              file=sys.stderr)
        return 1
    print(summary_line(path, scenario, loaded=not args.no_load))
    return 0


def warnings(scenario) -> list[str]:
    """What the port mappings assume without being told (a variable without a unit taken as SI...),
    once per FMU and mapping, as a run warns."""
    from ..fmu import mapping_warnings, read_description

    shared: dict[tuple, list] = {}
    for robot in scenario.robots:
        spec = robot.plant
        key = (os.fspath(spec.fmu), tuple(sorted((r, p.variable, p.scale) for r, p in spec.ports.items())))
        shared.setdefault(key, [spec, []])[1].append(robot.name)
    return [w for spec, names in shared.values() for w in mapping_warnings(spec, read_description(spec.fmu)[0], names)]


def load_problems(scenario) -> list[str]:
    """The problems of loading every robot's plant FMU as a run would (see :func:`orchestrator.fmu.
    validate.load_check_isolated_many`), robots of one FMU configuration loaded once, and an FMU
    that allows one instance per process alone in its child, as a run gives it a worker of its own."""
    from ..fmu import once_per_process, read_description
    from ..fmu.validate import load_check_isolated_many

    keys = {}
    for robot in scenario.robots:
        spec = robot.plant
        stat = os.stat(spec.fmu)
        keys[robot.name] = (os.fspath(spec.fmu), stat.st_size, stat.st_mtime_ns, scenario.h,
                            tuple(sorted(spec.parameters.items())),
                            tuple(sorted((r, p.variable, p.scale) for r, p in spec.ports.items())))
    todo = {}
    for robot in scenario.robots:
        if keys[robot.name] not in _LOADED:
            todo.setdefault(keys[robot.name], robot.plant)
    if todo:
        if len(_LOADED) + len(todo) > _LOADED_MAX:
            _LOADED.clear()
        alone = {k for k, spec in todo.items() if once_per_process(read_description(spec.fmu)[0])}
        groups = [[k for k in todo if k not in alone]] + [[k] for k in alone]
        for group in filter(None, groups):
            _LOADED.update(zip(group, load_check_isolated_many([todo[k] for k in group], h=scenario.h)))
    seen = set()
    problems = []
    for robot in scenario.robots:
        key = keys[robot.name]
        if key in seen:
            continue
        seen.add(key)
        problems += _LOADED[key]
    return problems


def summary_line(path: Path, scenario, loaded: bool = True) -> str:
    """``<file>: OK: 4 robots (robot1, ...), 1 FMU loaded (2.0/Unicycle.fmu), h = 0.01 s, t_end = 40.0 s (4000 steps), ...``"""
    from ..operators import live_robots

    names = scenario.robot_names
    fmus = list(dict.fromkeys(Path(r.plant.fmu) for r in scenario.robots))
    shown = ", ".join(f"{f.parent.name}/{f.name}" for f in fmus)
    parts = [f"{len(names)} robot{'s' * (len(names) != 1)} ({', '.join(names)})",
             f"{len(fmus)} FMU{'s' * (len(fmus) != 1)} {'loaded' if loaded else 'described, not loaded'} ({shown})",
             f"h = {scenario.h!r} s", f"t_end = {scenario.t_end!r} s ({scenario.n_steps} steps)",
             f"filter {scenario.filter.method}"]
    if len(scenario.world):
        parts.append(f"{len(scenario.world)} obstacle{'s' * (len(scenario.world) != 1)}")
    if live := live_robots(scenario):
        parts.append(f"live operators for {', '.join(live)} (run it with `lvca live`)")
    return f"{path}: OK: " + ", ".join(parts)
