"""A live run: people at operator stations drive robots, against the wall clock (``lvca live``).

:func:`run_live` runs the scenario through :func:`orchestrator.run.run_to_folder`, the
same master, units, filter and plants as ``lvca run``, with a :class:`~.pacing.Pacer`
first and a :class:`~.pacing.Publisher` last among the blocks, the live robots'
:class:`~orchestrator.operators.LiveSource` reading the :class:`~.board.Board`, and a
:class:`~.server.LiveServer` in a thread of its own for the stations. Besides what
``lvca run`` writes, the folder gets ``live/commands.csv`` (:mod:`.record`) and the
summary a ``"live"`` section (docs/live.md).
"""
from __future__ import annotations

import dataclasses
import signal
import sys
from pathlib import Path
from typing import Callable


from ..errors import LVCAError, Problem, ScenarioError, Terminated
from ..master import Interrupted, ProgressCallback, RunResult
from ..operators import LiveSource, live_robots
from ..output.folder import run_file, write_atomic
from ..run import RunHooks, replay_toml, run_to_folder
from ..scenario import Scenario
from ..summary import robot_contact_events, robot_min_separation
from .board import Board
from .info import run_info
from .pacing import Pacer, Publisher, lateness_warning, ms_figures
from .record import CommandLog, EventLog

#: the run folder's file of every command received
COMMANDS = Path("live") / "commands.csv"


class ListenError(LVCAError):
    """The stations' server cannot listen at the address given (``str`` says which and what to do)."""


def make_live(scenario: Scenario, names: list[str] | str) -> Scenario:
    """``scenario`` with the robots ``names`` (a list, or ``"all"``) driven live.

    Each gets ``[robots.operator] type = "live"`` with the default keys, whatever its
    operator was. Raises :class:`ScenarioError` naming an unknown robot.
    """
    every = scenario.robot_names
    names = list(every) if names == "all" else list(names)
    unknown = [n for n in names if n not in every]
    if unknown or not names:
        raise ScenarioError([Problem(str(scenario.path), "--live", ",".join(unknown) or "",
                                     f"no robot of this name; give robot names among {every}, comma-separated, "
                                     "or all")])
    robots = [dataclasses.replace(r, operator={"type": "live"}, source=LiveSource(r.v_max))
              if r.name in names else r for r in scenario.robots]
    return dataclasses.replace(scenario, robots=robots)


def station_figures(board: Board, robot: str) -> dict:
    """summary.json's "live" "stations" entry of one live robot (times in ms)."""
    seat = board.seats[robot]
    metrics = seat.metrics
    return {
        "connects": seat.connects, **seat.counts,
        "command_to_step_ms": ms_figures(metrics.get("command_to_step", [])) or {"n": 0, "median": None,
                                                                         "p99": None, "max": None},
        "state_to_send_ms": ms_figures(metrics.get("state_to_send", [])),
        "round_trip_ms": ms_figures(metrics.get("round_trip", [])),
        "events": dict(seat.log),  # the research log: frames and events kept, frames refused
    }


def robot_result(summary: dict, robot: str) -> dict | None:
    """The ``ended`` frame's ``result`` of ``robot`` from the run's summary (docs/live-protocol.md, ended):
    arrived and when (s), the final distance to its goal (m), its contacts (footprint overlap events with
    robots and obstacles) and its minimum footprint separation to another robot (m, negative: overlap);
    None without the robot's figures (no row)."""
    entry = (summary.get("robots") or {}).get(robot)
    if entry is None or not summary.get("rows_written"):
        return None
    reached = entry.get("completion_time")
    contacts = robot_contact_events(summary, robot) + (entry.get("obstacle_contacts") or {}).get("events", 0)
    return {"robot": robot, "arrived": reached is not None, "time_s": reached,
            "goal_distance_m": entry.get("final_distance_to_goal"), "contacts": int(contacts),
            "min_separation_m": robot_min_separation(summary, robot)}


