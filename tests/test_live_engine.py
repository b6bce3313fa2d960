"""The engine side of `lvca live`: pacing, zero-order hold, dead-man, start and end rules,
live/commands.csv and the summary's "live" section, in process with stations faked as
threads that call the board directly (the network is tests/test_live_protocol*.py's)."""
from __future__ import annotations

import csv
import json
import math
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.errors import ProblemsError, SourceError
from orchestrator.live.board import Board
from orchestrator.live.session import make_live, run_live
from orchestrator.master import EndRun, Master
from orchestrator.operators import LiveSource, ScriptedSource, Constant, build_source
from orchestrator.run import read_signals, simulate
from orchestrator import load_scenario
from orchestrator.units import COLUMN, SIGNALS, Bus, SourcesBlock, Unit

H = 0.02


def scenario(tmp_path: Path, operators: list[dict], t_end: float = 0.6, start_delay: float = 0.2, h: float = H,
             **top):
    """Robots 3 m apart on the x axis, heading +y, one per operator table."""
    robots = [{"name": f"r{i}", "goal": [-3.0 + 3 * i, 5.0], "operator": op,
               "parameters": {"x0": -3.0 + 3 * i, "y0": 0.0, "theta0": math.pi / 2}}
              for i, op in enumerate(operators)]
    return load_scenario({"name": "live_test", "h": h, "t_end": t_end, "start_delay": start_delay,
                          "defaults": {"fmu": "{fmus}/2.0/Unicycle.fmu"}, "robots": robots, **top},
                         base_dir=tmp_path)


HUMAN = {"type": "human", "patience": math.inf}
LIVE = {"type": "live"}


def command_of(robot: int, k: int) -> tuple[float, float]:
    """The command (m/s, rad/s) a fake station sends after seeing step k: varies every step."""
    return 0.1 + 0.01 * ((k + 3 * robot) % 17), 0.05 * ((k + robot) % 7 - 3)


class FakeStations:
    """Stands in for LiveServer: ``script(board, stop)`` runs in a thread from start() on."""

    def __init__(self, script):
        self.script = script
        self.stops: list[tuple[str, str]] = []

    def __call__(self, board, info, host, port, state_rate):
        self.board, self.info = board, info
        return self

    def start(self):
        self._stop = threading.Event()
        self.errors: list[BaseException] = []

        def run():
            try:
                self.script(self.board, self._stop)
            except BaseException as exc:  # the test reports it
                self.errors.append(exc)

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()
        return "127.0.0.1", 0

    def stop(self, reason, folder, results=None):
        self.stops.append((reason, folder))
        self.results = results
        self._stop.set()
        self._thread.join(5)


def follow(robots: list[str] | None = None, done_after: int | None = None, start: bool = False):
    """A script: take ``robots`` (default every live one), then after each new state send
    command_of(robot index, k) to each; say done after state ``done_after``."""
    def script(board, stop):
        names = sorted(board.seats) if robots is None else robots
        for name in names:
            board.claim(name, f"st-{name}")
        if start:
            board.request_start()
        seen = -1
        while not stop.is_set() and not board.ended.is_set():
            snap = board.snapshot()
            if snap is None or snap.k == seen or snap.status != "running":
                time.sleep(2e-4)
                continue
            seen = snap.k
            for name in names:
                board.command(name, f"st-{name}", *command_of(board.index[name], seen), seq=seen,
                              client_time=time.time())
            if done_after is not None and seen >= done_after:
                for name in names:
                    board.done(name, f"st-{name}")
    return script


