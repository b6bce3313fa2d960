"""The ``lvca`` command line: one module per command, each with ``add_parser(sub)``; their help
lines are in :mod:`.commands`, so that ``lvca COMMAND`` imports that command's module only.

``lvca run [SCENARIO]`` runs a scenario (the paper's four robots by default)
into a run folder; ``lvca plot DIR`` draws its figures; ``lvca COMMAND -h``
gives a command's options. Exit status: 0 on success, 1 if a run stopped on an
error (the folder still holds what was computed), 2 for invalid input, 130
after Ctrl-C, 143 after SIGTERM, 129 after SIGHUP.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

from .commands import COMMANDS
from .common import DEFAULT_SCENARIO, PROJECT

#: exit statuses after Ctrl-C, SIGTERM and SIGHUP
STOPPED = (130, 143, 129)

__all__ = ["DEFAULT_SCENARIO", "PROJECT", "Progress", "build_parser", "main"]

#: the modules of orchestrator.cli in the order of ``lvca -h``, each adding its commands
MODULES = tuple(dict.fromkeys(module for module, _ in COMMANDS.values()))
#: every module: :func:`build_parser`'s default
ALL = "all"


def __getattr__(name: str):
    if name == "Progress":  # imported on first use (cli/common.py)
        from .common import Progress

        return Progress
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def command_module(name: str):
    """The module of orchestrator.cli that adds the command ``name`` (imported now)."""
    return importlib.import_module(f".{COMMANDS[name][0]}", __name__)


def build_parser(sweep: bool = True, only: str | None = ALL) -> argparse.ArgumentParser:
    """The ``lvca`` parser; with ``sweep=False`` the sweep's options are left out (a run need
    not import the sweep and what it imports), and ``lvca sweep`` is only listed.

    ``only`` (a command's name) imports only that command's module and adds its options; every
    other command is listed with its help line (:mod:`.commands`) and no options, so ``lvca -h``
    reads the same and ``lvca run`` imports neither the live server nor the plots. None lists
    every command without options; the default, :data:`ALL`, adds them all."""
    parser = argparse.ArgumentParser(
        prog="lvca",
        description="Co-simulation of multi-operator, multi-robot teleoperation with collision avoidance "
                    "on the linear velocity only (LVCA), through FMI. `lvca run && lvca plot` runs the "
                    "paper's four-robot test; `lvca COMMAND -h` gives a command's options.",
        epilog="Exit status: 0 on success, 1 if a run stopped on an error (its folder still holds what "
               "was computed), 2 for invalid input, 130 after Ctrl-C, 143 after SIGTERM, 129 after SIGHUP.")
    sub = parser.add_subparsers(dest="command")
    chosen = MODULES if only == ALL else () if only is None else (COMMANDS[only][0],)
    for module in MODULES:
        if module in chosen:
            command = importlib.import_module(f".{module}", __name__)
            if module == "sweep":
                command.add_parser(sub, full=sweep)
            else:
                command.add_parser(sub)
        else:
            for name, (owner, text) in COMMANDS.items():
                if owner == module:
                    sub.add_parser(name, help=text)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``lvca`` with ``argv`` (default: the process's arguments); return the exit status."""
    program = argv is None
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] in (["analyze"], ["study"]):
        # their own parsers, so that their --help and flags pass through (`lvca study PROTOCOL`
        # and `lvca study report DIR`)
        return command_module(argv[0]).main(argv[1:])
    # only the command's own module: `lvca run` imports no other command's
    parser = build_parser(sweep=argv[:1] == ["sweep"], only=argv[0] if argv[:1] and argv[0] in COMMANDS else None)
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