def ended_by(result: RunResult | None, error: BaseException | None) -> str:
    """What ended a live run, in words (summary "live" "ended_by")."""
    if error is None:
        return result.ended if result is not None and result.ended else "t_end"
    if isinstance(error, Interrupted):
        return "interrupted"
    if isinstance(error, Terminated):
        return f"terminated ({signal.Signals(error.signum).name})"
    return f"failed: {type(error).__name__}"


class _Session(RunHooks):
    """The live parts of one run_to_folder call: the board, the server, the pacing units, the log."""

    # a second's block of rows at h = 1 ms takes some 20 ms to write for 20 robots, which the
    # next steps would start late by; blocks of 20 ms cost about 0.2 ms each
    flush_every = 0.02

    def __init__(self, scenario: Scenario, out_dir: Path, board: Board, serve, host: str, port: int,
                 state_rate: float, announce, stream=None):
        self.scenario, self.out_dir, self.board = scenario, Path(out_dir), board
        self.serve, self.host, self.port, self.state_rate, self.announce = serve, host, port, state_rate, announce
        self.stream = stream
        self.pacer = Pacer(board, scenario.n_steps)
        self.server = None
        self.reason: str | None = None
        self.log: CommandLog | None = None
        self.events: EventLog | None = None
        self.address: tuple[str, int] | None = None
        self.listening: float | None = None  # board time (s) the server started to listen
        self.live = {}

    def units(self, units: list) -> list:
        # the folder is ready and the plants are loaded: from now on a station can take a robot
        self.log = CommandLog(run_file(self.out_dir, *COMMANDS.parts), self.board, lambda: self.pacer.t0)
        self.events = EventLog(self.out_dir, self.board, lambda: self.pacer.t0)
        server = self.serve(self.board, run_info(self.scenario), self.host, self.port, self.state_rate)
        try:
            self.address = server.start()
        except OSError as exc:
            raise ListenError(str(exc)) from exc  # the server's message names the address and the fix
        self.server = server
        self.listening = self.board.clock()
        if self.announce is not None:
            self.announce(*self.address, sorted(self.board.seats))
        return [self.pacer, *units, Publisher(self.board, self.log, self.events)]

    def heartbeat(self) -> int:
        return self.pacer.beats

    def summary(self, result: RunResult | None, error: BaseException | None) -> dict:
        reason = self.reason = ended_by(result, error)
        if result is None:
            self.stop(reason)  # the watchdog's thread: the process ends after this summary
        elif not self.board.ended.is_set():
            self.board.finish(reason)  # the stations' ended, with each one's result, once the summary is known
        for log in (self.log, self.events):
            if log is not None:
                log.close()
        if result is not None and 0 < result.rows < result.n_steps + 1:
            # the replay ends where the run did, so that it has the same rows
            short = dataclasses.replace(self.scenario, t_end=(result.rows - 1) * self.scenario.h)
            write_atomic(run_file(self.out_dir, "replay.toml"), replay_toml(short, self.out_dir))
        elif result is None or not result.rows:
            # no row, nothing to replay: a replay.toml would rerun the whole scenario with no commands
            run_file(self.out_dir, "replay.toml").unlink(missing_ok=True)
        board = self.board
        host, port = self.address if self.address is not None else (self.host, None)
        paced = None if self.pacer.t0 is None else board.clock() - self.pacer.t0
        self.live = {
            "host": host, "port": port, "robots": sorted(board.seats),
            "started_by": self.pacer.started_by, "ended_by": reason,
            "waited": None if self.pacer.t0 is None or self.listening is None else self.pacer.t0 - self.listening,
            "pacing": self.pacer.figures(result.rows if result is not None else 0),
            "stations": {name: station_figures(board, name) for name in sorted(board.seats)},
            "run_wall_time": paced,
        }
        extra = {"live": self.live}
        warning = lateness_warning(self.live["pacing"])
        if warning is not None:
            print(f"lvca: warning: {warning}", file=self.stream or sys.stderr, flush=True)
            extra["warnings"] = [warning]
        if paced and result is not None and result.rows:
            # the lobby is no part of the run: its real-time factor is that of the paced steps
            extra["real_time_factor"] = (result.rows - 1) * self.scenario.h / paced
        return extra

    def stop(self, reason: str, results: dict | None = None) -> None:
        """End the board and the server (once); ``results``: each live robot's ended result."""
        if not self.board.ended.is_set():
            self.board.finish(reason)
        if self.server is not None:
            server, self.server = self.server, None
            server.stop(reason, str(self.out_dir), results)

    def end(self, reason: str, results: dict | None) -> None:
        """Send the stations ``ended`` but keep serving (a study's questionnaire); :meth:`stop` closes."""
        if not self.board.ended.is_set():
            self.board.finish(reason)
        if self.server is not None:
            self.server.end(reason, str(self.out_dir), results)


