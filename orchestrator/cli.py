"""The ``lvca`` command line.

``lvca run [SCENARIO] [--out DIR] [--step H] [--t-end T]`` runs a scenario (the
paper's four robots by default) and writes a run folder; ``lvca plot DIR``
draws its figures. Exit status: 0 on success, 1 if the run stopped on an error
(the folder still holds what was computed), 2 for an invalid scenario, 130
after Ctrl-C.
"""
from __future__ import annotations

import argparse
import faulthandler
import sys
import time
from pathlib import Path

from .errors import Problem, ScenarioError
from .master import Interrupted
from .progress import ProgressBar

PROJECT = Path(__file__).resolve().parent.parent
DEFAULT_SCENARIO = PROJECT / "scenarios" / "paper_four_robots.toml"
#: the help line of ``lvca sweep`` (orchestrator.sweep.add_parser gives the same)
SWEEP_HELP = "Monte-Carlo sweep of random episodes per method on Dask, resumable"


class Progress:
    """Progress of a run on stderr: simulated time, percentage, real-time factor."""

    def __init__(self, h: float, stream=None):
        self.h = h
        self.bar = ProgressBar(stream)
        self.t0 = time.perf_counter()

    def __call__(self, k: int, n: int) -> None:
        wall = time.perf_counter() - self.t0
        rtf = k * self.h / wall if wall > 0 else float("inf")
        frac = k / n if n else 1.0
        self.bar.show(frac, f"t = {k * self.h:7.2f} / {n * self.h:.2f} s  {100 * frac:5.1f} %  "
                            f"{rtf:6.1f}x real time")


