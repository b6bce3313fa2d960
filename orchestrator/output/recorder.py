"""The master's recorder for a run folder: rows are streamed, never accumulated.

The master fills blocks of rows; a writer thread puts them on disk, off the
master's critical path (a master in Python, which gives rows one at a time, writes
each block itself as it commits it: see ``thread`` in :class:`Recorder`):

- the master asks :meth:`Recorder.buffer` for the block to fill next, a float64
  C-contiguous array (B, n_robots, n_signals), writes the bus of each
  communication point into the next row of it, and calls
  :meth:`Recorder.commit` with the number of rows done when the block is full,
  and at the end or on an error (a master in Python may call :meth:`Recorder.row`
  instead, which does the same one row at a time);
- a committed block goes to the writer, which writes it to the operator
  commands, ``commands/<robot>.csv``, at every step (so that replaying them is
  bit-identical), to the signals file every ``stride``-th step
  (``output_interval``), and hands it to the
  :class:`~orchestrator.summary.SummaryBuilder` (every step).

A block is at most half of :data:`SIM_FLUSH` s of simulated time (:data:`PARTS`; one row at
least) and about ``flush_every`` s of wall time (its length follows the rate of
the last block); the first block is one row, so row 0 is on disk at once. There
are a few blocks (:attr:`Recorder.blocks`, :data:`SIM_FLUSH` s of rows in all, and
at most :data:`POOL_BYTES` bytes): the master fills one while the writer writes
the others, and :meth:`Recorder.buffer` waits for the writer when all are taken
(back-pressure). So memory is bounded whatever the run's length and the fleet's
size, and a crash of the process (an FMU's segfault in process) loses at most
:data:`SIM_FLUSH` s of rows. The writer takes the blocks waiting for it together
(up to :data:`BATCH` rows): one write per file for all of them.

Python threads share one interpreter lock: the writer runs beside the master
while the master is in C with the lock released (the FMUs' and the filter's
calls, a step in C) and while the writer itself is in C (the CSV formatter,
``os.write``); its Python and numpy work still takes turns with the master's.

The files of one block form a unit: when one of them fails (a full disk, a
file-size limit, a formatting error), those already appended are cut back to
where the block began and nothing more is written, so ``commands/``, the signals
file and the summary always cover the same steps. The error is raised in the
master's thread at its next :meth:`~Recorder.commit`, or by :meth:`Recorder.close`.
Signals (Ctrl-C) reach the main thread only, so they never part a block from its
summary in the writer thread.
"""
from __future__ import annotations

import contextlib
import os
import queue
import threading
import time
from pathlib import Path

import numpy as np

from ..errors import OutputError
from ..summary import SummaryBuilder
from ..units import COLUMN, SIGNALS
from .folder import run_file
from .rows import FORMATS, CSVRows

#: Rows of a block, at most.
BLOCK = 1024
#: Bytes of a block, at most (a fleet's rows are large: 10⁴ robots make 1.1 MB a row).
BLOCK_BYTES = 8 << 20
#: A block is SIM_FLUSH / PARTS s of rows at most, and there are PARTS blocks: every block the
#: writer wakes for costs the master GIL hand-overs, so few and large (measured: 2 beat 4).
PARTS = 2
#: Rows the writer writes at once, at most (the blocks waiting for it go together).
BATCH = BLOCK
#: Bytes of all the blocks, at most (two blocks at least).
POOL_BYTES = 64 << 20
#: Rows the summary takes at a time, at most: it takes row 0 alone, then rows 1 ... SUMMARY_ROWS,
#: and so on, whatever the blocks, so that its sums are the same from run to run.
SUMMARY_ROWS = 1024
#: Bytes of the rows kept for the summary, at most (fewer rows at a time for a large fleet).
SUMMARY_BYTES = 32 << 20
#: s of wall time between writes, at most.
FLUSH_EVERY = 1.0
#: s of simulated time between writes, at most: what a crash of the process (an FMU's
#: segfault in process) can lose: the rows of all the blocks.
SIM_FLUSH = 0.1


_NOTHING = object()  # no item taken after a batch


