"""The live run's server: station files over HTTP, stations and rosbridge clients over WebSocket.

:class:`LiveServer` runs an asyncio loop in a daemon thread. One port serves

- HTTP GET: the station files (:func:`orchestrator.live.static.static_file`) and
  ``/api/session`` (JSON: mode, protocol, protocols, run_info, free robots, status; needs the token);
- WebSocket ``/operator/<robot>`` (drive one robot) and ``/watch`` (state only), the
  native protocol of :mod:`orchestrator.live.protocol`;
- WebSocket ``/`` and ``/rosbridge``: the rosbridge v2 subset of
  :mod:`orchestrator.live.rosbridge`;
- WebSocket ``/answer``: a study trial's questionnaire answers (``answer`` frames, checked by the
  study's desk, :class:`orchestrator.live.trial.TrialDesk`).

A study's trial (``study=``) keeps serving after the run's end, once every station has its
``ended`` (:meth:`LiveServer.end`), for the questionnaire, until :meth:`LiveServer.stop`.

Every request passes :class:`.access.Access` (Host, Origin, the session token of ``?token=``;
a rosbridge client may instead send the token in its ``auth`` op). Connections are capped per
kind and per IP address, so that /watch or rosbridge floods never lock an operator out.

Every ``1/state_rate`` s the loop sends the latest :meth:`Board.snapshot` to every
connection, encoded once for all (only each operator's ``you`` part is its own). The
master's thread must never wait on this one: the server only touches the board through
its short, locked methods, and the pacer (:mod:`.pacing`) lowers the interpreter's switch
interval during the run so that the master gets the GIL back within ~0.1 ms.
"""
from __future__ import annotations

import asyncio
import http
import json
import logging
import math
import threading
import urllib.parse
from dataclasses import dataclass

import websockets
from websockets.asyncio.server import ServerConnection, serve
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from ..units import COLUMN
from .access import Access, new_token
from .board import DEAD_MAN, Board, Command, Refused, Snapshot
from .cues import Cues
from .protocol import (PROTOCOL, PROTOCOLS, answered_message, asked_protocol, ended_message, error_message, number,
                       parse, parse_answer, state_head, state_message, welcome_message)
from .rosbridge import RosbridgeSession, publish_frame, ros_message, topic_parts
from .static import static_file

#: bytes a station may leave unread in its write buffer before it misses states
WRITE_BACKLOG = 1 << 16
#: largest frame (bytes) a client may send; a larger one closes its connection (1009)
MAX_FRAME = 1 << 16
#: s after which the latest snapshot counts as stale and is sent again at the state rate
STALE = 0.25
#: frames a second one connection may send: at least 2 a step, and 100 a second at any h;
#: a connection may send a burst of :data:`BURST` s worth, at least :data:`BURST_MIN` frames
#: (a rosbridge client subscribes to a few topics at once on connecting)
RATE_PER_STEP, RATE_MIN, BURST, BURST_MIN = 2, 100.0, 0.1, 32
#: frames dropped from a flooding connection between two pauses of 1/rate s in reading it
BACK_OFF = 32
#: s between two errors saying a connection sends too fast
DROP_ERROR_PERIOD = 1.0
#: s between two keepalive pings, and s without the pong (nor any frame) after which a
#: connection is dead: a station whose machine froze (no TCP FIN) lets go of its robot within
#: some 3 s, while one that sends and never reads (so never answers a ping) stays
PING_INTERVAL, PING_TIMEOUT = 1.0, 2.0
#: /watch and rosbridge connections the server holds at once, and from one IP address; one
#: more gets HTTP 503. Operator connections are counted apart: at most one a live robot plus
#: OPERATORS_EXTRA (a taken robot's is refused at once), so a station can always get in
MAX_CONNECTIONS, MAX_PER_IP, OPERATORS_EXTRA = 64, 16, 16
#: rosbridge connections not yet authenticated (all, and from one IP address), and the s they
#: have to send the token in an auth op before they are closed
MAX_PENDING, MAX_PENDING_PER_IP, AUTH_TIMEOUT = 16, 4, 10.0
#: s start() waits for the server's thread to listen
START_TIMEOUT = 10.0
ROSBRIDGE_PATHS = ("/", "/rosbridge")
#: research-log frames a second one operator connection may send (Hz), and its burst (frames)
LOG_RATE, LOG_BURST = 2.0, 5.0
#: answer frames a second one /answer connection may send (Hz), and its burst (frames)
ANSWER_RATE, ANSWER_BURST = 2.0, 10.0
_ROBOT_SIGNALS = ("x", "y", "theta", "v", "omega", "v_ref", "v_new", "force")
_YOU_SIGNALS = ("v_ref", "omega_ref", "v_new", "omega_new", "force")


