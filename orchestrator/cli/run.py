"""``lvca run`` and ``lvca summarize``: a scenario into a run folder, and a killed run's summary rebuilt."""
from __future__ import annotations

import faulthandler
import os
import sys
from pathlib import Path

from ..errors import ScenarioError
from ..master import Interrupted
from ..summary import contact_report, obstacle_report
from .commands import HELP
from .common import DEFAULT_SCENARIO, live_refusal


def add_parser(sub) -> None:
    run = sub.add_parser("run", help=HELP["run"])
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
    run.add_argument("--fmu-dir", metavar="DIR",
                     help="folder of the project's own FMUs ({fmus} in a scenario; default: "
                          "`python -m models.build --where`); the same as LVCA_FMU_DIR=DIR")
    run.add_argument("--step-timeout", type=float, metavar="S",
                     help="s an FMU call may take before the FMU counts as hung (default 10)")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    run.set_defaults(func=cmd_run)
    summ = sub.add_parser("summarize", help=HELP["summarize"])
    summ.add_argument("dir", help="run folder")
    summ.set_defaults(func=cmd_summarize)


def cmd_run(args) -> int:
    from ..errors import FMUError, OutputError
    from ..output.folder import FolderRefused
    from ..run import run_to_folder
    from ..load import load_scenario

    if args.fmu_dir:  # through the environment, so isolated plants' workers see it too
        os.environ["LVCA_FMU_DIR"] = str(Path(args.fmu_dir).expanduser().resolve())
    path = Path(args.scenario)
    try:
        scenario = load_scenario(path, h=args.step, t_end=args.t_end, output_interval=args.output_interval,
                                 output_format=args.format, step_timeout=args.step_timeout,
                                 isolation="process" if args.isolate else None)
    except ScenarioError as exc:
        print(f"lvca run: {exc}", file=sys.stderr)
        return 2
    if refusal := live_refusal(scenario, "run"):
        print(refusal, file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("runs") / scenario.name
    print(f"running {scenario.name!r}: {len(scenario.robots)} robots, h = {scenario.h} s, "
          f"t_end = {scenario.t_end} s, filter {scenario.filter.method}"
          f"{f' ({scenario.filter.variant} variant)' if scenario.filter.method == 'lvca' else ''}"
          f"{', plants isolated in worker processes' if scenario.isolation == 'process' else ''}", file=sys.stderr)
    faulthandler.enable()  # an in-process FMU that crashes at least leaves a stack on stderr
    if args.quiet:
        progress = None
    else:
        from .common import Progress

        progress = Progress(scenario.h)
    try:
        result, summary = run_to_folder(scenario, out, progress=progress, guard=True)
    except (FolderRefused, ScenarioError) as exc:
        print(f"lvca run: {exc}", file=sys.stderr)
        return 2
    except (OutputError, FMUError) as exc:  # FMUError here: the braking could not be measured, before the run
        print(f"lvca run: {exc}", file=sys.stderr)
        return 1
    finally:
        if progress is not None:
            progress.close()  # ends the bar's line, so what follows starts on its own
    if result.error is not None:
        return stopped("lvca run", result.error, summary, out)
    print(_report(summary, out))
    return 0


def stopped(prog: str, error: BaseException, summary: dict, out: Path) -> int:
    """Say why a run stopped and what it wrote; its exit status (130 Ctrl-C, 128 + signal, else 1)."""
    from ..errors import Terminated

    print(f"{prog}: the run stopped ({summary['status']}): {error}", file=sys.stderr)
    print(f"{prog}: {summary['rows_written']} rows written to {out}/", file=sys.stderr)
    if isinstance(error, Interrupted):
        return 130
    if isinstance(error, Terminated):
        return 128 + error.signum
    return 1


def cmd_summarize(args) -> int:
    from ..output.summarize import rebuild_summary

    try:
        summary, note = rebuild_summary(Path(args.dir))
    except (OSError, ValueError, ScenarioError) as exc:
        print(f"lvca summarize: {exc}", file=sys.stderr)
        return 2
    print(note)
    print(_report(summary, Path(args.dir)))
    return 0


#: robots reported one line each at most; a larger fleet is summed up
ROBOT_LINES = 12


def _report(s: dict, out: Path) -> str:
    signals = "signals.parquet/" if s.get("output_format") == "parquet" else "signals.csv"
    lines = [f"wrote {out}/{signals} ({s['rows_written']} rows), summary.json, "
             "scenario.toml, commands/, replay.toml"]
    if not s.get("rows_computed"):
        lines.append("no row recorded: no figure to report")
        return "\n".join(lines)
    lines += obstacle_report(s)
    if s.get("min_distance") is None:
        lines.append("no robot pair to report")
    else:
        lines.append(f"minimum centre distance {s['min_distance']:.3f} m; "
                     f"footprint overlaps: {s['footprint_overlaps']['count']}")
        lines += contact_report(s)
    # the end of the rows: t_end, or where a killed run's rows stop (lvca summarize)
    end = "t_end" if s.get("completed", True) else f"the last row at {(s['rows_computed'] - 1) * s['h']:.2f} s"
    robot_lines = []
    for name, r in s["robots"].items():
        parts = []
        if "final_distance_to_goal" in r:
            ct, left = r["completion_time"], r["final_distance_to_goal"]
            if ct is not None:
                parts.append(f"final distance to goal {left:.3f} m, reached at {ct:.2f} s")
            elif r.get("stalled"):  # the stall says why
                parts.append(f"final distance to goal {left:.3f} m")
            else:
                parts.append(f"not reached by {end} ({'–' if left is None else f'{left:.2g}'} m to go)")
        if r.get("stalled"):
            parts.append(_stall_text(r["stall"]))
        if parts:
            robot_lines.append(f"  {name}: " + ", ".join(parts))
    if len(robot_lines) > ROBOT_LINES:  # a fleet: the count, and the first robots as a sample
        goals = [r for r in s["robots"].values() if "final_distance_to_goal" in r]
        reached = sum(r["completion_time"] is not None for r in goals)
        lines.append(f"goals reached by {end}: {reached} of {len(goals)} robots")
        robot_lines[ROBOT_LINES:] = [f"  ... and {len(robot_lines) - ROBOT_LINES} more robots "
                                     f"(summary.json has every robot)"]
    lines += robot_lines
    if s.get("stalled_robots"):
        limit = s.get("stall_time")
        names = s["stalled_robots"]
        more = f" and {len(names) - ROBOT_LINES} more" if len(names) > ROBOT_LINES else ""
        lines.append(f"stalled (commanded but held still for more than {limit:g} s): "
                     f"{', '.join(names[:ROBOT_LINES])}{more}")
    lines += _transparency_report(s)
    if s.get("wall_time") is not None and s.get("real_time_factor") is not None:
        waited = (s.get("live") or {}).get("waited")
        lobby = "" if not waited else f" ({waited:.2f} s of it waiting for the stations)"
        lines.append(f"wall time {s['wall_time']:.2f} s{lobby}, {s['real_time_factor']:.1f}x real time")
    return "\n".join(lines)


def _transparency_report(s: dict) -> list[str]:
    """The filter's own change of the command, then the change end to end (docs/delays.md,
    "Transparency"); a figure the run has not got is "–"."""
    def fig(x, digits: str) -> str:
        return "–" if x is None else format(x, digits)

    own = s.get("filter_transparency") or {}
    delay = own.get("end_to_end_delay")
    return [f"filter (against the command it received): "
            f"max |ω_filter − ω_in| = {fig(s.get('max_abs_omega_filter_minus_omega_in'), '.3g')} rad/s, "
            f"mean |v_in − v_filter| = {fig(own.get('v_mean'), '.4f')} m/s",
            f"end to end{f' (with {delay})' if delay else ''}: "
            f"max |ω_new − ω_ref| = {fig(s.get('max_abs_omega_new_minus_omega_ref'), '.3g')} rad/s, "
            f"mean |v_ref − v_new| = {fig(s.get('mean_abs_v_ref_minus_v_new'), '.4f')} m/s"]


def _stall_text(stall: dict) -> str:
    behind = f" behind {stall['binding']}" if stall.get("binding") else ""
    return f"stalled at {stall['start']:.2f} s{behind} (for {stall['duration']:.1f} s)"
