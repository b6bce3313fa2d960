"""The native station protocol: parsing, schemas, and the server against a board stepped by a fake master."""
from __future__ import annotations

import asyncio
import json
import math
import re
import threading
import time
import urllib.error
import urllib.parse
import urllib.request
from dataclasses import replace
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from orchestrator.live.board import Board, LiveLimits, Refused
from orchestrator.live.client import Station, StationRefused, go_to_goal, station_url
from orchestrator.live.info import run_info
from orchestrator.live.protocol import PROTOCOL, SCHEMAS, asked_protocol, parse
from orchestrator.live.server import MAX_PER_IP, LiveServer
from orchestrator import load_scenario
from orchestrator.units import COLUMN, SIGNALS

ROOT = Path(__file__).resolve().parents[1]
H = 0.01  # s, the fake master's step
V_MAX, OMEGA_MAX = 0.5, 1.0
V_CUT, K_V = 0.35, 25.0  # m/s, the fake filter's cut; N*s/m, the paper's gain
VALIDATOR = {name: jsonschema.Draft202012Validator(schema) for name, schema in SCHEMAS.items()}


def check(message: dict) -> dict:
    """``message`` validated against the schema its type names."""
    VALIDATOR[message["type"]].validate(message)
    return message


# -- parsing --------------------------------------------------------------------------------

#: every bad message of the issue's list (and a few more), with the field its error names
BAD = [
    ("not json", None),
    ("[1, 2]", None),
    ('"v_ref"', None),
    ('{"type": "fly"}', "type"),
    ('{"type": 3}', "type"),
    ('{"omega_ref": 0}', "v_ref"),
    ('{"v_ref": 0.1}', "omega_ref"),
    ('{"v_ref": "fast", "omega_ref": 0}', "v_ref"),
    ('{"v_ref": true, "omega_ref": 0}', "v_ref"),
    ('{"v_ref": NaN, "omega_ref": 0}', "v_ref"),
    ('{"v_ref": 0, "omega_ref": Infinity}', "omega_ref"),
    ('{"v_ref": 0, "omega_ref": -Infinity}', "omega_ref"),
    ('{"v_ref": 0, "omega_ref": null}', "omega_ref"),
    ('{"v_ref": 0, "omega_ref": 0, "seq": -1}', "seq"),
    ('{"v_ref": 0, "omega_ref": 0, "seq": 1.5}', "seq"),
    ('{"v_ref": 0, "omega_ref": 0, "seq": "7"}', "seq"),
    ('{"v_ref": 0, "omega_ref": 0, "t": "now"}', "t"),
    ('{"v_ref": 0, "omega_ref": 0, "echo": -1.0}', "echo"),
    ('{"v_ref": 0, "omega_ref": 0, "echo": 1e9}', "echo"),
    # legal JSON that once closed the connection (1011): integers beyond a double, deep nesting
    ('{"v_ref": 1' + "0" * 400 + ', "omega_ref": 0}', "v_ref"),
    ('{"v_ref": 0.1, "omega_ref": 0, "seq": 1' + "0" * 400 + "}", "seq"),
    ('{"v_ref": 0.1, "omega_ref": 0, "seq": 9223372036854775808}', "seq"),
    ('{"v_ref": 0.1, "omega_ref": 0, "t": -1' + "0" * 400 + "}", "t"),
    ("[" * 20000 + "]" * 20000, None),
    ('{"v_ref": ' + "[" * 20000 + "]" * 20000 + ', "omega_ref": 0}', None),
    ('{"v_ref": "' + "x" * 60000 + '", "omega_ref": 0}', "v_ref"),
]


@pytest.mark.parametrize("frame, field", BAD)
def test_a_bad_frame_is_refused_naming_its_field(frame, field):
    with pytest.raises(Refused) as e:
        parse(frame, now=100.0)
    assert e.value.field == field
    assert str(e.value)


