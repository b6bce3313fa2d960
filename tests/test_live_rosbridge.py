"""The rosbridge v2 subset: roslibpy drives a robot through cmd_vel and hears odom and haptic_force."""
from __future__ import annotations

import asyncio
import json
import math
import threading
import time

import pytest
import roslibpy
from websockets.asyncio.client import connect

from test_live_protocol import K_V, V_CUT, at, check, live, info, run  # noqa: F401 (fixtures)
from orchestrator.live.client import Station


def _wait(predicate, what: str, timeout: float = 10.0):
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.01)


def _yaw(q: dict) -> float:
    return math.atan2(2 * (q["w"] * q["z"] + q["x"] * q["y"]), 1 - 2 * (q["y"] ** 2 + q["z"] ** 2))


def test_roslibpy_drives_a_robot_and_hears_its_odometry_and_force(live):
    board, url, server = live
    host, port = server.address
    ros = roslibpy.Ros(host, port, transport="asyncio")  # no token in the URL: it authenticates
    ros.authenticate(server.token, "127.0.0.1", host, "", 0, "user", 0)  # the auth op, before any other
    ros.run()
    try:
        odom, odom2, force, cmd_seen = [], [], [], []
        lock = threading.Lock()

        def keep(into):
            def callback(message):
                with lock:
                    into.append(message)
            return callback
        roslibpy.Topic(ros, "/robot1/odom", "nav_msgs/Odometry").subscribe(keep(odom))
        roslibpy.Topic(ros, "/robot2/odom", "nav_msgs/Odometry").subscribe(keep(odom2))
        roslibpy.Topic(ros, "/robot1/haptic_force", "std_msgs/Float64").subscribe(keep(force))
        roslibpy.Topic(ros, "/robot1/cmd_vel", "geometry_msgs/Twist").subscribe(keep(cmd_seen))
        cmd_vel = roslibpy.Topic(ros, "/robot1/cmd_vel", "geometry_msgs/Twist")
        cmd_vel.advertise()
        _wait(lambda: board.holder("robot1") is not None, "advertise to take robot1")
        board.request_start()
        twist = {"linear": {"x": 0.45, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.5}}

        sent = [-math.inf]

        def moving():
            # 20 Hz, as a teleoperation client sends: a 10 ms poll's publishes, bunched by a starved
            # client loop, would pass the server's burst of 32 frames and get a "too fast" status op
            if time.monotonic() - sent[0] >= 0.05:
                cmd_vel.publish(roslibpy.Message(twist))
                sent[0] = time.monotonic()
            with lock:
                return bool(odom) and odom[-1]["twist"]["twist"]["linear"]["x"] == V_CUT and bool(force) \
                    and force[-1]["data"] != 0.0 and bool(cmd_seen) and cmd_seen[-1]["linear"]["x"] == 0.45
        _wait(moving, "robot1 to move under cmd_vel")
        with lock:
            last, last_force, seen = odom[-1], force[-1], cmd_seen[-1]
            other = odom2[-1]
    finally:
        ros.close()
    cmd = board.commands[0]
    assert (cmd.v_ref, cmd.omega_ref) == (0.45, 0.5) and cmd.station.startswith("rosbridge")
    assert last_force["data"] == pytest.approx(-K_V * (0.45 - V_CUT))
    assert seen["angular"]["z"] == 0.5
    assert last["twist"]["twist"]["angular"]["z"] == 0.5
    assert last["header"]["frame_id"] == "odom" and last["child_frame_id"] == "robot1/base_link"
    assert len(last["pose"]["covariance"]) == len(last["twist"]["covariance"]) == 36
    stamp = last["header"]["stamp"]
    assert stamp["secs"] + stamp["nsecs"] * 1e-9 == pytest.approx(last["header"]["seq"] * 0.01)
    q = last["pose"]["pose"]["orientation"]
    assert q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 == pytest.approx(1.0)
    assert last["pose"]["pose"]["position"]["x"] > -2.0  # it started at x = -2 facing +x
    assert _yaw(other["pose"]["pose"]["orientation"]) == pytest.approx(math.pi)  # robot2 faces -x
    _wait(lambda: board.holder("robot1") is None, "closing the connection to let go of robot1")


async def _ask(ws, message: dict) -> dict:
    await ws.send(json.dumps(message))
    while True:
        reply = json.loads(await ws.recv())
        if reply["op"] == "status":
            return reply


