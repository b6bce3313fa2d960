"""The native station protocol ``lvca-live/2``: its messages, their JSON schemas, parsing.

One JSON object per WebSocket text frame. :data:`SCHEMAS` holds one JSON schema (draft
2020-12) per message; ``docs/live-protocol.md`` shows the same schemas (a test compares
them). :func:`parse` turns a station's frame into a :class:`Incoming`, or raises
:class:`~orchestrator.live.board.Refused` naming the field at fault; the ``*_message``
builders give the server's frames as JSON text.

Versions (docs/live-protocol.md, "Versions"): a station may ask for one with
``?protocol=lvca-live/1`` on its WebSocket URL (:func:`asked_protocol`); without it it gets
:data:`PROTOCOL`. The two differ only in the welcome's ``limits.f_max``: in lvca-live/1 the
filter's force scale k_v v_max (N), in lvca-live/2 the robot's haptic device limit (N).
"""
from __future__ import annotations

import json
import math
import urllib.parse
from dataclasses import dataclass

from .board import Refused

#: the version a station gets unless it asks for another
PROTOCOL = "lvca-live/2"
#: every version the server speaks, oldest first
PROTOCOLS = ("lvca-live/1", "lvca-live/2")
#: the message fields an ``error`` may name; None: the frame as a whole
ERROR_FIELDS = ("v_ref", "omega_ref", "seq", "t", "echo", "type", "robot", "protocol", "events", "trial", "answer")
#: an error's field may also be a path inside a log frame's events or an answer ("events[3].kind",
#: "answer.tlx.mental", "answer.items[0]")
FIELD_PATH = r"^(events\[\d+\]|answer)[.\[]"
#: the research log (docs/live.md, Research logs): events a ``log`` frame may hold, the kinds, the
#: characters of an event's detail as JSON text, and the bytes of a log frame
LOG_EVENTS, LOG_DETAIL_CHARS, LOG_BYTES = 200, 500, 32768
LOG_KINDS = ("key", "touch", "ui", "visibility", "send_rate", "latency", "late_sending")
#: bytes of an ``answer`` frame (a weighted TLX with a few items is some 1 kB)
ANSWER_BYTES = 16384
#: characters of a value (as JSON text) echoed back in an error; a longer one is cut
ECHO_CHARS = 200
#: the largest seq (a signed 64-bit integer, what any client's counter fits in)
SEQ_MAX = 2**63 - 1

_NUM = {"type": "number"}
_NUM_OR_NULL = {"type": ["number", "null"]}
_STATUS = {"enum": ["waiting", "running", "ended"]}


def _obj(properties: dict, required: list[str] | None = None, closed: bool = True) -> dict:
    schema = {"type": "object", "properties": properties, "required": required or list(properties)}
    if closed:
        schema["additionalProperties"] = False
    return schema


_ROBOT_STATE = _obj({
    "name": {"type": "string"}, **{k: _NUM_OR_NULL for k in ("x", "y", "theta", "v", "omega", "v_ref", "v_new",
                                                             "force")},
    "footprint_radius": _NUM, "taken": {"type": "boolean"}, "arrived": {"type": "boolean"}})
_ACK = _obj({"seq": {"type": ["integer", "null"]}, "t": _NUM_OR_NULL,
             "applied_step": {"type": ["integer", "null"], "minimum": 0}})
_YOU = _obj({
    "robot": {"type": "string"}, **{k: _NUM_OR_NULL for k in ("v_ref", "omega_ref", "v_new", "omega_new", "force")},
    "status": {"enum": ["driving", "stopped", "idle", "done"]}, "clamped": {"type": "integer", "minimum": 0},
    "ack": {"oneOf": [{"type": "null"}, _ACK]}, "received_seq": {"type": ["integer", "null"]},
    "slowed_by": {"oneOf": [{"type": "null"}, _obj({"name": {"type": "string"},
                                                     "kind": {"enum": ["robot", "obstacle"]}})]},
    "free_side": {"enum": ["left", "right", None]}, "goal_distance": {"type": ["number", "null"], "minimum": 0},
    "arrived": {"type": "boolean"}, "overlap": {"type": "array", "items": {"type": "string"}}})

