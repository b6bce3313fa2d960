"""An operator station in Python: one person drives one robot from a force-feedback device.

It speaks the native protocol of ``lvca live`` (lvca-live/2, docs/live-protocol.md)
on ``ws://HOST:PORT/operator/<robot>?protocol=lvca-live/2``: it reads the welcome's
limits (v_max m/s, omega_max rad/s, f_max N: the robot's haptic device limit), then,
at ``rate`` Hz, sends ``{"v_ref", "omega_ref", "seq", "t"}`` from the device's axes
(v_ref = v_axis * v_max, omega_ref = omega_axis * omega_max), with ``"echo"``, the
stamp of the latest state, in the first command after each new state; it renders, on the
device, the force ``you.force`` (N) of every state message it receives, in newtons:
clipped to min(the device's ``--max-force``, f_max), as a fraction of ``--max-force``
(of f_max when that is not given). It ends on the server's ``ended``, after
``--duration`` s, or on Ctrl-C; the last two send ``{"type": "done"}`` first (this
operator has finished). The device stops pushing whenever the station stops.

    python -m orchestrator.live.devices.station ws://127.0.0.1:8765 r1 --device /dev/input/event5 --max-force 3

Exit status 0 when the run ended or the station was done, 2 for invalid input (a
device that cannot be used, a bad URL, a robot the server refuses), 1 when the
connection failed or was lost.
"""
from __future__ import annotations

import argparse
import inspect
import json
import math
import sys
import time
from dataclasses import dataclass, field
from urllib.parse import parse_qsl, urlencode, urlsplit

from .base import DeviceError, ForceDevice, NullDevice
from .linux_ff import DIRECTION_STICK, REFRESH_S, LinuxFFDevice

#: commands per second (Hz), the station page's rate
RATE = 50.0
#: the protocol version this station speaks (its f_max is the robot's device limit)
PROTOCOL = "lvca-live/2"


class StationError(Exception):
    """The station cannot go on; ``status`` is the exit status (2 invalid input, 1 failed)."""

    def __init__(self, message: str, status: int = 1):
        super().__init__(message)
        self.status = status


@dataclass
class StationReport:
    """What one station did: messages sent and received, and how it ended."""

    commands: int = 0
    states: int = 0
    #: the server's error messages, as received
    errors: list[dict] = field(default_factory=list)
    #: the reason of the server's ``ended`` message, None if the station stopped first
    ended: str | None = None
    folder: str | None = None
    #: whether the station sent {"type": "done"}
    done: bool = False


def operator_url(url: str, robot: str) -> str:
    """``ws://HOST:PORT/operator/<robot>`` from the server's address.

    ``url`` may be the ``http://HOST:PORT/`` that ``lvca live`` prints, or ``ws://``
    (``https``/``wss`` become ``wss``); any path in it is dropped, its query (``?token=``) kept,
    and ``protocol=`` :data:`PROTOCOL` added (a server older than lvca-live/2 ignores it).
    """
    parts = urlsplit(url)
    scheme = {"ws": "ws", "http": "ws", "wss": "wss", "https": "wss"}.get(parts.scheme)
    if scheme is None or not parts.netloc:
        raise StationError(f"URL {url!r} is not a server address: give ws://HOST:PORT or the "
                           "http://HOST:PORT/ that 'lvca live' prints", status=2)
    if not robot or "/" in robot:
        raise StationError(f"robot {robot!r} is not a robot name: give one of the scenario's "
                           "live robots, e.g. r1", status=2)
    params = [(k, v) for k, v in parse_qsl(parts.query, keep_blank_values=True) if k != "protocol"]
    return f"{scheme}://{parts.netloc}/operator/{robot}?{urlencode(params + [('protocol', PROTOCOL)])}"


