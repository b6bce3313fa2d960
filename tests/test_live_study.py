"""The live side of a study (issue 21): a trial's lobby, start, ended result, questionnaire answers,
the stations' research logs, and the per-run machine figures and pacing warning."""
from __future__ import annotations

import asyncio
import csv
import json
import math
import queue
import threading
import time
import urllib.request

import jsonschema
import pytest
from hypothesis import given, settings, strategies as st
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from orchestrator.live.board import Board, LiveLimits, Refused
from orchestrator.live.client import Station
from orchestrator.live.pacing import lateness_figures, lateness_warning
from orchestrator.live.protocol import LOG_KINDS, SCHEMAS, parse
from orchestrator.live.session import robot_result, run_live
from orchestrator.live.trial import TrialDesk, run_trial_live
from orchestrator import load_scenario
from orchestrator.questionnaire import TLX_KEYS, definition

H = 0.02  # s


def _scenario(tmp_path, t_end=0.6, robots=2):
    """r0 live (the seat), r1 scripted; r1 ends 0.3 m from r0 so that they never touch."""
    rs = [{"name": "r0", "goal": [0.05, 0.0], "operator": {"type": "live"},
           "parameters": {"x0": 0.0, "y0": 0.0, "theta0": 0.0}},
          {"name": "r1", "goal": [3.0, 3.0], "operator": {"type": "scripted", "v_ref": 0.0, "omega_ref": 0.0},
           "parameters": {"x0": 0.0, "y0": 2.0, "theta0": 0.0}}][:robots]
    return load_scenario({"name": "study_trial", "h": H, "t_end": t_end, "goal_tolerance": 0.2,
                          "defaults": {"fmu": "{fmus}/2.0/Unicycle.fmu"}, "robots": rs}, base_dir=tmp_path)


QUESTIONNAIRE = definition("raw", ["The force helped me (1-7)"])
GOOD = {"tlx": dict(zip(TLX_KEYS, (10, 20, 30, 40, 50, 65))), "items": [5]}


class Trial:
    """run_trial_live in a thread; ``url`` once it listens (from announce: no sleep)."""

    def __init__(self, tmp_path, **kw):
        self.start, self.skip, self.answers = threading.Event(), threading.Event(), []
        self.out = tmp_path / "trial"
        heard = queue.Queue()
        kw.setdefault("questionnaire", QUESTIONNAIRE)

        def go():
            try:
                self.value = run_trial_live(
                    _scenario(tmp_path), self.out, seats={"r0": "P07"},
                    trial={"id": "g1-t1", "label": "trial 1 of 3", "group": 1, "position": 1, "practice": False},
                    on_answer=lambda *a: self.answers.append(a), port=0, token=None, start=self.start,
                    skip=self.skip, announce=lambda host, port, robots: heard.put(port), **kw)
            except BaseException as exc:  # the test reports it
                self.value = exc
                heard.put(None)

        self.thread = threading.Thread(target=go, daemon=True)
        self.thread.start()
        port = heard.get(timeout=60)
        assert port is not None, self.value
        self.url = f"http://127.0.0.1:{port}/"

    def session(self) -> dict:
        return json.load(urllib.request.urlopen(self.url + "api/session"))

    def result(self):
        self.thread.join(60)
        assert not self.thread.is_alive()
        assert not isinstance(self.value, BaseException), self.value
        return self.value


async def _answer(url: str, *frames) -> list[dict]:
    async with connect(url.replace("http://", "ws://") + "answer", close_timeout=1.0) as ws:
        replies = []
        for frame in frames:
            await ws.send(frame if isinstance(frame, str) else json.dumps(frame))
            replies.append(json.loads(await ws.recv()))
        return replies


async def _until(station: Station, test) -> None:
    while not test():
        assert await station.recv() is not None, "closed"


def _answer_frame(answer, robot="r0", trial="g1-t1"):
    return {"type": "answer", "trial": trial, "robot": robot, "answer": answer}


