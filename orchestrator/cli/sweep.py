"""``lvca sweep``: Monte-Carlo sweeps on Dask (orchestrator.sweep). Only ``lvca sweep`` itself
imports the sweep: ``full=False`` lists the command without its options, so ``lvca run`` does
not import dask."""
from __future__ import annotations

import argparse
import signal
import sys
import threading
from contextlib import contextmanager

from .commands import HELP
from .common import live_refusal



def add_parser(sub, full: bool = True) -> argparse.ArgumentParser:
    """Register ``sweep`` on an argparse subparsers object; ``func`` is :func:`cmd_sweep`."""
    if not full:
        return sub.add_parser("sweep", help=HELP["sweep"])
    from ..sweep import DEFAULT_RESULTS, SweepConfig
    from ..sweep.randomize import DRAWN_OPERATOR_TYPES

    p = sub.add_parser(
        "sweep", help=HELP["sweep"],
        description="Run random episodes once per method on a Dask cluster: random square arenas of "
                    "Unicycles, or with --scenario the robots of your scenario (their FMUs, ports, "
                    "parameters, operators and filter) with what the --config's [randomize] table "
                    "declares drawn per episode. Each result is appended to a JSON Lines file as it "
                    "finishes (rerunning the command resumes); the aggregate table per method is "
                    "printed and written beside it as .md and .csv. See docs/sweep.md.")
    p.add_argument("--scenario", help="sweep this scenario's robots instead of random arenas")
    p.add_argument("--episodes", type=int, help=f"number of episodes (default {SweepConfig.episodes})")
    p.add_argument("--methods", help="comma-separated methods (default lvca,orca,none)")
    p.add_argument("--robots", type=int, help=f"robots per arena episode (default {SweepConfig.robots})")
    p.add_argument("--arena", type=float, help=f"side of the square arena in m (default {SweepConfig.arena})")
    p.add_argument("--t-end", type=float, help=f"simulated time per run in s (default {SweepConfig.t_end}, "
                                               "or the scenario's)")
    p.add_argument("--seed", type=int, help=f"master seed (default {SweepConfig.seed})")
    p.add_argument("--step-timeout", type=float, metavar="S",
                   help="s an FMU call may take before its run is recorded as hung and the sweep goes on "
                        "(default: the scenario's step_timeout, 10 s for an arena)")
    p.add_argument("--operator", choices=DRAWN_OPERATOR_TYPES,
                   help="give every robot of every episode this operator, seeded per episode and robot "
                        "(adversarial: drives at the nearest robot or obstacle to find contacts; "
                        "docs/operators.md); the same as [randomize] operator_type in --config")
    p.add_argument("--config", help="sweep config TOML (keys of SweepConfig, [operator] ranges, [randomize], "
                                    "the arena's plant fmu and its [parameters]); flags override it")
    p.add_argument("--results", default=str(DEFAULT_RESULTS),
                   help=f"JSON Lines results file, resumed if it exists (default {DEFAULT_RESULTS}); "
                        "the tables go beside it")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=int, default=2, help="worker processes of the local cluster (default 2)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--print-episode", type=int, metavar="I",
                   help="print the scenario of episode I with the first of --methods (TOML, for lvca run) "
                        "and exit; nothing runs")
    p.set_defaults(func=cmd_sweep)
    return p