def cmd_run(args) -> int:
    from .errors import OutputError, Terminated
    from .output.folder import FolderRefused
    from .run import run_to_folder
    from .scenario import load_scenario

    path = Path(args.scenario)
    try:
        scenario = load_scenario(path, h=args.step, t_end=args.t_end, output_interval=args.output_interval,
                                 output_format=args.format, step_timeout=args.step_timeout,
                                 isolation="process" if args.isolate else None)
    except ScenarioError as exc:
        print(f"lvca run: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("runs") / scenario.name
    print(f"running {scenario.name!r}: {len(scenario.robots)} robots, h = {scenario.h} s, "
          f"t_end = {scenario.t_end} s, filter {scenario.filter.method}"
          f"{', plants isolated in worker processes' if scenario.isolation == 'process' else ''}", file=sys.stderr)
    faulthandler.enable()  # an in-process FMU that crashes at least leaves a stack on stderr
    try:
        result, summary = run_to_folder(scenario, out, progress=None if args.quiet else Progress(scenario.h),
                                        guard=True)
    except FolderRefused as exc:
        print(f"lvca run: {exc}", file=sys.stderr)
        return 2
    except OutputError as exc:
        print(f"lvca run: {exc}", file=sys.stderr)
        return 1
    if result.error is not None:
        print(f"\nlvca run: the run stopped ({summary['status']}): {result.error}", file=sys.stderr)
        print(f"lvca run: {summary['rows_written']} rows written to {out}/", file=sys.stderr)
        if isinstance(result.error, Interrupted):
            return 130
        if isinstance(result.error, Terminated):
            return 128 + result.error.signum
        return 1
    print(_report(summary, out))
    return 0


def cmd_summarize(args) -> int:
    from .output.summarize import rebuild_summary

    try:
        summary, note = rebuild_summary(Path(args.dir))
    except (OSError, ValueError, ScenarioError) as exc:
        print(f"lvca summarize: {exc}", file=sys.stderr)
        return 2
    print(note)
    print(_report(summary, Path(args.dir)))
    return 0


def _report(s: dict, out: Path) -> str:
    signals = "signals.parquet/" if s.get("output_format") == "parquet" else "signals.csv"
    lines = [f"wrote {out}/{signals} ({s['rows_written']} rows), summary.json, "
             "scenario.toml, commands/, replay.toml"]
    if s.get("min_distance") is None:
        return "\n".join(lines + ["no robot pair to report"])
    lines.append(f"minimum centre distance {s['min_distance']:.3f} m; footprint overlaps: {s['footprint_overlaps']['count']}")
    for name, r in s["robots"].items():
        if "final_distance_to_goal" in r:
            ct = r["completion_time"]
            lines.append(f"  {name}: final distance to goal {r['final_distance_to_goal']:.3f} m, "
                         f"reached at {'never' if ct is None else f'{ct:.2f} s'}")
    lines.append(f"mean |v_ref - v_new| = {s['mean_abs_v_ref_minus_v_new']:.4f} m/s; "
                 f"max |omega_new - omega_ref| = {s['max_abs_omega_new_minus_omega_ref']:.3g} rad/s")
    if s.get("wall_time") is not None and s.get("real_time_factor") is not None:
        lines.append(f"wall time {s['wall_time']:.2f} s, {s['real_time_factor']:.1f}x real time")
    return "\n".join(lines)


def cmd_plot(args) -> int:
    from .plots import plot_run

    run_dir = Path(args.dir)
    if not any((run_dir / name).exists() for name in ("signals.csv", "signals.parquet")):
        print(f"lvca plot: {run_dir}/signals.csv (or signals.parquet) not found; give a folder written by "
              "`lvca run`", file=sys.stderr)
        return 2
    for path in plot_run(run_dir):
        print(f"wrote {path}")
    return 0


def _plant_spec(args):
    """The robot's plant spec and the scenario's step h (s) from --scenario/--robot,
    or None for the default mapping."""
    from .scenario import load_scenario

    if not args.scenario:
        return None
    scenario = load_scenario(args.scenario, check_fmus=False)
    names = scenario.robot_names
    if args.robot is None and len(names) == 1:
        return scenario.robots[0].plant, scenario.h
    for r in scenario.robots:
        if r.name == args.robot:
            return r.plant, scenario.h
    raise ScenarioError([Problem(str(args.scenario), "robots[].name", args.robot,
                                 f"no robot of this name; give --robot with one of {names}")])


def cmd_fmu(args) -> int:
    """``lvca fmu info`` and ``lvca fmu validate``: exit 1 for a file that is no FMU, or
    (validate) any problem, including those found by loading and initialising it."""
    from .fmu import describe_fmu, read_description, validate_plant_fmu

    try:
        spec = _plant_spec(args)
    except ScenarioError as exc:
        print(f"lvca fmu {args.fmu_command}: {exc}", file=sys.stderr)
        return 2
    h = 0.01
    if spec is not None:
        spec, h = spec
        spec.fmu = Path(args.fmu)
    if args.fmu_command == "info":
        md, problems = read_description(Path(args.fmu))
        if md is None:
            for p in problems:
                print(f"lvca fmu info: {p}", file=sys.stderr)
            return 1
        print(describe_fmu(Path(args.fmu), spec))
        return 0
    problems = validate_plant_fmu(Path(args.fmu), spec, h=h)
    for p in problems:
        print(p)
    print(f"{args.fmu}: {'OK' if not problems else f'{len(problems)} problem(s)'}")
    return 1 if problems else 0


def cmd_regress(args) -> int:
    from . import regress

    cases = args.cases or list(regress.CASES)
    unknown = [c for c in cases if c not in regress.CASES]
    if unknown:
        print(f"lvca regress: unknown case(s) {unknown}; the cases are {list(regress.CASES)}", file=sys.stderr)
        return 2
    failed = 0
    for case in cases:
        report = regress.update(case) if args.update else regress.check(case)
        if args.update:
            verb = "updated" if report.differences or report.notes != ["new reference"] else "created"
            print(f"{case}: {verb} {regress.REFERENCES.name}/{case}/")
            for d in report.differences:
                print(f"  changed: {d}")
            for n in report.notes:
                print(f"  note: {n}")
            if not report.differences and report.notes != ["new reference"]:
                print("  the results are unchanged within the tolerances")
        else:
            print(report)
            failed += not report.ok
    return 1 if failed else 0


def cmd_compare(args) -> int:
    """``lvca compare``: exit 2 for an invalid scenario, 1 when a run stopped (with the run's
    own message: robot, FMU, call, FMU log), 130 after Ctrl-C."""
    from .compare import METHODS, MethodRunError, compare_methods, format_table

    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        print(f"lvca compare: unknown method(s) {bad}; choose from {list(METHODS)}", file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        summaries = compare_methods(Path(args.scenario), out, methods,
                                    progress_factory=None if args.quiet else lambda m, sc: Progress(sc.h))
    except ScenarioError as exc:
        print(f"lvca compare: {exc}", file=sys.stderr)
        return 2
    except MethodRunError as exc:
        print(f"\nlvca compare: {exc}", file=sys.stderr)
        print(f"lvca compare: {exc.folder}/ holds what the {exc.method} run computed; "
              "no comparison was written", file=sys.stderr)
        return 130 if isinstance(exc.error, Interrupted) else 1
    except Exception as exc:  # anything else still gets a message, not a traceback
        print(f"lvca compare: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(format_table(summaries))
    print(f"wrote {out}/comparison.md, comparison.png and one run folder per method")
    return 0


def cmd_export(args) -> int:
    """``lvca export SCENARIO --ssp OUT.ssp``: exit 2 when the scenario cannot be exported."""
    from models.build import BuildError

    from .ssp import PARAMETER_SET, ExportError, export_ssp

    try:
        export = export_ssp(Path(args.scenario), Path(args.ssp), commands=args.commands,
                            fmi_version=args.fmi_version, h=args.step, t_end=args.t_end)
    except (ScenarioError, ExportError, BuildError) as exc:
        print(f"lvca export: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {export.path}: {len(export.robots)} robots, resources {', '.join(export.resources)}, "
          f"h = {export.h:g} s, t_end = {export.t_end:g} s; open loop (recorded commands), "
          f"v_new one step late; parameter set {PARAMETER_SET!r}")
    return 0


def build_parser(sweep: bool = True) -> argparse.ArgumentParser:
    """The ``lvca`` parser; with ``sweep=False`` the sweep's options are left out (a run need
    not import the sweep and what it imports), and ``lvca sweep`` is only listed."""
    parser = argparse.ArgumentParser(
        prog="lvca",
        description="Co-simulation of multi-operator, multi-robot teleoperation with collision avoidance "
                    "on the linear velocity only (LVCA), through FMI. `lvca run && lvca plot` runs the "
                    "paper's four-robot test; `lvca COMMAND -h` gives a command's options.",
        epilog="Exit status: 0 on success, 1 if a run stopped on an error (its folder still holds what "
               "was computed), 2 for invalid input, 130 after Ctrl-C, 143 after SIGTERM, 129 after SIGHUP.")
    sub = parser.add_subparsers(dest="command")
    run = sub.add_parser("run", help="run a scenario and write a run folder")
    run.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO),
                     help="scenario TOML file (default: the paper's four robots)")
    run.add_argument("--out", help="output folder (default: runs/<scenario name>)")
    run.add_argument("--step", type=float, help="communication step h in s (overrides the scenario)")
    run.add_argument("--t-end", type=float, help="end time in s (overrides the scenario)")
    run.add_argument("--output-interval", type=float, metavar="T",
                     help="record a row every T s, a whole number of steps (default: every step); "
                          "the simulation itself is unchanged")
    run.add_argument("--format", choices=("csv", "parquet"),
                     help="signals as CSV (default) or as a Parquet dataset folder (needs pyarrow)")
    run.add_argument("--isolate", action="store_true",
                     help="run each plant FMU in its own worker process, so a crashing FMU cannot take the run down")
    run.add_argument("--step-timeout", type=float, metavar="S",
                     help="s an FMU call may take before the FMU counts as hung (default 10)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)
    summ = sub.add_parser("summarize", help="rebuild a run folder's summary.json from the rows on disk "
                                            "(after a kill)")
    summ.add_argument("dir", help="run folder")
    summ.set_defaults(func=cmd_summarize)
    plot = sub.add_parser("plot", help="draw Figs. 9-11 of a run folder as PNG")
    plot.add_argument("dir", nargs="?", default="runs/paper_four_robots", help="run folder")
    plot.set_defaults(func=cmd_plot)
    cmp_ = sub.add_parser("compare", help="run a scenario once per avoidance method and compare them")
    cmp_.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO), help="scenario (default: the paper's)")
    cmp_.add_argument("--methods", default="lvca,orca,none", help="comma-separated: lvca, orca, none")
    cmp_.add_argument("--out", default="runs/compare", help="output folder (default runs/compare)")
    cmp_.add_argument("--quiet", action="store_true", help="no progress bar")
    cmp_.set_defaults(func=cmd_compare)
    # parsed by analysis.cli (see main); listed here for the help text
    sub.add_parser("analyze", help="python-control analysis of the plant's velocity loops: "
                   "lvca analyze [SCENARIO | --fmu FMU] [--robot NAME] [--out DIR]")
    if sweep:
        from .sweep import add_parser as add_sweep_parser

        add_sweep_parser(sub)
    else:  # listed for the help text; orchestrator.sweep is imported only for `lvca sweep`
        sub.add_parser("sweep", help=SWEEP_HELP)
    reg = sub.add_parser("regress", help="compare runs with their fixed-step references, or regenerate them")
    reg.add_argument("cases", nargs="*", help="cases (default: all)")
    reg.add_argument("--update", action="store_true", help="deliberately regenerate the references")
    reg.set_defaults(func=cmd_regress)
    fmu = sub.add_parser("fmu", help="inspect or validate a plant FMU")
    fmu_sub = fmu.add_subparsers(dest="fmu_command", required=True)
    for name, text in (("info", "variables, capabilities and the port mapping check"),
                       ("validate", "fmpy's validation, our plant checks, and a load check: instantiate, "
                                    "set the robot's parameters, initialise")):
        p = fmu_sub.add_parser(name, help=text)
        p.add_argument("fmu", help="the FMU file")
        p.add_argument("--scenario", help="check the mapping of a robot of this scenario")
        p.add_argument("--robot", help="the robot's name (needed when the scenario has several)")
        p.set_defaults(func=cmd_fmu)
    exp = sub.add_parser("export", help="write a scenario as an SSP 1.0 package for other FMI tools "
                                        "(plants, the LVCA FMU, the recorded commands; open loop)")
    exp.add_argument("scenario", help="scenario TOML file")
    exp.add_argument("--ssp", required=True, metavar="OUT.ssp", help="the package to write")
    exp.add_argument("--commands", metavar="RUN_DIR",
                     help="run folder whose commands/<robot>.csv the package replays "
                          "(needed unless every operator is recorded)")
    exp.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                     help="FMI version of the LVCA and command FMUs (default 2; libcosim loads 2 only)")
    exp.add_argument("--step", type=float, help="communication step h in s (overrides the scenario)")
    exp.add_argument("--t-end", type=float, help="end time in s (overrides the scenario)")
    exp.set_defaults(func=cmd_export)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["analyze"]:  # its own parser, so that its --help and flags pass through
        from analysis.cli import main as analyze

        return analyze(argv[1:])
    parser = build_parser(sweep=argv[:1] == ["sweep"])
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
