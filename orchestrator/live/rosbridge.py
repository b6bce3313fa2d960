"""The subset of the rosbridge v2 protocol a ROS teleoperation tool uses, on the live server's port.

Ops ``auth``, ``advertise``, ``unadvertise``, ``publish``, ``subscribe`` and ``unsubscribe``
with the field names of rosbridge's ROSBRIDGE_PROTOCOL.md; any other op gets a ``status``
message of level ``error``. A connection without ``?token=`` in its URL must first send
``{"op": "auth", "mac": TOKEN}`` (or ``"token": TOKEN``; roslibpy's and roslibjs's
``authenticate(mac, ...)`` send ``mac``): until then every other op is refused, and a wrong
token closes the connection. Topics, per robot ``<r>`` of the run:

- ``/<r>/cmd_vel`` (geometry_msgs/Twist): ``linear.x`` = v_ref (m/s), ``angular.z`` =
  omega_ref (rad/s); advertising or publishing it takes the robot, unadvertising lets it go.
  Subscribing gives the command the master holds.
- ``/<r>/odom`` (nav_msgs/Odometry): pose and body-frame twist, stamped with simulated time.
- ``/<r>/haptic_force`` (std_msgs/Float64): the haptic force f (N).

:class:`RosbridgeSession` is one connection's state, with no I/O: the server feeds it
frames and sends what it returns.
"""
from __future__ import annotations

import logging
import math

from ..units import COLUMN
from .board import Board, Refused
from .protocol import dumps, finite, load_json, number, shown

#: accepted type names per topic kind (ROS 1 and ROS 2 spellings)
TYPES = {
    "cmd_vel": ("geometry_msgs/Twist", "geometry_msgs/msg/Twist"),
    "odom": ("nav_msgs/Odometry", "nav_msgs/msg/Odometry"),
    "haptic_force": ("std_msgs/Float64", "std_msgs/msg/Float64"),
}
OPS = ("auth", "advertise", "unadvertise", "publish", "subscribe", "unsubscribe")
#: subscription ids one connection may hold on one topic (roslibpy and roslibjs use one each)
MAX_IDS = 64
#: frame of the odometry pose, and suffix of the robot's own frame
ODOM_FRAME, BASE_FRAME = "odom", "base_link"
_ZERO_COVARIANCE = [0.0] * 36
_X, _Y, _THETA, _V, _OMEGA, _V_REF, _OMEGA_REF, _FORCE = (COLUMN[s] for s in (
    "x", "y", "theta", "v", "omega", "v_ref", "omega_ref", "force"))


def _vector(x=0.0, y=0.0, z=0.0) -> dict:
    return {"x": x, "y": y, "z": z}


def _twist(v, omega) -> dict:
    return {"linear": _vector(number(v)), "angular": _vector(z=number(omega))}


