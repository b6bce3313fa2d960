"""lvca sweep: episodes per seed, one task per (episode, method) on Dask, the
resumable results file, the aggregate table, and the CLI.

Small sweeps only (2-3 robots, 10 s, 1-3 episodes) on one shared LocalCluster.
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _in_process import lvca_main
from orchestrator import sweep
from orchestrator import load_scenario
from orchestrator.sweep import (Episode, ResultsMismatch, SweepConfig, SweepConfigError, aggregate, format_table,
                                load_config, make_episode, run_sweep, run_task, scenario_toml, wilson_interval)

SMALL = dict(robots=2, t_end=10.0, arena=6.0)
HUMAN = {"k_theta": 1.5, "noise_v": 0.01, "reaction_delay": 0.2, "veer_max": 0.8}


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        yield c


def lines(path: Path) -> list[str]:
    return path.read_text(encoding="utf-8").splitlines()


def keys(records) -> list[tuple[int, str]]:
    return sorted((r["episode"], r["method"]) for r in records)


# --------------------------------------------------------------------------
# Episodes
# --------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), index=st.integers(0, 10_000), robots=st.integers(2, 6),
       arena=st.sampled_from([6.0, 8.0, 10.0]))
def test_episode_is_deterministic_and_respects_the_spacing(seed, index, robots, arena):
    config = SweepConfig(seed=seed, robots=robots, arena=arena).validated()
    e = make_episode(config, index)
    assert e == make_episode(SweepConfig(seed=seed, robots=robots, arena=arena, episodes=3), index)
    assert e.index == index and len(e.starts) == len(e.goals) == len(e.headings) == len(e.operators) == robots
    half = arena / 2 - config.safety_radius
    for pts in (e.starts, e.goals):
        assert all(abs(c) <= half for p in pts for c in p)
        for i in range(robots):
            for j in range(i + 1, robots):
                assert math.dist(pts[i], pts[j]) >= 2 * config.safety_radius + config.spacing_margin
    for s, g, theta, op in zip(e.starts, e.goals, e.headings, e.operators):
        assert math.dist(s, g) >= config.min_goal_distance
        # the heading points at the goal
        assert math.cos(theta) * (g[0] - s[0]) + math.sin(theta) * (g[1] - s[1]) == pytest.approx(math.dist(s, g))
        assert set(op) == set(config.operator) | {"seed"}
        for k, (lo, hi) in config.operator.items():
            assert lo <= op[k] <= hi
        assert isinstance(op["seed"], int) and 0 <= op["seed"] < 2**31
    assert len({op["seed"] for op in e.operators}) == robots


def test_episode_streams_are_the_spawned_children_and_differ():
    config = SweepConfig(seed=7)
    e3 = make_episode(config, 3)
    rng = np.random.default_rng(np.random.SeedSequence(7).spawn(5)[3])
    half = config.arena / 2 - config.safety_radius
    assert e3.starts[0] == tuple(rng.uniform(-half, half, 2))  # the first draw is robot 1's start
    assert make_episode(config, 4) != e3
    assert make_episode(SweepConfig(seed=8), 3) != e3


def test_fixed_operator_parameter_and_impossible_placement():
    config = load_config(None, operator={"veer_max": 0.5})
    assert all(op["veer_max"] == 0.5 for op in make_episode(config, 0).operators)
    assert config.operator["k_theta"] == sweep.DEFAULT_OPERATOR_RANGES["k_theta"]  # the others keep their ranges
    with pytest.raises(SweepConfigError, match="cannot place"):
        make_episode(SweepConfig(arena=2.0, spacing_margin=0.9, robots=2, min_goal_distance=0.0), 0)


def test_patience_inf_is_a_fixed_operator_value(tmp_path):
    """The old operator model in a sweep: [operator] patience = inf, drawn as itself."""
    path = tmp_path / "c.toml"
    path.write_text("[operator]\npatience = inf\n")
    config = load_config(path)
    assert all(op["patience"] == math.inf for op in make_episode(config, 0).operators)
    path.write_text("[operator]\npatience = [2.0, inf]\n")
    with pytest.raises(SweepConfigError, match=r"inf only alone, as a fixed value"):
        load_config(path)


# --------------------------------------------------------------------------
# Config
# --------------------------------------------------------------------------

def test_config_from_toml_and_flags(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text('episodes = 5\nrobots = 3\narena = 9\nmethods = ["lvca", "none"]\ntau = "inf"\n'
                    '[operator]\nreaction_delay = [0.2, 0.25]\nb_h = 12.0\n', encoding="utf-8")
    c = load_config(path, robots=2, methods=None, t_end=None)
    assert (c.episodes, c.robots, c.arena, c.methods, c.tau) == (5, 2, 9.0, ("lvca", "none"), math.inf)
    assert c.operator["reaction_delay"] == (0.2, 0.25) and c.operator["b_h"] == (12.0, 12.0)
    assert c.to_dict()["tau"] == "inf" and isinstance(c.to_dict()["arena"], float)
    assert load_config(None, methods="orca, lvca").methods == ("orca", "lvca")


def test_config_problems_are_all_reported(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('episode = 5\nrobots = 0\nmethods = ["lvca", "rvo"]\n[operator]\nveer = [0, 1]\n'
                    'k_theta = [2.0, 1.0]\nnoise_v = [-1, 0.1]\n', encoding="utf-8")
    with pytest.raises(SweepConfigError) as info:
        load_config(path)
    text = str(info.value)
    for needle in ("episode = 5: unknown key; did you mean 'episodes'", "robots = 0", "methods = 'rvo'",
                   "operator.veer", "did you mean 'veer_max'", "operator.k_theta = [2.0, 1.0]: low is above high",
                   "operator.noise_v = -1"):
        assert needle in text, needle
    assert all(p.file == str(path) for p in info.value.problems)
    with pytest.raises(SweepConfigError, match="whole number of steps"):
        load_config(None, t_end=10.005)
    with pytest.raises(SweepConfigError, match="footprints could overlap"):
        load_config(None, footprint_radius=0.6)


# --------------------------------------------------------------------------
# One task
# --------------------------------------------------------------------------

def test_scenario_is_the_same_episode_for_every_method(tmp_path):
    from models import build

    config = SweepConfig(**SMALL)
    e = make_episode(config, 1)
    fmu = build.fmu_path("Unicycle", 2)
    texts = {m: scenario_toml(config, e, m, fmu) for m in config.methods}
    # the files differ only in the method (and the name and comment that mention it)
    rest = {m: [line for line in t.splitlines() if not line.startswith(("#", "name = \"sweep_", "method = "))]
            for m, t in texts.items()}
    assert rest["lvca"] == rest["orca"] == rest["none"]
    assert all(f'method = "{m}"' in t.splitlines() for m, t in texts.items())
    for m, text in texts.items():
        path = tmp_path / f"{m}.toml"
        path.write_text(text, encoding="utf-8")
        s = load_scenario(path)
        assert s.filter.method == m and s.t_end == config.t_end and s.h == config.h
        for r, start, goal, theta, op in zip(s.robots, e.starts, e.goals, e.headings, e.operators):
            assert (r.plant.parameters["x0"], r.plant.parameters["y0"], r.plant.parameters["theta0"]) == (*start, theta)
            assert r.goal == goal and r.safety_radius == config.safety_radius and r.v_max == config.v_max
            assert {k: r.operator[k] for k in op} == op and r.operator["type"] == "human"


def head_on() -> Episode:
    """Two robots 6 m apart driving straight at each other."""
    return Episode(0, ((-3.0, 0.0), (3.0, 0.0)), ((3.0, 0.0), (-3.0, 0.0)), (0.0, math.pi),
                   (dict(HUMAN, seed=1), dict(HUMAN, seed=2)))


def test_head_on_collides_without_avoidance_and_not_with_lvca():
    config = SweepConfig(robots=2, t_end=15.0)
    none, lvca = run_task(config, head_on(), "none"), run_task(config, head_on(), "lvca")
    assert none["error"] is None and lvca["error"] is None
    assert none["collided"] and none["overlap_events"] >= 1 and none["max_depth"] > 0.3
    assert none["min_separation"] < 0
    assert not lvca["collided"] and lvca["overlap_events"] == 0 and lvca["max_depth"] == 0.0
    assert lvca["min_separation"] > 0
    assert lvca["transparency"]["omega_max"] == 0.0  # LVCA never touches omega
    assert none["completion_rate"] == 1.0 and none["mean_completion_time"] == pytest.approx(
        sum(none["completion_times"]) / 2)
    assert none["params"] == lvca["params"] == head_on().to_dict()
    assert all(d <= 0.2 for d in none["final_distances"])  # both drove through: the goals are reached
    json.dumps(none, allow_nan=False)


def test_a_failing_run_is_a_record_with_its_error():
    bad = Episode(0, ((-3.0, 0.0), (3.0, 0.0)), ((3.0, 0.0), (-3.0, 0.0)), (0.0, math.pi),
                  (dict(HUMAN, seed=1, k_h=-1.0), dict(HUMAN, seed=2)))
    r = run_task(SweepConfig(robots=2, t_end=10.0), bad, "lvca")
    assert r["error"].startswith("ScenarioError") and "k_h" in r["error"]
    assert r["collided"] is None and r["episode"] == 0 and r["method"] == "lvca"


# --------------------------------------------------------------------------
# Sweeps on a cluster, resume, refusal
# --------------------------------------------------------------------------

def test_small_sweep_writes_a_header_and_one_record_per_task(tmp_path, client):
    config = SweepConfig(episodes=2, **SMALL)
    path = tmp_path / "results.jsonl"
    seen = []
    out = run_sweep(config, path, client=client, progress=lambda done, failed: seen.append(done))
    assert (out.total, out.ran, out.skipped, out.failed, out.interrupted) == (6, 6, 0, [], False)
    rows = [json.loads(line) for line in lines(path)]
    assert rows[0]["type"] == "header" and rows[0]["config"] == config.to_dict()
    records = rows[1:]
    assert keys(records) == [(i, m) for i in range(2) for m in sorted(config.methods)]
    assert all(r["error"] is None and r["completed"] for r in records)
    for i in range(2):
        params = [r["params"] for r in records if r["episode"] == i]
        assert params == [make_episode(config, i).to_dict()] * 3  # the same episode for every method
    assert seen == list(range(7))
    assert keys(out.records) == keys(records)


def test_resume_runs_only_the_missing_tasks(tmp_path, client):
    path = tmp_path / "results.jsonl"
    run_sweep(SweepConfig(episodes=1, **SMALL), path, client=client)
    before = lines(path)
    assert len(before) == 4
    out = run_sweep(SweepConfig(episodes=3, **SMALL), path, client=client)
    assert (out.ran, out.skipped, len(out.records)) == (6, 3, 9)
    after = lines(path)
    assert after[:4] == before  # what was there is untouched
    assert keys(json.loads(line) for line in after[4:]) == [(i, m) for i in (1, 2) for m in ("lvca", "none", "orca")]
    # nothing left: no cluster is contacted (this address would fail)
    again = run_sweep(SweepConfig(episodes=3, **SMALL), path, scheduler="tcp://127.0.0.1:9")
    assert (again.ran, again.skipped) == (0, 9) and lines(path) == after


def test_resume_after_a_torn_last_line(tmp_path, client, capsys):
    config = SweepConfig(episodes=1, methods=("lvca", "none"), **SMALL)
    path = tmp_path / "results.jsonl"
    run_sweep(config, path, client=client)
    full = lines(path)
    # a sweep killed while writing its last record: half a line, no newline
    path.write_text("\n".join(full[:2]) + "\n" + full[2][: len(full[2]) // 2], encoding="utf-8")
    out = run_sweep(config, path, client=client)
    assert out.ran == 1 and out.skipped == 1
    now = lines(path)
    assert now[:2] == full[:2] and len(now) == 3
    assert keys(json.loads(line) for line in now[1:]) == [(0, "lvca"), (0, "none")]
    assert "torn last line" in capsys.readouterr().err


def test_interrupt_keeps_what_was_written(tmp_path, client):
    config = SweepConfig(episodes=2, **SMALL)
    path = tmp_path / "results.jsonl"

    def ctrl_c_after_two(done, failed):
        if done == 2:
            raise KeyboardInterrupt

    out = run_sweep(config, path, client=client, progress=ctrl_c_after_two)
    assert out.interrupted and out.ran == 2
    assert len(lines(path)) == 3
    assert all(json.loads(line) for line in lines(path))
    rest = run_sweep(config, path, client=client)
    assert (rest.ran, rest.skipped, rest.interrupted) == (4, 2, False)
    assert len(lines(path)) == 7


def test_a_failed_task_is_not_written_and_a_rerun_retries_it(tmp_path, client, monkeypatch):
    config = SweepConfig(episodes=2, methods=("none",), **SMALL)
    path = tmp_path / "results.jsonl"
    real = sweep.make_episode
    # an episode the worker cannot even read: run_task raises, as when a worker dies
    monkeypatch.setattr(sweep.cluster, "make_episode",
                        lambda c, i: Episode(i, None, None, None, None) if i else real(c, i))
    out = run_sweep(config, path, client=client)
    assert out.ran == 1 and [(i, m) for i, m, _ in out.failed] == [(1, "none")]
    assert "TypeError" in out.failed[0][2] and len(lines(path)) == 2
    monkeypatch.setattr(sweep.cluster, "make_episode", real)
    again = run_sweep(config, path, client=client)
    assert (again.ran, again.skipped, again.failed) == (1, 1, [])
    assert keys(json.loads(line) for line in lines(path)[1:]) == [(0, "none"), (1, "none")]


def test_a_different_config_is_refused(tmp_path, client):
    path = tmp_path / "results.jsonl"
    run_sweep(SweepConfig(episodes=1, methods=("none",), **SMALL), path, client=client)
    before = path.read_bytes()
    other = SweepConfig(episodes=1, methods=("none",), **dict(SMALL, robots=3, t_end=12.0))
    with pytest.raises(ResultsMismatch) as info:
        run_sweep(other, path, client=client)
    text = str(info.value)
    assert str(path) in text and "robots: file has 2, this sweep has 3" in text
    assert "t_end: file has 10.0, this sweep has 12.0" in text and "seed" not in text
    assert path.read_bytes() == before
    # more episodes and other methods are an extension, not a difference
    assert sweep.config_differences(SweepConfig(**SMALL).to_dict(),
                                    SweepConfig(episodes=9, methods=("orca",), **SMALL).to_dict()) == []


def test_a_file_that_is_not_a_results_file_is_refused(tmp_path):
    path = tmp_path / "other.jsonl"
    path.write_text('{"hello": 1}\n', encoding="utf-8")
    with pytest.raises(ResultsMismatch, match="not a lvca-sweep/1 header"):
        run_sweep(SweepConfig(**SMALL), path)
    path.write_text("not json\n", encoding="utf-8")
    with pytest.raises(ResultsMismatch, match="other.jsonl:1: not a JSON line"):
        sweep.read_results(path)


def test_a_second_sweep_on_the_same_file_is_refused(tmp_path):
    path = tmp_path / "results.jsonl"
    with sweep.ResultsFile(path, SweepConfig(**SMALL)):
        with pytest.raises(sweep.ResultsLocked, match="another lvca sweep"):
            sweep.ResultsFile(path, SweepConfig(**SMALL))


# --------------------------------------------------------------------------
# Aggregation
# --------------------------------------------------------------------------

@pytest.mark.parametrize("k, n, low, high", [
    # by hand: centre = (p + z²/2n)/(1 + z²/n), half = z/(1 + z²/n)·√(p(1-p)/n + z²/4n²), z = 1.96
    (0, 10, 0.0, 0.27753),      # upper = (z²/n)/(1 + z²/n) = 0.38415/1.38415
    (5, 10, 0.23659, 0.76341),  # centre 0.5, half = 1.41599·√(0.025 + 0.0096038)
    (1, 20, 0.00888, 0.23613),  # centre 0.122506, half 0.113625
    (10, 10, 0.72247, 1.0),
])
def test_wilson_interval_against_hand_computed_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=5e-5) and hi == pytest.approx(high, abs=5e-5)


def test_wilson_interval_of_nothing():
    assert all(math.isnan(x) for x in wilson_interval(0, 0))


def record(episode, method, collided, separation=0.3, times=(10.0, 20.0), omega=(0.0, 0.0), error=None):
    return {"type": "record", "episode": episode, "method": method, "collided": collided,
            "overlap_events": None if collided is None else int(collided), "max_depth": 0.1 if collided else 0.0, "min_separation": separation,
            "transparency": {"omega_rms": omega[0], "omega_max": omega[1], "v_rms": 0.05, "v_max": 0.2},
            "force": {"mean_abs": 1.0, "peak_abs": 5.0}, "completion_times": list(times), "error": error}


def test_aggregate_counts_collisions_per_method():
    records = [
        record(0, "none", True, -0.2), record(1, "none", True, -0.4), record(2, "none", False, 0.1, (None, 15.0)),
        record(3, "none", True, -0.1), record(1, "none", False),  # a duplicate of episode 1: ignored
        record(4, "none", None, None, error="FMUError: boom"),
        record(0, "lvca", False, 0.35, omega=(0.0, 0.0)), record(1, "lvca", False, 0.25),
        record(0, "orca", False, 0.3, omega=(0.2, 1.5)), record(1, "orca", False, 0.2, omega=(0.4, 1.9)),
    ]
    rows = aggregate(records)
    assert [r["method"] for r in rows] == ["lvca", "orca", "none"]
    none = rows[2]
    assert (none["episodes"], none["errors"], none["collisions"], none["overlap_events"]) == (4, 1, 3, 3)
    assert none["collision_rate"] == 0.75
    assert none["collision_ci"] == pytest.approx(list(wilson_interval(3, 4)))
    assert none["min_separation_worst"] == -0.4
    assert none["min_separation_mean"] == pytest.approx((-0.2 - 0.4 + 0.1 - 0.1) / 4)
    assert none["completion_rate"] == 7 / 8 and none["completion_time_mean"] == pytest.approx(105 / 7)
    lvca, orca = rows[0], rows[1]
    assert lvca["collisions"] == 0 and lvca["collision_ci"][0] == 0.0 and lvca["collision_ci"][1] > 0.5
    assert orca["omega_rms_mean"] == pytest.approx(0.3) and orca["omega_max_worst"] == 1.9
    assert lvca["force_mean"] == 1.0 and lvca["v_rms_mean"] == pytest.approx(0.05)
    table = format_table(rows)
    assert table.splitlines()[0].startswith("| method") and len(table.splitlines()) == 5
    assert "75.0% [" in table and "| none " in table


def test_aggregate_of_only_errors_shows_dashes():
    rows = aggregate([record(0, "lvca", None, None, error="FMUError: boom")])
    assert rows[0]["episodes"] == 0 and rows[0]["errors"] == 1 and rows[0]["collision_rate"] is None
    assert "–" in format_table(rows)


# --------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------

def parse(argv):
    from orchestrator.cli import sweep as cli_sweep

    parser = argparse.ArgumentParser(prog="lvca")
    cli_sweep.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["sweep", *argv])


def test_cli_on_the_embedded_local_cluster(tmp_path, capsys):
    path = tmp_path / "r.jsonl"
    args = parse(["--episodes", "1", "--robots", "2", "--t-end", "10", "--methods", "lvca,none",
                  "--results", str(path), "--workers", "1"])
    assert args.func(args) == 0
    out, err = capsys.readouterr()
    assert "| lvca " in out and "| none " in out and "orca" not in out
    assert "2 of 2 tasks" in err and "local cluster of 1 worker" in err
    assert len(lines(path)) == 3


def test_cli_on_an_existing_scheduler_and_its_refusals(tmp_path, capsys, client):
    path = tmp_path / "r.jsonl"
    address = client.scheduler.address
    common = ["--robots", "2", "--t-end", "10", "--methods", "orca", "--results", str(path), "--quiet"]
    args = parse(["--episodes", "1", "--scheduler", address, *common])
    assert args.func(args) == 0
    assert f"the cluster at {address}" in capsys.readouterr().err
    args = parse(["--episodes", "1", "--seed", "3", *common])
    assert args.func(args) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "seed: file has 0, this sweep has 3" in err
    args = parse(["--episodes", "-1", *common])
    assert args.func(args) == 2 and "episodes = -1" in capsys.readouterr().err
    assert len(lines(path)) == 2


def test_cli_main_sweep_when_wired(tmp_path, capsys):
    from orchestrator import cli

    choices = next((a.choices for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction)), {})
    assert "sweep" in choices
    path = tmp_path / "r.jsonl"
    path.write_text("not json\n", encoding="utf-8")  # refused before any cluster starts
    assert cli.main(["sweep", "--results", str(path)]) == 2
    assert "not a JSON line" in capsys.readouterr().err


# --------------------------------------------------------------------------
# Damaged results files, unreachable schedulers, crashing FMUs
# --------------------------------------------------------------------------

PROJECT = Path(__file__).resolve().parent.parent


def lvca_sweep(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", "sweep", *map(str, args)], cwd=PROJECT,
                          capture_output=True, text=True, timeout=timeout)


def test_corrupt_lines_and_incomplete_records_are_moved_aside(tmp_path, client, capsys):
    config = SweepConfig(episodes=2, methods=("none",), **SMALL)
    path = tmp_path / "results.jsonl"
    run_sweep(config, path, client=client)
    head, *rows = lines(path)
    first, second = sorted(rows, key=lambda line: json.loads(line)["episode"])  # they come in any order
    incomplete = json.dumps({"type": "record", "episode": 1, "method": "none"})  # lacks its figures
    corrupt = second[: len(second) // 2] + "}"  # complete line, broken JSON
    path.write_text("\n".join([head, first, corrupt, incomplete]) + "\n", encoding="utf-8")
    assert keys(sweep.read_results(path)[1]) == [(0, "none")]  # reading never blocks on them
    out = run_sweep(config, path, client=client)
    assert (out.ran, out.skipped) == (1, 1)  # episode 1 runs again
    err = capsys.readouterr().err
    assert f"{path}:3: not a JSON line" in err and f"{path}:4: a record without the key(s) ['collided'," in err
    assert err.count(f"moved to {path}.rejected") == 2 and "warning" in err
    assert lines(Path(f"{path}.rejected")) == [corrupt, incomplete]
    now = lines(path)
    assert now[:2] == [head, first] and len(now) == 3 and json.loads(now[2])["episode"] == 1
    assert sweep.record_problem(json.loads(first)) is None


@pytest.mark.parametrize("row, why", [
    ({"type": "note"}, "not a record"),
    ({"type": "record", **{k: None for k in sweep.RECORD_KEYS}, "episode": -1, "method": "x"}, "not an integer"),
    ({"type": "record", **{k: None for k in sweep.RECORD_KEYS}, "episode": 0, "method": "x"}, "wrong type"),
    ([1, 2], "not a record"),
])
def test_record_problems(row, why):
    assert why in sweep.record_problem(row)


def test_an_unreachable_scheduler_fails_fast_and_leaves_no_file(tmp_path):
    path = tmp_path / "new" / "results.jsonl"
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    result = lvca_sweep("--episodes", "1", "--robots", "2", "--t-end", "2", "--results", path,
                        "--scheduler", f"tcp://127.0.0.1:{port}", "--quiet")
    assert result.returncode == 1, result.stderr
    # the refused TCP connection, not Dask's own retries until a timeout ("within 3 s")
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in result.stderr
    assert "Traceback" not in result.stderr
    assert not path.exists() and not path.parent.exists()  # no header-only file, no empty folder


def test_a_silent_scheduler_times_out_within_5_s():
    """A port that accepts connections but never speaks Dask: the timeout the test sets (0.5 s, the
    least connect waits for an answer), not the command line's 3 s."""
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        address = "tcp://127.0.0.1:%d" % server.getsockname()[1]
        start = time.monotonic()
        with pytest.raises(sweep.SchedulerError,
                           match=f"cannot connect to the Dask scheduler at {address} within 0.5 s"):
            sweep.connect(address, timeout=0.5)
        assert time.monotonic() - start < 5.0


