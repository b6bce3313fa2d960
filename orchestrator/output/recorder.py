"""The master's recorder for a run folder: rows are streamed, never accumulated.

:class:`Recorder` takes the bus of every communication point
(:meth:`Recorder.row`), keeps a block of rows, and hands each block, at least
once per second of wall time, to

- the operator commands, ``commands/<robot>.csv``, at every step (so that
  replaying them is bit-identical);
- the signals file, every ``stride``-th step (``output_interval``);
- the :class:`~orchestrator.summary.SummaryBuilder`, at every step.

Memory is one block, whatever the run's length. The files are appended in this
order, so when a write fails the summary covers exactly the rows on disk.
"""
from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path

import numpy as np

from ..summary import SummaryBuilder
from ..units import COLUMN, SIGNALS
from .rows import FORMATS, CSVRows

#: Rows kept before a block is written, at most (a block is also written each second).
BLOCK = 1024
#: s of wall time between writes, at most: what a crash can lose.
FLUSH_EVERY = 1.0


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
        s of wall time between two writes at most (the files are synced to disk every
        :data:`FLUSH_EVERY` s whatever it is).
    """

    def __init__(self, folder: Path, robot_names: list[str], h: float, summary: SummaryBuilder,
                 stride: int = 1, fmt: str = "csv", recorded_header: str = "time,v_ref,omega_ref",
                 flush_every: float = FLUSH_EVERY):
        self.h = h
        self.flush_every = float(flush_every)
        self.stride = stride
        self.summary = summary
        n = len(robot_names)
        self._buf = np.empty((BLOCK, n, len(SIGNALS)))
        self._views = list(self._buf)
        self._i = 0  # rows in the block
        self._done = 0  # of which already written by another thread
        self.rows = 0  # rows handed over: the watchdog's heartbeat
        self._k0 = 0
        self._deadline = 0.0  # the first row is written at once
        self._synced = time.perf_counter()
        self._lock = threading.Lock()
        self.error: BaseException | None = None
        #: the master's flushes run inside it (the guard defers signals there), see run_to_folder
        self.shield = contextlib.nullcontext
        columns = [f"{r}.{s}" for r in robot_names for s, _ in SIGNALS]
        commands = Path(folder) / "commands"
        commands.mkdir(exist_ok=True)
        self._commands = [CSVRows(commands / f"{r}.csv", ["v_ref", "omega_ref"], header=recorded_header)
                          for r in robot_names]
        writer = FORMATS[fmt]
        self.signals = writer(Path(folder) / f"signals{writer.suffix}", columns)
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
        self._i = i + 1  # after the copy: a flush from another thread takes whole rows only
        self.rows += 1
        if i + 1 == BLOCK or time.perf_counter() >= self._deadline:
            self.flush()

    def flush(self, timeout: float = -1, owner: bool = True) -> bool:
        """Write the rows kept so far; False if the lock was not had in ``timeout`` s.

        The master's thread (``owner``) empties the block; another thread (the
        guard's, during a long step) writes what is there and leaves the block
        to the owner, which never runs ``row`` meanwhile on the rows written.
        """
        if owner:
            with self.shield():
                return self._flush(timeout, owner)
        return self._flush(timeout, owner)

    def _flush(self, timeout: float, owner: bool) -> bool:
        if not self._lock.acquire(timeout=timeout):
            return False
        try:
            lo, hi = self._done, self._i
            if owner:
                self._i = self._done = 0
                self._deadline = time.perf_counter() + self.flush_every
            else:
                self._done = hi
            if hi == lo or self.error is not None:
                return True
            rows = self._buf[lo:hi]
            ks = self._k0 + np.arange(lo, hi)
            if owner:
                self._k0 += hi
            times = ks * self.h
            try:
                for i, f in enumerate(self._commands):
                    f.append(times, rows[:, i, self._cmd_cols])
                keep = ks % self.stride == 0
                self.signals.append(times[keep], rows[keep])
                if time.perf_counter() - self._synced >= FLUSH_EVERY:
                    self.signals.sync()
                    self._synced = time.perf_counter()
            except BaseException as exc:
                self.error = exc  # nothing more is written: the files stay as they are
                raise
            self.summary.update(times, rows)
            return True
        finally:
            self._lock.release()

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