def ros_message(kind: str, robot: str, k: int, t: float, row) -> dict:
    """The ROS message of topic ``kind`` for ``robot`` from its bus ``row`` at step ``k``, t (s)."""
    if kind == "haptic_force":
        return {"data": number(row[_FORCE])}
    if kind == "cmd_vel":
        return _twist(row[_V_REF], row[_OMEGA_REF])
    theta = float(row[_THETA])
    secs = int(math.floor(t))
    nsecs = min(int(round((t - secs) * 1e9)), 999_999_999)
    return {
        # ROS 1 (seq, stamp.secs/nsecs) and ROS 2 (stamp.sec/nanosec) spellings both: each reader takes its own
        "header": {"seq": k, "stamp": {"secs": secs, "nsecs": nsecs, "sec": secs, "nanosec": nsecs},
                   "frame_id": ODOM_FRAME},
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


class _Failed(Exception):
    """A request this session refuses; str is the status message."""


class RosbridgeSession:
    """One rosbridge connection: its subscriptions and the robots it drives.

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
        #: topic -> {subscription id -> throttle (s)}
        self.subscriptions: dict[str, dict] = {}
        self._throttle: dict[str, float] = {}  # topic -> the smallest throttle of its ids (s)
        self._last_sent: dict[str, float] = {}
        #: robots this connection drives (it advertised or published their cmd_vel)
        self.held: set[str] = set()

    def _topic(self, message: dict) -> tuple[str, str, str]:
        topic = message.get("topic")
        if not isinstance(topic, str):
            raise _Failed(f"{message.get('op')} needs a topic (a string), got {shown(topic)}")
        robot, kind = topic_parts(topic)
        if robot not in self.board.index or kind not in TYPES:
            raise _Failed(f"unknown topic {topic!r}; topics: /<robot>/{{{','.join(TYPES)}}} for robots "
                          f"{self.board.robot_names}")
        type_ = message.get("type")
        if type_ is not None and type_ not in TYPES[kind]:
            raise _Failed(f"topic {topic} has type {TYPES[kind][0]}, not {shown(type_)}")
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
        """Act on one frame from the client; return the frames to send back (status errors)."""
        try:
            message = load_json(frame)
        except ValueError as e:
            return [status_frame(f"not JSON ({shown(str(e))[1:-1]}); rosbridge messages are JSON objects with an op")]
        if not isinstance(message, dict):
            return [status_frame("a rosbridge message is a JSON object with a string op")]
        id = message.get("id")
        if id is not None and not isinstance(id, str) and not (
                isinstance(id, int) and not isinstance(id, bool) and finite(id) is not None):
            return [status_frame(f"id must be a string (or an integer), got {shown(id)}; this message was ignored")]
        op = message.get("op")
        try:
            if not isinstance(op, str):
                raise _Failed(f"a rosbridge message is a JSON object with a string op (one of {list(OPS)}), "
                              f"got op {shown(op)}")
            if op not in OPS:
                raise _Failed(f"op {shown(op)} is not supported by lvca live; it speaks {list(OPS)}")
            if not self.authenticated and op != "auth":
                raise _Failed(f"op {op} refused: authenticate first, with {{\"op\": \"auth\", \"mac\": TOKEN}} "
                              "(the token of the URL lvca live printed), or connect to ws://HOST:PORT/?token=TOKEN")
            getattr(self, "_" + op)(message, id)
        except _Failed as e:
            self._count_error(message)
            return [status_frame(str(e), id)]
        except Exception as e:  # one odd frame costs its sender a status, not the connection
            logging.getLogger(__name__).exception("a rosbridge frame failed")
            return [status_frame(f"this message could not be handled ({type(e).__name__}); it was ignored", id)]
        return []

    def _auth(self, message: dict, id) -> None:
        if self.authenticated:
            return
        token = message.get("token", message.get("mac"))
        if not self._token_ok(token if isinstance(token, str) else None):
            self.refused = True
            raise _Failed("auth refused: wrong token; give the token of the URL lvca live printed, in mac or token")
        self.authenticated = True

    def _count_error(self, message: dict) -> None:
        robot = topic_parts(str(message.get("topic", "")))[0]
        if robot in self.held:
            self.board.count(robot, "errors")

    def _advertise(self, message: dict, id) -> None:
        topic, robot = self._cmd_vel(message)
        if message.get("type") is None:
            raise _Failed(f"advertise needs the topic's type, {TYPES['cmd_vel'][0]}")
        self._take(robot)

    def _unadvertise(self, message: dict, id) -> None:
        topic, robot, kind = self._topic(message)
        if kind == "cmd_vel" and robot in self.held:
            self.held.discard(robot)
            self.board.release(robot, self.station)

    def _publish(self, message: dict, id) -> None:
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

    def _subscribe(self, message: dict, id) -> None:
        topic, _, _ = self._topic(message)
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

    def due(self, now: float) -> list[str]:
        """The subscribed topics whose throttle lets a message go at board time ``now`` (s)."""
        topics = []
        for topic, throttle in self._throttle.items():
            if now - self._last_sent.get(topic, -math.inf) >= throttle:
                topics.append(topic)
                self._last_sent[topic] = now
        return topics

    def close(self) -> None:
        """The connection has closed: let go of every robot it drives."""
        for robot in self.held:
            self.board.release(robot, self.station)
        self.held.clear()
