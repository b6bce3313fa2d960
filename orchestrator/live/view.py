"""``lvca view``'s playback server: the station page on a run folder, live or simulated.

:func:`read_run` turns a folder into the JSON of ``/api/run`` (the scenario's
:func:`~orchestrator.live.info.run_info`, decimated signals, summary.json);
:class:`ViewServer` serves it and the station files over HTTP. ``/api/run`` is built again
only when the folder's signals (or summary.json) change on disk, so a live run that is still
going shows the rows written so far, and a finished one is built once; it is gzipped for a
browser that accepts it.

Every request passes the Host check of :class:`.access.Access`; ``/api/*`` also the Origin
check and the session token (``?token=``). Each connection's socket times out after
:data:`SOCKET_TIMEOUT` s and at most :data:`MAX_THREADS` are served at once (one more gets 503 at
once; at most :data:`MAX_PER_IP` from one address), so slow clients cannot pile up threads
nor, from one address, take every slot; a client that leaves early is no error.
:meth:`ViewServer.stop` hangs up on every client still being served, then joins their
threads, so it returns at once whatever the clients do (none waits out its timeout).
"""
from __future__ import annotations

import gzip
import json
import math
import socket
import sys
import threading
import tomllib
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..errors import ScenarioError
from ..output import read_signals, read_summary
from .access import Access, new_token
from .info import run_info
from .static import static_file

#: most frames per s of simulated time that /api/run sends (the last row is added to them)
FRAME_RATE = 50.0
#: the signals of each robot a playback shows
FIELDS = ("x", "y", "theta", "v", "v_ref", "v_new", "force")
#: significant digits of each signal column sent, counted at the column's largest magnitude
#: (positions within 10 m to 1e-5 m, speeds within 1 m/s to 1e-6 m/s): plenty for drawing
DIGITS = 6
#: s a connection may stay silent (or not read) in the middle of a request before it is closed
SOCKET_TIMEOUT = 10.0
#: requests served at once (threads), and from one IP address; one more is answered 503 from
#: the accepting thread
MAX_THREADS, MAX_PER_IP = 32, 8
#: what a client that leaves or stalls raises; the server drops it quietly
GONE = (BrokenPipeError, ConnectionResetError, ConnectionAbortedError, TimeoutError)


class NotARun(ValueError):
    """The folder is not a run folder, or has no rows yet; the message names it."""


def _scenario(folder: Path, summary: dict | None):
    """The folder's scenario without its FMUs, or a light stand-in (see :func:`_light`)."""
    from ..load import load_scenario

    copy = folder / "scenario.toml"
    text = copy.read_text(encoding="utf-8")
    original = Path((summary or {}).get("scenario_file") or copy)
    for anchor in dict.fromkeys((original, copy)):  # relative files (recorded commands) lie by the original
        try:
            return load_scenario(anchor, check_fmus=False, text=text)
        except ScenarioError:
            continue
    return _light(folder, text, summary)


def _light(folder: Path, text: str, summary: dict | None):
    """What :func:`run_info` reads, from scenario.toml's plain keys and summary.json, for a
    scenario this installation cannot load (an operator type or plant it does not know)."""
    from ..scenario.world import World, read_world

    raw = tomllib.loads(text)
    defaults = raw.get("defaults", {})
    entries = {r.get("name"): r for r in raw.get("robots", []) if isinstance(r, dict)}
    known = (summary or {}).get("robots") or {}
    names = list(entries) if all(isinstance(n, str) for n in entries) and entries else list(known)

    def key(name, k, default):
        return entries.get(name, {}).get(k, known.get(name, {}).get(k, defaults.get(k, default)))

    robots = [SimpleNamespace(name=n, footprint_radius=key(n, "footprint_radius", 0.3),
                              safety_radius=key(n, "safety_radius", 0.5), v_max=key(n, "v_max", 0.5),
                              goal=key(n, "goal", None),
                              operator={**defaults.get("operator", {}), **entries.get(n, {}).get("operator", {})})
              for n in names]
    try:
        world = read_world(folder / "scenario.toml")
    except ScenarioError:
        world = World()
    f = raw.get("filter", {})
    return SimpleNamespace(
        name=raw.get("name", folder.name), robot_names=names, robots=robots, world=world,
        h=raw.get("h", (summary or {}).get("h", 0.01)), t_end=raw.get("t_end", (summary or {}).get("t_end", 0.0)),
        start_delay=raw.get("start_delay", 0.0),
        filter=SimpleNamespace(method=f.get("method", "lvca"), tau=f.get("tau", math.inf), k_v=f.get("k_v", 25.0)))