#: one JSON schema per message, by name; server -> station first, then station -> server
SCHEMAS: dict[str, dict] = {
    "welcome": _obj({
        "type": {"const": "welcome"}, "protocol": {"enum": list(PROTOCOLS)}, "robot": {"type": ["string", "null"]},
        "info": {"type": "object", "required": ["scenario", "h", "t_end", "filter", "robots", "world"]},
        "state_rate": {"type": "number", "exclusiveMinimum": 0}, "dead_man": {"type": "number", "exclusiveMinimum": 0},
        "limits": {"oneOf": [{"type": "null"}, _obj({"v_max": _NUM, "omega_max": _NUM, "f_max": _NUM})]},
        "status": _STATUS}),
    "state": _obj({
        "type": {"const": "state"}, "k": {"type": "integer", "minimum": 0}, "t": _NUM, "stamp": _NUM,
        "status": _STATUS, "robots": {"type": "array", "items": _ROBOT_STATE},
        "you": {"oneOf": [{"type": "null"}, _YOU]}}),
    "error": _obj({
        "type": {"const": "error"},
        "field": {"anyOf": [{"enum": [*ERROR_FIELDS, None]}, {"type": "string", "pattern": FIELD_PATH}]},
        "value": {}, "message": {"type": "string"}}),
    "ended": _obj({"type": {"const": "ended"}, "reason": {"type": "string"}, "folder": {"type": ["string", "null"]},
                   "result": {"oneOf": [{"type": "null"}, _obj({
                       "robot": {"type": "string"}, "arrived": {"type": "boolean"}, "time_s": _NUM_OR_NULL,
                       "goal_distance_m": _NUM_OR_NULL, "contacts": {"type": "integer", "minimum": 0},
                       "min_separation_m": _NUM_OR_NULL})]}}),
    "answered": _obj({"type": {"const": "answered"}, "trial": {"type": "string"}, "robot": {"type": "string"},
                      "participant": {"type": "string"}}),
    "command": _obj({
        "type": {"const": "command"}, "v_ref": _NUM, "omega_ref": _NUM, "seq": {"type": "integer", "minimum": 0, "maximum": SEQ_MAX},
        "t": _NUM, "echo": {"type": "number", "minimum": 0}}, required=["v_ref", "omega_ref"], closed=False),
    "done": _obj({"type": {"const": "done"}}, closed=False),
    "start": _obj({"type": {"const": "start"}}, closed=False),
    "log": _obj({"type": {"const": "log"}, "events": {"type": "array", "maxItems": LOG_EVENTS, "items": _obj(
        {"t": _NUM, "kind": {"enum": list(LOG_KINDS)}, "detail": {"type": "object"}}, required=["t", "kind"])}},
        closed=False),
    "answer": _obj({"type": {"const": "answer"}, "trial": {"type": "string"}, "robot": {"type": "string"},
                    "answer": {"type": "object"}}, closed=False),
}
#: the messages a station sends on /operator and /watch, by ``type`` (``answer`` goes to /answer)
STATION_TYPES = ("command", "done", "start", "log")


@dataclass(frozen=True)
class Incoming:
    """A station's message after validation: ``kind`` is one of :data:`STATION_TYPES`.

    For a command: ``v_ref`` (m/s) and ``omega_ref`` (rad/s) as received (not yet
    clamped), ``seq``, the client's time ``t`` (s, its own clock) and ``echo`` (s, the
    board-clock ``stamp`` of the latest state the station had), each None if absent.
    For a log: ``events``, (page t s, kind, detail as compact JSON text) each.
    """

    kind: str
    v_ref: float = 0.0
    omega_ref: float = 0.0
    seq: int | None = None
    t: float | None = None
    echo: float | None = None
    events: tuple = ()


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def finite(value) -> float | None:
    """``value`` as a finite float, or None if it is no JSON number or does not fit a double
    (NaN, Infinity, an integer of 400 digits)."""
    if not _is_number(value):
        return None
    try:
        x = float(value)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def shown(value) -> str:
    """``value`` as JSON text of at most :data:`ECHO_CHARS` characters (cut with an ellipsis)."""
    try:
        text = json.dumps(value)
    except (ValueError, TypeError, RecursionError):
        text = repr(value)
    return text if len(text) <= ECHO_CHARS else text[:ECHO_CHARS] + "…"


def load_json(frame: str):
    """``json.loads`` of a client's frame; ValueError for text that is not JSON or nests too deep."""
    try:
        return json.loads(frame)
    except RecursionError:
        raise ValueError("nested too deeply") from None


def _finite(message: dict, key: str, what: str) -> float | None:
    if key not in message:
        return None
    value = finite(message[key])
    if value is None:
        raise Refused(key, message[key], f"{key} must be a finite number ({what}), got {shown(message[key])}")
    return value


