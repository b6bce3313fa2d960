"""A small Python operator station, for scripts, tests and benchmarks (protocol ``lvca-live/2``).

:class:`Station` is one WebSocket connection (asyncio): it reads ``welcome``, keeps the
latest ``state``, collects ``error`` frames and the ``ended`` frame, and sends commands
stamped with ``seq``, the client's time ``t`` and the ``echo`` of the latest state.
:func:`drive_to_goal` steers a robot to its goal from the states with a unicycle
go-to-goal law and says ``done`` on arrival. From a shell::

    python -m orchestrator.live.client 'http://127.0.0.1:8765/?token=TOKEN' robot1

The session token comes in the URL (``?token=``, as ``lvca live`` prints it) or apart
(``token=``, ``--token``).
"""
from __future__ import annotations

import argparse
import asyncio
import json
import math
import sys
import time
import urllib.parse
from dataclasses import dataclass, field

from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

#: the go-to-goal law's turn gain (rad/s per rad of heading error)
K_OMEGA = 2.0
#: m from the goal within which v_ref falls in proportion to the distance
SLOW_RADIUS = 0.5


class StationRefused(Exception):
    """The server refused the connection (robot taken, not live, unknown); ``error`` is its frame."""

    def __init__(self, error: dict):
        super().__init__(error.get("message", str(error)))
        self.error = error


def station_url(url: str, robot: str | None, token: str | None = None, protocol: str | None = None) -> str:
    """The WebSocket URL of ``robot``'s station (``/watch`` if None) on the server at ``url``.

    ``url`` is the http(s):// address ``lvca live`` prints (with its ``?token=``), or a
    ws(s):// one; ``token``, if given, is used instead of the URL's; ``protocol`` asks for a
    version (``?protocol=``, docs/live-protocol.md), None for the server's.
    """
    parts = urllib.parse.urlsplit(url)
    scheme = {"http": "ws", "https": "wss"}.get(parts.scheme, parts.scheme)
    if scheme not in ("ws", "wss"):
        raise ValueError(f"not a server address: {url!r}; give e.g. http://127.0.0.1:8765/?token=TOKEN")
    path = "/watch" if robot is None else "/operator/" + urllib.parse.quote(robot, safe="")
    if token is None:
        token = (urllib.parse.parse_qs(parts.query).get("token") or [None])[0]
    params = {k: v for k, v in (("token", token), ("protocol", protocol)) if v is not None}
    return urllib.parse.urlunsplit((scheme, parts.netloc, path, urllib.parse.urlencode(params), ""))


@dataclass
class Station:
    """One connection to a live server; use as ``async with Station(url, robot) as s``.

    Attributes after entering: ``welcome`` (dict), ``state`` (the latest state, or None),
    ``errors`` (every error frame received), ``ended`` (the ended frame, or None).
    """

    url: str
    robot: str | None = None
    token: str | None = None
    welcome: dict | None = None
    #: the version asked for (None: the server's); a keyword, after the old positional ones
    protocol: str | None = None
    state: dict | None = None
    errors: list = field(default_factory=list)
    ended: dict | None = None
    seq: int = 0
    _conn: object = field(default=None, repr=False)
    _echoed: float | None = field(default=None, repr=False)

    async def __aenter__(self) -> "Station":
        self._conn = await connect(station_url(self.url, self.robot, self.token, self.protocol), compression=None,
                                   close_timeout=1.0)
        first = json.loads(await self._conn.recv())
        if first.get("type") == "error":
            await self._conn.close()
            raise StationRefused(first)
        self.welcome = first
        return self

    async def __aexit__(self, *exc) -> None:
        await self._conn.close()

    async def recv(self) -> dict | None:
        """The next frame from the server (kept as ``state``, ``errors`` or ``ended``); None once closed."""
        try:
            message = json.loads(await self._conn.recv())
        except ConnectionClosed:
            return None
        kind = message.get("type")
        if kind == "state":
            self.state = message
        elif kind == "error":
            self.errors.append(message)
        elif kind == "ended":
            self.ended = message
        return message

    async def send(self, message) -> None:
        """Send one frame: a dict as JSON, a str as it is (to try the server's checks)."""
        await self._conn.send(message if isinstance(message, str) else json.dumps(message))

    async def command(self, v_ref: float, omega_ref: float) -> dict:
        """Send a command (m/s, rad/s) with the next ``seq``, ``t`` (this process's clock, s) and,
        in the first command after each new state of the running run, ``echo``."""
        self.seq += 1
        message = {"v_ref": v_ref, "omega_ref": omega_ref, "seq": self.seq, "t": time.perf_counter()}
        state = self.state
        # a stamp echoed twice would count the wait for the next state into the round trip
        if state is not None and state["status"] == "running" and state["stamp"] != self._echoed:
            message["echo"] = self._echoed = state["stamp"]
        await self.send(message)
        return message

    async def done(self) -> None:
        """Say this operator has finished."""
        await self.send({"type": "done"})

    async def start(self) -> None:
        """Ask the server to start the run now."""
        await self.send({"type": "start"})