def test_a_trial_waits_for_the_experimenter_sends_the_result_and_takes_each_answer_once(tmp_path):
    trial = Trial(tmp_path)
    lobby = trial.session()
    assert lobby["study"] == {"id": "g1-t1", "trial": "trial 1 of 3", "practice": False, "seats": {"r0": "P07"},
                              "phase": "lobby", "answered": []}
    assert lobby["questionnaire"] == QUESTIONNAIRE

    async def drive():
        async with Station(trial.url, "r0") as st:
            await st.start()  # a station may not start a study's trial
            await _until(st, lambda: st.errors)
            assert st.errors[0]["field"] == "type" and "experimenter" in st.errors[0]["message"]
            # answers before the end are refused
            early = await _answer(trial.url, _answer_frame(GOOD))
            assert early[0]["type"] == "error" and early[0]["field"] == "trial"
            trial.start.set()
            await _until(st, lambda: st.state is not None and st.state["status"] == "running")
            while st.ended is None:
                try:
                    await st.command(0.1, 0.0)
                except ConnectionClosed:  # the run ended after the latest state
                    break
                if await st.recv() is None:
                    break
            while await st.recv() is not None:  # ended, then the close
                pass
            return st.ended, st._conn.close_code

    ended, code = asyncio.run(asyncio.wait_for(drive(), 60))
    assert code == 1000 and ended["reason"] == "t_end"
    assert trial.session()["study"]["phase"] == "questionnaire"
    bad = dict(GOOD, tlx={**GOOD["tlx"], "mental": 101})
    replies = asyncio.run(asyncio.wait_for(_answer(
        trial.url, "not json", json.dumps(_answer_frame(GOOD))[:-1], _answer_frame(bad), _answer_frame(GOOD, robot="r1"),
        _answer_frame(GOOD, trial="g9-t9"), json.dumps(_answer_frame({"x": "y" * 20000})), _answer_frame(GOOD)),
        30))
    assert [r["type"] for r in replies] == ["error"] * 6 + ["answered"]
    assert [r["field"] for r in replies[:6]] == [None, None, "answer.tlx.mental", "robot", "trial", "answer"]
    assert replies[6] == {"type": "answered", "trial": "g1-t1", "robot": "r0", "participant": "P07"}

    result, summary = trial.result()  # every seat answered: it returns
    assert len(trial.answers) == 1
    participant, robot, answer = trial.answers[0]
    assert (participant, robot) == ("P07", "r0")
    assert answer["tlx_score"] == sum(GOOD["tlx"].values()) / 6 and answer["items"][0]["value"] == 5
    assert summary["study"] == {"trial": "g1-t1", "seats": {"r0": "P07"}, "answered": {"r0": "P07"},
                                "missing": [], "questionnaire": "every seat answered"}
    on_disk = json.loads((trial.out / "summary.json").read_text())
    assert on_disk["study"] == summary["study"] and on_disk["live"]["started_by"] == "the experimenter"
    # the ended result is the summary's, for the station's robot
    r0 = on_disk["robots"]["r0"]
    assert ended["result"] == {"robot": "r0", "arrived": r0["completion_time"] is not None,
                               "time_s": r0["completion_time"], "goal_distance_m": r0["final_distance_to_goal"],
                               "contacts": 0, "min_separation_m": on_disk["pairs"][0]["min_separation"]}
    assert ended["result"]["arrived"] and 0 <= ended["result"]["time_s"] <= 0.6
    machine = on_disk["machine"]
    assert machine["cpus"] >= 1 and len(machine["load_start"]) == 3 and isinstance(machine["nice"], int)


def test_an_answer_is_final_and_a_failed_store_can_be_retried():
    class Ended:
        status = "ended"

    stored = []

    def store(*a):
        if not stored:
            stored.append(None)
            raise OSError("disk full")
        stored.append(a)

    desk = TrialDesk({"id": "t", "label": "trial 1 of 1"}, {"a": "P1", "b": "P2"}, QUESTIONNAIRE, store)
    desk.board = Ended()
    with pytest.raises(OSError):
        desk.submit("t", "a", GOOD)
    assert desk.session("ended")["answered"] == [] and not desk.complete()
    assert desk.submit("t", "a", GOOD) == "P1"
    with pytest.raises(Refused) as e:
        desk.submit("t", "a", GOOD)
    assert e.value.field == "answer" and "final" in str(e.value)
    assert desk.phase("ended") == "questionnaire"
    desk.submit("t", "b", GOOD)
    assert desk.complete() and desk.phase("ended") == "between" and len(stored) == 3


