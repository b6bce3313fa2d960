"""Running an FMU experiment in a forked child process, for FMUs allowed only once per process.

An FMU that declares ``canBeInstantiatedOnlyOncePerProcess`` may keep global state
in its binary (a pythonfmu slave's module, a tool's solver), so a second instance
in the same process, even after the first was freed, is not allowed. The analysis
needs a fresh instance at rest for every experiment, so for such an FMU each
experiment runs in a child forked from this process, which itself never loads
the FMU's binary. Without fork (Windows) the FMU is refused with the reason.
"""
from __future__ import annotations

import multiprocessing
from typing import Callable, TypeVar

from ...isolation import can_fork

from .errors import AnalysisError

__all__ = ["in_child"]

T = TypeVar("T")


def in_child(fmu, function: Callable[..., T], *args) -> T:
    """``function(*args)`` in a child forked for it: its result, or its exception raised here.

    ``fmu`` names the FMU in the messages. The child's exception keeps its class
    (AnalysisError, FMUFailure, ...) and message; a child that dies without an answer
    (a crash in the FMU's binary) raises an AnalysisError with its exit code.
    """
    if not can_fork():
        raise AnalysisError(
            f"{str(fmu)!r} may be instantiated only once per process (canBeInstantiatedOnlyOncePerProcess), "
            "and lvca analyze starts a fresh instance for each experiment, each in a forked child process, "
            "which this platform does not offer; run the analysis on Linux or macOS, or export the FMU "
            "without that restriction")
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child, args=(send, function, args), name="lvca-analyze-fmu", daemon=True)
    child.start()
    send.close()
    try:
        status, value = receive.recv()
    except EOFError:
        child.join()
        raise AnalysisError(f"{str(fmu)!r}: the child process that ran the FMU ended without an answer "
                            f"(exit code {child.exitcode}); the FMU crashed. What to do: check it with "
                            "lvca fmu validate") from None
    finally:
        receive.close()
    child.join()
    if status == "error":
        raise value
    return value


def _child(send, function, args) -> None:
    try:
        answer = ("ok", function(*args))
    except BaseException as exc:  # every failure goes back to the parent, which raises it
        answer = ("error", exc)
    try:
        send.send(answer)
    except Exception:  # an exception that does not pickle: its message does
        send.send(("error", AnalysisError(str(answer[1]))))
    finally:
        send.close()
