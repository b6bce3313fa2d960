"""The ``lvca`` command line: one module per command, each with ``add_parser(sub)``.

``lvca run [SCENARIO]`` runs a scenario (the paper's four robots by default)
into a run folder; ``lvca plot DIR`` draws its figures; ``lvca COMMAND -h``
gives a command's options. Exit status: 0 on success, 1 if a run stopped on an
error (the folder still holds what was computed), 2 for invalid input, 130
after Ctrl-C, 143 after SIGTERM, 129 after SIGHUP.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys

from . import analyze, compare, export, fmu, live, new, plot, regress, run, study, sweep, validate, view
from .common import DEFAULT_SCENARIO, PROJECT, Progress

#: exit statuses after Ctrl-C, SIGTERM and SIGHUP
STOPPED = (130, 143, 129)

__all__ = ["DEFAULT_SCENARIO", "PROJECT", "Progress", "build_parser", "main"]

#: in the order of ``lvca -h``
COMMANDS = (new, validate, run, live, study, view, plot, compare, analyze, sweep, regress, fmu, export)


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
    for command in COMMANDS:
        if command is globals()["sweep"]:
            command.add_parser(sub, full=sweep)
        else:
            command.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``lvca`` with ``argv`` (default: the process's arguments); return the exit status."""
    program = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["analyze"]:  # its own parser, so that its --help and flags pass through
        return analyze.main(argv[1:])
    if argv[:1] == ["study"]:  # its own parser too: `lvca study PROTOCOL` and `lvca study report DIR`
        return study.main(argv[1:])
    parser = build_parser(sweep=argv[:1] == ["sweep"])
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    try:
        code = args.func(args)
    except KeyboardInterrupt:
        if not program:
            raise
        # a Ctrl-C that no command turned into a stop (loading the scenario, measuring a plant)
        print(f"lvca {args.command}: interrupted (Ctrl-C)", file=sys.stderr)
        code = 130
    if program and code in STOPPED:
        # the process is on its way out with its folder complete: a repeated Ctrl-C must not
        # turn the exit status into a traceback (an in-process caller keeps its handlers)
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(s, signal.SIG_IGN)
        if getattr(args, "exit_at_once", False):  # the command wrote and said everything (lvca sweep)
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(code)
    return code