def test_everything_outside_the_subset_gets_a_status_error_and_the_session_goes_on(live):
    board, url, _ = live
    ws_url = at(url, "/rosbridge", "ws")
    twist = {"linear": {"x": 0.1}, "angular": {"z": 0.0}}

    async def go():
        async with Station(url, "robot2"), connect(ws_url) as ws:
            await ws.send(json.dumps({"op": "publish", "topic": "/robot1/cmd_vel", "msg": twist}))
            asks = [
                ({"op": "call_service", "id": "c1", "service": "/rosapi/topics"}, "not supported"),
                ({"op": "set_level", "level": "info"}, "not supported"),
                ({"op": "subscribe", "id": "s1", "topic": "/robot1/camera"}, "unknown topic"),
                ({"op": "subscribe", "topic": "/robot1/odom", "type": "std_msgs/String"}, "has type"),
                ({"op": "subscribe", "topic": "/robot1/odom", "compression": "png"}, "compression"),
                ({"op": "subscribe", "topic": "/robot1/odom", "throttle_rate": -5}, "throttle_rate"),
                ({"op": "advertise", "topic": "/robot1/cmd_vel"}, "type"),
                ({"op": "advertise", "topic": "/robot1/odom", "type": "nav_msgs/Odometry"}, "published by the server"),
                ({"op": "advertise", "topic": "/robot2/cmd_vel", "type": "geometry_msgs/Twist"}, "already driven"),
                ({"op": "publish", "topic": "/robot3/cmd_vel", "msg": twist}, "not live"),
                ({"op": "publish", "topic": "/robot1/cmd_vel", "msg": {"linear": {"x": "fast"}}}, "linear.x"),
                ({"op": "publish", "topic": "/robot1/cmd_vel", "msg": 3}, "msg"),
                ({"op": 7}, "string op"),
            ]
            replies = [await _ask(ws, message) for message, _ in asks]
            await ws.send("{{not json")
            replies.append(json.loads(await ws.recv()))
            await ws.send(json.dumps({"op": "subscribe", "id": "odom", "topic": "robot1/odom", "throttle_rate": 0}))
            odom = json.loads(await ws.recv())
            return asks, replies, odom
    asks, replies, odom = run(go())
    for (message, words), reply in zip(asks, replies):
        assert reply["op"] == "status" and reply["level"] == "error" and words in reply["msg"], (message, reply)
        assert reply.get("id") == message.get("id")
    assert "not JSON" in replies[-1]["msg"]
    assert odom["op"] == "publish" and odom["topic"] == "robot1/odom"  # the name as subscribed
    assert [c.v_ref for c in board.commands] == [0.1]  # it drives robot1, and no bad publish got through
    own = sum(str(m.get("topic")).startswith("/robot1/") for m, _ in asks)
    assert board.seats["robot1"].counts["errors"] == own  # the errors on the robot it drives


def test_unadvertise_lets_go_and_unsubscribe_stops_the_messages(live):
    board, url, _ = live
    ws_url = url.replace("http", "ws")

    async def quiet(ws, seconds: float) -> list:
        got = []
        try:
            async with asyncio.timeout(seconds):
                while True:
                    got.append(json.loads(await ws.recv()))
        except TimeoutError:
            return got

    async def go():
        async with connect(ws_url) as ws:
            await ws.send(json.dumps({"op": "advertise", "topic": "/robot1/cmd_vel", "type": "geometry_msgs/msg/Twist"}))
            await ws.send(json.dumps({"op": "subscribe", "id": "a", "topic": "/robot2/haptic_force"}))
            await ws.send(json.dumps({"op": "subscribe", "id": "b", "topic": "/robot2/haptic_force"}))
            await ws.send(json.dumps({"op": "subscribe", "id": "slow", "topic": "/robot1/odom",
                                      "throttle_rate": 10 ** 7}))
            board.request_start()
            first = json.loads(await ws.recv())
            held = board.holder("robot1")
            await ws.send(json.dumps({"op": "unadvertise", "topic": "/robot1/cmd_vel"}))
            await ws.send(json.dumps({"op": "unsubscribe", "id": "a", "topic": "/robot2/haptic_force"}))
            still = await quiet(ws, 0.3)
            await ws.send(json.dumps({"op": "unsubscribe", "topic": "/robot2/haptic_force"}))
            await quiet(ws, 0.1)
            after = await quiet(ws, 0.3)
            return first, held, still, after
    first, held, still, after = run(go())
    assert first["op"] == "publish" and held is not None and board.holder("robot1") is None
    topics = [m["topic"] for m in still]
    assert "/robot2/haptic_force" in topics and topics.count("/robot1/odom") <= 1  # throttled to one
    assert all(check_float(m) for m in still if m["topic"] == "/robot2/haptic_force")
    assert [m for m in after if m["topic"] == "/robot2/haptic_force"] == []


def check_float(message: dict) -> bool:
    return set(message["msg"]) == {"data"} and isinstance(message["msg"]["data"], float)


BIG = "1" + "0" * 400  # an integer no double holds


