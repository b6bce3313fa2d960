"""Where the stations meet the master: the one object both threads share.

The server's thread (:mod:`orchestrator.live.server`) calls the station side:
:meth:`Board.claim`, :meth:`Board.command`, :meth:`Board.done`,
:meth:`Board.release`, :meth:`Board.request_start` and :meth:`Board.snapshot`.
The master's thread calls the master side: :meth:`Board.publish` after the
blocks of each step, :meth:`Board.wait_start` before the first paced step, and
:meth:`Board.take` for each live robot's command at each step. Every method
holds one lock for a few attribute reads and writes, so neither side waits on
the other for longer than that.

Times on the board are seconds of :meth:`Board.clock`, a monotonic clock whose
zero is the board's creation; they are comparable across both threads.
"""
from __future__ import annotations

import threading
import time
from array import array
from collections import deque
from dataclasses import dataclass, field

import numpy as np

# a seat's limits are the live operator's (orchestrator/operators/live.py): operators is below live
from ..operators.live import DEAD_MAN, LiveLimits

#: research-log events one live robot's stations may leave in a run (``live/events/<robot>.csv``);
#: more are refused, so that a runaway page cannot fill the disk
LOG_MAX_EVENTS = 200_000


class Refused(Exception):
    """A station's request that the board cannot grant.

    ``field`` is the message field at fault (``"robot"``, ``"v_ref"`` ...),
    ``value`` the value received; ``str(self)`` says what to do.
    """

    def __init__(self, field: str, value: object, message: str):
        super().__init__(message)
        self.field = field
        self.value = value


@dataclass
class Command:
    """One command as the board received it; ``v_ref`` and ``omega_ref`` after clamping.

    ``arrival`` and ``applied_at`` are board-clock times (s). ``applied_step`` is the
    step k whose plants received the command first, None while it is pending or once a
    later command replaced it before any step (``superseded``).
    """

    robot: str
    station: str
    v_ref: float
    omega_ref: float
    arrival: float
    clamped: bool
    seq: int | None = None
    client_time: float | None = None
    echo: float | None = None
    applied_step: int | None = None
    applied_at: float | None = None
    superseded: bool = False


@dataclass(frozen=True)
class Snapshot:
    """The bus after the blocks of step ``k`` (t = k*h s), published at board time ``stamp`` (s).

    ``data`` is a private copy, shape (n_robots, len(SIGNALS)), columns of
    :data:`orchestrator.units.SIGNALS`.
    """

    k: int
    t: float
    stamp: float
    data: np.ndarray
    status: str


#: the counters of each seat (summary "live" "stations")
COUNTS = ("commands", "applied", "superseded", "clamped", "dropped", "errors")


@dataclass
class _Seat:
    limits: LiveLimits
    holder: str | None = None
    #: the newest command received, the one before it, and the one the master holds now
    latest: Command | None = None
    before: Command | None = None
    current: Command | None = None
    done: bool = False
    released_at: float | None = None
    #: samples per metric name (s), e.g. "state_to_send", "round_trip", "command_to_step"
    metrics: dict[str, array] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COUNTS, 0))
    connects: int = 0
    #: the research log's counts (summary "live" "stations" "events"): frames and events kept, frames refused
    log: dict[str, int] = field(default_factory=lambda: {"frames": 0, "events": 0, "refused": 0})


def _sample(seat: _Seat, metric: str, value: float) -> None:
    samples = seat.metrics.get(metric)
    if samples is None:
        samples = seat.metrics[metric] = array("d")  # 8 bytes a sample, no object each
    samples.append(value)