def test_good_frames_parse_to_their_values():
    c = parse('{"v_ref": 0.25, "omega_ref": -1, "seq": 3.0, "t": 12.5, "echo": 2.0}', now=5.0)
    assert (c.kind, c.v_ref, c.omega_ref, c.seq, c.t, c.echo) == ("command", 0.25, -1.0, 3, 12.5, 2.0)
    assert parse(b'{"type": "command", "v_ref": 1, "omega_ref": 0}', now=0.0).seq is None
    assert parse('{"type": "done"}', now=0.0).kind == "done"
    assert parse('{"type": "start", "by": "lobby"}', now=0.0).kind == "start"
    with pytest.raises(Refused):
        parse(b"\xff\xfe", now=0.0)


def test_every_schema_is_a_valid_json_schema():
    for schema in SCHEMAS.values():
        jsonschema.Draft202012Validator.check_schema(schema)


_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(-10, 10), st.text(max_size=2),
                    st.lists(st.integers(), max_size=1))


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(["type", "v_ref", "omega_ref", "seq", "t", "echo", "other"]), _VALUES)
       | st.fixed_dictionaries({"v_ref": st.floats(-10, 10), "omega_ref": st.floats(-10, 10)},
                               optional={"seq": st.integers(-2, 10), "t": _VALUES, "echo": st.floats(0, 99)}))
def test_parse_accepts_exactly_what_the_schemas_accept(message):
    """The parser and the schemas of docs/live-protocol.md agree on every JSON object (echo <= now)."""
    kind = message.get("type", "command")
    by_schema = kind in ("command", "done", "start") and VALIDATOR[kind].is_valid(message)
    try:
        parse(json.dumps(message), now=100.0)
        by_parser = True
    except Refused:
        by_parser = False
    assert by_parser == by_schema


# -- the docs -------------------------------------------------------------------------------

def _doc_blocks(kind: str) -> dict[str, object]:
    text = (ROOT / "docs" / "live-protocol.md").read_text()
    blocks = re.findall(rf"<!-- {kind}: (\w+) -->\s*```json\n(.*?)```", text, re.S)
    return {name: json.loads(body) for name, body in blocks}


def test_the_docs_show_every_schema_as_the_code_has_it():
    assert _doc_blocks("schema") == SCHEMAS


def test_the_docs_examples_follow_their_schemas():
    examples = _doc_blocks("example")
    assert set(examples) == set(SCHEMAS)
    for name, example in examples.items():
        VALIDATOR[name].validate(example)


# -- the server -----------------------------------------------------------------------------

class FakeMaster:
    """Steps a board like the live master: publishes k = 0, waits for the start, then every H s
    takes the live commands, cuts v to at most V_CUT (the filter), with the haptic force
    -K_V (v_ref - v_new), and moves unicycles at exactly v_new and omega_ref."""

    def __init__(self, board: Board, poses: list[tuple[float, float, float]]):
        self.board = board
        self.data = np.zeros((len(board.robot_names), len(SIGNALS)))
        for i, (x, y, theta) in enumerate(poses):
            self.data[i, [COLUMN["x"], COLUMN["y"], COLUMN["theta"]]] = x, y, theta
        self.k = 0
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        b, d = self.board, self.data
        b.publish(0, 0.0, d)
        t0 = b.wait_start()
        while not b.ended.is_set():
            self.k += 1
            b.ended.wait(max(0.0, t0 + self.k * H - b.clock()))
            for name in b.seats:
                i = b.index[name]
                v_ref, w = b.take(name, self.k, b.clock())
                v = min(v_ref, V_CUT)
                d[i, [COLUMN["v_ref"], COLUMN["omega_ref"], COLUMN["v_new"], COLUMN["omega_new"], COLUMN["v"],
                      COLUMN["omega"], COLUMN["force"]]] = v_ref, w, v, w, v, w, -K_V * (v_ref - v)
            d[:, COLUMN["x"]] += H * d[:, COLUMN["v"]] * np.cos(d[:, COLUMN["theta"]])
            d[:, COLUMN["y"]] += H * d[:, COLUMN["v"]] * np.sin(d[:, COLUMN["theta"]])
            d[:, COLUMN["theta"]] += H * d[:, COLUMN["omega"]]
            b.publish(self.k, self.k * H, d)


