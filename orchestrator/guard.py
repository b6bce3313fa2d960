"""Termination signals and the hung-FMU watchdog of a run in the main thread.

While a :class:`RunGuard` is active:

- SIGINT, SIGTERM and SIGHUP raise ``KeyboardInterrupt`` (SIGINT) or
  :class:`~orchestrator.errors.Terminated` in the main thread, once, so the run
  stops at the next Python instruction and writes its folder; a second signal
  while that happens only gets a "still writing" note, so it cannot tear the
  folder;
- a watcher thread hears every signal too (through the wakeup file descriptor,
  which the C-level handler writes even while the main thread is stuck inside
  an FMU call, where Python cannot interrupt it). If the main thread has not
  started to write the folder ``grace`` s after a signal, or if no row was
  recorded for ``step_timeout`` s (a hung FMU) while an FMU call was under way
  all that time (``fmu_state``: the master's own work, a slow block, is never
  timed), the thread calls
  ``on_abandon(message, code)`` to write the folder from the rows flushed so
  far, then ends the process with exit status ``code``; and after a second
  without a new row it calls ``on_idle()`` (write the rows kept so far), so
  rows reach the disk within a second even while one step takes long.

Only the process that owns the terminal should use it: the command line.
"""
from __future__ import annotations

import os
import select
import signal
import sys
import threading
import time
from contextlib import contextmanager
from typing import Callable

from .errors import Terminated

SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: Exit status after a signal: 128 + its number (130, 143, 129), as shells report it.
EXIT = {s: 128 + int(s) for s in SIGNALS}
#: s without a new row after which the watcher writes the rows kept so far
IDLE = 1.0


class RunGuard:
    """See the module docstring.

    Parameters
    ----------
    heartbeat : callable
        Returns a number that grows while the run progresses (rows recorded).
    describe : callable
        Returns what the run is doing now ("robot 'r1' (FMU ...) doStep at t = ..."),
        for the hung-FMU message.
    on_abandon : callable
        ``on_abandon(message, exit_code)``: write the folder from another thread.
    step_timeout : float
        s without progress before the run is declared hung (inf: never).
    fmu_state : callable, optional
        Returns (whether an FMU call is under way, FMU calls returned so far)
        (:meth:`orchestrator.master.Master.fmu_state`): only the time spent in one FMU call
        counts toward ``step_timeout``. None times every stretch without a new row.
    """

    def __init__(self, heartbeat: Callable[[], int], describe: Callable[[], str],
                 on_abandon: Callable[[str, int], None], step_timeout: float = 10.0, grace: float = 3.0,
                 stream=None, on_idle: Callable[[], object] | None = None,
                 fmu_state: Callable[[], tuple[bool, int]] | None = None):
        self.heartbeat, self.describe, self.on_abandon = heartbeat, describe, on_abandon
        self.fmu_state = fmu_state
        self.on_idle = on_idle
        self.step_timeout, self.grace = step_timeout, grace
        self.stream = stream or sys.stderr
        self.signum: int | None = None
        self._asked: float | None = None
        self._finishing = False
        self._deferring = 0
        self._pending: int | None = None
        self._writer = threading.Lock()  # whoever writes the folder holds it: main thread or watcher
        self._done = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> "RunGuard":
        if threading.current_thread() is not threading.main_thread():
            return self  # signals reach only the main thread; nothing to guard
        self._old = {s: signal.signal(s, self._on_signal) for s in SIGNALS}
        self._old_xfsz = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a core dump
        self._r, w = os.pipe()
        os.set_blocking(w, False)
        self._w = w
        self._old_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._watch, name="lvca-guard", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._thread is None:
            return
        self._done.set()
        os.write(self._w, b"\0")  # wake the watcher now rather than at its next timeout
        self._thread.join()
        signal.set_wakeup_fd(self._old_fd)
        for s, old in self._old.items():
            signal.signal(s, old)  # the command line ignores a repeat itself (orchestrator.cli.main)
        signal.signal(signal.SIGXFSZ, self._old_xfsz)
        os.close(self._r)
        os.close(self._w)

    def _on_signal(self, signum, frame) -> None:
        if self._finishing or self.signum is not None:
            if self._finishing:
                self._say("still writing the run folder; it will be complete in a moment")
            return
        self.signum = signum
        if self._deferring:
            self._pending = signum
            return
        self._raise(signum)

    @staticmethod
    def _raise(signum: int) -> None:
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise Terminated(f"terminated by {signal.Signals(signum).name}", signum)

    @contextmanager
    def deferred(self):
        """A signal that arrives meanwhile takes effect at the end (main thread only): a block of
        rows and the summary of it are written together, or not at all."""
        self._deferring += 1
        try:
            yield
        finally:
            self._deferring -= 1
        if not self._deferring and self._pending is not None:
            signum, self._pending = self._pending, None
            self._raise(signum)

    @contextmanager
    def finishing(self):
        """The main thread writes the folder; signals are only acknowledged meanwhile."""
        with self._writer:
            self._finishing = True
            try:
                yield
            finally:
                self._finishing = False

    def _say(self, text: str) -> None:
        try:
            print(f"\nlvca: {text}", file=self.stream, flush=True)
        except Exception:
            pass

    def _watch(self) -> None:
        beat, since, idle_done = self.heartbeat(), time.monotonic(), False
        stuck, last_calls = since, None  # since when one FMU call is under way (fmu_state)
        while not self._done.is_set():
            ready, _, _ = select.select([self._r], [], [], 0.1)
            now = time.monotonic()
            if self._done.is_set():
                return
            if ready:
                got = os.read(self._r, 64)
                if got and self._asked is None and not self._finishing:
                    self._asked, self._asked_signal = now, got[0]
            if self._finishing:
                continue
            if self._asked is not None and now - self._asked >= self.grace:
                signum = self.signum or self._asked_signal
                name = signal.Signals(signum).name
                self._abandon(f"{name} received while the run was inside {self.describe()}, which did not "
                              f"return within {self.grace:g} s; stopped there", EXIT[signum])
                return
            b = self.heartbeat()
            if b != beat:
                beat, since, idle_done = b, now, False
            elif not idle_done and now - since >= IDLE and self.on_idle is not None:
                # a slow step: the rows computed before it reach the disk anyway
                self.on_idle()
                idle_done = True
            if self.fmu_state is not None:
                # only one FMU call's own time is timed: not the master's work, nor a slow block
                in_fmu, calls = self.fmu_state()
                if not in_fmu or calls != last_calls:
                    stuck, last_calls = now, calls
            else:
                stuck = since
            if b == beat and now - max(since, stuck) >= self.step_timeout:
                self._abandon(f"{self.describe()} did not return within step_timeout = {self.step_timeout:g} s: "
                              "the FMU hangs (or is slower than that: raise step_timeout in the scenario or "
                              "--step-timeout; isolation = \"process\" / --isolate stops only the FMU)", 1)
                return

    def _abandon(self, message: str, code: int) -> None:
        if not self._writer.acquire(blocking=False):
            return  # the main thread came back and is writing the folder itself
        self._say(message)
        try:
            self.on_abandon(message, code)
        finally:
            os._exit(code)
