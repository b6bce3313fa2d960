"""The rosbridge v2 subset: roslibpy drives a robot through cmd_vel, hears odom and haptic_force
(also while the run waits), says done, calls rosapi, and gets no status it cannot handle."""
from __future__ import annotations

import asyncio
import json
import logging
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
    ros.run()
    # the auth op, before any other: sent once connected, in this thread. roslibpy's own
    # authenticate() sends it from a "ready" handler that may run after the subscriptions below.
    ros.send_on_ready(roslibpy.Message({"op": "auth", "mac": server.token, "client": "127.0.0.1", "dest": host,
                                        "rand": "", "t": 0, "level": "user", "end": 0}))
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


SET_LEVEL = json.dumps({"op": "set_level", "level": "error"})  # the statuses of refusals, please


def test_everything_outside_the_subset_gets_a_status_error_and_the_session_goes_on(live):
    board, url, _ = live
    ws_url = at(url, "/rosbridge", "ws")
    twist = {"linear": {"x": 0.1}, "angular": {"z": 0.0}}

    async def go():
        async with Station(url, "robot2"), connect(ws_url) as ws:
            await ws.send(SET_LEVEL)
            await ws.send(json.dumps({"op": "publish", "topic": "/robot1/cmd_vel", "msg": twist}))
            asks = [
                ({"op": "advertise_service", "id": "c1", "service": "/x", "type": "std_srvs/Empty"},
                 "not supported"),
                ({"op": "set_level", "level": "debug"}, "level must be"),
                ({"op": "subscribe", "id": "d", "topic": "/robot1/done"}, "publishes nothing"),
                ({"op": "advertise", "topic": "/robot3/done", "type": "std_msgs/Empty"}, "not live"),
                ({"op": "publish", "topic": "/robot1/done", "msg": {"data": 3}}, "std_msgs/Bool"),
                ({"op": "publish", "topic": "/robot2/done", "msg": {}}, "does not drive robot2"),
                ({"op": "advertise", "topic": "/robot1/done", "type": "std_msgs/String"}, "std_msgs/Empty or"),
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
            await ws.send(SET_LEVEL)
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
    session.level = "error"  # the statuses of refusals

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


# -- done, rosapi, statuses, the waiting run (issue 23) ---------------------------------------

async def _next(ws, predicate, what: str, seconds: float = 5.0) -> dict:
    """The next frame from ``ws`` for which ``predicate`` holds, within ``seconds`` of board time."""
    try:
        async with asyncio.timeout(seconds):
            while True:
                message = json.loads(await ws.recv())
                if predicate(message):
                    return message
    except TimeoutError:
        raise AssertionError(f"no {what} within {seconds} s") from None


def _on(topic: str):
    return lambda m: m.get("op") == "publish" and m.get("topic") == topic


def test_the_latest_odom_and_force_arrive_while_the_run_waits_and_each_state_once(live):
    board, url, _ = live
    ws_url = url.replace("http", "ws")

    async def go():
        async with connect(ws_url) as ws:
            await ws.send(json.dumps({"op": "subscribe", "id": "o1", "topic": "/robot1/odom"}))
            first = await _next(ws, _on("/robot1/odom"), "odom while the run waits")
            # subscribed later, after the state was sent: the latest state still comes
            await ws.send(json.dumps({"op": "subscribe", "id": "f", "topic": "/robot2/haptic_force"}))
            force = await _next(ws, _on("/robot2/haptic_force"), "haptic_force while the run waits")
            await ws.send(json.dumps({"op": "subscribe", "id": "o2", "topic": "/robot2/odom"}))
            other = await _next(ws, _on("/robot2/odom"), "a second odom while the run waits")
            # the waiting state is resent to the stations at the state rate: each topic gets it once
            again = []
            try:
                async with asyncio.timeout(0.3):
                    while True:
                        again.append(json.loads(await ws.recv()))
            except TimeoutError:
                pass
            return first, force, other, again
    first, force, other, again = run(go())
    assert board.status == "waiting" and not board.started.is_set()
    assert first["msg"]["header"]["seq"] == 0 and first["msg"]["pose"]["pose"]["position"]["x"] == -2.0
    assert force["msg"] == {"data": 0.0}
    assert other["msg"]["pose"]["pose"]["position"]["x"] == 2.0
    assert _yaw(other["msg"]["pose"]["pose"]["orientation"]) == pytest.approx(math.pi)
    assert again == []


def test_roslibpy_says_done_for_each_robot_it_drives_and_the_run_may_end(live):
    board, url, server = live
    ros = roslibpy.Ros(f"ws://127.0.0.1:{server.address[1]}/?token={server.token}", transport="asyncio")
    ros.run()
    try:
        one = roslibpy.Topic(ros, "/robot1/cmd_vel", "geometry_msgs/Twist")
        two = roslibpy.Topic(ros, "/robot2/cmd_vel", "geometry_msgs/Twist")
        one.advertise()
        two.advertise()
        _wait(lambda: board.holder("robot1") and board.holder("robot2"), "advertise to take both robots")
        assert not board.all_done()
        roslibpy.Topic(ros, "/robot1/done", "std_msgs/Empty").publish(roslibpy.Message({}))
        bool_done = roslibpy.Topic(ros, "/robot2/done", "std_msgs/Bool")
        bool_done.publish(roslibpy.Message({"data": False}))  # not done: says nothing
        _wait(lambda: board.seats["robot1"].done, "robot1's done")
        # frames of one connection are handled in order: once this took, the false was handled
        roslibpy.Topic(ros, "/robot2/cmd_vel", "geometry_msgs/Twist").publish(roslibpy.Message(
            {"linear": {"x": 0.2, "y": 0, "z": 0}, "angular": {"x": 0, "y": 0, "z": 0}}))
        _wait(lambda: len(board.commands) == 1, "robot2's command")
        false_left_it = not board.seats["robot2"].done and not board.all_done()
        bool_done.publish(roslibpy.Message({"data": True}))
        _wait(board.all_done, "every live operator done")
    finally:
        ros.close()
    assert false_left_it
    assert board.seats["robot1"].counts["errors"] == board.seats["robot2"].counts["errors"] == 0


def _call(ros, service: str, service_type: str, args: dict | None = None):
    return roslibpy.Service(ros, service, service_type).call(roslibpy.ServiceRequest(args or {}), timeout=5)


def test_rosapi_answers_topics_types_and_the_run_time_and_refuses_other_services(live):
    board, url, server = live
    ros = roslibpy.Ros(f"ws://127.0.0.1:{server.address[1]}/?token={server.token}", transport="asyncio")
    ros.run()
    try:
        topics = _call(ros, "/rosapi/topics", "rosapi/Topics")
        listed = ros.get_topics()
        odoms = ros.get_topics_for_type("nav_msgs/msg/Odometry")
        bools = ros.get_topics_for_type("std_msgs/Bool")
        kind = ros.get_topic_type("/robot2/haptic_force")
        unknown_kind = ros.get_topic_type("/robot2/camera")
        services = ros.get_services()
        waiting = ros.get_time()
        board.request_start()
        _wait(lambda: (board.snapshot().k or 0) >= 20, "the run to move")
        before = board.snapshot().t
        moving = ros.get_time()
        after = board.snapshot().t
        with pytest.raises(roslibpy.core.ServiceException) as refused:
            _call(ros, "/rosapi/get_param", "rosapi/GetParam", {"name": "/use_sim_time"})
        with pytest.raises(roslibpy.core.ServiceException) as bad_args:
            _call(ros, "/rosapi/topics_for_type", "rosapi/TopicsForType", {"type": 7})
    finally:
        ros.close()
    names = board.robot_names
    expected = [(f"/{r}/{kind_}", type_) for r in names for kind_, type_ in (
        ("cmd_vel", "geometry_msgs/Twist"), ("odom", "nav_msgs/Odometry"), ("haptic_force", "std_msgs/Float64"),
        ("done", "std_msgs/Empty")) if kind_ != "done" or r in board.seats]
    assert list(zip(topics["topics"], topics["types"])) == expected and listed == topics["topics"]
    assert odoms == [f"/{r}/odom" for r in names]
    assert bools == ["/robot1/done", "/robot2/done"]  # the live robots
    assert (kind, unknown_kind) == ("std_msgs/Float64", "")  # rosapi's answer for an unknown topic
    assert "/rosapi/topics" in services and "/rosapi/get_time" in services
    assert (waiting.secs, waiting.nsecs) == (0, 0)
    t = moving.secs + moving.nsecs * 1e-9
    assert before <= t + 1e-9 and t <= after + 1e-9 and moving.nsecs % 10_000_000 == 0  # a state's k*h, h = 10 ms
    assert "not offered" in str(refused.value) and "/rosapi/topics" in str(refused.value)
    assert "args.type" in str(bad_args.value)


def test_a_call_without_a_service_or_before_auth_gets_a_failed_response_with_its_id(live):
    board, url, server = live
    bare = f"ws://127.0.0.1:{server.address[1]}/"

    async def go():
        async with connect(bare) as ws:  # not authenticated yet
            await ws.send(json.dumps({"op": "call_service", "id": "early", "service": "/rosapi/topics"}))
            early = json.loads(await ws.recv())
            await ws.send(json.dumps({"op": "auth", "mac": server.token}))
            await ws.send(json.dumps({"op": "call_service", "id": 7, "service": ["x"]}))
            nameless = json.loads(await ws.recv())
            await ws.send(json.dumps({"op": "call_service", "id": "t", "service": "rosapi/topics", "args": []}))
            topics = json.loads(await ws.recv())
            return early, nameless, topics
    early, nameless, topics = run(go())
    assert early == {"op": "service_response", "service": "/rosapi/topics", "id": "early", "result": False,
                     "values": early["values"]} and "authenticate first" in early["values"]
    assert nameless["result"] is False and nameless["id"] == 7 and nameless["service"] is None
    assert topics["result"] is True and topics["id"] == "t" and "/robot1/odom" in topics["values"]["topics"]


def test_refusals_are_logged_on_the_server_and_roslibpy_never_sees_a_status(live, caplog):
    board, url, server = live
    caplog.set_level(logging.WARNING)
    ros = roslibpy.Ros(f"ws://127.0.0.1:{server.address[1]}/?token={server.token}", transport="asyncio")
    ros.run()
    heard = []
    try:
        roslibpy.Topic(ros, "/robot1/camera", "sensor_msgs/Image").subscribe(heard.append)  # unknown topic
        roslibpy.Topic(ros, "/robot9/cmd_vel", "geometry_msgs/Twist").advertise()  # no such robot
        # answered after both refusals (one connection's frames in order): they have been handled
        assert "/robot1/odom" in ros.get_topics()
    finally:
        ros.close()
    server_side = [r.getMessage() for r in caplog.records if r.name == "orchestrator.live.rosbridge"]
    assert "unknown topic '/robot1/camera'" in server_side[0] and len(server_side) <= 2  # at most one a second
    client_side = [r for r in caplog.records if r.name == "roslibpy" and r.levelno >= logging.WARNING]
    assert client_side == [] and heard == []


def test_set_level_chooses_which_statuses_a_client_hears():
    from orchestrator.live.board import Board, LiveLimits
    from orchestrator.live.rosbridge import RosbridgeSession
    session = RosbridgeSession(Board(["r"], {"r": LiveLimits(0.5, 1.0)}), "st")

    def ask(**message):
        return [json.loads(f) for f in session.handle(json.dumps(message))]
    bad = {"op": "subscribe", "id": "x", "topic": "/r/camera"}
    assert ask(**bad) == []  # the default, as rosbridge itself: none
    assert ask(op="set_level", level="error") == []
    assert [(m["op"], m["level"], m["id"]) for m in ask(**bad)] == [("status", "error", "x")]
    assert ask(op="set_level", level="loud")[0]["msg"].startswith("set_level: level must be one of")
    assert session.level == "error"
    assert ask(op="set_level", level="none") == [] and ask(**bad) == []
    assert session.say("a warning", level="warning") is None
    session.level = "info"
    assert json.loads(session.say("a warning", level="warning"))["level"] == "warning"


def test_a_connection_s_refusals_are_logged_at_most_once_a_second_with_the_count_of_the_rest(caplog):
    from orchestrator.live.board import Board, LiveLimits
    from orchestrator.live.rosbridge import LOG_PERIOD, RosbridgeSession
    board = Board(["r"], {"r": LiveLimits(0.5, 1.0)})
    now = [100.0]
    board.clock = lambda: now[0]
    session = RosbridgeSession(board, "st")
    caplog.set_level(logging.WARNING, logger="orchestrator.live.rosbridge")
    for t in (0.0, 0.1, 0.5, LOG_PERIOD - 1e-6, LOG_PERIOD, LOG_PERIOD + 0.5, 2 * LOG_PERIOD + 0.1):
        now[0] = 100.0 + t
        session.handle(json.dumps({"op": "subscribe", "id": f"at {t}", "topic": "/r/camera"}))
    logged = [r.getMessage() for r in caplog.records]
    assert len(logged) == 3 and all("unknown topic '/r/camera'" in m for m in logged)
    assert '[id "at 0.0"]' in logged[0] and "more not logged" not in logged[0]
    assert f'[id "at {LOG_PERIOD}"]' in logged[1] and logged[1].endswith("(and 3 more not logged)")
    assert logged[2].endswith("(and 1 more not logged)")


# -- through the CLI, on a foreign FMI 3.0 plant -----------------------------------------------

#: KinematicLag's variables renamed (its binary reads value references only): a plant FMU the
#: project does not ship, FMI 3.0, with its own names, km/h, deg/s and deg
ROVER_NAMES = {"speed_cmd": "drive_kmh", "yaw_rate_cmd": "turn_dps", "pos_x": "east", "pos_y": "north",
               "heading": "yaw_deg", "speed": "fwd_kmh", "start_x": "init_x", "start_y": "init_y",
               "start_heading": "init_yaw"}


def _rover_fmu(path):
    from _foreign_fmus import renamed_lag_fmu

    return renamed_lag_fmu(path, ROVER_NAMES, "Rover")


def _rover_scenario(path, fmu) -> None:
    path.write_text(f'''name = "rover_ros"
h = 0.01
t_end = 60.0
[filter]
variant = "paper"
[[robots]]
name = "rover"
fmu = "{fmu}"
v_max = 0.5
goal = [1.0, 4.0]
[robots.parameters]
init_x = 1.0
init_y = -1.0
init_yaw = 90.0
[robots.ports]
v_ref = "drive_kmh"
omega_ref = "turn_dps"
x = "east"
y = "north"
theta = "yaw_deg"
v = "fwd_kmh"
omega = false
[robots.operator]
type = "live"
[[robots]]
name = "bot"
fmu = "{{fmus}}/2.0/Unicycle.fmu"
v_max = 0.5
goal = [-3.0, -3.0]
[robots.parameters]
x0 = -3.0
y0 = 3.0
theta0 = -1.5707963267948966
[robots.operator]
type = "scripted"
v_ref = 0.1
omega_ref = 0.0
''')


def test_lvca_live_on_a_foreign_fmi3_plant_gives_a_ros_client_the_waiting_pose_and_ends_on_its_done(tmp_path):
    import re
    import subprocess
    import sys
    scenario, out = tmp_path / "rover_ros.toml", tmp_path / "run"
    _rover_scenario(scenario, _rover_fmu(tmp_path / "Rover.fmu"))
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "live", str(scenario), "--port", "0",
                             "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        found = re.fullmatch(r"lvca: stations at http://(127\.0\.0\.1):(\d+)/\?token=([\w-]{32})\n", line)
        assert found, (line, proc.stderr.read() if proc.poll() is not None else "")
        host, port, token = found.groups()
        ros = roslibpy.Ros(f"ws://{host}:{port}/?token={token}", transport="asyncio")
        ros.run()
        odom, lock = [], threading.Lock()

        def keep(message):
            with lock:
                odom.append(message)
        try:
            topics = ros.get_topics()
            waiting_time = ros.get_time()
            roslibpy.Topic(ros, "/rover/odom", "nav_msgs/Odometry").subscribe(keep)
            _wait(lambda: bool(odom), "the rover's odom while the run waits")
            with lock:
                waiting = odom[0]
            cmd_vel = roslibpy.Topic(ros, "/rover/cmd_vel", "geometry_msgs/Twist")
            cmd_vel.advertise()  # the only live robot taken: the run starts
            sent = [-math.inf]

            def driven():
                if time.monotonic() - sent[0] >= 0.05:  # 20 Hz
                    cmd_vel.publish(roslibpy.Message({"linear": {"x": 0.3, "y": 0, "z": 0},
                                                      "angular": {"x": 0, "y": 0, "z": 0}}))
                    sent[0] = time.monotonic()
                with lock:
                    return odom[-1]["header"]["seq"] >= 100
            _wait(driven, "a second of the run", timeout=30)
            roslibpy.Topic(ros, "/rover/done", "std_msgs/Empty").publish(roslibpy.Message({}))
            stdout, stderr = proc.communicate(timeout=30)  # not t_end = 60 s
        finally:
            ros.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr
    assert "/rover/done" in topics and "/bot/done" not in topics and "/bot/odom" in topics
    assert (waiting_time.secs, waiting_time.nsecs) == (0, 0)
    head, pose = waiting["header"], waiting["pose"]["pose"]
    assert head["seq"] == 0 and head["stamp"]["secs"] == head["stamp"]["nsecs"] == 0
    assert (pose["position"]["x"], pose["position"]["y"]) == pytest.approx((1.0, -1.0))
    assert _yaw(pose["orientation"]) == pytest.approx(math.pi / 2)  # init_yaw = 90 deg, in rad
    summary = json.loads((out / "summary.json").read_text())
    assert summary["live"]["ended_by"] == "every live operator done"
    assert summary["live"]["stations"]["rover"]["errors"] == 0
    rows = (out / "signals.csv").read_text().splitlines()
    assert 100 < len(rows) - 1 < 3000  # ended by the done, long before t_end = 60 s
