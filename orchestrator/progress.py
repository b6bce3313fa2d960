"""Progress on stderr for long runs: one updating bar on a terminal, and a line
per tenth of the work otherwise (CI logs, pipes), or after :data:`QUIET_MAX` s
without one.

:class:`Ticker` redraws a caller's line from a thread every ``period`` s, so
the bar (its elapsed time and estimate) moves even while the work reports
nothing, e.g. during a slow step. :class:`RunProgress` is the line of a run (``lvca run``,
``lvca live``, a study's trials); :class:`LateProgress` starts it at the first step.
"""
from __future__ import annotations

import sys
import threading
import time
import weakref
from typing import Callable

#: s of wall time after which a log (not a terminal) gets a line even within a tenth
QUIET_MAX = 30.0


class ProgressBar:
    """Shows ``frac`` (0..1) of the work with a caller's text line; safe to call from two threads."""

    def __init__(self, stream=None):
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.stream.isatty()
        self.last_decile = -1
        self.open_line = False
        self.ended = False  # done or closed: ticks draw nothing more
        self._last_line = time.monotonic()
        self._lock = threading.Lock()

    def show(self, frac: float, line: str, redraw: bool = False) -> None:
        """Draw the bar; a ``redraw`` (a tick with no new work done) prints nothing to a log
        unless it has been quiet for :data:`QUIET_MAX` s."""
        with self._lock:
            if self.ended and redraw:
                return  # a late tick must not reopen a finished bar
            done = frac >= 1.0
            self.ended = done
            if self.tty:
                bar = "#" * int(30 * min(frac, 1.0))
                self.stream.write(f"\r[{bar:<30}] {line}\033[K")
                if done:
                    self.stream.write("\n")
            else:
                now = time.monotonic()
                new_decile = int(10 * frac) > self.last_decile and not redraw
                if not (new_decile or now - self._last_line >= QUIET_MAX):
                    return
                if new_decile:
                    self.last_decile = int(10 * frac)
                self._last_line = now
                self.stream.write(line + "\n")
            self.stream.flush()
            self.open_line = self.tty and not done

    def close(self) -> None:
        """End an unfinished bar's line (after Ctrl-C or a failure)."""
        with self._lock:
            self.ended = True
            if self.open_line:
                self.stream.write("\n")
                self.stream.flush()
                self.open_line = False


class Ticker:
    """Calls ``owner.tick()`` every ``period`` s from a daemon thread until :meth:`stop`,
    or until ``owner`` is garbage (a caller that forgets to stop cannot leave it running)."""

    def __init__(self, owner, period: float = 0.5):
        self._stop = threading.Event()
        self._thread = threading.Thread(target=_tick, args=(weakref.ref(owner), period, self._stop),
                                        name="lvca-progress", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)


def _tick(ref: Callable[[], object], period: float, stop: threading.Event) -> None:
    while not stop.wait(period):
        owner = ref()
        if owner is None:
            return
        try:
            owner.tick()
        except Exception:
            return  # a closed stream at exit: the bar is only a courtesy
        del owner


def clock(seconds: float) -> str:
    """``m:ss``, or ``h:mm:ss`` from an hour on."""
    m, s = divmod(int(round(seconds)), 60)
    return f"{m // 60:d}:{m % 60:02d}:{s:02d}" if m >= 60 else f"{m:d}:{s:02d}"


class RunProgress:
    """Progress of a run on stderr: simulated time, percentage, real-time factor, wall time
    elapsed and left.

    The master reports every n/200 steps; a :class:`Ticker` redraws
    the line every :attr:`TICK` s in between, so elapsed time, real-time factor and estimate
    move on even while a step takes long (the simulated time shown is the last reported).
    """

    #: s between redraws without a report
    TICK = 0.5

    def __init__(self, h: float, stream=None):
        self.h = h
        self.bar = ProgressBar(stream)
        self.t0 = time.perf_counter()
        self.state: tuple[int, int] | None = None  # (k, n) last reported, one assignment
        self._ticker = Ticker(self, self.TICK)

    def __call__(self, k: int, n: int) -> None:
        self.state = (k, n)
        self._draw(k, n, redraw=False)
        if k >= n:
            self._ticker.stop()

    def tick(self) -> None:
        """Redraw with the last reported step (the ticker's thread)."""
        state = self.state
        if state is not None:
            self._draw(*state, redraw=True)

    def close(self) -> None:
        """Stop redrawing and end an unfinished line (after Ctrl-C or a failure)."""
        self._ticker.stop()
        self.bar.close()

    def _draw(self, k: int, n: int, redraw: bool) -> None:
        wall = time.perf_counter() - self.t0
        rtf = k * self.h / wall if wall > 0 else float("inf")
        frac = k / n if n else 1.0
        left = "–" if k == 0 else clock(wall * (n - k) / k)
        self.bar.show(frac, f"t = {k * self.h:7.2f} / {n * self.h:.2f} s  {100 * frac:5.1f} %  "
                            f"{rtf:6.1f}x real time  {clock(wall)} elapsed, {left} left", redraw=redraw)


class LateProgress:
    """A :class:`RunProgress` started at the first step: a live run's wait for its stations is
    not run time. ``h`` is the communication step (s)."""

    def __init__(self, h: float):
        self.h, self.bar = h, None

    def __call__(self, k: int, n: int) -> None:
        if self.bar is None:
            self.bar = RunProgress(self.h)
        self.bar(k, n)

    def close(self) -> None:
        """Stop the bar, if it started (after Ctrl-C or a failure)."""
        if self.bar is not None:
            self.bar.close()
