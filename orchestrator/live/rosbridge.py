"""The subset of the rosbridge v2 protocol a ROS teleoperation tool uses, on the live server's port.

Ops ``auth``, ``set_level``, ``advertise``, ``unadvertise``, ``publish``, ``subscribe``,
``unsubscribe`` and ``call_service``, with the field names of rosbridge's ROSBRIDGE_PROTOCOL.md.
A connection without ``?token=`` in its URL must first send ``{"op": "auth", "mac": TOKEN}``
(or ``"token": TOKEN``; roslibpy's and roslibjs's ``authenticate(mac, ...)`` send ``mac``):
until then every other op but ``set_level`` is refused, and a wrong token closes the
connection. Topics, per robot ``<r>`` of the run:

- ``/<r>/cmd_vel`` (geometry_msgs/Twist): ``linear.x`` = v_ref (m/s), ``angular.z`` =
  omega_ref (rad/s); advertising or publishing it takes the robot, unadvertising lets it go.
  Subscribing gives the command the master holds.
- ``/<r>/odom`` (nav_msgs/Odometry): pose and body-frame twist, stamped with simulated time.
- ``/<r>/haptic_force`` (std_msgs/Float64): the haptic force f (N).
- ``/<r>/done`` (std_msgs/Empty, or std_msgs/Bool with ``data`` true), live robots only:
  publishing it says the operator is done with the robot, as a native station's
  ``{"type": "done"}`` does.

Each subscribed topic gets each state at most once, and a new subscription the latest state
at once, also while the run waits for its start (as rosbridge gives a latched topic's last
message). The rosapi services ``/rosapi/topics``, ``/rosapi/topic_type``,
``/rosapi/topics_for_type``, ``/rosapi/services`` and ``/rosapi/get_time`` (the run's
simulated time) are answered; any other call gets a ``service_response`` with ``result``
false. A refused request is logged on the server, as rosbridge itself does; it is also sent
as a ``status`` frame only once the client has asked for them with ``set_level``
(roslibpy has no handler for ``status`` and logs a traceback for each): docs/live-protocol.md,
rosbridge v2 subset.

:class:`RosbridgeSession` is one connection's state, with no I/O: the server feeds it
frames and sends what it returns.
"""
from __future__ import annotations

import logging
import math

from ..units import COLUMN
from .board import Board, Refused
from .protocol import dumps, finite, load_json, number, shown

_LOG = logging.getLogger(__name__)

#: accepted type names per topic kind (ROS 1 and ROS 2 spellings); the first is the one listed
TYPES = {
    "cmd_vel": ("geometry_msgs/Twist", "geometry_msgs/msg/Twist"),
    "odom": ("nav_msgs/Odometry", "nav_msgs/msg/Odometry"),
    "haptic_force": ("std_msgs/Float64", "std_msgs/msg/Float64"),
    "done": ("std_msgs/Empty", "std_msgs/msg/Empty", "std_msgs/Bool", "std_msgs/msg/Bool"),
}
#: the topics the server publishes (a client subscribes to them); done only a client publishes
SERVED = ("cmd_vel", "odom", "haptic_force")
OPS = ("auth", "set_level", "advertise", "unadvertise", "publish", "subscribe", "unsubscribe", "call_service")
#: status levels of set_level, from fewest frames to most: a client at level L hears the
#: statuses of L and of the levels before it ("none": none, the default)
LEVELS = ("none", "error", "warning", "info")
#: the rosapi services answered, with their types
SERVICES = {
    "/rosapi/get_time": "rosapi/GetTime",
    "/rosapi/services": "rosapi/Services",
    "/rosapi/topic_type": "rosapi/TopicType",
    "/rosapi/topics": "rosapi/Topics",
    "/rosapi/topics_for_type": "rosapi/TopicsForType",
}
#: subscription ids one connection may hold on one topic (roslibpy and roslibjs use one each)
MAX_IDS = 64
#: s between two refusals of one connection logged on the server (the others are counted)
LOG_PERIOD = 1.0
#: frame of the odometry pose, and suffix of the robot's own frame
ODOM_FRAME, BASE_FRAME = "odom", "base_link"
_ZERO_COVARIANCE = [0.0] * 36
_X, _Y, _THETA, _V, _OMEGA, _V_REF, _OMEGA_REF, _FORCE = (COLUMN[s] for s in (
    "x", "y", "theta", "v", "omega", "v_ref", "omega_ref", "force"))