@pytest.fixture(scope="module")
def info():
    scenario = load_scenario(ROOT / "scenarios" / "paper_four_robots.toml")
    # the paper variant, as FakeMaster's cut (0 <= v_new <= v_ref): its force scale is k_v v_max
    scenario.filter = replace(scenario.filter, variant="paper")
    info = run_info(scenario)
    for r in info["robots"][:2]:
        r["live"] = True
    return info


@pytest.fixture
def live(info):
    """A server on a free port of 127.0.0.1 for a board whose robot1 and robot2 are live."""
    names = [r["name"] for r in info["robots"]]
    board = Board(names, {n: LiveLimits(V_MAX, OMEGA_MAX) for n in names[:2]})
    master = FakeMaster(board, [(-2.0, 0.0, 0.0), (2.0, 0.0, math.pi), (0.0, 3.0, 0.0), (0.0, -3.0, 0.0)])
    master.thread.start()
    server = LiveServer(board, info, port=0)
    server.start()
    yield board, server.url, server
    server.stop("test over")
    board.finish("test over")
    master.thread.join(5)


def at(url: str, path: str, scheme: str = "http") -> str:
    """``path`` on the server of ``url`` (the page's URL, with its ?token=), keeping the token."""
    parts = urllib.parse.urlsplit(url)
    return urllib.parse.urlunsplit((scheme, parts.netloc, path, parts.query, ""))


def run(coro):
    return asyncio.run(asyncio.wait_for(coro, 30))


async def _until(station: Station, predicate, what: str) -> dict:
    while True:
        message = await station.recv()
        assert message is not None, f"connection closed while waiting for {what}"
        check(message)
        if predicate(message):
            return message


def _running(m: dict) -> bool:
    return m["type"] == "state" and m["status"] == "running"


def test_a_station_drives_its_robot_and_every_frame_follows_its_schema(live):
    board, url, _ = live

    async def go():
        async with Station(url, "robot1") as one, Station(url, "robot2") as two:
            check(one.welcome)
            # no device limit: f_max is the filter's force scale, the largest force that occurs
            assert one.welcome["protocol"] == "lvca-live/2"
            assert one.welcome["limits"] == {"v_max": V_MAX, "omega_max": OMEGA_MAX, "f_max": K_V * V_MAX}
            await _until(one, _running, "the run to start (both robots taken)")
            sent = await one.command(0.3, 0.2)
            state = await _until(one, lambda m: m["type"] == "state" and (m["you"]["ack"] or {}).get(
                "applied_step") is not None, "the command's applied step")
            you = state["you"]
            assert you["ack"]["seq"] == sent["seq"] and you["ack"]["t"] == sent["t"]
            assert you["v_ref"] == 0.3 and you["omega_ref"] == 0.2 and you["status"] == "driving"
            assert state["robots"][0]["taken"] and state["robots"][1]["taken"] and not state["robots"][2]["taken"]
            assert [r["name"] for r in state["robots"]] == board.robot_names
            await one.command(2.0, -9.0)  # beyond both limits: clamped, counted
            state = await _until(one, lambda m: m["type"] == "state" and m["you"]["clamped"] == 1, "the clamp")
            assert not one.errors and not two.errors
            return state
    state = run(go())
    assert board.commands[0].applied_step is not None
    clamped = board.commands[-1]
    assert (clamped.v_ref, clamped.omega_ref, clamped.clamped) == (V_MAX, -OMEGA_MAX, True)
    metrics = board.seats["robot1"].metrics
    assert len(metrics["round_trip"]) == 2 and all(0 <= s < 30 for s in metrics["round_trip"])
    assert metrics["state_to_send"] and all(s >= 0 for s in metrics["state_to_send"])
    assert state["k"] > 0 and state["stamp"] <= board.clock()