def cmd_sweep(args) -> int:
    """``lvca sweep``. Exit status: 0 when every task is in the file, 1 if some failed
    (rerun to retry them), 2 for an invalid config or a mismatched results file, 130 after Ctrl-C."""
    from ..sweep import (ResultsLocked, ResultsMismatch, SchedulerError, SweepConfigError, SweepProgress,
                         aggregate, format_table, load_config, read_results, run_sweep)

    try:
        config = load_config(args.config, episodes=args.episodes, methods=args.methods, robots=args.robots,
                             arena=args.arena, t_end=args.t_end, seed=args.seed, scenario=args.scenario,
                             step_timeout=args.step_timeout, operator_type=args.operator)
    except SweepConfigError as exc:
        print(f"lvca sweep: {exc}", file=sys.stderr)
        return 2
    if args.scenario and (refusal := live_refusal(args.scenario, "sweep")):
        print(refusal, file=sys.stderr)
        return 2
    if args.print_episode is not None:
        return _print_episode(config, args.print_episode)
    if args.workers < 1:
        print(f"lvca sweep: --workers = {args.workers}: give at least 1", file=sys.stderr)
        return 2
    wanted = config.episodes * len(config.methods)
    try:
        head, records = read_results(args.results)
    except ResultsMismatch as exc:
        print(f"lvca sweep: {exc}", file=sys.stderr)
        return 2
    done = {(r["episode"], r["method"]) for r in records}
    already = sum((i, m) in done for i in range(config.episodes) for m in config.methods)
    progress = None if args.quiet else SweepProgress(wanted, already)
    try:
        with _ctrl_c_raises():
            outcome = run_sweep(config, args.results, scheduler=args.scheduler, workers=args.workers,
                                progress=progress)
    except (SweepConfigError, ResultsMismatch, ResultsLocked) as exc:
        print(f"lvca sweep: {exc}", file=sys.stderr)
        return 2
    except SchedulerError as exc:
        print(f"lvca sweep: {exc}", file=sys.stderr)
        return 2 if exc.malformed else 1
    except OSError as exc:  # the local cluster could not start
        print(f"lvca sweep: cannot run on {args.scheduler or 'a local cluster'}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # Ctrl-C while the cluster closed: the file (and its tables) are intact
        print(f"\nlvca sweep: interrupted; {args.results} keeps every finished task; "
              "rerun the same command to resume", file=sys.stderr)
        args.exit_at_once = True
        return 130
    finally:
        if progress is not None:
            progress.close()
    have = len(outcome.records)
    print(f"{have} of {outcome.total} tasks in {outcome.path} ({outcome.ran} run now, "
          f"{outcome.skipped} from before)", file=sys.stderr)
    for i, m, message in outcome.failed:
        print(f"lvca sweep: episode {i} / {m}: the worker failed: {message}", file=sys.stderr)
    for i, m, message in outcome.errored:
        print(f"lvca sweep: episode {i} / {m}: the run failed (recorded, in the errors column): {message}",
              file=sys.stderr)
    for i, m, message in outcome.hung:
        print(f"lvca sweep: episode {i} / {m}: hung (recorded, in the hung column): {message}", file=sys.stderr)
    if outcome.records:
        print(format_table(aggregate(outcome.records)))
    if outcome.tables:
        print(f"tables: {outcome.tables[0]}, {outcome.tables[1]}", file=sys.stderr)
    if outcome.table_error:
        print(f"lvca sweep: warning: {outcome.table_error}", file=sys.stderr)
    if outcome.interrupted:
        print(f"lvca sweep: interrupted; {have} of {outcome.total} tasks kept in {outcome.path}; "
              "rerun the same command to resume", file=sys.stderr)
        # the file, its tables and the cluster are closed: the process may end without the
        # interpreter's teardown, which with dask imported takes a second or more on a busy machine
        args.exit_at_once = True
        return 130
    if outcome.failed:
        print(f"lvca sweep: {len(outcome.failed)} task(s) failed and were not written; rerun to retry them",
              file=sys.stderr)
        return 1
    return 0


@contextmanager
def _ctrl_c_raises():
    """Meanwhile SIGINT raises KeyboardInterrupt in the main thread, which stops the sweep, also in
    a process that inherited SIGINT ignored (one a shell starts in the background: a CI job, a
    test runner), where Python would leave it ignored. Elsewhere than the main thread: nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def main(argv: list[str] | None = None) -> int:
    """``python -m orchestrator.sweep ...``, the same as ``lvca sweep ...``."""
    parser = argparse.ArgumentParser(prog="lvca")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["sweep", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


def _print_episode(config, index: int) -> int:
    """``--print-episode I``: the TOML of episode ``index`` run with the first method, on stdout."""
    from ..sweep import SweepConfigError, episode_scenario, make_episode

    if index < 0:
        print(f"lvca sweep: --print-episode = {index}: give an episode number >= 0", file=sys.stderr)
        return 2
    try:
        anchor, text = episode_scenario(config, make_episode(config, index), config.methods[0])
    except SweepConfigError as exc:
        print(f"lvca sweep: {exc}", file=sys.stderr)
        return 2
    if config.fleet is not None:
        text = f"# relative paths in it are relative to {anchor.parent}: save it there to run it\n" + text
    sys.stdout.write(text)
    return 0
