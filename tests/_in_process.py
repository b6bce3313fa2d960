"""``lvca`` run in the test's own process, answered as ``subprocess.run`` would be.

A subprocess costs a Python start and the imports (numpy, fmpy; distributed for ``lvca sweep``),
seconds on a loaded machine. Where a test is about what a command does, not about the process
(its signals, its exit by a crash, its limits), ``lvca_main(*args)`` runs
``orchestrator.cli.main`` here instead: the same exit status (``main``'s return value, or
argparse's ``SystemExit`` code), and what it printed on stdout and stderr.
"""
from __future__ import annotations

import contextlib
import io
import os
import sys
from pathlib import Path
from types import SimpleNamespace


class _Captured(io.StringIO):
    """What a command prints, kept as text; ``fileno`` is the process's own stream's, for
    ``faulthandler.enable()`` (``lvca run``), which writes there only if the process crashes."""

    def __init__(self, fd: int):
        super().__init__()
        self._fd = fd

    def fileno(self) -> int:
        return self._fd


def lvca_main(*args, cwd: Path | None = None) -> SimpleNamespace:
    """``lvca ARGS`` in process: an object with ``returncode``, ``stdout`` and ``stderr`` (str).

    ``cwd``: the working folder while the command runs (restored after), as ``subprocess.run``'s.
    An exception that the command lets out is raised here, so a traceback fails the test.
    """
    from orchestrator.cli import main

    out, err = _Captured(sys.__stdout__.fileno()), _Captured(sys.__stderr__.fileno())
    old = os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([os.fspath(a) if isinstance(a, os.PathLike) else str(a) for a in args])
            except SystemExit as exc:  # argparse's way out
                code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(old)
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue(), args=args)