def parse(frame: str | bytes, now: float) -> Incoming:
    """Validate one frame from a station; ``now`` is the board clock (s), the latest ``echo`` allowed.

    Raises :class:`Refused` whose ``field`` is the first field at fault (None if the
    frame is not a JSON object).
    """
    if isinstance(frame, bytes):
        try:
            frame = frame.decode("utf-8")
        except UnicodeDecodeError:
            raise Refused(None, frame[:ECHO_CHARS].decode("utf-8", "replace"),
                          "a frame must be UTF-8 JSON text; send one JSON object per text frame")
    try:
        message = load_json(frame)
    except ValueError as e:
        raise Refused(None, frame[:ECHO_CHARS], f"not JSON ({shown(str(e))[1:-1]}); send one JSON object per "
                                                'frame, e.g. {"v_ref": 0.2, "omega_ref": 0.0}')
    if not isinstance(message, dict):
        raise Refused(None, message, 'a message must be a JSON object, e.g. {"v_ref": 0.2, "omega_ref": 0.0}')
    kind = message.get("type", "command")
    if kind not in STATION_TYPES:
        raise Refused("type", kind, f"unknown message type {shown(kind)}; a station sends one of "
                                    f"{list(STATION_TYPES)} (a command may omit type)")
    if kind == "log":
        return Incoming("log", events=_log_events(message, frame))
    if kind != "command":
        return Incoming(kind)
    values = {}
    for key, what in (("v_ref", "m/s"), ("omega_ref", "rad/s")):
        if key not in message:
            raise Refused(key, None, f"a command needs {key} ({what}), e.g. "
                                     '{"v_ref": 0.2, "omega_ref": 0.0}')
        values[key] = _finite(message, key, what)
    seq = message.get("seq")
    if "seq" in message:
        x = finite(seq)
        if x is None or x != int(x) or not 0 <= seq <= SEQ_MAX:
            raise Refused("seq", seq, f"seq must be an integer from 0 to 2^63 - 1 (your command counter), "
                                      f"got {shown(seq)}")
        seq = int(seq)
    t = _finite(message, "t", "s, your clock")
    echo = _finite(message, "echo", "s, the stamp of the latest state you received")
    if echo is not None and not 0.0 <= echo <= now:
        raise Refused("echo", message["echo"], f"echo must be the stamp of a state you received "
                                               f"(between 0 and the server's clock, {now:.3f} s), got {echo!r}")
    return Incoming("command", values["v_ref"], values["omega_ref"], seq, t, echo)


def _log_events(message: dict, frame: str) -> tuple:
    """A log frame's events, checked (docs/live-protocol.md, log); :class:`Refused` names the first at fault."""
    if len(frame) > LOG_BYTES:
        raise Refused("events", f"{len(frame)} characters", f"a log frame may hold {LOG_BYTES} characters; "
                                                           "send fewer events a frame")
    events = message.get("events")
    if not isinstance(events, list):
        raise Refused("events", events, 'a log frame needs "events": a list of {"t", "kind", "detail"}')
    if len(events) > LOG_EVENTS:
        raise Refused("events", len(events), f"a log frame may hold {LOG_EVENTS} events, this one has "
                                             f"{len(events)}; send at most one frame a second")
    out = []
    for i, event in enumerate(events):
        where = f"events[{i}]"
        if not isinstance(event, dict) or set(event) - {"t", "kind", "detail"}:
            raise Refused("events", shown(event), f'{where} must be {{"t": s, "kind": ..., "detail": {{...}}}}, '
                                                  "with no other key")
        t = finite(event.get("t"))
        if t is None:
            raise Refused(where + ".t", event.get("t"), "t must be a finite number (s, the page's clock)")
        kind = event.get("kind")
        if kind not in LOG_KINDS:
            raise Refused(where + ".kind", kind, f"kind must be one of {list(LOG_KINDS)}")
        detail = event.get("detail", {})
        if not isinstance(detail, dict):
            raise Refused(where + ".detail", detail, "detail must be a JSON object")
        try:
            text = dumps(detail)
        except (ValueError, TypeError, RecursionError):
            raise Refused(where + ".detail", shown(detail), "detail must be JSON without NaN or Infinity") from None
        if len(text) > LOG_DETAIL_CHARS:
            raise Refused(where + ".detail", shown(detail), f"an event's detail may hold {LOG_DETAIL_CHARS} "
                                                            "characters of JSON")
        out.append((t, kind, text))
    return tuple(out)