def drive(ws, device: ForceDevice, *, rate: float = RATE, duration: float | None = None,
          clock=time.monotonic, log=None) -> StationReport:
    """Drive one robot over an open connection ``ws`` until the run ends.

    ``ws`` has ``recv(timeout=s)`` (raising TimeoutError) and ``send(str)``, as a
    ``websockets`` sync connection has; ``device`` is open. ``rate`` (Hz) is the
    command rate, ``duration`` (s, None: no limit) when to say done, ``clock`` the
    client's time (s) sent as ``t``; ``log`` gets one line per server error.
    """
    from websockets.exceptions import ConnectionClosed

    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    report = StationReport()
    try:
        limits = _welcome(ws)
        v_max, omega_max, f_max = (float(limits[key]) for key in ("v_max", "omega_max", "f_max"))
        period = 1.0 / rate
        start = next_send = clock()
        echo = echoed = None
        while True:
            for msg in _messages_until(ws, next_send, clock):
                kind = msg.get("type")
                if kind == "state":
                    report.states += 1
                    echo = msg.get("stamp", echo)
                    you = msg.get("you")
                    if isinstance(you, dict):
                        device.render(_finite(you.get("force")), f_max)
                elif kind == "error":
                    report.errors.append(msg)
                    log(f"station: server error on {msg.get('field')!r} = {msg.get('value')!r}: "
                        f"{msg.get('message')}")
                elif kind == "ended":
                    report.ended, report.folder = msg.get("reason"), msg.get("folder")
                    return report
            if duration is not None and clock() - start >= duration:
                break
            v_axis, omega_axis = device.axes()
            command = {"v_ref": v_axis * v_max, "omega_ref": omega_axis * omega_max,
                       "seq": report.commands, "t": clock()}
            if echo is not None and echo != echoed:
                # once per state: a stamp echoed again would count the wait for the next state
                command["echo"] = echoed = echo
            ws.send(json.dumps(command))
            report.commands += 1
            # a late station skips the missed sends instead of bursting them
            next_send = max(next_send + period, clock())
    except KeyboardInterrupt:
        pass
    except ConnectionClosed as exc:
        raise StationError(f"the server closed the connection before the run ended ({exc})") from None
    except DeviceError as exc:  # lost during the run: a failed run, not invalid input
        raise StationError(str(exc)) from None
    try:
        ws.send(json.dumps({"type": "done"}))
        report.done = True
    except ConnectionClosed:
        pass  # the run is over for this robot either way
    return report


def _welcome(ws) -> dict:
    """The limits of the welcome message; the server's refusal as a StationError."""
    from websockets.exceptions import ConnectionClosed

    try:
        raw = ws.recv(timeout=10.0)
    except TimeoutError:
        raise StationError("no welcome from the server within 10 s: is it 'lvca live'?") from None
    except ConnectionClosed as exc:
        raise StationError(f"the server closed the connection before its welcome ({exc})") from None
    try:
        msg = json.loads(raw)
    except ValueError:
        msg = None
    if not isinstance(msg, dict):
        raise StationError(f"the server's first message is not a JSON object: {str(raw)[:200]}")
    if msg.get("type") == "error":
        raise StationError(f"the server refused: {msg.get('message')}", status=2)
    limits = msg.get("limits") if msg.get("type") == "welcome" else None
    if not isinstance(limits, dict) or not all(
            isinstance(limits.get(key), (int, float)) for key in ("v_max", "omega_max", "f_max")):
        raise StationError(f"the server's first message is not a welcome with limits "
                           f"{{v_max, omega_max, f_max}}: {str(msg)[:200]}")
    return limits


def _messages_until(ws, deadline: float, clock):
    """The messages (dicts) that arrive before ``deadline`` (s of ``clock``)."""
    while True:
        wait = deadline - clock()
        if wait <= 0.0:
            return
        try:
            raw = ws.recv(timeout=wait)
        except TimeoutError:
            return
        try:
            msg = json.loads(raw)
        except ValueError:
            continue
        if isinstance(msg, dict):
            yield msg


def _finite(value) -> float:
    """A force as received, 0 N unless it is a finite number."""
    if isinstance(value, (int, float)) and math.isfinite(value):
        return float(value)
    return 0.0


