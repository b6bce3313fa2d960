"""The two zero-time units a live run adds to the master's blocks: the pace and the publication.

- :class:`Pacer`, the first block: at step 0 it shows the stations the start poses and
  waits for the start (every live robot taken, or a start request); then it releases
  step k at t0 + k*h of board time and records how late each step started.
- :class:`Publisher`, the last block: hands the bus of each step to the stations, and
  streams the commands whose fate is known to ``live/commands.csv``.

Neither writes into the bus, so a live run's rows are those its replay computes.
"""
from __future__ import annotations

import gc
import math
import sys
import time

import numpy as np

from ..master import EndRun
from ..units import Bus, Unit

#: s before a deadline at which the pacer stops sleeping and spins: a sleep overshoots
#: by some 0.1 ms on Linux, a spin by about a microsecond
SPIN = 3e-4
#: s between two checks for the start while waiting (each is a heartbeat for the watchdog)
POLL = 0.1
#: s a thread may hold the GIL while another waits for it, during a paced run (Python's
#: default, 5 ms, would make a step late by that whenever a station's thread runs)
SWITCH_INTERVAL = 1e-4
#: why a run ends when every live operator has said done (summary "live" "ended_by")
ALL_DONE = "every live operator done"


def ms_figures(samples) -> dict | None:
    """n, median, p99 and max (ms) of ``samples`` (s); None without samples."""
    x = np.asarray(samples, dtype=float)
    if not len(x):
        return None
    return {"n": int(len(x)), "median": float(np.median(x) * 1e3), "p99": float(np.percentile(x, 99) * 1e3),
            "max": float(x.max() * 1e3)}


def lateness_warning(pacing: dict) -> str | None:
    """The warning of a run whose p99 step lateness exceeds h (``pacing``: :func:`lateness_figures`), or None."""
    late = pacing.get("lateness_ms")
    if late is None or late["p99"] <= pacing["h"] * 1e3:
        return None
    return (f"the p99 step lateness, {late['p99']:.3f} ms, exceeds h = {pacing['h'] * 1e3:g} ms: one step in a "
            "hundred started more than a step late, so the stations saw the run stutter; give the run a less "
            "loaded machine, a larger h, or fewer robots (docs/live.md, Pacing)")


def lateness_figures(lateness: np.ndarray, h: float) -> dict:
    """summary.json's "pacing": ``lateness`` (s) of each paced step, ``h`` (s)."""
    late = np.asarray(lateness, dtype=float)
    late = late[np.isfinite(late)]
    ms = ms_figures(late)
    if ms is not None:
        del ms["n"]  # it is "steps"
    return {"h": float(h), "steps": int(len(late)), "lateness_ms": ms,
            "deadline_misses": int(np.count_nonzero(late > h))}


class Pacer(Unit):
    """Releases step k at ``t0 + k*h`` (s of ``board.clock()``) and records its lateness.

    Parameters
    ----------
    board : orchestrator.live.board.Board
        The run's board.
    n_steps : int
        Steps of the run (``lateness`` has n_steps + 1 entries).

    After the run ``lateness[k]`` (s) is the start of step k minus its deadline, NaN
    for steps not run; ``t0`` is the board time of the start (None if it never came),
    ``started_by`` says what started it. ``beats`` grows while it waits for the start.
    """

    name = "pacer"

    def __init__(self, board, n_steps: int):
        self.board = board
        self.lateness = np.full(n_steps + 1, np.nan)
        self.t0: float | None = None
        self.started_by: str | None = None
        self.beats = 0
        self.h = math.nan

    def start(self, bus: Bus, h: float, t0: float) -> None:
        self.data, self.h = bus.data, h
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch, SWITCH_INTERVAL))
        # the start-up heap (modules, plants, scenario) lives for the whole run: a full collection
        # during the paced steps must not walk it again, each walk costs milliseconds
        gc.collect()
        gc.freeze()

    def stop(self) -> None:
        sys.setswitchinterval(self._switch)
        gc.unfreeze()

    def step(self, k: int, t: float) -> None:
        board = self.board
        if k == 0:
            board.publish(0, t, self.data)  # the start poses, for the lobby
            while not board.started.wait(POLL):
                self.beats += 1
            self.t0 = deadline = board.wait_start()
            self.started_by = board.started_by
        else:
            if board.all_done():
                raise EndRun(ALL_DONE)
            deadline = self.t0 + k * self.h
            clock = board.clock
            left = deadline - clock()
            if left > SPIN:
                time.sleep(left - SPIN)
            while clock() < deadline:
                pass
        board.released = now = board.clock()
        self.lateness[k] = now - deadline

    def figures(self, rows: int | None = None) -> dict:
        """summary.json's "pacing" of the first ``rows`` steps (all those run so far by default).

        A run stopped inside step k has paced it but not recorded it: the pacing of a run
        covers exactly its recorded rows.
        """
        return lateness_figures(self.lateness if rows is None else self.lateness[:rows], self.h)


class Publisher(Unit):
    """Publishes the bus of every step to the board (the stations' state), and streams
    the settled commands to ``log`` (a :class:`orchestrator.live.record.CommandLog`) and the
    research-log events to ``events`` (an :class:`orchestrator.live.record.EventLog`)."""

    name = "publisher"

    def __init__(self, board, log=None, events=None):
        self.board, self.log, self.events = board, log, events

    def start(self, bus: Bus, h: float, t0: float) -> None:
        self.data = bus.data

    def step(self, k: int, t: float) -> None:
        self.board.publish(k, t, self.data)
        if self.log is not None:
            self.log.write()
        if self.events is not None and self.board.events:
            self.events.write()