def go_to_goal(x: float, y: float, theta: float, goal, v_max: float, omega_max: float,
               detour: float = 0.0) -> tuple[float, float]:
    """Unicycle go-to-goal law: (v_ref m/s, omega_ref rad/s) from pose (m, m, rad) toward ``goal`` (m).

    Turns toward the goal's direction (plus ``detour`` rad) at ``K_OMEGA`` per rad of
    heading error, and drives at v_max scaled by the cosine of that error (never backward)
    and, within ``SLOW_RADIUS`` of the goal, by the distance.
    """
    dx, dy = goal[0] - x, goal[1] - y
    error = math.remainder(math.atan2(dy, dx) + detour - theta, math.tau)
    omega = max(-omega_max, min(omega_max, K_OMEGA * error))
    v = v_max * min(1.0, math.hypot(dx, dy) / SLOW_RADIUS) * max(0.0, math.cos(error))
    return v, omega


@dataclass
class Unblocker:
    """Turns a blocked robot aside: once |f| > ``force`` N for ``patience`` s, the detour (rad)
    grows at ``rate`` rad/s up to ``largest``, and shrinks back at that rate once free."""

    force: float = 3.0
    patience: float = 2.0
    rate: float = 0.5
    largest: float = math.pi / 2
    blocked: float = 0.0
    detour: float = 0.0

    def update(self, f: float, dt: float) -> float:
        """The detour (rad) after ``dt`` s at force ``f`` (N)."""
        self.blocked = self.blocked + dt if abs(f) > self.force else 0.0
        step = self.rate * dt if self.blocked > self.patience else -self.rate * dt
        self.detour = min(self.largest, max(0.0, self.detour + step))
        return self.detour


async def drive_to_goal(url: str, robot: str, rate: float = 50.0, tolerance: float = 0.2,
                        start: bool = False, wait_end: bool = True, token: str | None = None) -> dict:
    """Drive ``robot`` to its goal from the states; say done within ``tolerance`` m of it.

    Sends a command every ``1/rate`` s while the run is running; ``start`` asks the
    server to start at once. Returns ``{"arrived", "commands", "errors", "ended"}``
    once the run has ended (``wait_end``) or as soon as the robot has arrived.
    """
    async with Station(url, robot, token) as station:
        me = next(r for r in station.welcome["info"]["robots"] if r["name"] == robot)
        limits = station.welcome["limits"]
        if me["goal"] is None:
            raise ValueError(f"robot {robot!r} has no goal in the scenario; give it goal = [x, y]")
        if start:
            await station.start()
        receiver = asyncio.create_task(_receive(station))
        unblocker, arrived, commands, period = Unblocker(), False, 0, 1.0 / rate
        loop = asyncio.get_running_loop()
        tick = loop.time()
        while not receiver.done():
            # on a fixed grid: a plain sleep(period) drifts below the rate by the loop's own time
            tick = max(tick + period, loop.time() - period)
            await asyncio.sleep(tick - loop.time())
            state = station.state
            if state is None or state["status"] != "running" or arrived:
                if arrived and not wait_end:
                    break
                continue
            pose = state["robots"][[r["name"] for r in state["robots"]].index(robot)]
            try:
                if math.hypot(me["goal"][0] - pose["x"], me["goal"][1] - pose["y"]) <= tolerance:
                    await station.command(0.0, 0.0)
                    await station.done()
                    arrived = True
                    continue
                detour = unblocker.update(state["you"]["force"] or 0.0, period)
                await station.command(*go_to_goal(pose["x"], pose["y"], pose["theta"], me["goal"],
                                                  limits["v_max"], limits["omega_max"], detour))
            except ConnectionClosed:
                break  # the run ended between the last state and this command
            commands += 1
        receiver.cancel()
        return {"arrived": arrived, "commands": commands, "errors": station.errors, "ended": station.ended}


async def _receive(station: Station) -> None:
    while await station.recv() is not None:
        pass


def main(argv: list[str] | None = None) -> int:
    """``python -m orchestrator.live.client URL ROBOT``: drive ROBOT to its goal; exit 0 if it arrived."""
    p = argparse.ArgumentParser(prog="python -m orchestrator.live.client", description=main.__doc__)
    p.add_argument("url", help="the server's address, as lvca live prints it (http://HOST:PORT/?token=TOKEN)")
    p.add_argument("robot", help="the live robot to drive")
    p.add_argument("--rate", type=float, default=50.0, help="commands per second (Hz)")
    p.add_argument("--tolerance", type=float, default=0.2, help="m from the goal at which the robot has arrived")
    p.add_argument("--start", action="store_true", help="ask the server to start the run at once")
    p.add_argument("--token", help="the session token (default: the URL's ?token=)")
    args = p.parse_args(argv)
    try:
        result = asyncio.run(drive_to_goal(args.url, args.robot, args.rate, args.tolerance, args.start,
                                           token=args.token))
    except StationRefused as e:
        print(f"lvca live client: {e}", file=sys.stderr)
        return 2
    except InvalidStatus as e:
        body = e.response.body.decode(errors="replace").strip()
        print(f"lvca live client: the server refused {args.robot!r} (HTTP {e.response.status_code}): {body}",
              file=sys.stderr)
        return 2
    except (OSError, ValueError) as e:
        print(f"lvca live client: cannot drive {args.robot!r} at {args.url}: {e}", file=sys.stderr)
        return 2
    print(json.dumps({"robot": args.robot, "arrived": result["arrived"], "commands": result["commands"],
                      "errors": len(result["errors"]), "ended": result["ended"]}))
    return 0 if result["arrived"] else 1


if __name__ == "__main__":
    sys.exit(main())