def test_every_bad_message_gets_its_error_and_the_robot_drives_on(live):
    board, url, _ = live

    async def go():
        async with Station(url, "robot1") as one:
            await one.start()
            await _until(one, _running, "the run to start")
            for frame, _ in BAD:
                await one.send(frame)
                await one.send({"v_ref": 0.4, "omega_ref": 0.0})
                await asyncio.sleep(2 * H)  # within the connection's rate (2 frames a step)
            await one.send({"type": "command", "v_ref": 0.1, "omega_ref": 0.0})
            await _until(one, lambda m: m["type"] == "state" and m["you"]["v_ref"] == 0.1, "the last command")
            return one.errors
    errors = run(go())
    assert [e["field"] for e in errors] == [field for _, field in BAD]
    assert errors[9]["value"] == "NaN" and errors[0]["value"] == "not json"
    for (frame, _), error in zip(BAD, errors):  # an error echoes a bounded part of what it got
        assert len(json.dumps(error)) <= 1200, (frame[:40], len(json.dumps(error)))
    assert errors[-1]["value"] == "x" * 200 + "…"
    assert board.seats["robot1"].counts["errors"] == len(BAD)
    assert board.seats["robot1"].counts["commands"] == len(BAD) + 1


def test_a_robot_is_never_driven_by_two_stations_nor_a_modelled_one_at_all(live):
    board, url, _ = live

    async def refused(robot):
        async with connect(station_url(url, robot)) as ws:
            error = check(json.loads(await ws.recv()))
            with pytest.raises(ConnectionClosed):
                await ws.recv()
            return error, ws.close_code

    async def go():
        async with Station(url, "robot1"):
            return [await refused(r) for r in ("robot1", "robot3", "robot9")]
    results = run(go())
    for (error, code), word in zip(results, ("already driven", "not live", "no robot")):
        assert error["field"] == "robot" and word in error["message"] and code == 1008
    assert board.seats["robot1"].connects == 1


def test_a_station_that_leaves_lets_go_of_its_robot_and_can_come_back(live):
    board, url, _ = live

    async def go():
        async with Station(url) as watch:
            async with Station(url, "robot1") as one:
                await one.start()
                await _until(one, _running, "the run to start")
                await one.command(0.4, 0.0)
                await _until(one, lambda m: m["type"] == "state" and m["you"]["v_ref"] == 0.4, "the command")
            left = board.clock()
            state = await _until(watch, lambda m: m["type"] == "state" and not m["robots"][0]["taken"]
                                 and m["stamp"] > left, "robot1 free again")
            stopped = state["robots"][0]["v_ref"]
        # Board.take would resume the old station's last command on a reconnection within the dead-man time
        await asyncio.sleep(board.seats["robot1"].limits.dead_man)
        async with Station(url, "robot1") as again:
            state = await _until(again, lambda m: m["type"] == "state" and m["stamp"] > left, "a state")
            return stopped, state
    stopped, state = run(go())
    assert stopped == 0.0
    assert state["you"]["v_ref"] == 0.0 and state["you"]["status"] == "idle" and state["robots"][0]["taken"]
    assert board.seats["robot1"].connects == 2


def test_watch_and_lobby_see_states_drive_nothing_and_may_start(live):
    board, url, _ = live

    async def go():
        async with Station(url) as watch:
            assert check(watch.welcome)["robot"] is None and watch.welcome["limits"] is None
            state = await _until(watch, lambda m: m["type"] == "state", "a state")
            assert state["status"] == "waiting" and state["you"] is None
            await watch.command(0.2, 0.0)
            await watch.done()
            await watch.start()
            await _until(watch, _running, "the start")
            return watch.errors
    errors = run(go())
    assert [e["field"] for e in errors] == ["robot", "robot"]
    assert not board.commands