def _clean(value):
    """``value`` with every non-finite float as None (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


def _column(values: np.ndarray) -> list:
    return [v if math.isfinite(v) else None for v in values.tolist()]


def decimals(values: np.ndarray, digits: int = DIGITS) -> int:
    """The decimals that keep ``digits`` significant digits of the largest finite magnitude of
    ``values`` (0 for a column of zeros or of non-finite values only)."""
    finite = np.abs(values[np.isfinite(values)])
    top = float(finite.max()) if finite.size else 0.0
    return max(0, digits - math.floor(math.log10(top)) - 1) if top > 0 else 0


def _rounded(values: np.ndarray) -> list:
    """A signal column for drawing: :func:`decimals` decimals (a shorter JSON), null for non-finite."""
    d = decimals(values)
    return [round(v, d) if math.isfinite(v) else None for v in values.tolist()]


def frame_rows(times: np.ndarray, rate: float = FRAME_RATE) -> np.ndarray:
    """Indices of the rows to show: every n-th row, n the fewest rows spanning 1/rate s
    (``times`` in s, evenly spaced), and the last row."""
    if len(times) < 2:
        return np.arange(len(times))
    dt = (times[-1] - times[0]) / (len(times) - 1)
    stride = max(1, math.ceil(round(1.0 / (rate * dt), 9))) if dt > 0 else 1
    rows = np.arange(0, len(times), stride)
    return rows if rows[-1] == len(times) - 1 else np.append(rows, len(times) - 1)


def read_run(folder) -> dict:
    """The JSON of ``/api/run`` for a run folder (lengths m, angles rad, speeds m/s, forces N).

    ``info`` (:func:`run_info` of its scenario.toml; a robot is ``live`` when summary.json's
    ``live.robots`` names it, for a live run), ``times`` (s, at most :data:`FRAME_RATE`
    frames per s plus the last row, as written), ``robots`` (name -> each of :data:`FIELDS` ->
    list, aligned with ``times``, rounded to :data:`DIGITS` significant digits of the column's
    largest magnitude (:func:`decimals`); null for a non-finite value), ``summary``
    (summary.json, or null), ``marks`` (the timeline's overlaps, contacts and stalls:
    :func:`marks`) and ``folder``.

    Raises
    ------
    NotARun
        No scenario.toml or no signals in ``folder``, or no row yet.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise NotARun(f"{folder} is not a folder; give a run folder written by `lvca run` or `lvca live`")
    if not (folder / "scenario.toml").exists():
        raise NotARun(f"{folder} is not a run folder (no scenario.toml); give a folder written by "
                      "`lvca run` or `lvca live`")
    try:
        columns = read_signals(folder)
    except (FileNotFoundError, ValueError) as exc:
        raise NotARun(f"{folder}: cannot read its signals: {exc}") from None
    times = columns["time"]
    if not len(times):
        raise NotARun(f"{folder} has no rows yet; wait for the run to write some, then try again")
    summary = read_summary(folder)
    try:
        scenario = _scenario(folder, summary)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise NotARun(f"{folder}/scenario.toml cannot be read: {exc}") from None
    info = run_info(scenario)
    live = ((summary or {}).get("live") or {}).get("robots")
    if live is not None:  # who was driven live is the run's fact, not its scenario.toml's (--live)
        for r in info["robots"]:
            r["live"] = r["name"] in live
    rows = frame_rows(times)
    robots = {}
    for r in info["robots"]:
        robots[r["name"]] = {f: _rounded(columns[f"{r['name']}.{f}"][rows]) for f in FIELDS
                             if f"{r['name']}.{f}" in columns}
    return _clean({"folder": str(folder.resolve()), "info": info, "times": _column(times[rows]),
                   "robots": robots, "summary": summary,
                   "marks": marks(times, columns, info, getattr(scenario, "world", None), summary)})


def _stretches(times: np.ndarray, on: np.ndarray) -> list[tuple[float, float]]:
    """(first, last) times (s) of each run of True rows in ``on``."""
    if not on.any():
        return []
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(times[a]), float(times[b])) for a, b in zip(starts, ends)]