@pytest.mark.parametrize("address, why", [
    ("not an address", "missing port number"),
    ("tcp://127.0.0.1:abc", "invalid literal"),
    ("http://127.0.0.1:8786", "unknown address scheme 'http'"),
    ("127.0.0.1:99999", "port 99999 is not in 1-65535"),
])
def test_a_malformed_scheduler_address_gets_a_message(tmp_path, address, why):
    """Refused at once, before any connection: in process, but for one address as a process of its own."""
    path = tmp_path / "results.jsonl"
    run = lvca_sweep if address == "not an address" else lambda *a, timeout: lvca_main("sweep", *a)
    result = run("--episodes", "1", "--results", path, "--scheduler", address, "--quiet", timeout=60)
    assert result.returncode == 2
    assert f"--scheduler {address!r} is not a Dask scheduler address ({why}" in result.stderr
    assert "Traceback" not in result.stderr and not path.exists()


def test_plant_fmu_and_parameters_keys(tmp_path, fault_fmu):
    config_file = tmp_path / "sweep.toml"
    config_file.write_text(f'fmu = "{fault_fmu}"\nrobots = 2\n[parameters]\nT_v = 0.2\nerror_at = 5\n',
                           encoding="utf-8")
    config = load_config(config_file)
    assert config.fmu == str(fault_fmu) and config.parameters == {"T_v": 0.2, "error_at": 5.0}
    assert config.to_dict()["fmu"] == str(fault_fmu)
    # unset, the keys stay out of the header, so that older results files still resume
    assert "fmu" not in SweepConfig().to_dict() and "parameters" not in SweepConfig().to_dict()
    text = scenario_toml(config, make_episode(config, 0), "lvca", config.fmu)
    scenario = load_scenario_text(tmp_path, text)
    assert all(r.plant.parameters["T_v"] == 0.2 and r.plant.parameters["error_at"] == 5.0 for r in scenario.robots)
    assert all(str(r.plant.fmu) == str(fault_fmu) for r in scenario.robots)
    # relative to the config file
    (tmp_path / "plant.fmu").write_bytes(fault_fmu.read_bytes())
    config_file.write_text('fmu = "plant.fmu"\n', encoding="utf-8")
    assert load_config(config_file).fmu == str(tmp_path / "plant.fmu")
    config_file.write_text('fmu = "missing.fmu"\n[parameters]\nx0 = 1.0\nm = "heavy"\n', encoding="utf-8")
    with pytest.raises(SweepConfigError) as info:
        load_config(config_file)
    text = str(info.value)
    assert "fmu = " in text and "must be the path of an existing FMU file" in text
    assert "parameters.x0 = 1.0: is set by each episode" in text and "parameters.m = 'heavy': must be a finite number" in text