def test_done_says_so_and_stop_sends_ended_then_closes(live):
    board, url, server = live

    async def go():
        async with Station(url, "robot1") as one, Station(url, "robot2") as two:
            await _until(one, _running, "the start")
            await one.done()
            await _until(one, lambda m: m["type"] == "state" and m["you"]["status"] == "done", "done")
            assert not board.all_done()
            await two.done()
            while not board.all_done():
                await asyncio.sleep(0.01)
            await asyncio.to_thread(server.stop, "every live operator done", "/tmp/run")
            await _until(one, lambda m: m["type"] == "ended", "ended")
            assert await one.recv() is None
            return one.ended, one._conn.close_code
    ended, code = run(go())
    assert ended == {"type": "ended", "reason": "every live operator done", "folder": "/tmp/run", "result": None}
    assert code == 1000


def test_http_serves_the_station_files_and_the_session(live):
    board, url, _ = live
    page = urllib.request.urlopen(url)
    assert page.headers["Content-Type"].startswith("text/html") and b"<html" in page.read().lower()
    session = json.load(urllib.request.urlopen(at(url, "/api/session")))
    assert session["mode"] == "live" and session["protocol"] == "lvca-live/2"
    assert session["protocols"] == ["lvca-live/1", "lvca-live/2"]
    assert session["free"] == ["robot1", "robot2"] and session["status"] == "waiting"
    assert session["info"]["robots"][0]["name"] == "robot1"
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(at(url, "/nothing.html"))
    assert e.value.code == 404


# -- versions -------------------------------------------------------------------------------

def test_a_station_asks_for_a_version_in_its_url():
    assert asked_protocol("/operator/r1?token=T") == PROTOCOL == "lvca-live/2"
    assert asked_protocol("/operator/r1?token=T&protocol=lvca-live/1") == "lvca-live/1"
    assert asked_protocol("/watch?protocol=lvca-live%2F2") == "lvca-live/2"
    for target, value in [("/watch?protocol=lvca-live/3", "lvca-live/3"), ("/watch?protocol=2", "2"),
                          ("/watch?protocol=", ""),
                          ("/watch?protocol=lvca-live/1&protocol=lvca-live/2", ["lvca-live/1", "lvca-live/2"])]:
        with pytest.raises(Refused) as e:
            asked_protocol(target)
        assert e.value.field == "protocol" and e.value.value == value
        assert "lvca-live/1 and lvca-live/2" in str(e.value)


@pytest.fixture
def with_device(info):
    """A server whose robot1 has a haptic device limit of 8 N (robot2 none)."""
    names = [r["name"] for r in info["robots"]]
    info = json.loads(json.dumps(info))
    info["robots"][0]["device_f_max"] = 8.0
    board = Board(names, {n: LiveLimits(V_MAX, OMEGA_MAX) for n in names[:2]})
    server = LiveServer(board, info, port=0)
    server.start()
    yield board, server.url
    server.stop("test over")
    board.finish("test over")


def test_the_welcome_f_max_is_the_device_limit_and_lvca_live_1_keeps_the_force_scale(with_device):
    _, url = with_device

    async def go():
        out = {}
        for robot, protocol in [("robot1", None), ("robot1", "lvca-live/1"), ("robot1", "lvca-live/2"),
                                ("robot2", None), ("robot2", "lvca-live/1")]:
            async with Station(url, robot, protocol=protocol) as one:
                out[robot, protocol] = check(one.welcome)
        async with Station(url, protocol="lvca-live/1") as watch:
            out["watch"] = check(watch.welcome)
        return out
    w = run(go())
    assert w["robot1", None]["protocol"] == w["robot1", "lvca-live/2"]["protocol"] == "lvca-live/2"
    assert w["robot1", None]["limits"]["f_max"] == w["robot1", "lvca-live/2"]["limits"]["f_max"] == 8.0
    assert w["robot1", "lvca-live/1"]["protocol"] == "lvca-live/1"
    assert w["robot1", "lvca-live/1"]["limits"]["f_max"] == K_V * V_MAX  # as lvca-live/1 always said
    assert w["robot2", None]["limits"]["f_max"] == w["robot2", "lvca-live/1"]["limits"]["f_max"] == K_V * V_MAX
    assert w["watch"]["protocol"] == "lvca-live/1" and w["watch"]["limits"] is None
    for welcome in w.values():  # both numbers for every robot, whatever the version
        assert [(r["f_max"], r["device_f_max"]) for r in welcome["info"]["robots"][:2]] == [
            (K_V * V_MAX, 8.0), (K_V * V_MAX, None)]