class Board:
    """The live robots' seats, their latest commands, and the latest state.

    Parameters
    ----------
    robot_names : list of str
        Every robot of the scenario, in bus order.
    live : dict of str to LiveLimits
        The robots driven by people, by name.
    auto_start : bool
        Start once every live robot is taken (a study's trial waits for the experimenter instead).
    station_start : bool
        Whether a station's ``start`` may start the run (not in a study: :meth:`start_now` only).
    """

    def __init__(self, robot_names: list[str], live: dict[str, LiveLimits], auto_start: bool = True,
                 station_start: bool = True):
        unknown = sorted(set(live) - set(robot_names))
        if unknown:
            raise ValueError(f"live robots {unknown} are not among the scenario's robots {robot_names}")
        self.robot_names = list(robot_names)
        self.index = {name: i for i, name in enumerate(robot_names)}
        self.seats = {name: _Seat(limits) for name, limits in live.items()}
        #: the commands received and not yet consumed by the command log, in arrival order
        #: (:class:`orchestrator.live.record.CommandLog` pops them once settled)
        self.commands: deque[Command] = deque()
        #: research-log events received and not yet written: (robot, board time s, page t s, kind, detail
        #: JSON text), in arrival order (:class:`orchestrator.live.record.EventLog` pops them)
        self.events: deque[tuple[str, float, float, str, str]] = deque()
        self.auto_start, self.station_start = auto_start, station_start
        self.status = "waiting"
        self.started = threading.Event()
        #: what started the run ("every live robot taken" or "start request"), set where it happened
        self.started_by: str | None = None
        self.ended = threading.Event()
        self.end_reason: str | None = None
        #: board time (s) at which the pacer released the current step: every live robot's
        #: command for that step is the one received before this one instant
        self.released: float | None = None
        self._lock = threading.Lock()
        self._epoch = time.perf_counter()
        self._snapshot: Snapshot | None = None

    def clock(self) -> float:
        """Board time (s): monotonic, zero at the board's creation."""
        return time.perf_counter() - self._epoch

    # -- the stations' side ---------------------------------------------------------

    def _seat(self, robot: str) -> _Seat:
        seat = self.seats.get(robot)
        if seat is None:
            if robot in self.index:
                raise Refused("robot", robot, f"robot {robot!r} is not live: its operator is modelled; "
                                              f"live robots: {sorted(self.seats)}")
            raise Refused("robot", robot, f"no robot {robot!r} in this run; robots: {self.robot_names}")
        return seat

    def claim(self, robot: str, station: str) -> None:
        """Give ``robot`` to ``station``; raises :class:`Refused` if it is taken or not live."""
        with self._lock:
            seat = self._seat(robot)
            if self.ended.is_set():
                raise Refused("robot", robot, f"the run has ended ({self.end_reason}); no robot can be taken now")
            if seat.holder is not None:
                raise Refused("robot", robot, f"robot {robot!r} is already driven by another station; "
                                              f"free live robots: {self._free()}")
            seat.holder = station
            seat.done = False
            seat.connects += 1
            if self.auto_start and all(s.holder is not None for s in self.seats.values()):
                self._start("every live robot taken")

    def _start(self, why: str) -> None:
        # under the lock: the first reason to start is the one recorded
        if not self.started.is_set():
            self.started_by = why
            self.started.set()

    def _free(self) -> list[str]:
        return sorted(name for name, s in self.seats.items() if s.holder is None)

    def free(self) -> list[str]:
        """The live robots no station holds."""
        with self._lock:
            return self._free()

    def holder(self, robot: str) -> str | None:
        """The station that holds ``robot``, or None."""
        with self._lock:
            seat = self.seats.get(robot)
            return None if seat is None else seat.holder

    def release(self, robot: str, station: str) -> None:
        """``station`` lets go of ``robot`` (it disconnected): the robot's commands fall to 0 now."""
        with self._lock:
            seat = self.seats.get(robot)
            if seat is not None and seat.holder == station:
                seat.holder = None
                seat.released_at = self.clock()
                # the station's last command must not come back if it (or another) takes the robot again
                seat.latest = seat.before = seat.current = None

    def command(self, robot: str, station: str, v_ref: float, omega_ref: float, seq: int | None = None,
                client_time: float | None = None, echo: float | None = None) -> Command:
        """Take a command (m/s, rad/s) for the next step; values beyond the limits are clamped.

        The caller has checked that the values are finite numbers. Raises
        :class:`Refused` if ``station`` does not hold ``robot``.
        """
        arrival = self.clock()
        with self._lock:
            seat = self._seat(robot)
            if seat.holder != station:
                raise Refused("robot", robot, f"this station does not hold robot {robot!r}; take it first")
            lim = seat.limits
            v = min(max(v_ref, -lim.v_max), lim.v_max)
            w = min(max(omega_ref, -lim.omega_max), lim.omega_max)
            cmd = Command(robot, station, float(v), float(w), arrival, v != v_ref or w != omega_ref,
                          seq, client_time, echo)
            counts = seat.counts
            if seat.latest is not None and seat.latest.applied_step is None:
                seat.latest.superseded = True
                counts["superseded"] += 1
            seat.before, seat.latest = seat.latest, cmd
            counts["commands"] += 1
            counts["clamped"] += cmd.clamped
            self.commands.append(cmd)
        return cmd

    def done(self, robot: str, station: str) -> None:
        """``station``'s operator has finished with ``robot``."""
        with self._lock:
            seat = self._seat(robot)
            if seat.holder != station:
                raise Refused("robot", robot, f"this station does not hold robot {robot!r}")
            seat.done = True

    def request_start(self) -> None:
        """A station's start: start the run now, without waiting for every live robot to be taken.

        Raises :class:`Refused` when stations may not start it (a study's trial: the experimenter does).
        """
        if not self.station_start:
            raise Refused("type", "start", "in a study the experimenter starts each trial; wait for the start")
        with self._lock:
            self._start("start request")

    def start_now(self, why: str) -> None:
        """Start the run now (the experimenter's start, ``why`` in words for summary "live" "started_by")."""
        with self._lock:
            self._start(why)

    def seated(self) -> bool:
        """Whether every live robot is held by a station now."""
        with self._lock:
            return all(s.holder is not None for s in self.seats.values())

    def log_events(self, robot: str, station: str, events: list[tuple[float, str, str]]) -> None:
        """Keep a research-log frame of ``station``, which holds ``robot``: events (page t s, kind,
        detail JSON text). Raises :class:`Refused` (the frame is not kept) if it does not hold the
        robot, or once the robot's stations have left :data:`LOG_MAX_EVENTS` events."""
        arrival = self.clock()
        with self._lock:
            seat = self._seat(robot)
            if seat.holder != station:
                raise Refused("robot", robot, f"this station does not hold robot {robot!r}")
            if seat.log["events"] + len(events) > LOG_MAX_EVENTS:
                seat.log["refused"] += 1
                raise Refused("events", len(events), f"robot {robot!r} has logged {seat.log['events']} events, "
                                                     f"the most a run keeps is {LOG_MAX_EVENTS}; send fewer")
            seat.log["frames"] += 1
            seat.log["events"] += len(events)
            self.events.extend((robot, arrival, t, kind, detail) for t, kind, detail in events)

    def log_refused(self, robot: str) -> None:
        """Count a research-log frame of ``robot``'s station refused by the server's checks."""
        with self._lock:
            self.seats[robot].log["refused"] += 1

    def record(self, robot: str, metric: str, value: float) -> None:
        """Keep one sample (s) of a station's ``metric`` ("state_to_send", "round_trip", ...)."""
        with self._lock:
            _sample(self.seats[robot], metric, value)

    def count(self, robot: str, name: str, n: int = 1) -> None:
        """Add ``n`` to a station's counter ``name`` (one of :data:`COUNTS`, e.g. "errors", "dropped")."""
        with self._lock:
            self.seats[robot].counts[name] += n

    def snapshot(self) -> Snapshot | None:
        """The latest published state, or None before the first."""
        return self._snapshot

    # -- the master's side -----------------------------------------------------------

    def publish(self, k: int, t: float, data: np.ndarray) -> None:
        """Publish the bus of step ``k`` (t in s) for the stations."""
        self._snapshot = Snapshot(k, t, self.clock(), data.copy(), self.status)

    def wait_start(self, poll: float = 0.1) -> float:
        """Block until every live robot is taken or a start is requested; return the board time (s).

        Waits in slices of ``poll`` s, so that Ctrl-C reaches the waiting thread.
        """
        while not self.started.wait(poll):
            pass
        self.status = "running"
        return self.clock()

    def take(self, robot: str, k: int, now: float) -> tuple[float, float]:
        """The command (m/s, rad/s) of ``robot`` for step ``k``, at board time ``now`` (s).

        Zero-order hold of the latest command received before ``now``; (0, 0) before the
        first, after its station let go (also once another station has taken the robot and
        not yet sent one), or when it is older than the dead-man time. A command that
        arrived after ``now`` (the server's thread got the lock between the master's clock
        reading and this call) waits for the next step.
        """
        with self._lock:
            seat = self.seats[robot]
            cmd = seat.latest
            if cmd is not None and cmd.arrival > now:
                cmd = seat.before if seat.before is not None and seat.before.arrival <= now else seat.current
                if cmd is not None and cmd.superseded and cmd.applied_step is None:
                    cmd.superseded = False  # the one that superseded it is for a later step
                    seat.counts["superseded"] -= 1
            if (cmd is None or seat.holder is None or cmd.station != seat.holder
                    or now - cmd.arrival > seat.limits.dead_man):
                return 0.0, 0.0
            if cmd.applied_step is None:
                cmd.applied_step, cmd.applied_at = k, now
                seat.current = cmd
                seat.counts["applied"] += 1
                _sample(seat, "command_to_step", now - cmd.arrival)
            return cmd.v_ref, cmd.omega_ref

    def all_done(self) -> bool:
        """Whether the live operators have finished: at least one live robot has been taken,
        and the operator of every live robot ever taken has said done (a robot nobody took,
        in a run started by a start request, does not hold the run)."""
        with self._lock:
            taken = [s for s in self.seats.values() if s.connects]
            return bool(taken) and all(s.done for s in taken)

    def finish(self, reason: str) -> None:
        """The run has ended (``reason`` in words)."""
        self.status = "ended"
        self.end_reason = reason
        self.ended.set()
        self.started.set()  # a run stopped while waiting must not wait on
