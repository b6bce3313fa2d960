"""``live/commands.csv``: every command a live run received, streamed as each one's fate is known.

One row per command, in arrival order: ``robot, station, seq, client_time`` (as the
station sent them, empty if not), ``arrival`` (s of board time since the run's start,
negative for a command sent in the lobby), ``applied_step`` (the step k whose plants
received it first; empty if a later command replaced it first, or it aged past the
dead-man time before any step), ``v_ref, omega_ref`` (m/s, rad/s, as applied: after
clamping) and ``clamped`` (1 if either value was beyond the limits).

``live/events/<robot>.csv`` (:class:`EventLog`): the research log of the robot's stations
(keys, touches, UI, tab visibility, send rate, latency, docs/live.md), one row per event:
``received`` (s of board time since the run's start, as ``arrival`` above), ``t`` (s, the
page's own clock), ``kind`` and ``detail`` (JSON text).
"""
from __future__ import annotations

import csv
import threading
from pathlib import Path
from typing import Callable

from ..output.folder import run_file

HEADER = "robot,station,seq,client_time,arrival,applied_step,v_ref,omega_ref,clamped"
#: s of board time between two flushes of the file
FLUSH_PERIOD = 1.0


def _cell(value) -> str:
    if value is None:
        return ""
    return repr(float(value)) if isinstance(value, float) else str(value)


class CommandLog:
    """Streams the settled commands of ``board`` to ``path``.

    ``origin()`` returns the board time (s) of the run's start, or None before it; rows
    are written only once it is known, so that ``arrival`` is relative to it.
    """

    def __init__(self, path: Path, board, origin: Callable[[], float | None]):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.board, self.origin = board, origin
        self._file = open(self.path, "w", encoding="utf-8", newline="")
        self._csv = csv.writer(self._file, lineterminator="\n")  # a station's id may hold a comma
        self._file.write(HEADER + "\n")
        self._file.flush()
        self._flushed = board.clock()
        self._lock = threading.Lock()  # the watchdog's thread may close the log while the master writes

    def _settled(self, cmd, now: float) -> bool:
        # a command older than the dead-man time when no step took it can never be applied
        return (cmd.applied_step is not None or cmd.superseded
                or now - cmd.arrival > self.board.seats[cmd.robot].limits.dead_man)

    def write(self, final: bool = False) -> None:
        """Write the commands settled so far (all of them if ``final``), in arrival order."""
        with self._lock:
            if self._file is None:
                return
            t0 = self.origin()
            now = self.board.clock()
            if t0 is None:
                if not final:
                    return
                t0 = now  # the run never started: arrivals count back from its end
            commands = self.board.commands  # a deque the server's thread appends to: pop from the left only
            rows = []
            while commands:
                cmd = commands[0]
                if not final and not self._settled(cmd, now):
                    break
                rows.append([_cell(v) for v in (
                    cmd.robot, cmd.station, cmd.seq, cmd.client_time, cmd.arrival - t0, cmd.applied_step,
                    cmd.v_ref, cmd.omega_ref, int(cmd.clamped))])
                commands.popleft()  # written: the board keeps no command it no longer needs
            self._csv.writerows(rows)
            if final or now - self._flushed >= FLUSH_PERIOD:
                self._file.flush()
                self._flushed = now

    def close(self) -> None:
        """Write every remaining command and close the file."""
        self.write(final=True)
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None


EVENTS_HEADER = ("received", "t", "kind", "detail")


class EventLog:
    """Streams the research-log events of ``board`` (:meth:`Board.log_events`) to
    ``folder/live/events/<robot>.csv``, one file per live robot, once the run's start
    (``origin()``, board time s) is known, as :class:`CommandLog` does."""

    def __init__(self, folder: Path, board, origin: Callable[[], float | None]):
        self.board, self.origin = board, origin
        self._files, self._csv = {}, {}
        for robot in sorted(board.seats):
            path = run_file(Path(folder), "live", "events", f"{robot}.csv")
            path.parent.mkdir(parents=True, exist_ok=True)
            f = self._files[robot] = open(path, "w", encoding="utf-8", newline="")
            self._csv[robot] = csv.writer(f, lineterminator="\n")  # the detail's JSON holds commas
            self._csv[robot].writerow(EVENTS_HEADER)
            f.flush()
        self._flushed = board.clock()
        self._lock = threading.Lock()

    def write(self, final: bool = False) -> None:
        """Write the events received so far (before the start: only when ``final``)."""
        with self._lock:
            if not self._files:
                return
            t0 = self.origin()
            now = self.board.clock()
            events = self.board.events
            if t0 is None:
                if not final:
                    return
                t0 = now
            while events:
                robot, received, t, kind, detail = events.popleft()
                self._csv[robot].writerow((repr(received - t0), repr(t), kind, detail))
            if final or now - self._flushed >= FLUSH_PERIOD:
                for f in self._files.values():
                    f.flush()
                self._flushed = now

    def close(self) -> None:
        """Write every remaining event and close the files."""
        self.write(final=True)
        with self._lock:
            for f in self._files.values():
                f.close()
            self._files = {}