def test_a_version_the_server_does_not_speak_is_refused_before_the_robot_is_taken(live):
    board, url, _ = live

    async def refused(robot):
        async with connect(station_url(url, robot, protocol="lvca-live/9")) as ws:
            error = check(json.loads(await ws.recv()))
            with pytest.raises(ConnectionClosed):
                await ws.recv()
            return error, ws.close_code

    async def go():
        results = [await refused("robot1"), await refused(None)]
        async with Station(url, "robot1") as one:  # robot1 is free: the refusal took nothing
            return results, check(one.welcome)["robot"]
    results, robot = run(go())
    for error, code in results:
        assert error["field"] == "protocol" and error["value"] == "lvca-live/9" and code == 1008
        assert "speaks lvca-live/1 and lvca-live/2" in error["message"]
    assert robot == "robot1" and board.seats["robot1"].connects == 1


def test_run_info_carries_each_robots_device_limit():
    import math as _math

    from orchestrator.haptics import device_for

    raw = {"robots": [{"name": n, "fmu": "plant.fmu", "safety_radius": 0.5, "footprint_radius": 0.3, "v_max": 0.5,
                       "operator": {"type": "human", "goal": [1.0, 0.0]}}
                      for n in ("a", "b", "c")]}
    raw["haptic"] = {"device": "falcon"}
    raw["robots"][1]["haptic"] = {"device": {"f_max": 3.0}}
    raw["robots"][2]["haptic"] = {"device": "none"}
    scenario = load_scenario(raw, check_fmus=False)
    robots = run_info(scenario)["robots"]
    assert [r["device_f_max"] for r in robots] == [8.0, 3.0, None]
    assert [device_for(scenario, n).f_max for n in "abc"] == [8.0, 3.0, _math.inf]
    plain = run_info(load_scenario({"robots": raw["robots"][:1]}, check_fmus=False))["robots"]
    assert plain[0]["device_f_max"] is None and plain[0]["f_max"] == robots[0]["f_max"] > 0


def test_the_goal_seeking_law_turns_toward_the_goal_and_never_backs():
    assert go_to_goal(0, 0, 0, (2, 0), V_MAX, OMEGA_MAX) == (V_MAX, 0.0)
    v, w = go_to_goal(0, 0, 0, (0, 2), V_MAX, OMEGA_MAX)
    assert w == OMEGA_MAX and v == pytest.approx(0.0, abs=1e-12)
    v, w = go_to_goal(0, 0, 0, (-2, 0.001), V_MAX, OMEGA_MAX)
    assert v == 0.0 and abs(w) == OMEGA_MAX
    assert go_to_goal(0, 0, 0, (0.25, 0), V_MAX, OMEGA_MAX)[0] == pytest.approx(V_MAX * 0.25 / 0.5)


def test_a_station_refused_at_connect_raises_with_the_servers_error(live):
    _, url, _ = live

    async def go():
        with pytest.raises(StationRefused) as e:
            async with Station(url, "robot4"):
                pass
        return e.value.error
    assert run(go())["field"] == "robot"


# -- what one connection may cost -----------------------------------------------------------