def run(url: str, robot: str, device: ForceDevice, *, rate: float = RATE,
        duration: float | None = None, log=None) -> StationReport:
    """Open ``device``, connect to the server at ``url`` as ``robot``'s operator, and drive."""
    from websockets.exceptions import InvalidHandshake, InvalidURI
    from websockets.sync.client import connect

    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"--rate {rate!r} must be a positive number of commands per s")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"--duration {duration!r} must be a positive number of s")
    uri = operator_url(url, robot)
    options = {"open_timeout": 10.0}
    if "proxy" in inspect.signature(connect).parameters:
        options["proxy"] = None  # the server is on this machine or the LAN, never behind a proxy
    with device:
        try:
            ws = connect(uri, **options)
        except (InvalidURI, InvalidHandshake) as exc:
            raise StationError(f"{uri}: the server refused the connection ({exc}); check the URL "
                               "and the robot's name", status=2) from None
        except (OSError, TimeoutError) as exc:
            raise StationError(f"no lvca live server at {url} ({exc}): start 'lvca live' and "
                               "pass the address it prints") from None
        with ws:
            return drive(ws, device, rate=rate, duration=duration, log=log)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m orchestrator.live.devices.station",
        description="Drive one robot of 'lvca live' from a force-feedback joystick or wheel "
                    "(Linux evdev); see docs/devices.md.")
    p.add_argument("url", help="the server: ws://HOST:PORT or the http://HOST:PORT/ lvca live prints")
    p.add_argument("robot", help="the live robot to drive, e.g. r1")
    p.add_argument("--device", required=True,
                   help="the device's event file, /dev/input/eventN, or 'null' (no device: "
                        "stands still, renders nothing)")
    p.add_argument("--rate", type=float, default=RATE, help="commands per second (Hz), default 50")
    p.add_argument("--duration", type=float, default=None,
                   help="s after which this operator is done (default: until the run ends)")
    p.add_argument("--v-axis", default="-ABS_Y", help="axis read as v, evdev name, '-' negates "
                   "(default -ABS_Y: stick forward is +v)")
    p.add_argument("--omega-axis", default="-ABS_X", help="axis read as omega (default -ABS_X: "
                   "stick left is a counter-clockwise turn)")
    p.add_argument("--direction", type=lambda s: int(s, 0), default=DIRECTION_STICK,
                   help="the effect's direction 0..0xffff (default 0x0000: the stick's y axis; "
                        "0x4000: the x axis, a wheel's rim)")
    p.add_argument("--invert-force", action="store_true", help="negate the force, for a device "
                   "that pushes the wrong way")
    p.add_argument("--effect-ms", type=int, default=0, help="the effect's replay length (ms), "
                   "default 0: until stopped")
    p.add_argument("--max-force", type=float, default=None, metavar="N",
                   help="the force (N) the device pushes at full scale; forces are rendered in newtons "
                        "against it, clipped to the robot's f_max. Default: not known, the robot's f_max "
                        "is the full scale (measure it, see docs/devices.md)")
    p.add_argument("--ff-refresh", type=float, default=REFRESH_S, metavar="S",
                   help=f"s between two re-sends of the effect (default {REFRESH_S:g}; some wheels drop an "
                        "endless effect after about 65 s); 0: never")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.device == "null":
            device: ForceDevice = NullDevice(max_force_N=args.max_force)
        else:
            device = LinuxFFDevice(args.device, v_axis=args.v_axis, omega_axis=args.omega_axis,
                                   direction=args.direction, invert_force=args.invert_force,
                                   effect_ms=args.effect_ms, max_force_N=args.max_force,
                                   refresh_s=args.ff_refresh or None)
        report = run(args.url, args.robot, device, rate=args.rate, duration=args.duration)
    except (DeviceError, ValueError) as exc:
        print(f"station: {exc}", file=sys.stderr)
        return 2
    except StationError as exc:
        print(f"station: {exc}", file=sys.stderr)
        return exc.status
    how = f"the run ended ({report.ended})" if report.ended else "done"
    print(f"station {args.robot}: {report.commands} commands sent, {report.states} states "
          f"received, {len(report.errors)} errors; {how}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