@dataclass(eq=False)
class _Station:
    """One open WebSocket connection."""

    conn: ServerConnection
    name: str
    robot: str | None = None
    index: int = -1
    last: Command | None = None
    clamped: int = 0
    done: bool = False
    ros: RosbridgeSession | None = None
    dead_man: float = DEAD_MAN
    received_seq: int | None = None
    limiter: "_Limiter | None" = None
    spare: bool = True  # the one frame outside the rate an operator may send: its done
    protocol: str = PROTOCOL  # the version it asked for (?protocol=)
    log_limiter: "_Limiter | None" = None  # its research-log frames (LOG_RATE)


class _Limiter:
    """A token bucket: ``rate`` frames a second (Hz), bursts of ``burst`` frames; counts the rest."""

    def __init__(self, rate: float, burst: float, clock):
        self.rate, self.burst, self.clock = rate, burst, clock
        self.tokens, self.at = burst, clock()
        self.dropped = 0  # since the last error about it
        self.dropped_total = 0
        self.told = -math.inf  # board time (s) of that error

    def admit(self) -> bool:
        now = self.clock()
        self.tokens = min(self.burst, self.tokens + (now - self.at) * self.rate)
        self.at = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        self.dropped += 1
        self.dropped_total += 1
        return False

    def complaint(self) -> int:
        """Frames dropped since the last complaint, if one is due now (at most one a second), else 0."""
        if not self.dropped or self.at - self.told < DROP_ERROR_PERIOD:
            return 0
        n, self.dropped, self.told = self.dropped, 0, self.at
        return n


def _response(status: int, data: bytes, content_type: str) -> Response:
    headers = Headers([("Content-Type", content_type), ("Content-Length", str(len(data))),
                       ("Cache-Control", "no-store"), ("Connection", "close")])
    return Response(status, http.HTTPStatus(status).phrase, headers, data)


def _is_done(frame) -> bool:
    """Whether ``frame`` is a well-formed ``{"type": "done"}`` (a cheap look first: a short frame
    that says done)."""
    if len(frame) >= 64 or (b"done" not in frame if isinstance(frame, bytes) else "done" not in frame):
        return False
    try:
        return parse(frame, 0.0).kind == "done"
    except Refused:
        return False


def _text(status: int, text: str) -> Response:
    return _response(status, (text + "\n").encode(), "text/plain; charset=utf-8")


def _ip(conn: ServerConnection) -> str:
    peer = conn.remote_address
    return peer[0] if peer else "?"


def _not_found(text: str) -> Response:
    return _response(404, (text + "\n").encode(), "text/plain; charset=utf-8")