def test_skip_ends_the_wait_for_answers_and_says_who_is_missing(tmp_path):
    trial = Trial(tmp_path)

    async def drive():
        async with Station(trial.url, "r0") as st:
            trial.start.set()
            while await st.recv() is not None:
                pass
            return st.ended

    assert asyncio.run(asyncio.wait_for(drive(), 60))["result"]["robot"] == "r0"
    trial.skip.set()
    _, summary = trial.result()
    assert summary["study"]["missing"] == ["r0"] and summary["study"]["questionnaire"] == "skipped"
    assert trial.answers == []


def test_a_study_board_never_starts_on_its_own():
    board = Board(["a", "b"], {"a": LiveLimits(0.5, 1.0), "b": LiveLimits(0.5, 1.0)}, auto_start=False,
                  station_start=False)
    board.claim("a", "s1")
    board.claim("b", "s2")
    assert board.seated() and not board.started.is_set()
    with pytest.raises(Refused) as e:
        board.request_start()
    assert e.value.field == "type" and not board.started.is_set()
    board.start_now("the experimenter")
    assert board.started.is_set() and board.started_by == "the experimenter"
    board.finish("t_end")
    board.release("a", "s1")
    with pytest.raises(Refused):  # the run has ended: no robot can be taken
        board.claim("a", "s3")