def read_rows(folder: Path, robots: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """times (s) and the signals (rows, robots, SIGNALS) of a run folder."""
    cols = read_signals(folder)
    data = np.stack([np.stack([cols[f"{r}.{name}"] for name, _ in SIGNALS], axis=-1) for r in robots], axis=1)
    return cols["time"], data


def read_commands(folder: Path) -> list[dict]:
    with open(folder / "live" / "commands.csv", newline="") as f:
        return list(csv.DictReader(f))


def summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


# -- units, without threads ---------------------------------------------------------

class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def live_block(dead_man: float = 0.1):
    """A board with a fake clock, robot "a" live, "b" scripted at 0.3 m/s, in a SourcesBlock
    with t_start = 0.1 s."""
    board = Board(["a", "b"], {"a": LiveSource(0.5, 1.0, dead_man).limits})
    clock = board.clock = FakeClock()
    live = LiveSource(0.5, 1.0, dead_man)
    live.attach(board, "a")
    block = SourcesBlock([live, ScriptedSource([Constant(0.3)], [])], t_start=0.1, delayed=[False, True])
    bus = Bus(["a", "b"])
    block.start(bus, H, 0.0)
    return board, clock, block, bus


def test_zero_order_hold_applied_step_dead_man_and_release():
    board, clock, block, bus = live_block(dead_man=0.1)
    board.claim("a", "st")
    v = lambda: (bus["v_ref"][0], bus["omega_ref"][0])  # noqa: E731
    block.step(0, 0.0)
    assert v() == (0.0, 0.0)  # nothing received yet
    clock.t = 0.005
    first = board.command("a", "st", 0.2, 0.1)
    clock.t = 0.007
    second = board.command("a", "st", 0.25, -0.1)  # replaces the first before any step
    clock.t = H
    block.step(1, H)
    assert v() == (0.25, -0.1) and bus["v_ref"][1] == 0.0  # b waits for t_start, a does not
    assert first.superseded and first.applied_step is None and second.applied_step == 1
    assert second.applied_at == H
    for k in range(2, 6):  # held while younger than the dead-man time
        clock.t = k * H
        block.step(k, k * H)
        assert v() == (0.25, -0.1), k
    assert second.applied_step == 1  # the step it took effect, not the last one that used it
    assert bus["v_ref"][1] == 0.3  # b from t_start = 0.1 s on
    clock.t = 0.007 + 0.1 + 1e-6
    block.step(6, 6 * H)
    assert v() == (0.0, 0.0)  # dead-man
    clock.t = 0.2
    third = board.command("a", "st", 0.9, 5.0)  # beyond the limits: clamped
    assert (third.v_ref, third.omega_ref, third.clamped) == (0.5, 1.0, True)
    block.step(7, 7 * H)
    assert v() == (0.5, 1.0)
    board.release("a", "st")
    block.step(8, 8 * H)
    assert v() == (0.0, 0.0)  # the station let go: at once, not after the dead-man time


def test_delayed_flags_gate_only_the_delayed_sources():
    a, b = ScriptedSource([Constant(0.2)], []), ScriptedSource([Constant(0.3)], [])
    bus = Bus(["a", "b"])
    block = SourcesBlock([a, b], t_start=0.1, delayed=[False, True])
    block.start(bus, H, 0.0)
    block.step(0, 0.0)
    assert list(bus["v_ref"]) == [0.2, 0.0]
    block.step(5, 0.1)
    assert list(bus["v_ref"]) == [0.2, 0.3]
    with pytest.raises(ValueError, match="1 delayed flags for 2 sources"):
        SourcesBlock([a, b], delayed=[True])


def test_an_undelayed_human_acts_before_the_start_delay_and_the_others_are_unchanged(tmp_path):
    # the start delay's bookkeeping: the paper variant, which does not cut robots 3 m apart (the safe
    # variant's last-resort bound counts each one's braking path in any direction, and cuts r0 as r1 speeds up)
    paper = {"variant": "paper"}
    base = simulate(scenario(tmp_path, [HUMAN, {**HUMAN, "seed": 2}], t_end=0.4, filter=paper))
    early = simulate(scenario(tmp_path, [HUMAN, {**HUMAN, "seed": 2, "delayed": False}], t_end=0.4, filter=paper))
    k0 = round(0.2 / H)
    assert base.error is None and early.error is None
    assert np.all(base.signal("v_ref")[:k0] == 0.0)
    assert np.any(early.signal("v_ref")[:k0, 1] != 0.0) and np.all(early.signal("v_ref")[:k0, 0] == 0.0)
    # robot r0's own commands do not depend on r1's (they are 3 m apart, LVCA does not cut)
    assert np.array_equal(base.signal("v_ref")[:, 0], early.signal("v_ref")[:, 0])


def test_end_run_ends_the_run_normally_before_its_step():
    class Stop(Unit):
        name = "stopper"

        def step(self, k, t):
            if k == 3:
                raise EndRun("enough")

    result = Master([Stop()], Bus(["a"]), H).run(10)
    assert result.error is None and result.rows == 3 and result.ended == "enough" and not result.completed


# -- scenario keys and refusals -------------------------------------------------------

def test_live_operator_keys_are_checked(tmp_path):
    def problems(spec):
        return build_source(spec, scenario_file=tmp_path / "s.toml", key="robots[0].operator", v_max=0.5)[1]

    src, none = build_source({"type": "live", "dead_man": 0.2, "omega_max": 2.0}, scenario_file=tmp_path / "s.toml",
                             key="r", v_max=0.5)
    assert not none and src.limits.dead_man == 0.2 and src.limits.omega_max == 2.0 and src.limits.v_max == 0.5
    [p] = problems({"type": "live", "dead_man": -1.0})
    assert p.key == "robots[0].operator.dead_man" and p.value == -1.0 and "(s)" in p.message
    [p] = problems({"type": "live", "dead_mann": 1.0})
    assert "did you mean 'dead_man'" in p.message
    [p] = problems({"type": "human", "goal": [0, 0], "delayed": "no"})
    assert p.key == "robots[0].operator.delayed" and "true or false" in p.message
    [p] = problems({"type": "lve"})
    assert "did you mean 'live'" in p.message


def test_a_live_source_refuses_to_run_without_a_board(tmp_path):
    result = simulate(scenario(tmp_path, [LIVE, HUMAN], t_end=0.1))
    assert isinstance(result.error, SourceError) and "lvca live" in str(result.error)


@pytest.mark.parametrize("command", [["run"], ["compare"], ["export", "--ssp", "x.ssp"], ["regress"]])
def test_commands_other_than_live_refuse_live_operators(tmp_path, capsys, command):
    path = tmp_path / "live.toml"
    path.write_text(scenario(tmp_path, [LIVE, HUMAN]).text)
    assert main([command[0], str(path), *command[1:]]) == 2
    err = capsys.readouterr().err
    assert f"robot 'r0' of {path} has a live operator" in err and "lvca live" in err and "replay.toml" in err


def test_lvca_live_refuses_a_scenario_without_live_robots_and_unknown_names(tmp_path, capsys):
    path = tmp_path / "modelled.toml"
    path.write_text(scenario(tmp_path, [HUMAN, HUMAN]).text)
    assert main(["live", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "no robot is live" in capsys.readouterr().err
    assert main(["live", str(path), "--live", "r0,zz", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "--live" in err and "'zz'" in err and "['r0', 'r1']" in err


# -- whole runs with fake stations -------------------------------------------------------

def test_a_live_run_paces_holds_and_records_every_command(tmp_path):
    sc = scenario(tmp_path, [LIVE, HUMAN, LIVE, HUMAN], t_end=0.6)
    stations = FakeStations(follow())
    out = tmp_path / "run"
    switch = sys.getswitchinterval()
    result, s = run_live(sc, out, serve=stations)
    assert result.error is None and not stations.errors and s["status"] == "completed"
    assert sys.getswitchinterval() == switch  # the pacer's short GIL slices end with the run
    assert stations.stops == [("t_end", str(out))]
    live = summary(out)["live"]
    assert live["started_by"] == "every live robot taken" and live["ended_by"] == "t_end"
    assert live["robots"] == ["r0", "r2"]
    pacing = live["pacing"]
    assert pacing["h"] == H and pacing["steps"] == sc.n_steps + 1
    assert all(math.isfinite(pacing["lateness_ms"][q]) for q in ("median", "p99", "max"))
    assert pacing["lateness_ms"]["max"] >= pacing["lateness_ms"]["median"] >= 0.0
    assert isinstance(pacing["deadline_misses"], int) and 0 <= pacing["deadline_misses"] <= pacing["steps"]
    # paced steps cannot outrun the wall clock: the last starts n*h after t0, the lobby not counted
    assert live["run_wall_time"] >= sc.n_steps * H and s["real_time_factor"] <= sc.t_end / (sc.n_steps * H)
    assert s["wall_time"] >= live["waited"] + live["run_wall_time"]

    times, data = read_rows(out, sc.robot_names)
    rows = read_commands(out)
    for name in ("r0", "r2"):
        i = sc.robot_names.index(name)
        mine = [r for r in rows if r["robot"] == name]
        station = live["stations"][name]
        assert station["commands"] == len(mine) > 0 and station["connects"] == 1
        assert station["applied"] + station["superseded"] <= len(mine)
        assert station["command_to_step_ms"]["n"] == station["applied"] > 0
        # zero-order hold: the row of step k holds the latest command applied at or before k
        applied = {int(r["applied_step"]): (float(r["v_ref"]), float(r["omega_ref"]))
                   for r in mine if r["applied_step"]}
        assert len(applied) == station["applied"]
        held = (0.0, 0.0)
        for k in range(len(times)):
            held = applied.get(k, held)
            assert (data[k, i, COLUMN["v_ref"]], data[k, i, COLUMN["omega_ref"]]) == held, (name, k)
        # each command the station sent after seeing step k, with the values it sent
        for r in mine:
            assert (float(r["v_ref"]), float(r["omega_ref"])) == command_of(i, int(r["seq"]))
            assert r["clamped"] == "0" and math.isfinite(float(r["arrival"]))
            if r["applied_step"]:
                assert int(r["applied_step"]) > int(r["seq"])  # it arrived after state k was published
    # live robots act from the first step, modelled ones after start_delay
    k0 = round(sc.start_delay / H)
    v_ref = data[:, :, COLUMN["v_ref"]]
    assert np.all(v_ref[:k0, [1, 3]] == 0.0) and np.any(v_ref[k0:, [1, 3]] != 0.0)
    assert np.any(v_ref[1:k0, [0, 2]] != 0.0)


def test_the_run_ends_when_every_live_operator_is_done(tmp_path):
    sc = scenario(tmp_path, [LIVE, HUMAN], t_end=5.0)
    out = tmp_path / "run"
    result, s = run_live(sc, out, serve=FakeStations(follow(done_after=10)))
    assert result.error is None and result.ended == "every live operator done"
    assert s["status"] == "ended" and not s["completed"] and s["live"]["ended_by"] == "every live operator done"
    assert 11 <= result.rows < sc.n_steps + 1 and s["rows_written"] == result.rows
    assert summary(out)["status"] == "ended"
    assert s["live"]["pacing"]["steps"] == result.rows
    replay = load_scenario(out / "replay.toml")  # ends where the run did
    assert replay.n_steps == result.rows - 1
    # the same folder can take the next live run (live/ belongs to a run folder)
    result, s = run_live(sc, out, serve=FakeStations(follow(done_after=5)))
    assert result.error is None and s["status"] == "ended"


def test_a_start_request_starts_without_every_robot(tmp_path):
    sc = scenario(tmp_path, [LIVE, LIVE], t_end=0.3)
    out = tmp_path / "run"
    result, s = run_live(sc, out, serve=FakeStations(follow(robots=["r0"], start=True)))
    assert result.error is None and s["live"]["started_by"] == "start request"
    _, data = read_rows(out, sc.robot_names)
    assert np.all(data[:, 1, COLUMN["v_ref"]] == 0.0)  # nobody took r1
    assert np.any(data[:, 0, COLUMN["v_ref"]] != 0.0)
    assert s["live"]["stations"]["r1"]["commands"] == 0 and s["live"]["stations"]["r1"]["connects"] == 0


def test_live_names_make_modelled_robots_live(tmp_path):
    sc = scenario(tmp_path, [HUMAN, HUMAN, HUMAN])
    live = make_live(sc, ["r1"])
    assert [type(r.source).__name__ for r in live.robots] == ["HumanOperator", "LiveSource", "HumanOperator"]
    assert live.robots[1].operator == {"type": "live"} and sc.robots[1].operator["type"] == "human"
    assert all(type(r.source) is LiveSource for r in make_live(sc, "all").robots)
    with pytest.raises(ProblemsError, match="'nobody'"):
        make_live(sc, ["nobody"])
    out = tmp_path / "run"
    result, s = run_live(sc, out, live_names=["r1"], serve=FakeStations(follow()))
    assert result.error is None and s["live"]["robots"] == ["r1"]
    assert 'type = "recorded"' in (out / "replay.toml").read_text()


@pytest.mark.parametrize("when", ["waiting", "running"])
def test_ctrl_c_ends_the_run_with_its_folder_and_stops_the_server(tmp_path, when):
    import signal

    def on_disk() -> int:
        try:
            return max(0, len((out / "signals.csv").read_text().splitlines()) - 1)
        except OSError:
            return 0

    def script(board, stop):
        if when == "running":
            board.claim("r0", "st")
            # 5 rows on disk, not only published: a Ctrl-C inside a write cuts its rows back
            while (board.snapshot() is None or board.snapshot().k < 5 or on_disk() < 5) and not stop.is_set():
                time.sleep(1e-3)
        else:  # the lobby's start poses are published: the master waits for the start
            while board.snapshot() is None and not stop.is_set():
                time.sleep(1e-3)
        # a real SIGINT, as Ctrl-C sends: it wakes the master's thread wherever it waits, where
        # _thread.interrupt_main only sets a flag (once lost under load while the thread waited)
        os.kill(os.getpid(), signal.SIGINT)
        if not stop.wait(5.0):
            board.request_start()  # the interrupt was lost: fail, do not hang

    sc = scenario(tmp_path, [LIVE, HUMAN], t_end=5.0)
    out = tmp_path / "run"
    stations = FakeStations(script)
    # Python's own Ctrl-C handler, whatever an earlier test left (a RunGuard ignores SIGINT after one)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        result, s = run_live(sc, out, serve=stations)
    finally:
        signal.signal(signal.SIGINT, old)
    assert s["status"] == "interrupted" and s["live"]["ended_by"] == "interrupted"
    assert stations.stops == [("interrupted", str(out))]
    assert summary(out)["status"] == "interrupted"
    if when == "waiting":
        assert result.rows == 0 and s["live"]["started_by"] is None and s["live"]["pacing"]["steps"] == 0
    else:
        assert result.rows >= 5 and s["live"]["pacing"]["steps"] == result.rows
    assert (out / "live" / "commands.csv").read_text().startswith("robot,station,seq,")


def test_a_stop_inside_a_step_paces_only_the_recorded_rows(tmp_path, monkeypatch):
    # the pacer has released step 5 but the run stops before its row: the figures are of 5 rows
    import orchestrator.live.pacing as pacing

    step = pacing.Publisher.step

    def publish(self, k, t):
        if k == 5:
            raise KeyboardInterrupt
        step(self, k, t)

    monkeypatch.setattr(pacing.Publisher, "step", publish)

    def script(board, stop):
        board.claim("r0", "st")
        stop.wait(5.0)

    out = tmp_path / "run"
    result, s = run_live(scenario(tmp_path, [LIVE], t_end=5.0), out, serve=FakeStations(script))
    rows = len(read_signals(out)["time"])
    assert s["status"] == "interrupted" and result.rows == rows == 5
    assert s["live"]["pacing"]["steps"] == 5 == summary(out)["live"]["pacing"]["steps"]


def test_a_server_that_cannot_listen_is_the_runs_error(tmp_path):
    from orchestrator.live.session import ListenError

    class Busy(FakeStations):
        def start(self):
            raise OSError("cannot listen on 127.0.0.1:1: address already in use; choose another --port")

    result, s = run_live(scenario(tmp_path, [LIVE]), tmp_path / "run", serve=Busy(None))
    assert isinstance(result.error, ListenError) and "another --port" in str(result.error)
    assert s["status"] == "failed" and s["live"]["port"] is None


def test_commands_csv_is_streamed_during_the_run(tmp_path, monkeypatch):
    import orchestrator.live.record as record

    monkeypatch.setattr(record, "FLUSH_PERIOD", 0.0)  # flush at every step
    out = tmp_path / "run"
    seen: list[int] = []

    def script(board, stop):
        follow_script = follow(done_after=None)
        reader = threading.Thread(target=follow_script, args=(board, stop), daemon=True)
        reader.start()
        while not stop.is_set() and (board.snapshot() is None or board.snapshot().k < 12):
            time.sleep(1e-3)
        seen.append(len((out / "live" / "commands.csv").read_text().splitlines()))
        reader.join()

    result, s = run_live(scenario(tmp_path, [LIVE], t_end=0.4), out, serve=FakeStations(script))
    assert result.error is None and seen and seen[0] > 5  # the header and the commands applied so far
    assert 0 <= s["live"]["waited"] < 5.0


# -- the board's races and rules, with a fake clock -------------------------------------------

def fake_board(live=("a", "b")) -> tuple[Board, FakeClock]:
    board = Board(["a", "b", "c"], {name: LiveSource(0.5, 1.0, 0.5).limits for name in live})
    board.clock = FakeClock()
    return board, board.clock


def test_a_robot_let_go_never_gets_its_old_command_back():
    board, clock = fake_board()
    board.claim("a", "st")
    board.command("a", "st", 0.3, 0.2)
    clock.t = 0.01
    assert board.take("a", 1, clock.t) == (0.3, 0.2)
    board.release("a", "st")  # e.g. rosbridge unadvertise, then advertise again at once
    board.claim("a", "st")
    clock.t = 0.02
    assert board.take("a", 2, clock.t) == (0.0, 0.0)


@pytest.mark.parametrize("first", ["claims", "request"])
def test_started_by_is_what_started_the_run_when_it_did(first):
    board, _ = fake_board()
    if first == "request":
        board.claim("a", "st1")
        board.request_start()
        board.claim("b", "st2")  # every robot taken now, but the run had started already
        assert board.started_by == "start request"
    else:
        board.claim("a", "st1")
        board.claim("b", "st2")
        board.release("a", "st1")  # what board.free() says afterwards is no matter
        board.request_start()
        assert board.started_by == "every live robot taken"
    assert board.started.is_set()


def test_take_leaves_a_command_that_arrived_after_now_for_the_next_step():
    board, clock = fake_board()
    board.claim("a", "st")
    clock.t = 0.001
    early = board.command("a", "st", 0.1, 0.0)
    clock.t = 0.012  # the master read now = 0.010, then the server's thread got the lock first
    late = board.command("a", "st", 0.2, 0.0)
    assert board.take("a", 1, 0.010) == (0.1, 0.0)
    assert early.applied_step == 1 and not early.superseded and late.applied_step is None
    assert board.take("a", 2, 0.020) == (0.2, 0.0)
    assert late.applied_step == 2
    counts = board.seats["a"].counts
    assert (counts["commands"], counts["applied"], counts["superseded"]) == (2, 2, 0)
    assert min(board.seats["a"].metrics["command_to_step"]) >= 0.0  # never negative


def test_done_ends_the_run_once_every_robot_taken_is_done():
    board, _ = fake_board()
    assert not board.all_done()  # nobody took any robot
    board.request_start()
    board.claim("a", "st")
    assert not board.all_done()
    board.done("a", "st")
    assert board.all_done()  # b was never taken: it does not hold the run
    board.claim("b", "st2")
    assert not board.all_done()
    board.release("b", "st2")
    assert not board.all_done()  # taken once: its operator must say done
    board.claim("b", "st3")
    board.done("b", "st3")
    assert board.all_done()


def test_the_command_log_consumes_the_commands_and_the_board_keeps_counts(tmp_path):
    from orchestrator.live.record import CommandLog
    from orchestrator.live.session import station_figures
    board, clock = fake_board()
    log = CommandLog(tmp_path / "commands.csv", board, lambda: 0.0)
    board.claim("a", "st")
    for k in range(1, 201):
        clock.t = k * 0.01 - 0.005
        board.command("a", "st", 0.1, 0.0)
        board.command("a", "st", 0.9, 0.0)  # supersedes the first, clamped
        clock.t = k * 0.01
        board.take("a", k, clock.t)
        log.write()
    assert len(board.commands) <= 2  # only the commands whose fate is not known yet
    log.close()
    assert len(board.commands) == 0
    rows = (tmp_path / "commands.csv").read_text().splitlines()
    assert len(rows) == 1 + 400
    figures = station_figures(board, "a")
    assert {k: figures[k] for k in ("commands", "applied", "superseded", "clamped", "dropped", "errors")} == {
        "commands": 400, "applied": 200, "superseded": 200, "clamped": 200, "dropped": 0, "errors": 0}
    assert figures["command_to_step_ms"]["n"] == 200
    assert figures["command_to_step_ms"]["max"] == pytest.approx(5.0)


def test_the_pacer_freezes_the_start_up_heap_for_the_paced_run():
    import gc
    from orchestrator.live.pacing import Pacer
    board, _ = fake_board()
    pacer = Pacer(board, 10)
    pacer.start(Bus(["a", "b", "c"]), 0.01, 0.0)
    try:
        assert gc.get_freeze_count() > 0
    finally:
        pacer.stop()
    assert gc.get_freeze_count() == 0