def _vector(x=0.0, y=0.0, z=0.0) -> dict:
    return {"x": x, "y": y, "z": z}


def _twist(v, omega) -> dict:
    return {"linear": _vector(number(v)), "angular": _vector(z=number(omega))}


def ros_time(t: float) -> dict:
    """A ROS time of ``t`` (s, >= 0) in the ROS 1 (``secs``/``nsecs``) and ROS 2
    (``sec``/``nanosec``) spellings both: each reader takes its own."""
    secs = int(math.floor(t))
    nsecs = min(int(round((t - secs) * 1e9)), 999_999_999)
    return {"secs": secs, "nsecs": nsecs, "sec": secs, "nanosec": nsecs}


def ros_message(kind: str, robot: str, k: int, t: float, row) -> dict:
    """The ROS message of topic ``kind`` for ``robot`` from its bus ``row`` at step ``k``, t (s)."""
    if kind == "haptic_force":
        return {"data": number(row[_FORCE])}
    if kind == "cmd_vel":
        return _twist(row[_V_REF], row[_OMEGA_REF])
    theta = float(row[_THETA])
    return {
        "header": {"seq": k, "stamp": ros_time(t), "frame_id": ODOM_FRAME},
        "child_frame_id": f"{robot}/{BASE_FRAME}",
        "pose": {"pose": {"position": _vector(number(row[_X]), number(row[_Y])),
                          "orientation": {"x": 0.0, "y": 0.0, "z": number(math.sin(theta / 2)),
                                          "w": number(math.cos(theta / 2))}},
                 "covariance": _ZERO_COVARIANCE},
        "twist": {"twist": _twist(row[_V], row[_OMEGA]), "covariance": _ZERO_COVARIANCE},
    }


def topic_parts(topic: str) -> tuple[str, str]:
    """(robot, kind) of a topic name such as ``/robot1/odom`` (leading slash optional)."""
    robot, _, kind = topic.strip("/").partition("/")
    return robot, kind


def publish_frame(topic: str, msg: dict) -> str:
    """A rosbridge ``publish`` frame."""
    return dumps({"op": "publish", "topic": topic, "msg": msg})


def status_frame(msg: str, id=None, level: str = "error") -> str:
    """A rosbridge ``status`` frame; ``id`` is that of the request it answers, if it had one."""
    frame = {"op": "status", "level": level, "msg": msg}
    if id is not None:
        frame["id"] = id
    return dumps(frame)


def service_response_frame(service, id, values, result: bool) -> str:
    """A rosbridge ``service_response`` frame: ``values`` the response (an object), or the
    reason of a failure (a string, ``result`` false), as rosbridge's call_service sends them."""
    frame = {"op": "service_response", "service": service, "values": values, "result": result}
    if id is not None:
        frame["id"] = id
    return dumps(frame)


class _Failed(Exception):
    """A request this session refuses; str is the status message."""