def load_scenario_text(folder: Path, text: str):
    path = folder / "episode.toml"
    path.write_text(text, encoding="utf-8")
    return load_scenario(path)


def test_a_crashing_fmu_fails_only_its_episodes(tmp_path, fault_fmu):
    """The fault FMU segfaults at 0.5 s in the robots that start at x0 > 0: those episodes'
    run processes die, they are recorded as failed with the signal and the time, and the
    rest run to the end; the sweep ends without a Dask traceback (the heartbeat one included)."""
    config_file = tmp_path / "sweep.toml"
    config_file.write_text(f'episodes = 4\nrobots = 2\narena = 6.0\nt_end = 1.0\nseed = 2\nmethods = ["none"]\n'
                           f'fmu = "{fault_fmu}"\n[parameters]\nsegfault_at = 0.5\narm_x0_above = 0.0\n',
                           encoding="utf-8")
    config = load_config(config_file)
    crashing = {i for i in range(4) if any(x > 0 for x, _ in make_episode(config, i).starts)}
    assert crashing and crashing != set(range(4))  # the seed gives both kinds
    path = tmp_path / "results.jsonl"
    result = lvca_sweep("--config", config_file, "--results", path, "--quiet", "--workers", "2", timeout=180)
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr and "heartbeat" not in result.stderr, result.stderr
    head, records = sweep.read_results(path)
    assert keys(records) == [(i, "none") for i in range(4)]
    for r in records:
        if r["episode"] in crashing:
            assert r["error"].startswith("FMUError: the run's process was killed by SIGSEGV at about t = 0.5 s; "
                                         f"most likely a plant FMU crashed ('{fault_fmu}')"), r["error"]
            assert r["status"] == "error" and r["hung"] is None
            assert r["collided"] is None and r["params"] == make_episode(config, r["episode"]).to_dict()
            assert f"episode {r['episode']} / none: the run failed (recorded" in result.stderr
        else:
            assert r["error"] is None and r["completed"], r["error"]
    assert f"{len(crashing)} |" in result.stdout.splitlines()[-1].replace("  ", " ")  # the errors column