def test_legal_but_odd_frames_get_a_status_and_the_connection_stays_open(live):
    board, url, _ = live
    ws_url = url.replace("http", "ws")
    frames = [  # (frame, words of the status, id the status carries)
        ('{"op":"publish","topic":"/robot1/cmd_vel","msg":{"linear":{"x":%s},"angular":{"z":0}}}' % BIG,
         "linear.x", None),
        ('{"op":"subscribe","topic":"/robot1/odom","throttle_rate":%s,"id":"t"}' % BIG, "throttle_rate", "t"),
        ('{"op":"subscribe","topic":"/robot1/odom","throttle_rate":NaN}', "throttle_rate", None),
        ('{"op":"subscribe","topic":"/robot1/odom","id":[1]}', "id must be", None),
        ('{"op":"unsubscribe","topic":"/robot1/odom","id":{"a":1}}', "id must be", None),
        ('{"op":"call_service","service":"/x","id":NaN}', "id must be", None),
        ('{"op":5,"id":"x"}', "string op", "x"),
        ('{"op":"subscribe","topic":"/robot1/odom","type":{"a":1}}', "has type", None),
        ("[" * 20000 + "]" * 20000, "not JSON", None),
        ('{"op":"subscribe","topic":"/robot1/odom","compression":[1]}', "compression", None),
    ]

    async def go():
        async with connect(ws_url) as ws:
            replies = []
            for frame, _, _ in frames:
                await ws.send(frame)
                replies.append(json.loads(await ws.recv()))
            board.request_start()  # the states move: the subscription gets them
            await ws.send(json.dumps({"op": "subscribe", "id": "ok", "topic": "/robot1/odom"}))
            odom = json.loads(await ws.recv())
            return replies, odom
    replies, odom = run(go())
    for (frame, words, id), reply in zip(frames, replies):
        assert reply["op"] == "status" and reply["level"] == "error" and words in reply["msg"], (frame[:50], reply)
        assert reply.get("id") == id and len(reply["msg"]) < 400
    assert odom["op"] == "publish" and odom["topic"] == "/robot1/odom"
    assert board.seats["robot1"].counts["commands"] == 0


def test_unadvertise_then_advertise_does_not_bring_the_old_command_back(live):
    board, url, _ = live
    ws_url = url.replace("http", "ws")
    advertise = json.dumps({"op": "advertise", "topic": "/robot1/cmd_vel", "type": "geometry_msgs/Twist"})

    async def cmd_vel(ws, predicate, what):
        for _ in range(500):
            m = json.loads(await ws.recv())
            if m.get("topic") == "/robot1/cmd_vel" and predicate(m["msg"]["linear"]["x"]):
                return m
        raise AssertionError(f"no cmd_vel {what}")

    async def go():
        async with connect(ws_url) as ws:
            await ws.send(advertise)
            await ws.send(json.dumps({"op": "subscribe", "topic": "/robot1/cmd_vel"}))
            board.request_start()
            await ws.send(json.dumps({"op": "publish", "topic": "/robot1/cmd_vel",
                                      "msg": {"linear": {"x": 0.3}, "angular": {"z": 0.0}}}))
            await cmd_vel(ws, lambda x: x == 0.3, "of 0.3")
            await ws.send(json.dumps({"op": "unadvertise", "topic": "/robot1/cmd_vel"}))
            await ws.send(advertise)  # within the dead-man time of the 0.3
            await cmd_vel(ws, lambda x: x == 0.0, "of 0 after the unadvertise")
            return [(await cmd_vel(ws, lambda x: True, ""))["msg"]["linear"]["x"] for _ in range(10)]
    after = run(go())
    assert after == [0.0] * 10
    _wait(lambda: board.holder("robot1") is None, "the closed connection to let go of robot1")


def test_subscription_ids_per_topic_are_capped_and_the_throttle_is_kept_per_topic():
    from orchestrator.live.board import Board, LiveLimits
    from orchestrator.live.rosbridge import MAX_IDS, RosbridgeSession
    session = RosbridgeSession(Board(["r"], {"r": LiveLimits(0.5, 1.0)}), "st")

    def ask(**message):
        return session.handle(json.dumps({"topic": "/r/odom", **message}))
    for i in range(MAX_IDS):
        assert ask(op="subscribe", id=f"s{i}", throttle_rate=100 + i) == []
    refused = ask(op="subscribe", id="one-more")
    assert len(refused) == 1 and f"{MAX_IDS} subscriptions" in json.loads(refused[0])["msg"]
    assert ask(op="subscribe", id="s5", throttle_rate=50) == []  # an id it holds: renewed, not refused
    assert session.due(0.0) == ["/r/odom"]
    assert session.due(0.049) == [] and session.due(0.05) == ["/r/odom"]  # the smallest throttle, 50 ms
    assert ask(op="unsubscribe", id="s5") == []
    assert session.due(0.05 + 0.099) == [] and session.due(0.05 + 0.1) == ["/r/odom"]  # now s0's 100 ms
    assert ask(op="unsubscribe") == [] and session.due(100.0) == []


def test_odometry_stamps_its_header_in_ros_1_and_ros_2_spellings():
    from orchestrator.live.rosbridge import ros_message
    from orchestrator.units import SIGNALS
    header = ros_message("odom", "r", 1234, 12.345, [0.0] * len(SIGNALS))["header"]
    assert header["seq"] == 1234 and header["frame_id"] == "odom"
    assert header["stamp"] == {"secs": 12, "nsecs": 345_000_000, "sec": 12, "nanosec": 345_000_000}