def parse_answer(frame: str | bytes) -> tuple[str, str, dict]:
    """An ``answer`` frame of /answer: (trial id, robot, the raw answer); :class:`Refused` names the field."""
    if isinstance(frame, bytes):
        frame = frame.decode("utf-8", "replace")
    if len(frame) > ANSWER_BYTES:
        raise Refused("answer", f"{len(frame)} characters", f"an answer frame may hold {ANSWER_BYTES} characters")
    try:
        message = load_json(frame)
    except ValueError as e:
        raise Refused(None, frame[:ECHO_CHARS], f"not JSON ({shown(str(e))[1:-1]}); send one answer object")
    if not isinstance(message, dict) or message.get("type") != "answer":
        raise Refused("type", message.get("type") if isinstance(message, dict) else message,
                      'send {"type": "answer", "trial": ..., "robot": ..., "answer": {...}}')
    for key in ("trial", "robot"):
        if not isinstance(message.get(key), str):
            raise Refused(key, message.get(key), f"{key} must be a string (the study's session names it)")
    if not isinstance(message.get("answer"), dict):
        raise Refused("answer", message.get("answer"), "answer must be a JSON object (docs/live-protocol.md)")
    return message["trial"], message["robot"], message["answer"]


def answered_message(trial: str, robot: str, participant: str) -> str:
    """The ``answered`` frame: the answer was checked and stored."""
    return dumps({"type": "answered", "trial": trial, "robot": robot, "participant": participant})


def dumps(message) -> str:
    """Compact JSON text of a message (no NaN: non-finite numbers must be None already)."""
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


def number(value: float) -> float | None:
    """``value`` as a JSON number, None if it is not finite."""
    value = float(value)
    return value if math.isfinite(value) else None


def asked_protocol(target: str) -> str:
    """The version a station asks for in the ``protocol`` parameter of its request ``target``
    (path and query), :data:`PROTOCOL` if none; :class:`Refused` (field ``protocol``) for one
    the server does not speak, or for the parameter given twice."""
    asked = urllib.parse.parse_qs(urllib.parse.urlsplit(target).query, keep_blank_values=True).get("protocol")
    if not asked:
        return PROTOCOL
    if len(asked) == 1 and asked[0] in PROTOCOLS:
        return asked[0]
    value = asked[0] if len(asked) == 1 else asked
    raise Refused("protocol", value, f"this server speaks {' and '.join(PROTOCOLS)}, not {shown(value)}: ask for "
                                     f"one with ?protocol={PROTOCOL} (the default when left out); "
                                     "see docs/live-protocol.md, Versions")


def welcome_message(robot: str | None, info: dict, state_rate: float, dead_man: float, limits: dict | None,
                    status: str, protocol: str = PROTOCOL) -> str:
    """The ``welcome`` frame in version ``protocol``: ``limits`` = {v_max (m/s), omega_max (rad/s),
    f_max (N)} or None (f_max as that version means it, see the module docstring)."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol {protocol!r} is none of {PROTOCOLS}")
    return dumps({"type": "welcome", "protocol": protocol, "robot": robot, "info": info, "state_rate": state_rate,
                  "dead_man": dead_man, "limits": limits, "status": status})


def state_head(k: int, t: float, stamp: float, status: str, robots: list[dict]) -> str:
    """The part of a ``state`` frame every station shares, to be closed by :func:`state_message`."""
    return dumps({"type": "state", "k": k, "t": number(t), "stamp": stamp, "status": status, "robots": robots})[:-1]


def state_message(head: str, you: dict | None) -> str:
    """A station's ``state`` frame: the shared ``head`` plus its own ``you`` part (None on /watch)."""
    return f'{head},"you":{dumps(you)}}}'


def error_message(refused: Refused) -> str:
    """The ``error`` frame for a refused message or request; a value longer than
    :data:`ECHO_CHARS` characters of JSON comes back as its cut JSON text."""
    value = refused.value
    try:
        if isinstance(value, str):
            value = value if len(value) <= ECHO_CHARS else value[:ECHO_CHARS] + "…"
        elif len(dumps(value)) > ECHO_CHARS:
            value = shown(value)
    except (ValueError, TypeError, RecursionError):  # NaN or Infinity, which Python's JSON reader accepts
        value = shown(value)
    return dumps({"type": "error", "field": refused.field, "value": value, "message": str(refused)[:4 * ECHO_CHARS]})


def ended_message(reason: str, folder: str | None, result: dict | None = None) -> str:
    """The ``ended`` frame, sent before the server closes the connection (1000); ``result`` is the
    station's robot's (:func:`orchestrator.live.session.robot_result`), None on /watch."""
    return dumps({"type": "ended", "reason": reason, "folder": folder, "result": result})