def test_a_ctrl_c_between_a_records_fsync_and_its_count_keeps_it_in_the_tables(tmp_path, monkeypatch):
    """The tables are the file's: a Ctrl-C that lands after a record reached the disk but before
    the sweep counted it (inside its fsync) still leaves results.md with that record."""
    import os

    from orchestrator.sweep import cluster
    from orchestrator.sweep.episodes import make_episode
    from orchestrator.sweep.tasks import run_task

    config = SweepConfig(episodes=2, robots=2, t_end=2.0, seed=5).validated()
    record = run_task(config, make_episode(config, 0), "lvca")
    fsync = os.fsync

    def dispatch(config, todo, out, outcome, *args):
        out.append(record)  # the header line
        calls = []

        def interrupted_fsync(fd):
            fsync(fd)
            calls.append(fd)
            raise KeyboardInterrupt

        monkeypatch.setattr(os, "fsync", interrupted_fsync)
        try:
            out.append({**record, "episode": 1})
        finally:
            monkeypatch.setattr(os, "fsync", fsync)

    monkeypatch.setattr(cluster, "_dispatch", dispatch)
    path = tmp_path / "results.jsonl"
    with pytest.raises(KeyboardInterrupt):
        cluster.run_sweep(config, path)
    _, on_disk = sweep.read_results(path)
    assert sorted(r["episode"] for r in on_disk) == [0, 1]
    assert "2 of " in path.with_suffix(".md").read_text(encoding="utf-8")  # both records, not 1
    assert path.with_suffix(".csv").read_text(encoding="utf-8").splitlines()[1].startswith("lvca,2,")
