"""Termination signals and the hung-FMU watchdog of a run in the main thread.

While a :class:`RunGuard` is active, SIGINT, SIGTERM and SIGHUP are blocked in
the main thread and taken by a watcher thread instead. That thread

- turns a signal into an exception in the main thread (``KeyboardInterrupt``
  for SIGINT, :class:`~orchestrator.errors.Terminated` for the others), so the
  run stops at the next Python instruction and writes its folder;
- if the main thread does not come back within ``grace`` s (it is stuck inside
  an FMU call, where Python cannot interrupt it), or if no row was recorded
  for ``step_timeout`` s (a hung FMU), calls ``on_abandon(message, code)`` to
  write the folder from the rows flushed so far, then ends the process with
  exit status ``code``;
- during :meth:`RunGuard.finishing` only says it is still writing, so a second
  Ctrl-C cannot tear the folder.

Only the process that owns the terminal should use it: the command line.
"""
from __future__ import annotations

import _thread
import os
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


def _raise_terminated(signum, frame):
    name = signal.Signals(signum).name
    raise Terminated(f"terminated by {name}", signum)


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
    """

    def __init__(self, heartbeat: Callable[[], int], describe: Callable[[], str],
                 on_abandon: Callable[[str, int], None], step_timeout: float = 10.0, grace: float = 3.0,
                 stream=None):
        self.heartbeat, self.describe, self.on_abandon = heartbeat, describe, on_abandon
        self.step_timeout, self.grace = step_timeout, grace
        self.stream = stream or sys.stderr
        self.signum: int | None = None
        self._finishing = False
        self._done = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> "RunGuard":
        if threading.current_thread() is not threading.main_thread():
            return self  # signals reach only the main thread; nothing to guard
        self._old = {s: signal.signal(s, _raise_terminated) for s in (signal.SIGTERM, signal.SIGHUP)}
        self._old[signal.SIGINT] = signal.signal(signal.SIGINT, signal.default_int_handler)
        self._old_xfsz = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a core dump
        signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
        self._thread = threading.Thread(target=self._watch, name="lvca-guard", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        if self._thread is None:
            return
        self._done.set()
        self._thread.join()
        signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)
        for s, old in self._old.items():
            signal.signal(s, old)
        signal.signal(signal.SIGXFSZ, self._old_xfsz)

    @contextmanager
    def finishing(self):
        """Signals are only acknowledged while the folder is written."""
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
        beat, since = self.heartbeat(), time.monotonic()
        asked: float | None = None
        while not self._done.is_set():
            got = signal.sigtimedwait(SIGNALS, 0.1)
            now = time.monotonic()
            if got is not None:
                if self._finishing:
                    self._say("still writing the run folder; it will be complete in a moment")
                elif asked is None:
                    self.signum, asked = got.si_signo, now
                    _thread.interrupt_main(got.si_signo)
                else:  # a second signal: the user means it
                    asked = now - self.grace
            if self._finishing:
                continue
            if asked is not None and now - asked >= self.grace:
                name = signal.Signals(self.signum).name
                self._abandon(f"{name} received while the run was inside {self.describe()}, which did not "
                              f"return within {self.grace:g} s; stopped there", EXIT[self.signum])
                return
            b = self.heartbeat()
            if b != beat:
                beat, since = b, now
            elif now - since >= self.step_timeout:
                self._abandon(f"{self.describe()} did not return within step_timeout = {self.step_timeout:g} s: "
                              "the FMU hangs (or is slower than that: raise step_timeout in the scenario or "
                              "--step-timeout; isolation = \"process\" / --isolate stops only the FMU)", 1)
                return

    def _abandon(self, message: str, code: int) -> None:
        self._finishing = True
        self._say(message)
        try:
            self.on_abandon(message, code)
        finally:
            os._exit(code)