def _server(board, info, host, port, state_rate):
    from .server import LiveServer  # the network side, with websockets: only for a live run

    return LiveServer(board, info, host, port, state_rate)


def run_live(scenario: Scenario, out_dir: Path, host: str = "127.0.0.1", port: int = 8765,
             state_rate: float = 50.0, live_names: list[str] | str | None = None,
             progress: ProgressCallback | None = None, log=None, *, guard: bool = False,
             announce: Callable[[str, int, list[str]], None] | None = None, serve=None,
             board_options: dict | None = None, after: Callable[[dict], None] | None = None) -> tuple[RunResult, dict]:
    """Run ``scenario`` live into ``out_dir``; return the result (no rows) and the summary.

    Parameters
    ----------
    scenario : Scenario
        Its robots with ``type = "live"`` operators (and those of ``live_names``) are
        driven from operator stations; the others keep their sources.
    out_dir : Path
        The run folder (as for ``lvca run``).
    host, port : str, int
        Where the stations' server listens (port 0: a free one).
    state_rate : float
        States sent to each station per second (Hz).
    live_names : list of str or "all", optional
        Robots to drive live whatever their operator (:func:`make_live`).
    progress, log
        As for :func:`orchestrator.run.run_to_folder`.
    guard : bool
        Ctrl-C, SIGTERM and SIGHUP end the run cleanly (the command line's main thread).
    announce : callable, optional
        ``announce(host, port, live_robot_names)`` once the server listens.
    serve : callable, optional
        ``serve(board, info, host, port, state_rate)`` -> an object with ``start() ->
        (host, port)`` and ``stop(reason, folder, results)`` (and ``end``, the same without
        closing, with ``after``); default :class:`.server.LiveServer`.
    board_options : dict, optional
        :class:`.board.Board`'s ``auto_start`` and ``station_start`` (a study's trial: both False).
    after : callable, optional
        ``after(summary)`` once the run has ended and the stations have their ``ended``, while
        the server still serves (a study's questionnaire); the server closes when it returns.

    Raises
    ------
    ScenarioError
        No robot is live, or ``live_names`` names an unknown robot.
    OutputError
        The folder cannot be used. A server that cannot listen is the result's error, a
        :class:`ListenError`.
    """
    if live_names:
        scenario = make_live(scenario, live_names)
    names = live_robots(scenario)
    if not names:
        raise ScenarioError([Problem(str(scenario.path), "robots[].operator.type", None,
                                     'no robot is live; give one [robots.operator] type = "live", or run '
                                     "lvca live --live NAMES (or --live all)")])
    sources = {r.name: r.source for r in scenario.robots if r.name in names}
    board = Board(scenario.robot_names, {name: s.limits for name, s in sources.items()}, **(board_options or {}))
    for name, source in sources.items():
        source.attach(board, name)
    session = _Session(scenario, out_dir, board, serve or _server, host, port, state_rate, announce, log)
    results = None
    try:
        result, summary = run_to_folder(scenario, Path(out_dir), progress=progress, guard=guard, log=log,
                                        hooks=session)
        results = {name: robot_result(summary, name) for name in sorted(board.seats)}
        if after is not None and session.server is not None:
            session.end(session.reason or "the live session ended", results)
            after(summary)
    finally:
        # whatever happened, no station is left waiting
        session.stop(session.reason or "the live session ended", results)
    return result, summary