def marks(times: np.ndarray, columns: dict, info: dict, world, summary: dict | None) -> list[dict]:
    """The timeline's marks of a run (times in s), by time: ``overlap`` (two robots' footprints
    overlap: centre distance below the sum of their footprint radii, from every row),
    ``contact`` (a robot's footprint overlaps an obstacle: its clearance below 0) and ``stall``
    (summary.json's longest stall of each stalled robot, with what bound it). Each: ``kind``,
    ``robots`` (names), ``t0``, ``t1`` and, for a contact, ``obstacle``, for a stall, ``binding``."""
    out = []
    robots = [r for r in info["robots"] if f"{r['name']}.x" in columns and f"{r['name']}.y" in columns]
    pos = {r["name"]: (columns[f"{r['name']}.x"], columns[f"{r['name']}.y"]) for r in robots}
    for a, ra in enumerate(robots):
        for rb in robots[a + 1:]:
            (xa, ya), (xb, yb) = pos[ra["name"]], pos[rb["name"]]
            with np.errstate(invalid="ignore"):
                on = np.hypot(xa - xb, ya - yb) < ra["footprint_radius"] + rb["footprint_radius"]
            out += [{"kind": "overlap", "robots": [ra["name"], rb["name"]], "t0": t0, "t1": t1}
                    for t0, t1 in _stretches(times, on)]
    if world is not None and len(world):
        for r in robots:
            x, y = pos[r["name"]]
            ok = np.isfinite(x) & np.isfinite(y)
            clear = np.full((len(times), len(world)), np.inf)
            clear[ok] = world.distances(np.column_stack([x[ok], y[ok]])) - r["footprint_radius"]
            for o, name in enumerate(world.names):
                out += [{"kind": "contact", "robots": [r["name"]], "obstacle": name, "t0": t0, "t1": t1}
                        for t0, t1 in _stretches(times, clear[:, o] < 0)]
    for name, entry in ((summary or {}).get("robots") or {}).items():
        stall = (entry or {}).get("stall")
        if stall and stall.get("start") is not None and stall.get("duration") is not None:
            out.append({"kind": "stall", "robots": [name], "t0": float(stall["start"]),
                        "t1": float(stall["start"]) + float(stall["duration"]), "binding": stall.get("binding")})
    return sorted(out, key=lambda m: (m["t0"], m["kind"]))


def _stamp(folder: Path) -> tuple:
    """What changes when the folder's run changes: (name, mtime ns, size) of its signals and summary."""
    stamp = []
    for name in ("signals.csv", "signals.parquet", "summary.json", "scenario.toml"):
        try:
            st = (folder / name).stat()
        except OSError:
            continue
        stamp.append((name, st.st_mtime_ns, st.st_size))
    return tuple(stamp)


class RunBody:
    """The body of ``/api/run`` for one folder (JSON bytes, and gzipped on demand), built again
    only when :func:`_stamp` of the folder changes. Thread-safe."""

    def __init__(self, folder: Path):
        self.folder = folder
        self._lock = threading.Lock()
        self._stamp = None
        self._json: bytes = b""
        self._gzip: bytes | None = None

    def get(self, gzipped: bool = False) -> bytes:
        """The JSON (raises :class:`NotARun`), gzipped if ``gzipped``."""
        with self._lock:
            stamp = _stamp(self.folder)
            if stamp != self._stamp or not self._json:
                self._json = json.dumps(read_run(self.folder), allow_nan=False, separators=(",", ":")).encode()
                self._gzip = None
                self._stamp = stamp
            if not gzipped:
                return self._json
            if self._gzip is None:
                self._gzip = gzip.compress(self._json, compresslevel=5)
            return self._gzip


class _Server(ThreadingHTTPServer):
    """A ThreadingHTTPServer with at most MAX_THREADS requests in flight, quiet about clients that leave."""

    daemon_threads = True
    request_queue_size = 128  # listen backlog: beyond it a client's handshake stalls for seconds

    def __init__(self, *args, **kw):
        self.slots = threading.BoundedSemaphore(MAX_THREADS)
        self.per_ip: dict[str, int] = {}
        self.ip_lock = threading.Lock()
        #: the sockets of the requests being served, and their threads (under ip_lock), for stop()
        self.serving: set = set()
        self.threads: list[threading.Thread] = []
        super().__init__(*args, **kw)

    def _take(self, ip: str) -> bool:
        with self.ip_lock:
            if self.per_ip.get(ip, 0) >= MAX_PER_IP:
                return False
            if not self.slots.acquire(blocking=False):
                return False
            self.per_ip[ip] = self.per_ip.get(ip, 0) + 1
            return True

    def _give(self, ip: str) -> None:
        with self.ip_lock:
            self.per_ip[ip] -= 1
            if not self.per_ip[ip]:
                del self.per_ip[ip]
            self.slots.release()

    def process_request(self, request, client_address):
        if not self._take(client_address[0]):
            try:  # a short answer, never a wait: this is the accepting thread
                request.setblocking(False)
                request.send(b"HTTP/1.0 503 Service Unavailable\r\nContent-Type: text/plain\r\nConnection: close\r\n"
                             b"Retry-After: 1\r\n\r\nlvca view serves too many requests at once; retry\n")
            except OSError:
                pass
            self.shutdown_request(request)
            return
        # ThreadingMixIn's, keeping every thread: it joins only non-daemon ones
        thread = threading.Thread(target=self.process_request_thread, args=(request, client_address),
                                  daemon=True)
        with self.ip_lock:
            self.serving.add(request)
        try:
            thread.start()
        except BaseException:  # socketserver closes the request (shutdown_request)
            self._give(client_address[0])
            raise
        with self.ip_lock:
            self.threads = [t for t in self.threads if t.is_alive()] + [thread]

    def process_request_thread(self, request, client_address):
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._give(client_address[0])

    def shutdown_request(self, request):
        # out of `serving` before it is closed, under the lock: hang_up() never touches a closed socket
        with self.ip_lock:
            self.serving.discard(request)
        super().shutdown_request(request)

    def hang_up(self) -> None:
        """Shut down the socket of every request being served, and join their threads: one blocked
        reading a silent client or writing to one that does not read returns at once (its client
        is GONE). Once the accept loop has ended (``shutdown()``), so that no request comes after."""
        with self.ip_lock:
            for request in self.serving:
                try:
                    request.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass  # the client hung up first
            threads, self.threads = self.threads, []
        for thread in threads:
            thread.join()

    def handle_error(self, request, client_address):
        if not isinstance(sys.exc_info()[1], GONE):
            super().handle_error(request, client_address)