class WriterError(OutputError):
    """The writer thread failed otherwise than on a write (a formatting error, the summary's
    update): the message names the file and the rows; the rows before them are on disk."""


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
    thread : bool, optional
        Whether a writer thread writes the blocks. None (the default): yes for a master that
        fills blocks (:meth:`buffer`), no for one that gives rows (:meth:`row`: a master in
        Python, which would only take turns with the thread for the interpreter lock; it
        writes each block itself, as it commits it). The environment variable
        ``LVCA_RECORDER_THREAD`` (1 or 0) decides for every recorder.
    """

    def __init__(self, folder: Path, robot_names: list[str], h: float, summary: SummaryBuilder,
                 stride: int = 1, fmt: str = "csv", recorded_header: str = "time,v_ref,omega_ref",
                 flush_every: float = FLUSH_EVERY, sim_flush: float | None = None, extra: tuple[str, ...] = (),
                 thread: bool | None = None):
        self.h = h
        self.flush_every = float(flush_every)
        sim_flush = SIM_FLUSH if sim_flush is None else sim_flush
        self.write_rows = max(1, int(min(sim_flush / h + 1e-9, BLOCK)))
        self.stride = stride
        self.summary = summary
        n = len(robot_names)
        width = len(SIGNALS) + len(extra)
        #: rows of a block at most
        row_bytes = max(1, 8 * n * width)
        most = max(1, min(self.write_rows, BLOCK_BYTES // row_bytes))  # rows of a block written inline
        #: rows of a block at most (with a writer thread: SIM_FLUSH / PARTS s of rows)
        self.capacity = max(1, min(self.write_rows // PARTS, most))
        #: blocks in memory: SIM_FLUSH s of rows, at most POOL_BYTES, two at least
        self.blocks = max(2, min(self.write_rows // self.capacity, POOL_BYTES // (most * row_bytes)))
        self._most = most
        env = os.environ.get("LVCA_RECORDER_THREAD", "")
        self._threaded: bool | None = thread if env not in ("0", "1") else env == "1"
        self._thread: threading.Thread | None = None
        # the writer's copy of the rows not yet summarised, a chunk of the run's rows
        self._chunk = max(1, min(SUMMARY_ROWS, SUMMARY_BYTES // max(1, 8 * n * width)))
        self._stage = np.empty((self._chunk, n, width))
        self._staged = 0  # rows in it
        self._stage_k = 0  # the run's row of its first
        self._stage_marks: list | None = None  # the files' marks where it begins
        self._pool: queue.SimpleQueue = queue.SimpleQueue()  # free blocks
        for _ in range(self.blocks):
            self._pool.put(np.empty((most, n, width)))
        self._queue: queue.SimpleQueue = queue.SimpleQueue()  # pieces of blocks for the writer, in order
        self._cur: np.ndarray | None = None  # the block being filled
        self._view: np.ndarray | None = None  # its first rows, what buffer() gave
        self._size = 1  # rows of the next view: the first row is written at once
        self._i = 0  # rows given to row() in the block
        self._w = 0  # of which handed to the writer by another thread (the guard's, in a long step)
        self._k = 0  # rows committed before the block
        self._began = 0.0  # perf_counter when the block was given out
        self._deadline = 0.0  # row(): the wall time by which the block is committed
        #: rows of the current block complete, for a master in C: it may store its count here after
        #: each row, so that a flush from another thread (the watchdog's) writes them too
        self.filled = np.zeros(1, dtype=np.int64)
        self.rows = 0  # rows handed over: the watchdog's heartbeat
        self._synced = time.perf_counter()
        self._lock = threading.Lock()  # the hand-over of the current block's rows
        self.error: BaseException | None = None
        self._raised = False
        self._where = ""  # the file the writer is writing, for its error message
        #: the master's hand-overs run inside it (the guard defers signals there), see run_to_folder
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

    def _mode(self, threaded: bool) -> None:
        """Settle, at the first block, whether a writer thread writes the blocks."""
        if self._threaded is None:
            self._threaded = threaded
        if not self._threaded:
            self.capacity = self._most  # the master writes: the block being written is all a crash loses
        elif self._thread is None:
            self._thread = threading.Thread(target=self._run, name="lvca-recorder", daemon=True)
            self._thread.start()

    @property
    def rows_written(self) -> int:
        """Rows in the signals file (once the writer is done: after :meth:`close` or a flush)."""
        return self.signals.rows

    # ------------------------------------------------------------ the master's thread

    def buffer(self) -> np.ndarray:
        """The block to fill next: a float64 C-contiguous array (B, n_robots, n_signals).

        The same array until :meth:`commit`; B may differ from one block to the next
        (1 for the first; then as many rows as take about ``flush_every`` s, at most
        ``capacity``). Waits while every block is with the writer. Raises the writer's
        error (an :class:`~orchestrator.errors.OutputError`) once, if it failed.
        """
        if self._view is None:
            if self._threaded is not False and self._thread is None:
                self._mode(True)
            self._check()
            block = self._pool.get()  # back-pressure: the writer gives it back
            self._i = self._w = 0
            self.filled[0] = 0
            self._view = block[:self._size]
            self._cur = block
            self._began = now = time.perf_counter()
            self._deadline = now + self.flush_every
        return self._view

    def commit(self, rows: int) -> None:
        """The first ``rows`` rows of the block from :meth:`buffer` are complete: hand them to
        the writer (the next :meth:`buffer` is a new block). Raises the writer's error once."""
        view = self._view
        if view is None:
            if rows:
                raise ValueError(f"commit({rows}) without a block: call buffer() first")
            return
        rows = int(rows)
        if not 0 <= rows <= len(view):
            raise ValueError(f"commit({rows}): the block has {len(view)} rows")
        with self.shield():
            self._hand(rows)
        self._check()

    def _hand(self, rows: int) -> None:
        """The block's rows from the last hand-over up to ``rows`` go to the writer, and the
        block with them."""
        elapsed = time.perf_counter() - self._began
        with self._lock:
            self._queue.put((self._k, self._cur, self._w, rows, True))
            self._k += rows
            self.rows = self._k
            self._cur = self._view = None
            self._i = self._w = 0
            self.filled[0] = 0
            if not self._threaded:
                self._drain()  # written here, under the lock: a flush from another thread waits
        if rows:  # the next block: about flush_every s of rows at this block's rate
            rate = rows / elapsed if elapsed > 0 else float("inf")
            self._size = int(max(1, min(self.capacity, rate * self.flush_every)))

    def row(self, data: np.ndarray) -> None:
        """Take the bus of the next communication point (n_robots, n_signals)."""
        if self._view is None and self._threaded is not True:
            self._mode(False)
        view = self._view if self._view is not None else self.buffer()
        i = self._i
        view[i] = data
        self._i = i = i + 1  # after the copy: a flush from another thread takes whole rows only
        self.rows += 1
        if i == len(view) or time.perf_counter() >= self._deadline:
            self.commit(i)

    def _check(self) -> None:
        if self.error is not None and not self._raised:
            self._raised = True
            raise self.error

    def flush(self, timeout: float = -1, owner: bool = True) -> bool:
        """Have the rows kept so far written and summarised; False if that was not done in
        ``timeout`` s (negative: no limit).

        The master's thread (``owner``) commits its block. Another thread (the guard's,
        during a long step, or to write the folder of a hung run) hands the writer the rows
        of the block complete so far (those given to :meth:`row`, or counted in
        :attr:`filled`) and leaves the block to the master.
        """
        end = None if timeout < 0 else time.monotonic() + timeout
        if owner:
            if self._view is not None:
                self.commit(max(self._i, int(self.filled[0])))
        else:
            if not self._lock.acquire(timeout=timeout):
                return False
            try:
                if self._cur is not None:
                    hi = max(self._i, int(self.filled[0]))
                    if hi > self._w:
                        self._queue.put((self._k, self._cur, self._w, hi, False))
                        self._w = hi
                if not self._threaded:
                    self._queue.put(threading.Event())
                    self._drain()
                    return True
            finally:
                self._lock.release()
        done = threading.Event()
        self._queue.put(done)
        if not self._threaded:
            with self._lock:
                self._drain()
        return done.wait(None if end is None else max(0.0, end - time.monotonic()))

    def close(self) -> None:
        """Write what is left, stop the writer, sync and close the files; raises the writer's
        error (an OutputError naming the file, saying what to do) unless already raised."""
        try:
            if self._view is not None:
                with self.shield():
                    self._hand(max(self._i, int(self.filled[0])))
            self._queue.put(None)
            if self._thread is not None:
                self._thread.join()
            else:
                with self._lock:
                    self._drain()
            if self.error is None:
                for f in self.files:
                    f.sync()
        finally:
            for f in self.files:
                f.close()
        self._check()

    # ------------------------------------------------------------ the writer's thread

    def _run(self) -> None:
        while self._serve(self._queue.get()):
            pass

    def _drain(self) -> None:
        """Without a writer thread: serve what is waiting, in this thread."""
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            self._serve(item)

    def _serve(self, item) -> bool:
        """Write a piece of a block (with those waiting behind it), or answer a flush (an
        Event) or the end (None: False)."""
        if item is None:
            self._finish_chunk()
            return False
        if isinstance(item, threading.Event):
            self._finish_chunk()
            item.set()
            return True
        batch, rows, after = [item], item[3] - item[2], _NOTHING
        while rows < BATCH:  # the blocks already waiting go with it, in one write per file
            try:
                more = self._queue.get_nowait()
            except queue.Empty:
                break
            if not isinstance(more, tuple):
                after = more
                break
            batch.append(more)
            rows += more[3] - more[2]
        k0, lo = batch[0][0], batch[0][2]
        try:
            if rows and self.error is None:
                if len(batch) == 1:
                    self._write(k0, batch[0][1], lo, batch[0][3])
                else:
                    self._write(k0 + lo, np.concatenate([b[lo_:hi_] for _, b, lo_, hi_, _ in batch]), 0, rows)
        except BaseException as exc:  # noqa: BLE001 - kept for the master's thread
            if not self._threaded:  # a signal's exception, or the write's, in the master's own thread
                self.error, self._raised = exc, True  # nothing more is written: the files stay as they are
                raise
            self.error = exc if isinstance(exc, OutputError) else self._describe(exc, k0 + lo, k0 + lo + rows)
        finally:
            for _, block, _, _, last in batch:
                if last:
                    self._pool.put(block)
        return True if after is _NOTHING else self._serve(after)

    def _finish_chunk(self) -> None:
        """The summary takes the rows of the chunk so far (a flush, the end)."""
        try:
            if self.error is None:
                self._summarize()
        except BaseException as exc:  # noqa: BLE001 - kept for the master's thread
            self.error = exc

    def _write(self, k0: int, block: np.ndarray, lo: int, hi: int) -> None:
        """Rows lo:hi of ``block`` (rows k0+lo ... of the run) into every file, or into none
        (each file is cut back); then into the summary's chunk."""
        rows = block[lo:hi]
        ks = k0 + np.arange(lo, hi)
        times = ks * self.h
        marks = [f.mark() for f in self.files]
        try:
            self._where = "commands/<robot>.csv"
            CSVRows.append_each(self._commands, times, rows[:, :, self._cmd_cols])
            self._where = str(self.signals.path.name)
            if self.stride == 1:
                self.signals.append(times, rows)
            else:
                keep = ks % self.stride == 0
                self.signals.append(times[keep], rows[keep])
            if time.perf_counter() - self._synced >= FLUSH_EVERY:
                self.signals.sync()
                self._synced = time.perf_counter()
        except BaseException:
            self._rollback(marks)
            with contextlib.suppress(WriterError):  # the write's own error is the one to report
                self._summarize()  # the summary covers exactly the rows on disk
            raise
        self._stage_rows(k0 + lo, rows, marks)

    def _stage_rows(self, k: int, rows: np.ndarray, marks: list) -> None:
        """Rows of the run from ``k`` on, on disk from the files' ``marks`` on, into the
        summary's chunks (row 0 alone, then :attr:`_chunk` rows at a time)."""
        done = 0
        while done < len(rows):
            if self._staged == 0:
                self._stage_k = k + done
                self._stage_marks = marks if done == 0 else [f.mark() for f in self.files]
            end = 1 if self._stage_k == 0 else self._chunk - (self._stage_k - 1) % self._chunk
            take = min(len(rows) - done, end - self._staged)
            self._stage[self._staged:self._staged + take] = rows[done:done + take]
            self._staged += take
            done += take
            if self._staged == end:
                self._summarize()

    def _summarize(self) -> None:
        """The rows of the chunk so far into the summary; if it fails, they leave the files
        again (the summary and the files cover the same rows)."""
        m = self._staged
        if not m:
            return
        self._where = "summary.json"
        try:
            self.summary.update((self._stage_k + np.arange(m)) * self.h, self._stage[:m])
        except BaseException as exc:
            self._rollback(self._stage_marks)
            if not isinstance(exc, Exception):  # a signal's, without a writer thread: it stays what it is
                raise
            raise self._describe(exc, self._stage_k, self._stage_k + m) from exc
        finally:
            self._staged = 0

    def _rollback(self, marks: list) -> None:
        for f, mark in zip(self.files, marks):
            with contextlib.suppress(OSError):
                f.rollback(mark)

    def _describe(self, exc: BaseException, k_lo: int, k_hi: int) -> WriterError:
        """The writer's own failure (not a write's), naming the file and the rows."""
        what = "updating the summary" if self._where == "summary.json" else f"formatting the rows for {self._where}"
        if isinstance(exc, OutputError):
            return exc
        err = WriterError(0, f"{what} failed on the rows of t = {k_lo * self.h:.6g} ... {(k_hi - 1) * self.h:.6g} s "
                             f"({type(exc).__name__}: {exc}); the rows before them are on disk and in summary.json. "
                             "This is a bug: please report it with the run folder")
        err.__cause__ = exc
        return err