class RosbridgeSession:
    """One rosbridge connection: its subscriptions, the robots it drives, its status level.

    Parameters
    ----------
    board : Board
        The run's board.
    station : str
        This connection's name on the board.
    authenticated : bool
        Whether it has shown the session token already (in its URL); if not, its first op
        must be ``auth`` with a token that ``token_ok(token) -> bool`` accepts.
    """

    def __init__(self, board: Board, station: str, authenticated: bool = True, token_ok=None):
        self.board = board
        self.station = station
        self.authenticated, self._token_ok = authenticated, token_ok
        #: an auth op brought a wrong token: the server closes the connection
        self.refused = False
        #: the statuses it hears (set_level; one of :data:`LEVELS`)
        self.level = "none"
        #: topic -> {subscription id -> throttle (s)}
        self.subscriptions: dict[str, dict] = {}
        self._throttle: dict[str, float] = {}  # topic -> the smallest throttle of its ids (s)
        self._last_sent: dict[str, float] = {}
        self._sent_k: dict[str, int] = {}  # topic -> the step whose state it got last
        #: robots this connection drives (it advertised or published their cmd_vel)
        self.held: set[str] = set()
        self._logged_at, self._unlogged = -math.inf, 0

    # -- refusals: logged here, and a status if the client asked for them -------------------

    def say(self, msg: str, id=None, level: str = "error") -> str | None:
        """Log ``msg`` (a refusal, at ``level``) on the server, at most once a :data:`LOG_PERIOD`
        for this connection; return its ``status`` frame if the client's level hears it, else None."""
        now = self.board.clock()
        if now - self._logged_at >= LOG_PERIOD:
            more = f" (and {self._unlogged} more not logged)" if self._unlogged else ""
            _LOG.warning("rosbridge %s: %s%s%s", self.station, msg, "" if id is None else f" [id {shown(id)}]", more)
            self._logged_at, self._unlogged = now, 0
        else:
            self._unlogged += 1
        if LEVELS.index(level) <= LEVELS.index(self.level):
            return status_frame(msg, id, level)
        return None

    def _refusal(self, msg: str, id=None) -> list[str]:
        frame = self.say(msg, id)
        return [] if frame is None else [frame]

    def _topic(self, message: dict) -> tuple[str, str, str]:
        topic = message.get("topic")
        if not isinstance(topic, str):
            raise _Failed(f"{message.get('op')} needs a topic (a string), got {shown(topic)}")
        robot, kind = topic_parts(topic)
        if robot not in self.board.index or kind not in TYPES:
            raise _Failed(f"unknown topic {topic!r}; topics: /<robot>/{{{','.join(TYPES)}}} for robots "
                          f"{self.board.robot_names} (done for the live ones); /rosapi/topics lists them")
        type_ = message.get("type")
        if type_ is not None and type_ not in TYPES[kind]:
            wanted = " or ".join(TYPES[kind][::2])
            raise _Failed(f"topic {topic} has type {wanted}, not {shown(type_)}")
        if kind == "done" and robot not in self.board.seats:
            raise _Failed(f"{topic}: robot {robot!r} is not live (its operator is modelled), so it has no done; "
                          f"live robots: {sorted(self.board.seats)}")
        return topic, robot, kind

    def _cmd_vel(self, message: dict) -> tuple[str, str]:
        topic, robot, kind = self._topic(message)
        if kind != "cmd_vel":
            raise _Failed(f"{topic} is published by the server; subscribe to it, and publish /{robot}/cmd_vel")
        return topic, robot

    def _take(self, robot: str) -> None:
        if robot not in self.held:
            try:
                self.board.claim(robot, self.station)
            except Refused as e:
                raise _Failed(str(e)) from None
            self.held.add(robot)

    def handle(self, frame: str | bytes) -> list[str]:
        """Act on one frame from the client; return the frames to send back (service responses,
        and the statuses of refusals if the client asked for them)."""
        try:
            message = load_json(frame)
        except ValueError as e:
            return self._refusal(f"not JSON ({shown(str(e))[1:-1]}); rosbridge messages are JSON objects with an op")
        if not isinstance(message, dict):
            return self._refusal("a rosbridge message is a JSON object with a string op")
        id = message.get("id")
        if id is not None and not isinstance(id, str) and not (
                isinstance(id, int) and not isinstance(id, bool) and finite(id) is not None):
            return self._refusal(f"id must be a string (or an integer), got {shown(id)}; this message was ignored")
        op = message.get("op")
        try:
            if not isinstance(op, str):
                raise _Failed(f"a rosbridge message is a JSON object with a string op (one of {list(OPS)}), "
                              f"got op {shown(op)}")
            if op not in OPS:
                raise _Failed(f"op {shown(op)} is not supported by lvca live; it speaks {list(OPS)}")
            if not self.authenticated and op not in ("auth", "set_level"):
                raise _Failed(f"op {op} refused: authenticate first, with {{\"op\": \"auth\", \"mac\": TOKEN}} "
                              "(the token of the URL lvca live printed), or connect to ws://HOST:PORT/?token=TOKEN")
            return getattr(self, "_" + op)(message, id) or []
        except _Failed as e:
            self._count_error(message)
            if op == "call_service":  # a call always gets its response: the client waits for it
                self.say(str(e), id)
                return [service_response_frame(self._service_name(message), id, str(e), False)]
            return self._refusal(str(e), id)
        except Exception as e:  # one odd frame costs its sender a status, not the connection
            _LOG.exception("a rosbridge frame failed")
            return self._refusal(f"this message could not be handled ({type(e).__name__}); it was ignored", id)

    def _auth(self, message: dict, id) -> None:
        if self.authenticated:
            return
        token = message.get("token", message.get("mac"))
        if not self._token_ok(token if isinstance(token, str) else None):
            self.refused = True
            raise _Failed("auth refused: wrong token; give the token of the URL lvca live printed, in mac or token")
        self.authenticated = True

    def _set_level(self, message: dict, id) -> None:
        level = message.get("level")
        if level not in LEVELS:
            raise _Failed(f"set_level: level must be one of {list(LEVELS)}, got {shown(level)}; the level stays "
                          f"{self.level}")
        self.level = level

    def _count_error(self, message: dict) -> None:
        robot = topic_parts(str(message.get("topic", "")))[0]
        if robot in self.held:
            self.board.count(robot, "errors")

    def _advertise(self, message: dict, id) -> None:
        topic, robot, kind = self._topic(message)
        if kind not in ("cmd_vel", "done"):
            raise _Failed(f"{topic} is published by the server; subscribe to it, and publish /{robot}/cmd_vel")
        if message.get("type") is None:
            raise _Failed(f"advertise needs the topic's type, {' or '.join(TYPES[kind][::2])}")
        if kind == "cmd_vel":
            self._take(robot)

    def _unadvertise(self, message: dict, id) -> None:
        topic, robot, kind = self._topic(message)
        if kind == "cmd_vel" and robot in self.held:
            self.held.discard(robot)
            self.board.release(robot, self.station)

    def _publish(self, message: dict, id) -> None:
        topic, robot, kind = self._topic(message)
        if kind == "done":
            return self._done(topic, robot, message.get("msg", {}))
        topic, robot = self._cmd_vel(message)
        msg = message.get("msg")
        if not isinstance(msg, dict):
            raise _Failed(f"publish on {topic} needs msg, a geometry_msgs/Twist object")
        values = []
        for part, axis in (("linear", "x"), ("angular", "z")):
            vector = msg.get(part, {})
            value = vector.get(axis, 0.0) if isinstance(vector, dict) else None
            x = finite(value)
            if x is None:
                raise _Failed(f"{topic}: msg.{part}.{axis} must be a finite number, got {shown(value)}")
            values.append(x)
        self._take(robot)
        try:
            self.board.command(robot, self.station, values[0], values[1])
        except Refused as e:
            raise _Failed(str(e)) from None

    def _done(self, topic: str, robot: str, msg) -> None:
        # std_msgs/Empty is {}; std_msgs/Bool's false says nothing (done is not taken back)
        data = msg.get("data", True) if isinstance(msg, dict) else None
        if not isinstance(data, bool):
            raise _Failed(f"publish on {topic} needs msg {{}} (std_msgs/Empty) or {{\"data\": true}} (std_msgs/Bool), "
                          f"got msg {shown(msg)}")
        if not data:
            return
        if robot not in self.held:
            raise _Failed(f"{topic}: this connection does not drive {robot}; advertise or publish /{robot}/cmd_vel "
                          "first, and say done on the connection that drives it")
        try:
            self.board.done(robot, self.station)
        except Refused as e:
            raise _Failed(str(e)) from None

    def _subscribe(self, message: dict, id) -> None:
        topic, robot, kind = self._topic(message)
        if kind not in SERVED:
            raise _Failed(f"{topic} is published by the operator's client, to say done; the server publishes "
                          f"nothing on it (subscribe to /{robot}/{{{','.join(SERVED)}}})")
        raw = message.get("throttle_rate", 0) or 0
        throttle = finite(raw)
        if throttle is None or not throttle >= 0:
            raise _Failed(f"throttle_rate must be a finite number of ms >= 0, got {shown(raw)}")
        compression = message.get("compression")
        if compression not in (None, "none"):
            raise _Failed(f"compression {shown(compression)} is not supported; use none")
        ids = self.subscriptions.setdefault(topic, {})
        if id not in ids and len(ids) >= MAX_IDS:
            raise _Failed(f"{topic} has {MAX_IDS} subscriptions on this connection already, the most it may "
                          "hold; unsubscribe one first, or reuse its id")
        ids[id] = throttle / 1000.0
        self._throttle[topic] = min(ids.values())
        self._sent_k.pop(topic, None)  # a new subscription gets the latest state, as soon as its throttle lets it

    def _unsubscribe(self, message: dict, id) -> None:
        topic, _, _ = self._topic(message)
        ids = self.subscriptions.get(topic, {})
        if id is None:
            ids.clear()
        ids.pop(id, None)
        if ids:
            self._throttle[topic] = min(ids.values())
        else:
            self.subscriptions.pop(topic, None)
            self._throttle.pop(topic, None)
            self._last_sent.pop(topic, None)
            self._sent_k.pop(topic, None)

    # -- rosapi ----------------------------------------------------------------------------

    @staticmethod
    def _service_name(message: dict):
        service = message.get("service")
        return service if isinstance(service, str) else None

    def topics(self) -> list[tuple[str, str]]:
        """(topic, type) of every topic of this server: per robot in bus order, its cmd_vel, odom
        and haptic_force, and the done of a live robot."""
        return [(f"/{robot}/{kind}", TYPES[kind][0]) for robot in self.board.robot_names for kind in TYPES
                if kind in SERVED or robot in self.board.seats]

    def _call_service(self, message: dict, id) -> list[str]:
        service = message.get("service")
        if not isinstance(service, str):
            raise _Failed(f"call_service needs a service (a string), got {shown(service)}; services: {list(SERVICES)}")
        name = "/" + service.strip("/")
        if name not in SERVICES:
            raise _Failed(f"service {service!r} is not offered by lvca live; it answers {list(SERVICES)}")
        args = message.get("args")
        if args is None or args == []:
            args = {}
        if not isinstance(args, dict):
            raise _Failed(f"{service}: args must be an object ({SERVICES[name]}'s request), got {shown(args)}")
        topics = self.topics()
        if name == "/rosapi/topics":
            values = {"topics": [t for t, _ in topics], "types": [ty for _, ty in topics]}
        elif name == "/rosapi/topic_type":
            topic = args.get("topic")
            if not isinstance(topic, str):
                raise _Failed(f"{service} needs args.topic, a string, got {shown(topic)}")
            # rosapi answers an unknown topic with the empty type
            values = {"type": dict(topics).get("/" + topic.strip("/"), "")}
        elif name == "/rosapi/topics_for_type":
            type_ = args.get("type")
            if not isinstance(type_, str):
                raise _Failed(f"{service} needs args.type, a string such as {TYPES['odom'][0]!r}, got {shown(type_)}")
            values = {"topics": [t for t, _ in topics if type_ in TYPES[topic_parts(t)[1]]]}
        elif name == "/rosapi/services":
            values = {"services": list(SERVICES)}
        else:  # /rosapi/get_time: the simulated time of the latest state, 0 before the first
            snap = self.board.snapshot()
            values = {"time": ros_time(0.0 if snap is None else max(0.0, float(snap.t)))}
        return [service_response_frame(service, id, values, True)]

    # -- the server's side ------------------------------------------------------------------

    def due(self, now: float, k: int | None = None) -> list[str]:
        """The subscribed topics whose throttle lets a message go at board time ``now`` (s).

        With ``k`` (the step of the state to send), a topic that got that step's state already is
        not due: each subscription hears each state once, the latest one when it subscribes."""
        topics = []
        for topic, throttle in self._throttle.items():
            if k is not None and self._sent_k.get(topic) == k:
                continue
            if now - self._last_sent.get(topic, -math.inf) >= throttle:
                topics.append(topic)
                self._last_sent[topic] = now
                if k is not None:
                    self._sent_k[topic] = k
        return topics

    def close(self) -> None:
        """The connection has closed: let go of every robot it drives."""
        for robot in self.held:
            self.board.release(robot, self.station)
        self.held.clear()