class ViewServer:
    """An HTTP server of the station page in playback mode for one run folder.

    ``start()`` checks the folder (raising :class:`NotARun`), listens on (host, port) (port 0
    picks a free one) in a thread and returns the bound (host, port); ``stop()`` ends it.
    ``token``: True makes a fresh session token, a str is the token, None asks for none
    (loopback ``host`` only: ValueError else); :attr:`token` is it, :attr:`url` the page's URL.
    """

    def __init__(self, folder, host: str = "127.0.0.1", port: int = 8766, token: str | bool | None = True,
                 allow_origins=()):
        self.access = Access(host, new_token() if token is True else (token or None), allow_origins)
        self.folder = Path(folder)
        self.host, self.port = host, port
        self.address: tuple[str, int] | None = None
        self.httpd: ThreadingHTTPServer | None = None
        self.thread: threading.Thread | None = None
        self.run_body = RunBody(self.folder)

    @property
    def token(self) -> str | None:
        """The session token (None: the server asks for none)."""
        return self.access.token

    @property
    def url(self) -> str:
        """The page's URL, with ``?token=`` (once started)."""
        return self.access.url(*self.address)

    def session(self) -> dict:
        return {"mode": "view", "folder": str(self.folder.resolve())}

    def start(self) -> tuple[str, int]:
        self.run_body.get()  # a folder that cannot be shown fails here, not in the browser
        view = self

        class Handler(BaseHTTPRequestHandler):
            timeout = SOCKET_TIMEOUT

            def log_message(self, *args):  # the terminal shows the address, not every request
                pass

            def do_GET(self):
                path = self.path.split("?", 1)[0]
                if path.startswith("/api/"):
                    refused = view.access.refusal(self.path, self.headers, token=True)
                else:  # the station files are no secret: Host only
                    refused = view.access.refusal(self.path, self.headers, token=False, origin=False)
                if refused is not None:
                    return self._send(refused[0], (refused[1] + "\n").encode(), "text/plain; charset=utf-8")
                if path == "/api/session":
                    return self._json(200, view.session())
                if path == "/api/run":
                    gz = "gzip" in (self.headers.get("Accept-Encoding") or "").lower()
                    try:
                        body = view.run_body.get(gzipped=gz)
                    except NotARun as exc:
                        return self._json(404, {"error": str(exc)})
                    return self._send(200, body, "application/json", encoding="gzip" if gz else None)
                found = static_file(path)
                if found is None:
                    return self._send(404, b"not found", "text/plain; charset=utf-8")
                self._send(200, *found)

            def _json(self, status, body):
                self._send(status, json.dumps(body, allow_nan=False).encode(), "application/json")

            def _send(self, status, body: bytes, content_type: str, encoding: str | None = None):
                self.send_response(status)
                self.send_header("Content-Type", content_type)
                if encoding:
                    self.send_header("Content-Encoding", encoding)
                self.send_header("Vary", "Accept-Encoding")
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

        self.httpd = _Server((self.host, self.port), Handler)
        self.thread = threading.Thread(target=self.httpd.serve_forever, name="lvca-view", daemon=True)
        self.thread.start()
        host, port = self.httpd.server_address[:2]
        self.address = (host, port)
        self.access.port = port
        return host, port

    def stop(self) -> None:
        """Stop serving and return once every thread of the server has ended: within the accept
        loop's poll interval (0.5 s), whatever the clients do."""
        if self.httpd is not None:
            self.httpd.shutdown()  # the accept loop has ended: no request joins `serving` after this
            self.httpd.hang_up()
            self.httpd.server_close()
            self.thread.join()
            self.httpd = None
