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

from test_live_protocol import K_V, V_CUT, check, live, info, run  # noqa: F401 (fixtures)
from orchestrator.live.client import Station


def _wait(predicate, what: str, timeout: float = 10.0):
    end = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.01)


def _yaw(q: dict) -> float:
    return math.atan2(2 * (q["w"] * q["z"] + q["x"] * q["y"]), 1 - 2 * (q["y"] ** 2 + q["z"] ** 2))


def test_roslibpy_drives_a_robot_and_hears_its_odometry_and_force(live):
    board, url, _ = live
    host, port = url[len("http://"):-1].rsplit(":", 1)
    ros = roslibpy.Ros(host, int(port), transport="asyncio")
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

        def moving():
            cmd_vel.publish(roslibpy.Message(twist))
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
    ws_url = url.replace("http", "ws") + "rosbridge"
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
