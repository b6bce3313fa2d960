"""The master's recorder for a run folder: rows are streamed, never accumulated.

:class:`Recorder` takes the bus of every communication point
(:meth:`Recorder.row`), keeps a block of rows, and writes them, at least every
:data:`SIM_FLUSH` s of simulated time and every second of wall time, to

- the operator commands, ``commands/<robot>.csv``, at every step (so that
  replaying them is bit-identical);
- the signals file, every ``stride``-th step (``output_interval``);

and hands them to the :class:`~orchestrator.summary.SummaryBuilder` (every step)
when the block is full or flushed, so the summary's cost stays per block.

Memory is one block, whatever the run's length. The files of one write form a
unit: when one of them fails (a full disk, a file-size limit, a signal's
exception), those already appended are cut back to where the write began, so
``commands/``, the signals file and the summary always cover the same steps.
"""
from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path

import numpy as np

from ..summary import SummaryBuilder
from ..units import COLUMN, SIGNALS
from .folder import run_file
from .rows import FORMATS, CSVRows

#: Rows kept before they are handed to the summary, at most.
BLOCK = 1024
#: s of wall time between writes, at most.
FLUSH_EVERY = 1.0
#: s of simulated time between writes, at most: what a crash of the process (an FMU's
#: segfault in process) can lose.
SIM_FLUSH = 0.1


class Recorder:
    """Streams the rows of one run into ``folder`` (see the module docstring).

    Parameters
    ----------
    folder : Path
        The run folder, already prepared.
    robot_names : list of str
    h : float
        Communication step (s); row k is at t = k*h.
    summary : SummaryBuilder
    stride : int
        Record every ``stride``-th step in the signals file (1: every step).
    fmt : str
        "csv" or "parquet".
    flush_every : float
        s of wall time between two writes at most (the signals file is synced to disk every
        :data:`FLUSH_EVERY` s whatever it is).
    sim_flush : float, optional
        s of simulated time between two writes at most: every ``max(1, floor(sim_flush / h))``
        rows (default :data:`SIM_FLUSH`).
    extra : tuple of str
        The bus's columns after SIGNALS (:class:`orchestrator.units.Bus`), written after each
        robot's SIGNALS columns as ``<robot>.<name>`` (the haptic layer's, docs/haptics.md).
    """

    def __init__(self, folder: Path, robot_names: list[str], h: float, summary: SummaryBuilder,
                 stride: int = 1, fmt: str = "csv", recorded_header: str = "time,v_ref,omega_ref",
                 flush_every: float = FLUSH_EVERY, sim_flush: float | None = None, extra: tuple[str, ...] = ()):
        self.h = h
        self.flush_every = float(flush_every)
        sim_flush = SIM_FLUSH if sim_flush is None else sim_flush
        self.write_rows = max(1, int(min(sim_flush / h + 1e-9, BLOCK)))
        self.stride = stride
        self.summary = summary
        n = len(robot_names)
        self._buf = np.empty((BLOCK, n, len(SIGNALS) + len(extra)))
        self._views = list(self._buf)
        self._i = 0  # rows in the block
        self._w = 0  # of which written to the files (the guard's thread may write some)
        self._s = 0  # of which handed to the summary
        self.rows = 0  # rows handed over: the watchdog's heartbeat
        self._k0 = 0
        self._deadline = 0.0  # the first row is written at once
        self._synced = time.perf_counter()
        self._lock = threading.Lock()
        self.error: BaseException | None = None
        #: the master's flushes run inside it (the guard defers signals there), see run_to_folder
        self.shield = contextlib.nullcontext
        columns = [f"{r}.{s}" for r in robot_names for s in [*(name for name, _ in SIGNALS), *extra]]
        paths = [run_file(folder, "commands", f"{r}.csv") for r in robot_names]  # every name checked first
        writer = FORMATS[fmt]
        signals = run_file(folder, f"signals{writer.suffix}")
        run_file(folder, "commands").mkdir(exist_ok=True)
        self._commands = []
        self.signals = None
        try:
            for path in paths:
                self._commands.append(CSVRows(path, ["v_ref", "omega_ref"], header=recorded_header))
            self.signals = writer(signals, columns)
        except BaseException:
            for f in self._commands:
                f.close()
            raise
        self.files = [*self._commands, self.signals]
        self._cmd_cols = [COLUMN["v_ref"], COLUMN["omega_ref"]]

    @property
    def rows_written(self) -> int:
        """Rows in the signals file."""
        return self.signals.rows

    def row(self, data: np.ndarray) -> None:
        """Take the bus of the next communication point (the master's thread only)."""
        i = self._i
        self._views[i][...] = data
        self._i = i = i + 1  # after the copy: a flush from another thread takes whole rows only
        self.rows += 1
        if i == BLOCK or time.perf_counter() >= self._deadline:
            self.flush()
        elif i - self._w >= self.write_rows:
            with self.shield():
                self._write(-1, summarize=False, owner=True)

    def flush(self, timeout: float = -1, owner: bool = True) -> bool:
        """Write the rows kept so far and hand them to the summary; False if the lock was not
        had in ``timeout`` s.

        The master's thread (``owner``) empties the block; another thread (the
        guard's, during a long step) writes what is there and leaves the block
        to the owner, which never runs ``row`` meanwhile on the rows written.
        """
        if owner:
            with self.shield():
                return self._write(timeout, summarize=True, owner=True)
        return self._write(timeout, summarize=True, owner=False)

    def _write(self, timeout: float, summarize: bool, owner: bool) -> bool:
        if not self._lock.acquire(timeout=timeout):
            return False
        try:
            lo, hi = self._w, self._i
            if owner:
                self._deadline = time.perf_counter() + self.flush_every
            if self.error is not None:
                return True
            if hi > lo:
                self._append(lo, hi)
            self._w = hi
            if summarize:
                self._summarize(hi)
                if owner:
                    self._k0 += hi
                    self._i = self._w = self._s = 0
            return True
        finally:
            self._lock.release()

    def _append(self, lo: int, hi: int) -> None:
        """Rows lo:hi of the block into every file, or into none (each is cut back)."""
        rows = self._buf[lo:hi]
        ks = self._k0 + np.arange(lo, hi)
        times = ks * self.h
        marks = [f.mark() for f in self.files]
        try:
            CSVRows.append_each(self._commands, times, rows[:, :, self._cmd_cols])
            if self.stride == 1:
                self.signals.append(times, rows)
            else:
                keep = ks % self.stride == 0
                self.signals.append(times[keep], rows[keep])
            if time.perf_counter() - self._synced >= FLUSH_EVERY:
                self.signals.sync()
                self._synced = time.perf_counter()
        except BaseException as exc:
            for f, mark in zip(self.files, marks):
                with contextlib.suppress(OSError):
                    f.rollback(mark)
            self.error = exc  # nothing more is written: the files stay as they are
            self._summarize(lo)  # the summary covers exactly the rows on disk
            raise

    def _summarize(self, hi: int) -> None:
        """Hand rows up to ``hi`` of the block to the summary."""
        lo = self._s
        if hi > lo:
            self.summary.update((self._k0 + np.arange(lo, hi)) * self.h, self._buf[lo:hi])
            self._s = hi

    def close(self) -> None:
        """Write what is left, sync and close the files; raises an OutputError."""
        try:
            self.flush()
            if self.error is None:
                for f in self.files:
                    f.sync()
        finally:
            for f in self.files:
                f.close()
