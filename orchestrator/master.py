"""The fixed-step co-simulation master.

At each communication point t_k = t0 + k*h (k an integer; time is never
accumulated) the master does, in this order:

1. ``read`` every unit: the plants publish their outputs, and the bus becomes
   the frozen snapshot of step k;
2.-5. ``step`` the zero-time units in schedule order: the operator sources, the
   LVCA filter, the haptic block, the transport delay;
6.-7. ``step`` the time-advancing units: each plant takes its inputs from the bus
   and advances from t_k to t_{k+1};
8. record the bus: the row of t_k holds the snapshot of t_k and the commands
   computed from it. Plants write their outputs into the bus only after this
   (in ``read``, or at the end of their own ``step``), so the row is handed to
   the recorder as soon as the commands are complete; a plant that fails to
   step then still leaves the row of its last commands.

Every unit sees the same snapshot, so no result depends on the order of the
robots. At the last point, k = n_steps, the master reads and computes but does
not advance. A failure, or Ctrl-C, stops the run; the rows recorded so far are
kept (by the recorder: in memory, or streamed to a run folder by
:class:`orchestrator.output.Recorder`) together with the error. A zero-time unit
that raises :class:`EndRun` ends the run normally before the step it was called in
(a live run whose operators are all done); :attr:`RunResult.ended` says why.

This loop is the readable reference. Where the extension ``orchestrator._step`` is built, a
run whose plants are one :class:`~orchestrator.fastcall.FMUFleet` makes each step one C call
instead (:mod:`orchestrator.chain`: the same steps in the same order, bit-identical rows, the
same errors); ``LVCA_STEP=python`` in the environment keeps this loop for every run. A
recorder with ``buffer()`` and ``commit(rows)`` (:class:`MemoryRecorder`) gets the C step's
rows in blocks; any other gets ``row(data)``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import FMUError, LVCAError
from .chain import build as build_chain
from .units import COLUMN, PLANT_OUTPUTS, SIGNALS, Bus, Unit, columns_finite

#: s of wall time between progress reports at most (also every 1/200 of the run)
PROGRESS_PERIOD = 0.25


class MemoryRecorder:
    """Keeps every row in memory, for :attr:`RunResult.signals` (O(steps) memory)."""

    def __init__(self, n_rows: int, shape: tuple[int, int]):
        self.data = np.empty((n_rows, *shape))
        self.rows = 0

    def row(self, data: np.ndarray) -> None:
        self.data[self.rows] = data
        self.rows += 1

    def buffer(self) -> np.ndarray:
        """The block of rows to fill next (B, n_robots, n_signals), C-contiguous float64: the
        recorder protocol of the C step (:mod:`orchestrator.chain`); :meth:`commit` takes them."""
        return self.data[self.rows :]

    def commit(self, rows: int) -> None:
        """The first ``rows`` rows of the last :meth:`buffer` are complete."""
        self.rows += rows


@dataclass
class RunResult:
    """What a run computed.

    ``signals`` has shape (n_rows, n_robots, n_signals), in the column order of
    :data:`orchestrator.units.SIGNALS`; ``times`` (s) has n_rows entries, exactly
    ``t0 + k*h``. ``error`` is the exception that stopped the run, or None.
    """

    robot_names: list[str]
    h: float
    times: np.ndarray
    signals: np.ndarray
    n_steps: int
    wall_time: float
    error: BaseException | None = None
    #: rows the master computed (0 ... n_steps + 1); ``times`` holds them when kept in memory
    rows: int | None = None
    #: why a unit ended the run before t_end (:class:`EndRun`), None otherwise
    ended: str | None = None

    def __post_init__(self):
        if self.rows is None:
            self.rows = len(self.times)

    @property
    def completed(self) -> bool:
        return self.error is None and self.rows == self.n_steps + 1

    def signal(self, name: str) -> np.ndarray:
        """(n_rows, n_robots) history of one signal."""
        return self.signals[:, :, COLUMN[name]]

    @property
    def simulated_time(self) -> float:
        """Simulated time covered (s)."""
        return (self.rows - 1) * self.h if self.rows else 0.0


ProgressCallback = Callable[[int, int], None]


class EndRun(Exception):
    """Raised by a zero-time unit's ``step(k, t)``: the run ends normally before step k.

    The rows of steps 0 ... k-1 are the run; no error is reported. ``str(self)`` says why
    (it becomes :attr:`RunResult.ended`).
    """


class Master:
    """Steps ``units`` (in schedule order) on one bus with a fixed step ``h`` (s)."""

    def __init__(self, units: list[Unit], bus: Bus, h: float, t0: float = 0.0):
        if not (h > 0 and np.isfinite(h)):
            raise ValueError(f"communication step h = {h!r} s must be positive and finite")
        self.units = list(units)
        self.bus = bus
        self.h = float(h)
        self.t0 = float(t0)
        # zero-time units in their given order (steps 2-5), then the plants (6-7)
        self.blocks = [u for u in self.units if not u.advances_time]
        self.plants = [u for u in self.units if u.advances_time]
        self.schedule = self.blocks + self.plants
        #: the unit being called and the phase, for a watchdog in another thread
        self.unit: Unit | None = None
        self.phase = "start"
        #: the C step of the run (orchestrator.chain.Chain), None while the Python loop runs
        self.chain = None
        self.k = 0
        self._stopping = False

    @property
    def current_step(self) -> int:
        """The communication step being computed (k of t_k = t0 + k*h), for a watchdog in
        another thread: exact also while the C step runs, where the recorder's row count lags
        behind by up to a block."""
        chain = self.chain
        return chain.c.k if chain is not None else self.k

    def run(self, n_steps: int, progress: ProgressCallback | None = None, recorder=None) -> RunResult:
        """Run from t0 to t0 + n_steps*h; never raises for a failing unit.

        ``recorder.row(data)`` takes the bus of every communication point in
        turn; by default a :class:`MemoryRecorder` keeps them all in the result.
        """
        bus, h, t0 = self.bus, self.h, self.t0
        n_rows = n_steps + 1
        memory = recorder is None
        if memory:
            recorder = MemoryRecorder(n_rows, bus.data.shape)
        record = recorder.row
        data = bus.data
        first, width = COLUMN[PLANT_OUTPUTS[0]], len(PLANT_OUTPUTS)
        every = max(1, n_rows // 200)
        error: BaseException | None = None
        ended: str | None = None
        k = 0
        rows = 0
        unit: Unit | None = None
        blocks, plants = self.blocks, self.plants
        # only units that publish outputs are read: Unit.read does nothing
        readers = [u for u in self.schedule if type(u).read is not Unit.read]
        wall0 = time.perf_counter()
        next_report = wall0 + PROGRESS_PERIOD
        started: list[Unit] = []
        chain = self.chain = None
        self._stopping = False
        try:
            for unit in self.schedule:
                started.append(unit)
                self.unit = unit
                unit.start(bus, h, t0)
            unit = self.unit = None
            chain = self.chain = build_chain(self)
            if chain is not None:  # the same step in one C call (orchestrator.chain)
                self.unit, self.phase = chain.fleet, "step"  # the plant in an FMU call, for a watchdog
                chain.run(n_steps, recorder, progress, every, PROGRESS_PERIOD)
                rows = chain.rows
            for k in range(0 if chain is None else n_rows, n_rows):
                self.k = k
                t = t0 + k * h
                self.phase = "read"
                for unit in readers:
                    self.unit = unit
                    unit.read(k)
                unit = self.unit = None
                if not columns_finite(data, first, width):
                    raise FMUError(self._non_finite_message(k, t))
                self.phase = "step"
                for unit in blocks:
                    self.unit = unit
                    unit.step(k, t)
                # plants write their outputs only after this point, so the row taken
                # now is the row of t_k, and it survives a failing plant step
                unit = self.unit = None
                record(data)
                rows = k + 1
                if k < n_steps:
                    for unit in plants:
                        self.unit = unit
                        unit.step(k, t)
                    unit = self.unit = None
                # also on wall time, so that a slow run's progress line is never stale
                if progress is not None and (k % every == 0 or k == n_steps
                                             or time.perf_counter() >= next_report):
                    progress(k, n_steps)
                    next_report = time.perf_counter() + PROGRESS_PERIOD
        except EndRun as exc:
            ended = str(exc) or "ended by a unit"
            if chain is not None:
                rows = chain.rows
        except (Exception, KeyboardInterrupt) as exc:
            if chain is not None:
                k, unit, rows = chain.k, chain.unit, chain.rows
            error = exc if isinstance(exc, LVCAError) else _wrap(exc, unit, k, t0 + k * h)
        finally:
            self._stopping = True  # an FMU's terminate and free are timed by a watchdog too
            for u in started:
                self.unit = u
                try:
                    u.stop()
                except Exception:
                    pass  # a unit that fails to stop must not hide the run's own error
            self.unit = None
        wall = time.perf_counter() - wall0
        if memory:
            times, signals = t0 + np.arange(rows) * h, recorder.data[:rows]
        else:
            times, signals = np.empty(0), np.empty((0, *bus.data.shape))
        return RunResult(list(bus.robot_names), h, times, signals, n_steps, wall, error, rows, ended)

    def fmu_state(self) -> tuple[bool, int]:
        """(whether an FMU call is under way, FMU calls returned so far), for a watchdog in another
        thread (:class:`orchestrator.guard.RunGuard`): the C step says which plant is in a call;
        the Python loop, whether the unit being called advances time."""
        chain = self.chain
        if chain is not None and chain.fleet is not None and not self._stopping:
            return chain.fleet._current.value >= 0, chain.calls
        unit = self.unit
        return unit is not None and unit.advances_time, 0

    def _non_finite_message(self, k: int, t: float) -> str:
        data = self.bus.data
        fmus = {}
        for unit in self.plants:
            for p in getattr(unit, "plants", [unit]):
                if hasattr(p, "spec"):
                    fmus[p.spec.robot] = f" (FMU {str(p.spec.fmu)!r})"
        for i, name in enumerate(self.bus.robot_names):
            for s in PLANT_OUTPUTS:
                value = data[i, COLUMN[s]]
                if not np.isfinite(value):
                    return (
                        f"robot {name!r}{fmus.get(name, '')}: plant output {s!r} = {value!r} is non-finite at "
                        f"t = {t:.6g} s (step {k}); the plant FMU diverged or was given bad parameters"
                    )
        return f"non-finite plant output at t = {t:.6g} s"


class Interrupted(LVCAError):
    """The user stopped the run (Ctrl-C)."""


def _wrap(exc: BaseException, unit: Unit | None, k: int, t: float) -> BaseException:
    """Give an unexpected exception the unit and the time at which it happened."""
    if isinstance(exc, KeyboardInterrupt):
        return Interrupted(f"interrupted by the user (Ctrl-C) at t = {t:.6g} s (step {k})")
    who = f"unit {unit.name!r}" if unit is not None else "the master"
    wrapped = LVCAError(f"{who} failed at t = {t:.6g} s (step {k}): {type(exc).__name__}: {exc}")
    wrapped.__cause__ = exc
    return wrapped


__all__ = ["Master", "RunResult", "Interrupted", "EndRun", "SIGNALS"]
