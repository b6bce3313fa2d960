"""Stall detection (orchestrator/stall.py): a robot commanded but held still.

A scripted head-on scene: 'mover' drives at a robot parked in its way and
LVCA holds it at the safety distance; 'free' drives off into empty space.
The stall's start is checked against a brute-force reading of the definition
on the rows, the streaming tracker against the same brute force on random
blocked patterns cut into random blocks, and the report line through the CLI.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.run import simulate
from orchestrator import load_scenario
from orchestrator.stall import RELEASE_TIME, V_BLOCKED, V_COMMANDED, StallTracker, nearest_ahead
from orchestrator.summary import summarize
from orchestrator.units import COLUMN, SIGNALS

H = 0.01


def _robot(name, x0, y0, theta0, v_ref, goal=None):
    goal = "" if goal is None else f"goal = {list(goal)}\n"
    return (f'[[robots]]\nname = "{name}"\nfmu = "{{fmus}}/2.0/Unicycle.fmu"\n{goal}'
            f"[robots.parameters]\nx0 = {x0}\ny0 = {y0}\ntheta0 = {theta0}\n"
            f'[robots.operator]\ntype = "scripted"\nv_ref = {v_ref}\nomega_ref = 0.0\n')


SCENE = f"""name = "stall_head_on"
h = {H}
t_end = 9.0
start_delay = 0.5
[filter]
tau = 1.0
k_v = 25.0
""" + "".join([
    _robot("mover", -2.0, 0.0, 0.0, 0.4, goal=(3.0, 0.0)),
    _robot("parked", 0.0, 0.0, math.pi, 0.0),
    _robot("free", 0.0, 2.5, math.pi / 2, 0.3, goal=(0.0, 4.5)),
])


def brute_stretches(t, v_ref, v_new):
    """Every stretch (start, duration) of one robot by the definition, row by row."""
    out, start, released = [], None, None
    for k in range(len(t)):
        blocked = abs(v_ref[k]) > V_COMMANDED and abs(v_new[k]) < V_BLOCKED
        if blocked:
            if start is not None and released is not None and t[k] - released > RELEASE_TIME:
                out.append((start, released - start))
                start = None
            if start is None:
                start = t[k]
            released = None
        elif start is not None and released is None:
            released = t[k]
    if start is not None:
        out.append((start, (t[-1] if released is None else released) - start))
    return out


def brute_longest(t, v_ref, v_new, stall_time):
    best = None
    for s, d in brute_stretches(t, v_ref, v_new):
        if d > stall_time and (best is None or d > best[1]):
            best = (s, d)
    return best


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    path = tmp_path_factory.mktemp("stall") / "stall.toml"
    path.write_text(SCENE)
    scenario = load_scenario(path)
    result = simulate(scenario)
    assert result.error is None
    return path, scenario, result, summarize(result, scenario)


def test_the_robot_held_in_front_of_a_parked_one_stalls_behind_it(scene):
    _, scenario, result, s = scene
    mover = s["robots"]["mover"]
    assert mover["stalled"] and s["stalled_robots"] == ["mover"]
    i = scenario.robot_names.index("mover")
    ref = brute_longest(result.times, result.signal("v_ref")[:, i], result.signal("v_new")[:, i], 2.0)
    assert ref is not None
    assert abs(mover["stall"]["start"] - ref[0]) <= H * 1.0001
    assert abs(mover["stall"]["duration"] - ref[1]) <= H * 1.0001
    # it is held until the end of the run, and the parked robot is the one in its way
    assert mover["stall"]["start"] + mover["stall"]["duration"] == pytest.approx(scenario.t_end)
    assert mover["stall"]["binding"] == "parked"
    k = round(mover["stall"]["start"] / H)
    p = result.signals[k, :, :2]
    assert mover["stall"]["distance"] == pytest.approx(math.dist(p[0], p[1]), abs=1e-12)
    # held at the safety distance 2 * 0.5 m (LVCA stops it a little short of it, at most)
    assert 0.9 < mover["stall"]["distance"] < 1.1


def test_free_and_parked_robots_are_not_stalled(scene):
    s = scene[3]
    for name in ("free", "parked"):  # the parked robot is never commanded
        assert s["robots"][name]["stalled"] is False and s["robots"][name]["stall"] is None
    assert s["robots"]["free"]["completion_time"] is not None
    assert s["stall_time"] == 2.0


def test_stall_time_comes_from_the_scenario(scene):
    path, scenario, result, _ = scene
    long = load_scenario(path, stall_time=math.inf)
    assert summarize(result, long)["stalled_robots"] == []
    s = summarize(result, load_scenario(path, stall_time=8.0))  # the mover is held for less than 8 s
    assert s["stalled_robots"] == [] and s["robots"]["mover"]["stall"] is None


def test_report_and_summarize_through_the_cli(scene, tmp_path):
    path = scene[0]
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", str(path), "--out", str(out), "--quiet"]
    run = subprocess.run(cmd, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    s = json.loads((out / "summary.json").read_text())
    st_ = s["robots"]["mover"]["stall"]
    line = f"  mover: final distance to goal {s['robots']['mover']['final_distance_to_goal']:.3f} m, " \
           f"stalled at {st_['start']:.2f} s behind parked (for {st_['duration']:.1f} s)"
    assert line in run.stdout.splitlines()
    assert "reached at never" not in run.stdout and "not reached by" not in run.stdout  # the stall says why
    assert "stalled (commanded but held still for more than 2 s): mover" in run.stdout
    assert st_ == scene[3]["robots"]["mover"]["stall"]  # streamed block by block: the same as in one block
    again = subprocess.run([sys.executable, "-m", "orchestrator.cli", "summarize", str(out)],
                           capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert line in again.stdout.splitlines()


def _stub(n, method="none", stall_time=2.0):
    robots = [SimpleNamespace(safety_radius=0.5, v_max=0.5, footprint_radius=0.3) for _ in range(n)]
    return SimpleNamespace(robots=robots, filter=SimpleNamespace(method=method, tau=5.0), stall_time=stall_time)


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_streamed_stretches_equal_the_brute_force(data):
    """Random blocked/free patterns, fed in random blocks: the longest stall of each robot
    is the brute force's, also across block boundaries and releases shorter than RELEASE_TIME."""
    n, m, h = 3, 400, 0.05
    stall_time = data.draw(st.sampled_from([0.0, 0.3, 1.0, 2.0]))
    # runs of blocked (True) and free rows of random lengths, so stretches and releases vary
    pattern = np.zeros((m, n), dtype=bool)
    for j in range(n):
        k, state = 0, data.draw(st.booleans())
        while k < m:
            length = data.draw(st.integers(1, 60))
            pattern[k:k + length, j] = state
            k, state = k + length, not state
    rows = np.zeros((m, n, len(SIGNALS)))
    rows[:, :, COLUMN["x"]] = np.arange(n) * 2.0
    rows[:, :, COLUMN["v_ref"]] = 0.3
    rows[:, :, COLUMN["v_new"]] = np.where(pattern, 0.0, 0.3)
    times = np.arange(m) * h
    tracker = StallTracker(_stub(n, stall_time=stall_time))
    cuts = sorted(set(data.draw(st.lists(st.integers(1, m - 1), max_size=8))))
    for lo, hi in zip([0, *cuts], [*cuts, m]):
        tracker.update(times[lo:hi], rows[lo:hi])
    got = tracker.longest()
    for j in range(n):
        ref = brute_longest(times, rows[:, j, COLUMN["v_ref"]], rows[:, j, COLUMN["v_new"]], stall_time)
        if ref is None:
            assert got[j] is None
        else:
            assert got[j] is not None
            assert got[j][:2] == pytest.approx(ref, abs=1e-9)
            # the robots sit on a line along +x, all heading +x: the next one is ahead
            assert got[j][2] == (j + 1 if j + 1 < n else None)


def test_nearest_ahead_follows_the_commanded_direction():
    pos = np.array([[0.0, 0.0], [-0.8, 0.0], [2.0, 0.5], [3.0, 0.0]])
    theta = np.zeros(4)
    assert nearest_ahead(pos, theta, np.array([0.3, 0, 0, 0]), 0) == 2  # robot 1 is closer, but behind
    assert nearest_ahead(pos, theta, np.array([-0.3, 0, 0, 0]), 0) == 1  # reversing: behind is ahead
    assert nearest_ahead(pos, theta, np.array([0, 0, 0, 0.3]), 3) is None