def test_a_flooding_station_loses_its_excess_and_costs_the_other_robot_nothing(live):
    board, url, server = live
    flood_frames, normal_commands = 4000, 25

    async def flood(station):
        frame = json.dumps({"v_ref": 0.2, "omega_ref": 0.0})
        for i in range(flood_frames):
            await station.send(frame)
            if i % 100 == 0:
                await asyncio.sleep(0)

    async def normal(station):
        for _ in range(normal_commands):
            await station.command(0.3, 0.1)
            await asyncio.sleep(2 * H)  # 25 Hz, one command every second step

    async def go():
        async with Station(url, "robot1") as one, Station(url, "robot2") as two:
            await one.start()
            await _until(two, _running, "the start")
            began = time.monotonic()
            await asyncio.gather(flood(one), normal(two))
            last = two.seq
            state = await _until(two, lambda m: m["type"] == "state" and (m["you"]["ack"] or {}).get("seq") == last,
                                 "the normal station's last command applied")
            # the flooding connection stays open and, at a sane rate, drives its robot again
            first = one.seq + 1
            await _until(one, lambda m: m["type"] == "state", "a state")
            while (one.state["you"]["received_seq"] or 0) < first:
                await one.command(0.1, 0.0)
                for _ in range(5):  # states that queued while it flooded come first
                    await _until(one, lambda m: m["type"] == "state", "a state")
            return one.errors, two.errors, state, time.monotonic() - began, one.seq
    errors_one, errors_two, state, seconds, after = run(go())
    one, two = board.seats["robot1"].counts, board.seats["robot2"].counts
    assert errors_two == [] and two["dropped"] == 0 and two["errors"] == 0
    assert two["commands"] == normal_commands and two["applied"] + two["superseded"] == normal_commands
    assert state["you"]["ack"]["applied_step"] is not None
    assert one["dropped"] > 0 and one["commands"] + one["dropped"] == flood_frames + after
    assert one["commands"] <= server._burst + server.rate * (seconds + 1)  # the rate, not the flood
    assert errors_one and all(e["field"] is None and "frames a second allowed" in e["message"] for e in errors_one)
    assert len(errors_one) <= seconds + 2  # at most one a second
    assert sum(int(e["message"].split()[0]) for e in errors_one) <= one["dropped"]


def test_a_frame_the_server_fails_on_costs_an_error_not_the_connection(live, monkeypatch):
    import orchestrator.live.server as server_module
    board, url, _ = live
    real = server_module.parse

    def fragile(frame, now):
        if "boom" in frame:
            raise ZeroDivisionError("nobody foresaw this")
        return real(frame, now)
    monkeypatch.setattr(server_module, "parse", fragile)

    async def go():
        async with Station(url, "robot1") as one:
            await one.send('{"boom": 1}')
            error = await _until(one, lambda m: m["type"] == "error", "the error")
            await one.start()
            await one.command(0.2, 0.0)
            await _until(one, lambda m: m["type"] == "state" and m["you"]["received_seq"] == one.seq, "the command")
            return error
    error = run(go())
    assert error["field"] is None and "ZeroDivisionError" in error["message"]
    assert board.seats["robot1"].counts["errors"] == 1


def test_ack_is_the_latest_applied_command_and_received_seq_the_latest_received(live):
    board, url, _ = live

    async def go():
        async with Station(url, "robot1") as one:
            await one.start()
            await _until(one, _running, "the start")
            acks, received = [], []
            for _ in range(10):
                for _ in range(3):  # faster than the steps: most are superseded
                    await one.command(0.2, 0.0)
                m = await _until(one, lambda m: m["type"] == "state", "a state")
                acks.append(m["you"]["ack"])
                received.append(m["you"]["received_seq"])
            last = one.seq
            m = await _until(one, lambda m: m["type"] == "state" and (m["you"]["ack"] or {}).get("seq") == last,
                             "the last command applied")
            return acks + [m["you"]["ack"]], received
    acks, received = run(go())
    applied = {c.seq: c.applied_step for c in board.commands if c.applied_step is not None}
    for ack in acks:
        if ack is not None:
            assert ack["applied_step"] is not None and applied.get(ack["seq"], ack["applied_step"]) == ack["applied_step"]
    assert received == [3 * (i + 1) for i in range(10)]  # every state: the latest seq received