class LiveServer:
    """Serves a live run's stations from a thread of its own.

    Parameters
    ----------
    board : Board
        The run's board, shared with the master.
    info : dict
        :func:`orchestrator.live.info.run_info` of the run's scenario.
    host, port : str, int
        Where to listen; port 0 picks a free port.
    state_rate : float
        States per second (Hz) sent to every station.
    token : str, True or None
        The session token every station must present (``?token=``, or a rosbridge ``auth``
        op): True makes a fresh one (:func:`.access.new_token`), None asks for none (loopback
        ``host`` only: ValueError else). :attr:`token` is it, :attr:`url` the page's URL with it.
    allow_origins : iterable of str
        Origins (``http://host:port``) of other sites' pages that may use the server.
    study : optional
        A study trial's desk (:class:`orchestrator.live.trial.TrialDesk`): ``session(status)`` for
        /api/session's ``study``, ``questionnaire``, and ``submit(trial, robot, answer)`` -> the
        participant, or :class:`Refused`, for /answer. None: a plain live run.
    """

    def __init__(self, board: Board, info: dict, host: str = "127.0.0.1", port: int = 8765, state_rate: float = 50.0,
                 token: str | bool | None = True, allow_origins=(), study=None):
        self.access = Access(host, new_token() if token is True else (token or None), allow_origins)
        if not (isinstance(state_rate, (int, float)) and math.isfinite(state_rate) and state_rate > 0):
            raise ValueError(f"state_rate must be a positive number of states per second (Hz), got {state_rate!r}")
        self.board, self.info, self.study = board, info, study
        self.host, self.port, self.state_rate = host, port, float(state_rate)
        radius = {r["name"]: float(r["footprint_radius"]) for r in info["robots"]}
        self._radius = [radius[name] for name in board.robot_names]
        self._k_v = float(info["filter"]["k_v"])
        self._f_max = {r["name"]: r.get("f_max") for r in info["robots"]}  # N, the filter's force scale
        self._device_f_max = {r["name"]: r.get("device_f_max") for r in info["robots"]}  # N, None: no limit
        self._cues = Cues(info)  # the operators' cues of each state (slowed by, goal, overlap)
        self._stations: set[_Station] = set()
        self._kinds: dict[ServerConnection, tuple[str, str]] = {}  # open ones: (kind, IP address)
        self._heard: dict[ServerConnection, float] = {}  # board time (s) of each one's latest frame
        self._count = 0
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._end: asyncio.Event | None = None  # the run has ended: send ended, close the stations
        self._close: asyncio.Event | None = None  # stop listening
        self._ending = False
        self._over = False  # ended sent: a station that connects now gets it at once
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._ended = ("stopped", None)
        self._results: dict = {}
        self.rate = max(RATE_PER_STEP / float(info["h"]), RATE_MIN)  # frames/s one connection may send
        self._burst = max(float(BURST_MIN), self.rate * BURST)
        #: (host, port) bound, once started
        self.address: tuple[str, int] | None = None

    @property
    def token(self) -> str | None:
        """The session token (None: the server asks for none)."""
        return self.access.token

    @property
    def url(self) -> str:
        """The station page's URL, with ``?token=`` (once started)."""
        return self.access.url(*self.address)

    # -- the caller's thread ------------------------------------------------------------

    def start(self) -> tuple[str, int]:
        """Listen and serve from a daemon thread; return the bound (host, port).

        Raises OSError, saying which address, if the server cannot listen there (or has
        not within :data:`START_TIMEOUT` s).
        """
        self._thread = threading.Thread(target=self._run, name="lvca-live-server", daemon=True)
        self._thread.start()
        if not self._ready.wait(START_TIMEOUT):
            self._error = TimeoutError(f"not listening after {START_TIMEOUT:g} s")
        if self._error is not None:
            self._thread.join(1.0)
            raise OSError(f"cannot listen on {self.host}:{self.port}: {self._error}; "
                          f"choose another --port (0 picks a free one) or --host") from self._error
        return self.address

    def end(self, reason: str, folder: str | None = None, results: dict | None = None) -> None:
        """Send ``ended`` (``reason``, run ``folder``, each station's robot's ``results[robot]``) to
        every station and close them, but keep serving /api/session and /answer until :meth:`stop`."""
        if self._thread is None or self._loop is None or self._ending:
            return
        self._ending = True
        self._ended, self._results = (reason, folder), dict(results or {})
        try:
            self._loop.call_soon_threadsafe(self._end.set)
        except RuntimeError:  # the loop has already ended
            pass

    def stop(self, reason: str, folder: str | None = None, results: dict | None = None) -> None:
        """:meth:`end` (unless done already), then stop listening and end the thread."""
        if self._thread is None or self._loop is None:
            return
        self.end(reason, folder, results)
        try:
            self._loop.call_soon_threadsafe(self._close.set)
        except RuntimeError:
            pass
        self._thread.join()
        self._thread = None

    # -- the server's thread -------------------------------------------------------------

    def _run(self) -> None:
        self._loop = asyncio.new_event_loop()
        try:
            self._loop.run_until_complete(self._main())
        finally:
            self._loop.close()

    async def _main(self) -> None:
        self._end, self._close = asyncio.Event(), asyncio.Event()
        try:
            server = await serve(self._connection, self.host, self.port, process_request=self._http,
                                 compression=None, max_size=MAX_FRAME, close_timeout=1.0,
                                 ping_interval=None)  # self._keepalive instead
        except Exception as e:  # OSError, and OverflowError for a port beyond 65535: start() must hear
            self._error = e
            self._ready.set()
            return
        self.address = tuple(server.sockets[0].getsockname()[:2])
        self.access.port = self.address[1]
        self._ready.set()
        ticker = asyncio.create_task(self._tick())
        await self._end.wait()
        ticker.cancel()
        self._over = True
        # ended is written before the close frame on each connection: every station gets it first
        for station in list(self._stations):
            if station.ros is None:
                websockets.broadcast([station.conn], self._ended_frame(station))
        await asyncio.gather(*(s.conn.close(1000, "run ended") for s in list(self._stations)),
                             return_exceptions=True)
        await self._close.wait()
        server.close()
        await server.wait_closed()

    def _ended_frame(self, station: "_Station") -> str:
        reason, folder = self._ended
        return ended_message(reason, folder, None if station.robot is None else self._results.get(station.robot))

    def _http(self, connection: ServerConnection, request: Request) -> Response | None:
        path = urllib.parse.unquote(request.path.split("?", 1)[0])
        if request.headers.get("Upgrade", "").lower() == "websocket":
            if not (path in ROSBRIDGE_PATHS or path in ("/watch", "/answer") or path.startswith("/operator/")):
                return _not_found(f"no WebSocket route {path}; use /operator/<robot>, /watch, /answer, / or "
                                  "/rosbridge")
            # a rosbridge client may send its token in an auth op instead; a wrong one in the URL is refused
            needs = path not in ROSBRIDGE_PATHS or self.access.token_of(request.path) is not None
            refused = self.access.refusal(request.path, request.headers, token=needs)
            if refused is not None:
                return _text(*refused)
            full = self._full(self._kind(request.path, path), _ip(connection))
            return None if full is None else _text(503, full)
        if path == "/api/session":
            refused = self.access.refusal(request.path, request.headers, token=True)
            if refused is not None:
                return _text(*refused)
            study = self.study
            session = {"mode": "live", "protocol": PROTOCOL, "protocols": list(PROTOCOLS), "info": self.info,
                       "free": self.board.free(), "status": self.board.status,
                       "study": None if study is None else study.session(self.board.status),
                       "questionnaire": None if study is None else study.questionnaire}
            return _response(200, json.dumps(session).encode(), "application/json")
        refused = self.access.refusal(request.path, request.headers, token=False, origin=False)
        if refused is not None:  # the files are no secret: Host only
            return _text(*refused)
        found = static_file(path)
        if found is None:
            return _not_found(f"not found: {path}; the station page is at /")
        return _response(200, *found)

    def _kind(self, target: str, path: str) -> str:
        if path.startswith("/operator/"):
            return "operator"
        if path in ("/watch", "/answer") or self.access.token is None or self.access.token_of(target) is not None:
            return "viewer"
        return "pending"  # a rosbridge client that has not sent the token yet

    def _full(self, kind: str, ip: str) -> str | None:
        """Why one more connection of ``kind`` from ``ip`` is refused (a cap is reached), or None."""
        kinds = list(self._kinds.values())
        total = sum(k == kind for k, _ in kinds)
        mine = sum(k == kind and i == ip for k, i in kinds)
        if kind == "operator":
            cap, per_ip = len(self.board.seats) + OPERATORS_EXTRA, None
        elif kind == "viewer":
            cap, per_ip = MAX_CONNECTIONS, MAX_PER_IP
        else:
            cap, per_ip = MAX_PENDING, MAX_PENDING_PER_IP
        if total >= cap:
            return f"lvca live holds {cap} {kind} connections already; close one and retry"
        if per_ip is not None and mine >= per_ip:
            return (f"lvca live holds {per_ip} {kind} connections from {ip} already, the most one address may "
                    "hold; close one and retry")
        return None

    def _station_name(self, conn: ServerConnection, kind: str) -> str:
        self._count += 1
        peer = conn.remote_address
        where = f"{peer[0]}:{peer[1]}" if peer else "?"
        return f"{kind}#{self._count}@{where}"

    def _limiter(self) -> _Limiter:
        return _Limiter(self.rate, self._burst, self.board.clock)

    async def _drop(self, station: _Station, robot: str | None, say) -> None:
        """A frame over the rate: count it on ``robot``, complain (``say(text)`` is the frame) at
        most once a second, and read this connection at most BACK_OFF frames per 1/rate s."""
        if robot is not None:
            self.board.count(robot, "dropped")
        n = station.limiter.complaint()
        frame = say(self._too_fast(n)) if n else None
        if frame is not None:  # None: a rosbridge client that has not asked for statuses
            await station.conn.send(frame)
        # the rest of a flood waits in its TCP buffers, and TCP makes its sender wait, rather than
        # this thread parsing and dropping every frame (which starves the master of CPU); often
        # enough still that its pongs, queued behind the flood, come back within the keepalive
        if station.limiter.dropped_total % BACK_OFF == 0:
            await asyncio.sleep(1.0 / self.rate)

    def _too_fast(self, n: int) -> str:
        return (f"{n} frames dropped: this connection sends faster than the {self.rate:g} frames a second "
                f"allowed (2 a step of h = {float(self.info['h']):g} s, at least {RATE_MIN:g}/s); "
                "send at most one command a step, e.g. at 50 Hz")

    async def _connection(self, conn: ServerConnection) -> None:
        path = urllib.parse.unquote(conn.request.path.split("?", 1)[0])
        kind = self._kind(conn.request.path, path)
        full = self._full(kind, _ip(conn))  # again: handshakes that overlapped all passed _http
        if full is not None:
            await conn.close(1013, full[:120])
            return
        self._kinds[conn] = (kind, _ip(conn))
        self._heard[conn] = self.board.clock()
        keepalive = asyncio.create_task(self._keepalive(conn))
        try:
            if kind == "operator":
                await self._operator(conn, path[len("/operator/"):])
            elif path == "/watch":
                await self._watch(conn)
            elif path == "/answer":
                await self._answer(conn)
            else:
                await self._rosbridge(conn, authenticated=kind == "viewer")
        finally:
            keepalive.cancel()
            self._kinds.pop(conn, None)
            self._heard.pop(conn, None)

    async def _keepalive(self, conn: ServerConnection) -> None:
        """Close ``conn`` once it has neither sent a frame nor answered a ping for PING_TIMEOUT s."""
        clock = self.board.clock
        try:
            while True:
                await asyncio.sleep(PING_INTERVAL)
                if clock() - self._heard[conn] < PING_INTERVAL:
                    continue  # its frames say it is alive
                try:
                    async with asyncio.timeout(PING_TIMEOUT):
                        await (await conn.ping())
                except TimeoutError:
                    if clock() - self._heard[conn] >= PING_TIMEOUT:
                        await conn.close(1011, "keepalive ping timeout")
                        return
        except (websockets.ConnectionClosed, KeyError):
            return

    async def _operator(self, conn: ServerConnection, robot: str) -> None:
        station = _Station(conn, self._station_name(conn, "operator"), robot, self.board.index.get(robot, -1))
        try:
            station.protocol = asked_protocol(conn.request.path)  # before the claim: a refused one takes nothing
            self.board.claim(robot, station.name)
        except Refused as e:
            await conn.send(error_message(e))
            await conn.close(1008, f"{e.field} refused")
            return
        try:
            station.dead_man = self.board.seats[robot].limits.dead_man
            await self._native(station.conn, station)
        finally:
            self.board.release(robot, station.name)

    async def _watch(self, conn: ServerConnection) -> None:
        station = _Station(conn, self._station_name(conn, "watch"))
        try:
            station.protocol = asked_protocol(conn.request.path)
        except Refused as e:
            await conn.send(error_message(e))
            await conn.close(1008, "protocol refused")
            return
        await self._native(conn, station)

    def f_max(self, robot: str, protocol: str = PROTOCOL) -> float:
        """N: the welcome's ``limits.f_max`` of ``robot`` in version ``protocol``. lvca-live/2: the
        robot's haptic device limit, or the filter's force scale for a device without one (no
        force beyond it occurs, so a station clips at nothing it could get); lvca-live/1: the
        force scale, k_v v_max on the paper's filter (docs/live-protocol.md, Versions)."""
        scale = self._f_max.get(robot) or self._k_v * self.board.seats[robot].limits.v_max
        device = self._device_f_max.get(robot)
        return float(device) if protocol != "lvca-live/1" and device is not None else float(scale)

    def _welcome(self, station: _Station) -> str:
        limits = None
        if station.robot is not None:
            lim = self.board.seats[station.robot].limits
            limits = {"v_max": lim.v_max, "omega_max": lim.omega_max, "f_max": self.f_max(station.robot, station.protocol)}
        return welcome_message(station.robot, self.info, self.state_rate, station.dead_man, limits, self.board.status,
                               station.protocol)

    async def _native(self, conn: ServerConnection, station: _Station) -> None:
        await conn.send(self._welcome(station))
        if self._over:  # the run has ended: nothing more will come
            await conn.send(self._ended_frame(station))
            await conn.close(1000, "run ended")
            return
        self._stations.add(station)
        station.limiter = limiter = self._limiter()
        station.log_limiter = _Limiter(LOG_RATE, LOG_BURST, self.board.clock)
        try:
            async for frame in conn:
                self._heard[conn] = self.board.clock()
                if not limiter.admit():
                    # an operator's done may end the run: its first try passes even in a flood, once
                    if not (station.spare and station.robot is not None and _is_done(frame)):
                        await self._drop(station, station.robot, lambda text: error_message(Refused(None, None, text)))
                        continue
                    station.spare = False
                reply = self._on_native_guarded(station, frame)
                if reply is not None:
                    await conn.send(reply)
        except websockets.ConnectionClosed:
            pass
        finally:
            self._stations.discard(station)

    def _on_native_guarded(self, station: _Station, frame) -> str | None:
        try:
            return self._on_native(station, frame)
        except Exception as e:  # a frame nobody foresaw must cost its sender an error, not the connection
            logging.getLogger(__name__).exception("a station's frame failed")
            if station.robot is not None:
                self.board.count(station.robot, "errors")
            return error_message(Refused(None, None, f"this frame could not be handled ({type(e).__name__}); "
                                                     "it was ignored, see docs/live-protocol.md"))

    def _on_native(self, station: _Station, frame) -> str | None:
        """Act on one station frame; the error frame to send back, or None."""
        board = self.board
        try:
            msg = parse(frame, board.clock())
            if msg.kind == "start":
                board.request_start()
                return None
            if station.robot is None:
                raise Refused("robot", None, "this connection (/watch) drives no robot; "
                                             "open /operator/<robot> to drive one")
            if msg.kind == "done":
                board.done(station.robot, station.name)
                station.done = True
                return None
            if msg.kind == "log":
                if not station.log_limiter.admit():
                    raise Refused("events", None, f"log frames come faster than {LOG_RATE:g} a second; send "
                                                  "at most one a second (this one was not kept)")
                board.log_events(station.robot, station.name, msg.events)
                return None
            cmd = board.command(station.robot, station.name, msg.v_ref, msg.omega_ref, msg.seq, msg.t, msg.echo)
        except Refused as e:
            if station.robot is not None:
                board.count(station.robot, "errors")
                if isinstance(e.field, str) and e.field.startswith("events"):
                    board.log_refused(station.robot)  # the log's own count (the cap counted itself)
            return error_message(e)
        station.last = cmd
        if msg.seq is not None:
            station.received_seq = msg.seq
        station.clamped += cmd.clamped
        if msg.echo is not None:
            board.record(station.robot, "round_trip", cmd.arrival - msg.echo)
        return None

    async def _answer(self, conn: ServerConnection) -> None:
        """A study's questionnaire answers: each ``answer`` frame gets ``answered`` or an ``error``."""
        limiter = _Limiter(ANSWER_RATE, ANSWER_BURST, self.board.clock)
        try:
            async for frame in conn:
                self._heard[conn] = self.board.clock()
                if not limiter.admit():
                    # every frame gets its reply, and a flood waits: TCP makes its sender wait too
                    await conn.send(error_message(Refused(None, None, "answers come too fast: send one and wait "
                                                                      "for its reply")))
                    await asyncio.sleep(1.0 / ANSWER_RATE)
                    continue
                await conn.send(await self._on_answer(frame))
        except websockets.ConnectionClosed:
            pass

    async def _on_answer(self, frame) -> str:
        try:
            if self.study is None:
                raise Refused(None, None, "this run is no study trial: it takes no answers")
            trial, robot, raw = parse_answer(frame)
            # the desk stores it (a file written and synced): off this thread, which serves every station
            participant = await asyncio.get_running_loop().run_in_executor(None, self.study.submit, trial, robot, raw)
            return answered_message(trial, robot, participant)
        except Refused as e:
            return error_message(e)
        except Exception as e:  # the answer's storing failed: the station must hear it, the server go on
            logging.getLogger(__name__).exception("an answer could not be stored")
            return error_message(Refused(None, None, f"the answer could not be stored ({type(e).__name__}: "
                                                     f"{str(e)[:200]}); tell the experimenter, and submit again"))

    async def _rosbridge(self, conn: ServerConnection, authenticated: bool) -> None:
        session = RosbridgeSession(self.board, self._station_name(conn, "rosbridge"), authenticated,
                                   self.access.token_ok)
        station = _Station(conn, session.station, ros=session, limiter=self._limiter())
        self._stations.add(station)
        timer = None if authenticated else asyncio.get_running_loop().call_later(
            AUTH_TIMEOUT, lambda: asyncio.ensure_future(conn.close(1008, "no auth op with the token in time")))
        try:
            async for frame in conn:
                self._heard[conn] = self.board.clock()
                if not station.limiter.admit():
                    await self._drop(station, min(session.held, default=None), session.say)
                    continue
                was = session.authenticated
                for reply in session.handle(frame):
                    await conn.send(reply)
                if session.refused:
                    await conn.close(1008, "wrong token")
                    break
                if session.authenticated and not was:
                    timer.cancel()
                    full = self._full("viewer", _ip(conn))
                    if full is not None:
                        frame = session.say(full)
                        if frame is not None:
                            await conn.send(frame)
                        await conn.close(1013, full[:120])
                        break
                    self._kinds[conn] = ("viewer", _ip(conn))
        except websockets.ConnectionClosed:
            pass
        finally:
            if timer is not None:
                timer.cancel()
            self._stations.discard(station)
            session.close()

    async def _tick(self) -> None:
        """Send the states: at most state_rate a second, each as soon as its snapshot is out.

        A snapshot more than ``1.5 poll`` old waits for a younger one, up to half a period,
        so that the states sent are the freshest; one older than :data:`STALE` (the run
        waits, has ended or is stuck) is sent again at the state rate.
        """
        period = 1.0 / self.state_rate
        poll = min(0.002, period / 4)
        last_send, last = -math.inf, None
        while True:
            # sleep through most of the period at once: every wake-up takes the GIL from the master
            await asyncio.sleep(max(poll, last_send + period - poll / 2 - self.board.clock()))
            snap = self.board.snapshot()
            if snap is None:
                continue
            now = self.board.clock()
            age = now - snap.stamp
            if snap is last:
                if age < STALE or now < last_send + period:
                    continue
            elif now < last_send + period - poll / 2 or (age > 1.5 * poll and now < last_send + 1.5 * period):
                continue
            fresh = snap is not last
            last_send, last = now, snap
            try:
                self._send_state(snap, fresh)
            except Exception:  # a bad state must not end the loop that serves every station
                logging.getLogger(__name__).exception("sending the state of step %d failed", snap.k)

    def _send_state(self, snap: Snapshot, fresh: bool) -> None:
        board = self.board
        rows = snap.data.tolist()
        cues = self._cues
        cues.update(snap.k, snap.data)  # once per state, for every station
        free = set(board.free())
        robots = []
        for i, name in enumerate(board.robot_names):
            row = rows[i]
            entry = {"name": name}
            for s in _ROBOT_SIGNALS:
                entry[s] = number(row[COLUMN[s]])
            entry["footprint_radius"] = self._radius[i]
            entry["taken"] = name in board.seats and name not in free
            entry.update(cues.robot(i))
            robots.append(entry)
        head = state_head(snap.k, snap.t, snap.stamp, board.status, robots)
        watch = None
        ros_cache: dict[str, str] = {}
        now = board.clock()
        for station in list(self._stations):
            transport = station.conn.transport
            if transport is None or transport.get_write_buffer_size() > WRITE_BACKLOG:
                continue  # a slow station misses states rather than delaying the others
            if station.ros is not None:
                # stale states too: a subscription made while the run waits gets the start poses
                self._send_ros(station, snap, rows, ros_cache, now, fresh)
                continue
            if station.robot is None:
                watch = watch or state_message(head, None)
                websockets.broadcast([station.conn], watch)
                continue
            websockets.broadcast([station.conn], state_message(head, self._you(station, rows[station.index], now)))
            if fresh:
                board.record(station.robot, "state_to_send", board.clock() - snap.stamp)

    def _you(self, station: _Station, row: list, now: float) -> dict:
        cmd = station.last
        applied = self.board.seats[station.robot].current  # one attribute read: no lock needed
        if applied is not None and applied.station != station.name:
            applied = None
        you = {"robot": station.robot}
        for s in _YOU_SIGNALS:
            you[s] = number(row[COLUMN[s]])
        # "driving" only while a command that moves the robot is in force: a page that sends zeros
        # (no key held, its dead-man) holds the robot at 0, and says so ("stopped")
        if station.done:
            status = "done"
        elif cmd is None or now - cmd.arrival > station.dead_man:
            status = "idle"
        elif cmd.v_ref != 0.0 or cmd.omega_ref != 0.0:
            status = "driving"
        else:
            status = "stopped"
        you["status"] = status
        you["clamped"] = station.clamped
        you["ack"] = None if applied is None else {"seq": applied.seq, "t": applied.client_time,
                                                   "applied_step": applied.applied_step}
        you["received_seq"] = station.received_seq
        you.update(self._cues.you(station.index))
        return you

    def _send_ros(self, station: _Station, snap: Snapshot, rows: list, cache: dict, now: float,
                  fresh: bool = True) -> None:
        session = station.ros
        for topic in session.due(now, snap.k):  # each topic gets each state once
            robot, kind = topic_parts(topic)
            text = cache.get(topic)
            if text is None:
                row = rows[self.board.index[robot]]
                text = cache[topic] = publish_frame(topic, ros_message(kind, robot, snap.k, snap.t, row))
            websockets.broadcast([station.conn], text)
            if fresh and kind == "odom" and robot in session.held:
                self.board.record(robot, "state_to_send", self.board.clock() - snap.stamp)
