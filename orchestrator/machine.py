"""The machine a run ran on, for summary.json: its load and this process's priority.

A run's speed, and a live run's pacing, depend on what else the machine does: the load
averages at the start and at the end of the run, the CPU count, and the process's nice value
and scheduling policy say whether a slow or late step was the run's fault (docs/live.md,
The run folder). Every run folder's summary.json has them (:func:`orchestrator.run.run_to_folder`).
"""
from __future__ import annotations

import os

_POLICIES = {getattr(os, name): name for name in ("SCHED_OTHER", "SCHED_BATCH", "SCHED_IDLE", "SCHED_FIFO",
                                                    "SCHED_RR", "SCHED_DEADLINE") if hasattr(os, name)}


def load() -> list[float] | None:
    """The 1, 5 and 15 min load averages (runnable processes), or None where the OS has none."""
    try:
        return [float(x) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def priority() -> dict:
    """This process's nice value (-20 .. 19, higher is nicer) and scheduling policy (its name), each None if unknown."""
    try:
        nice = os.getpriority(os.PRIO_PROCESS, 0)
    except (AttributeError, OSError):
        nice = None
    try:
        policy = _POLICIES.get(os.sched_getscheduler(0), "unknown")
    except (AttributeError, OSError):
        policy = None
    return {"nice": nice, "policy": policy}


def machine(load_start: list[float] | None, load_end: list[float] | None) -> dict:
    """summary.json's ``"machine"``: ``{"cpus", "load_start", "load_end", "nice", "policy"}``."""
    return {"cpus": os.cpu_count(), "load_start": load_start, "load_end": load_end, **priority()}