@pytest.fixture
def quick_pings(monkeypatch):
    """The server's ping interval and timeout halved (s), for the frozen station's test, which reads them
    back. Not for the only-sending station's test: at half the figures it sends too briefly to see a
    server that closes it anyway (the close handshake's own timeout does not shrink with them)."""
    import orchestrator.live.server as server_module

    monkeypatch.setattr(server_module, "PING_INTERVAL", server_module.PING_INTERVAL / 2)
    monkeypatch.setattr(server_module, "PING_TIMEOUT", server_module.PING_TIMEOUT / 2)


def test_a_frozen_station_loses_its_robot_within_a_few_pings(quick_pings, live):
    from orchestrator.live.server import PING_INTERVAL, PING_TIMEOUT
    board, url, _ = live

    async def go():
        frozen = await connect(station_url(url, "robot1"), ping_interval=None)  # answers no ping of its own accord
        assert json.loads(await frozen.recv())["type"] == "welcome"
        frozen.transport.pause_reading()  # the machine froze: nothing read, no pong, no FIN
        refused = 0
        deadline = time.monotonic() + 10 * (PING_INTERVAL + PING_TIMEOUT)
        while True:
            try:
                async with Station(url, "robot1") as again:
                    return refused, again.welcome
            except StationRefused as e:
                assert e.error["field"] == "robot"
                refused += 1
            assert time.monotonic() < deadline, "the frozen station still holds its robot"
            await asyncio.sleep(0.2)
    refused, welcome = run(go())
    assert refused >= 1 and welcome["robot"] == "robot1"
    assert board.seats["robot1"].connects == 2


def test_a_station_that_only_sends_is_alive_though_it_answers_no_ping(live):
    from orchestrator.live.server import PING_INTERVAL, PING_TIMEOUT
    board, url, _ = live

    async def go():
        # max_queue=None: once it reads again, for its closing handshake, nothing stops it
        async with connect(station_url(url, "robot1"), ping_interval=None, max_queue=None) as sender:
            assert json.loads(await sender.recv())["type"] == "welcome"
            sender.transport.pause_reading()  # reads nothing, so answers no ping
            sent = 0
            for _ in range(int(1.5 * (PING_INTERVAL + PING_TIMEOUT) / 0.05)):
                await sender.send(json.dumps({"v_ref": 0.1, "omega_ref": 0.0}))
                sent += 1
                await asyncio.sleep(0.05)
            alive = sent, board.holder("robot1"), sender.state.name
            sender.transport.resume_reading()  # for its closing handshake
            return alive
    sent, holder, state = run(go())
    assert holder is not None and state == "OPEN"
    assert board.seats["robot1"].counts["commands"] == sent and board.seats["robot1"].connects == 1


def test_the_server_holds_at_most_max_per_ip_watch_connections_from_one_address_and_says_so(live):
    from websockets.exceptions import InvalidStatus
    board, url, server = live
    watch = at(url, "/watch", "ws")

    async def go():
        held = [await connect(watch) for _ in range(MAX_PER_IP)]
        try:
            with pytest.raises(InvalidStatus) as e:
                await connect(watch)
            await held.pop().close()
            while len(server._kinds) >= MAX_PER_IP:  # the server has seen it close
                await asyncio.sleep(0.01)
            async with connect(watch) as one_more:
                welcome = json.loads(await one_more.recv())
            return e.value.response, welcome
        finally:
            await asyncio.gather(*(c.close() for c in held))
    response, welcome = run(go())
    assert response.status_code == 503 and b"connections from 127.0.0.1" in response.body
    assert welcome["type"] == "welcome"


def test_a_server_asked_for_a_port_out_of_range_says_so_at_once(info):
    names = [r["name"] for r in info["robots"]]
    server = LiveServer(Board(names, {names[0]: LiveLimits(V_MAX, OMEGA_MAX)}), info, port=99999)
    with pytest.raises(OSError, match="cannot listen on 127.0.0.1:99999"):
        server.start()