def test_the_research_log_is_bounded_and_its_file_stays_well_formed(tmp_path):
    """A hostile page's log frames get errors; the good ones land in live/events/r0.csv and are counted."""
    trial = Trial(tmp_path, questionnaire=None)
    good = {"type": "log", "events": [{"t": 1.5, "kind": "key", "detail": {"key": "ArrowUp", "down": True}},
                                      {"t": 1.6, "kind": "visibility", "detail": {"hidden": False}},
                                      {"t": 1.7, "kind": "send_rate", "detail": {"hz": 49.8, "max_gap_ms": 31}}]}
    hostile = [
        ({"type": "log", "events": [{"t": 1.0, "kind": "bogus", "detail": {}}]}, "events[0].kind"),
        ({"type": "log", "events": [{"t": "soon", "kind": "key"}]}, "events[0].t"),
        ({"type": "log", "events": [{"t": 1.0, "kind": "ui", "detail": [1]}]}, "events[0].detail"),
        ({"type": "log", "events": [{"t": 1.0, "kind": "ui", "detail": {"x": "y" * 600}}]}, "events[0].detail"),
        ({"type": "log", "events": [{"t": 1.0, "kind": "ui", "extra": 1}]}, "events"),
        ({"type": "log", "events": [{"t": 1.0, "kind": "key"}] * 201}, "events"),
        ({"type": "log", "events": "all"}, "events"),
        ({"type": "log", "events": [{"t": 1.0, "kind": "ui", "detail": {"x": "y" * 400}}] * 90}, "events"),
    ]

    async def drive():
        async with Station(trial.url, "r0") as st:
            await st.send(good)
            for frame, _ in hostile:
                await st.send(frame)
            await st.send('{"type": "log", "events": [')  # garbage
            await _until(st, lambda: len(st.errors) >= len(hostile) + 1)
            errors = list(st.errors)
            # a flood: beyond LOG_BURST frames at once the rest are refused
            for _ in range(12):
                await st.send({"type": "log", "events": [{"t": 2.0, "kind": "ui", "detail": {"n": 1}}]})
            await _until(st, lambda: len(st.errors) > len(errors))
            trial.start.set()
            while await st.recv() is not None:
                pass
            return errors, st.errors[len(errors):]

    errors, flood = asyncio.run(asyncio.wait_for(drive(), 60))
    assert [e["field"] for e in errors[:len(hostile)]] == [f for _, f in hostile]
    assert errors[-1]["field"] is None  # not JSON
    assert flood and all(e["field"] == "events" and "a second" in e["message"] for e in flood)
    _, summary = trial.result()
    with open(trial.out / "live" / "events" / "r0.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["received", "t", "kind", "detail"]
    assert all(len(r) == 4 for r in rows)
    body = rows[1:]
    assert [r[2] for r in body[:3]] == ["key", "visibility", "send_rate"]
    assert json.loads(body[0][3]) == {"key": "ArrowUp", "down": True}
    assert all(float(r[0]) < 0 for r in body)  # sent in the lobby, before the start
    counts = summary["live"]["stations"]["r0"]["events"]
    assert counts["events"] == len(body) == 3 + counts["frames"] - 1
    assert counts["refused"] == len(hostile) + len(flood)  # the garbage frame is no log frame


def test_robot_result_counts_the_robots_own_contacts_and_separation():
    summary = {"rows_written": 10,
               "robots": {"a": {"completion_time": None, "final_distance_to_goal": 1.25,
                                "obstacle_contacts": {"events": 2}},
                          "b": {"completion_time": 3.5, "final_distance_to_goal": 0.1}, "c": {}},
               "pairs": [{"pair": ["a", "b"], "min_separation": -0.02}, {"pair": ["a", "c"], "min_separation": 0.4},
                         {"pair": ["b", "c"], "min_separation": 0.1}],
               "footprint_overlaps": {"pairs": [{"pair": ["a", "b"], "events": 3}]}}
    assert robot_result(summary, "a") == {"robot": "a", "arrived": False, "time_s": None, "goal_distance_m": 1.25,
                                          "contacts": 5, "min_separation_m": -0.02}
    assert robot_result(summary, "b") == {"robot": "b", "arrived": True, "time_s": 3.5, "goal_distance_m": 0.1,
                                          "contacts": 3, "min_separation_m": -0.02}
    assert robot_result(summary, "c")["contacts"] == 0 and robot_result(summary, "c")["min_separation_m"] == 0.1
    assert robot_result({**summary, "rows_written": 0}, "a") is None


def test_the_p99_warning_is_for_a_lateness_beyond_h_only():
    h = 0.01
    assert lateness_warning(lateness_figures([0.0] * 100 + [0.5], h)) is None  # one late step in 101
    assert lateness_warning(lateness_figures([0.0], h)) is None
    assert lateness_warning(lateness_figures([], h)) is None
    text = lateness_warning(lateness_figures([0.02] * 100, h))
    assert text is not None and "p99" in text and "10 ms" in text


def test_a_slow_run_warns_of_its_p99_lateness(tmp_path, monkeypatch, capsys):
    """A unit that takes 2 h a step makes every step after the first start at least a step late."""
    import orchestrator.live.session as session
    from orchestrator.units import Unit

    class Slow(Unit):
        name = "slow"

        def step(self, k, t):
            time.sleep(2 * H)

    units = session._Session.units
    monkeypatch.setattr(session._Session, "units", lambda self, us: [*units(self, us), Slow()])

    class Stations:
        def __call__(self, board, info, host, port, state_rate):
            self.board = board
            return self

        def start(self):
            self.board.claim("r0", "st")
            return "127.0.0.1", 0

        def stop(self, reason, folder, results=None):
            pass

    out = tmp_path / "slow"
    result, s = run_live(_scenario(tmp_path, t_end=0.2, robots=1), out, serve=Stations())
    assert result.error is None
    assert s["live"]["pacing"]["lateness_ms"]["p99"] > H * 1e3
    assert len(s["warnings"]) == 1 and "p99" in s["warnings"][0]
    assert json.loads((out / "summary.json").read_text())["warnings"] == s["warnings"]
    assert "lvca: warning: the p99 step lateness" in capsys.readouterr().err
    assert math.isfinite(s["machine"]["load_end"][0])


_EVENT_VALUES = st.one_of(st.none(), st.booleans(), st.integers(-3, 3), st.floats(-10, 10), st.text(max_size=3),
                          st.sampled_from(["key", "ui", "latency"]), st.dictionaries(st.text(max_size=2),
                                                                                     st.integers(), max_size=2))


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.lists(st.dictionaries(st.sampled_from(["t", "kind", "detail", "other"]), _EVENT_VALUES),
                          max_size=4),
                 st.lists(st.fixed_dictionaries({"t": st.floats(-10, 10), "kind": st.sampled_from(list(LOG_KINDS))},
                                                optional={"detail": st.dictionaries(st.text(max_size=3),
                                                                                    _EVENT_VALUES, max_size=3),
                                                          "other": _EVENT_VALUES}),
                          max_size=4),
                 _EVENT_VALUES))
def test_a_log_frame_parses_exactly_when_its_schema_accepts_it(events):
    """The parser and docs/live-protocol.md's log schema agree (frames well within the size bounds)."""
    message = {"type": "log", "events": events}
    by_schema = jsonschema.Draft202012Validator(SCHEMAS["log"]).is_valid(message)
    try:
        parse(json.dumps(message), now=0.0)
        by_parser = True
    except Refused:
        by_parser = False
    assert by_parser == by_schema
