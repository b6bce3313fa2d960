"""The master with the real plant FMUs: the paper's four-robot test end to end."""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from models import build
from orchestrator.cli import DEFAULT_SCENARIO, main
from orchestrator.errors import ScenarioError, SourceError
from orchestrator.output import read_signals
from orchestrator.run import run_to_folder, simulate
from orchestrator import load_scenario

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module", autouse=True)
def fmus():
    build.ensure_built(quiet=True)


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """The paper scenario, run once through the command line."""
    out = tmp_path_factory.mktemp("paper")
    assert main(["run", str(DEFAULT_SCENARIO), "--out", str(out), "--quiet"]) == 0
    return out, read_signals(out / "signals.csv"), json.loads((out / "summary.json").read_text())


def paper_variant_text() -> str:
    """The paper scenario with LVCA's paper variant: the paper's design rules and closed forms are
    the paper filter's; the safe variant's hold may reverse or raise a command (docs/method.md)."""
    text = DEFAULT_SCENARIO.read_text()
    assert text.count('variant = "safe"') == 1
    return text.replace('variant = "safe"', 'variant = "paper"')


@pytest.fixture(scope="module")
def paper_variant(tmp_path_factory):
    """The paper scenario under the paper variant, run once through the command line."""
    out = tmp_path_factory.mktemp("paper_variant")
    path = out / "scenario.in.toml"
    path.write_text(paper_variant_text())
    assert main(["run", str(path), "--out", str(out / "run"), "--quiet"]) == 0
    return read_signals(out / "run" / "signals.csv"), json.loads((out / "run" / "summary.json").read_text())


NAMES = ["robot1", "robot2", "robot3", "robot4"]
GOALS = {"robot1": (-3.5, -3.5), "robot2": (3.5, -3.5), "robot3": (3.5, 3.5), "robot4": (-3.5, 3.5)}


def test_output_grid_is_exact(paper):
    _, sig, _ = paper
    # written with %.17g, so the grid survives the CSV exactly
    assert np.array_equal(sig["time"], np.arange(4001) * 0.01)


def test_every_robot_reaches_its_goal(paper):
    _, sig, summary = paper
    for name in NAMES:
        gx, gy = GOALS[name]
        final = math.hypot(sig[f"{name}.x"][-1] - gx, sig[f"{name}.y"][-1] - gy)
        assert final < 0.2, (name, final)
        assert summary["robots"][name]["completion_time"] is not None


def test_no_footprint_overlap(paper):
    _, sig, summary = paper
    d_min = np.inf
    for i, a in enumerate(NAMES):
        for b in NAMES[i + 1:]:
            d = np.hypot(sig[f"{a}.x"] - sig[f"{b}.x"], sig[f"{a}.y"] - sig[f"{b}.y"])
            d_min = min(d_min, d.min())
    assert d_min > 0.6
    assert summary["footprint_overlaps"]["count"] == 0
    assert summary["min_distance"] == pytest.approx(d_min, abs=1e-12)
    # the robots did come close: the filter had something to do
    assert d_min < 1.5


def test_design_rules_hold_at_every_step(paper_variant):
    # the paper's design rules (|v_new| <= |v_ref|, same sign): the paper variant's
    sig, summary = paper_variant
    cut_somewhere = False
    for name in NAMES:
        v_ref, v_new = sig[f"{name}.v_ref"], sig[f"{name}.v_new"]
        assert np.all(np.abs(v_new) <= np.abs(v_ref))
        assert np.all((np.sign(v_new) == np.sign(v_ref)) | (v_new == 0))
        assert np.array_equal(sig[f"{name}.omega_new"], sig[f"{name}.omega_ref"])
        np.testing.assert_allclose(sig[f"{name}.force"], -25.0 * (v_ref - v_new), rtol=0, atol=1e-12)
        cut_somewhere |= bool(np.any(v_new < v_ref - 1e-3))
    assert cut_somewhere
    assert summary["max_abs_omega_new_minus_omega_ref"] == 0.0
    assert summary["max_abs_v_new_minus_abs_v_ref"] <= 0.0


def test_the_safe_variant_leaves_omega_and_keeps_the_force_law(paper):
    """What the safe variant keeps of the design rules: omega is never changed, the force is eq. 14."""
    _, sig, summary = paper
    for name in NAMES:
        v_ref, v_new = sig[f"{name}.v_ref"], sig[f"{name}.v_new"]
        assert np.array_equal(sig[f"{name}.omega_new"], sig[f"{name}.omega_ref"])
        np.testing.assert_allclose(sig[f"{name}.force"], -25.0 * (v_ref - v_new), rtol=0, atol=1e-12)
    assert summary["max_abs_omega_new_minus_omega_ref"] == 0.0


def test_commands_start_after_the_start_delay(paper):
    _, sig, _ = paper
    before = sig["time"] < 3.0 - 1e-9
    for name in NAMES:
        assert np.all(sig[f"{name}.v_ref"][before] == 0)
        assert np.any(sig[f"{name}.v_ref"][~before] != 0)


def test_run_folder_contents(paper):
    out, _, summary = paper
    for f in ("signals.csv", "summary.json", "scenario.toml", "replay.toml", "commands/robot1.csv"):
        assert (out / f).exists(), f
    assert (out / "scenario.toml").read_text() == DEFAULT_SCENARIO.read_text()
    assert summary["completed"] and summary["error"] is None
    assert summary["real_time_factor"] > 1
    assert len(summary["pairs"]) == 6


def test_two_runs_are_bit_identical_and_replay_reproduces_the_run(paper, tmp_path):
    out, _, _ = paper
    assert main(["run", str(DEFAULT_SCENARIO), "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert (tmp_path / "again" / "signals.csv").read_bytes() == (out / "signals.csv").read_bytes()
    # the recorded commands, replayed with zero-order hold, give the same run
    assert main(["run", str(out / "replay.toml"), "--out", str(tmp_path / "replay"), "--quiet"]) == 0
    assert (tmp_path / "replay" / "signals.csv").read_bytes() == (out / "signals.csv").read_bytes()


def test_force_feedback_reduces_the_gap(paper):
    """Paper Fig. 9: with feedback v_ref moves toward v_new; without it the gap stays large."""
    _, _, with_feedback = paper
    sc = load_scenario(DEFAULT_SCENARIO)
    sc.filter = replace(sc.filter, k_v=0.0)
    result = simulate(sc)
    assert result.error is None
    from orchestrator.summary import summarize

    without = summarize(result, sc)
    gap_25, gap_0 = with_feedback["mean_abs_v_ref_minus_v_new"], without["mean_abs_v_ref_minus_v_new"]
    assert gap_0 > 1.5 * gap_25, (gap_0, gap_25)
    assert without["footprint_overlaps"]["count"] == 0


def test_step_size_convergence():
    """h = 0.001 s and h = 0.01 s give the same trajectories: stated tolerance 0.1 m at
    every point of the 40 s run, 1 cm at the end and before the robots interact.

    The operators' noise lives on its own time grid, so it is the same at both h. (With
    the noise off, the four perfectly symmetric robots meet at a bifurcation and the
    side each one passes on depends on rounding: that is not a property of h.)
    """
    runs = {}
    for h in (0.01, 0.001):
        sc = load_scenario(DEFAULT_SCENARIO, h=h)
        # a property of the co-simulation's step: the paper variant, whose cut is continuous in the
        # state (the safe variant's hold switches on speed thresholds)
        sc.filter = replace(sc.filter, variant="paper")
        res = simulate(sc)
        assert res.error is None
        runs[h] = res.signals[:: round(0.01 / h)]
    a, b = runs[0.01], runs[0.001]
    assert a.shape == b.shape == (4001, 4, a.shape[2])
    err = np.abs(a[:, :, 0:2] - b[:, :, 0:2]).max(axis=(1, 2))
    assert err.max() < 0.1, err.max()
    assert err[-1] < 0.01, err[-1]
    assert err[: 1000].max() < 0.01  # first 10 s: the robots have not met yet


def test_nan_from_a_source_stops_the_run_and_keeps_the_rows(tmp_path):
    sc = load_scenario(DEFAULT_SCENARIO, t_end=8.0)
    inner = sc.robots[2].source

    class Broken:
        def reset(self, h):
            inner.reset(h)

        def step(self, k, t, *args):
            v, w = inner.step(k, t, *args)
            return (math.nan, w) if t >= 5.0 else (v, w)

    sc.robots[2].source = Broken()
    result = simulate(sc)
    assert isinstance(result.error, SourceError)
    assert "robot3" in str(result.error) and "t=5" in str(result.error)
    assert len(result.times) == 500
    streamed, summary = run_to_folder(sc, tmp_path)
    assert isinstance(streamed.error, SourceError) and streamed.rows == 500
    assert summary["error"]["type"] == "SourceError" and summary["status"] == "failed"
    assert len(read_signals(tmp_path / "signals.csv")["time"]) == 500
    assert json.loads((tmp_path / "summary.json").read_text())["completed"] is False


def test_fmu_failure_mid_run_exits_nonzero_with_partial_output(tmp_path):
    """A plant that diverges mid-run is stopped, named, and the rows before are written.

    A derivative filter far faster than the RK4 step (T_f = 1e-5 s, h_int = 1e-3 s)
    is stable while the robot stands still and blows up once it turns, after 3 s.
    """
    # a test of the run's FMU failure handling: the paper variant, so that no braking is
    # measured at start-up on the diverging plant
    text = paper_variant_text()
    assert "T_f = 0.01 " in text
    text = text.replace("T_f = 0.01 ", "T_f = 1e-5 ", 1)  # robot1 only
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(bad), "--out", str(tmp_path / "o"),
                           "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 1, proc.stderr
    assert "robot1" in proc.stderr and "doStep" in proc.stderr and "non-finite" in proc.stderr
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["error"]["type"] == "FMUError" and not summary["completed"]
    rows = read_signals(tmp_path / "o" / "signals.csv")["time"]
    assert 300 < len(rows) < 4001
    assert summary["error"]["time"] == rows[-1]


def test_ctrl_c_writes_partial_results(tmp_path):
    out = tmp_path / "o"
    # the scenario's own h, whose braking models other tests have measured already (at h = 1 ms the
    # start-up measurement alone takes 10 s); long enough to be still running when interrupted
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(DEFAULT_SCENARIO), "--out", str(out),
                             "--t-end", "60000"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    # wait for the first progress line, then interrupt as a user would
    line = proc.stderr.readline()
    while line and not line.startswith("t ="):
        line = proc.stderr.readline()
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Ctrl-C" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["error"]["type"] == "Interrupted"
    assert summary["rows_computed"] > 0 and summary["rows_written"] == summary["rows_computed"]


def test_invalid_scenario_lists_every_problem(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'h = -0.01\nt_end = "long"\n[filter]\ntau = -1\n'
        '[[robots]]\nname = "a"\nfmu = "missing.fmu"\nsafety_radius = 0.5\nv_mx = 1\n'
        '[robots.operator]\ntype = "human"\n'
    )
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    keys = {p.key for p in info.value.problems}
    assert {"h", "t_end", "filter.tau", "robots[0].v_mx", "robots[0].fmu"} <= keys
    msg = str(info.value)
    assert str(bad) in msg and "did you mean 'v_max'" in msg and "-0.01" in msg
    assert main(["run", str(bad), "--quiet"]) == 2


def test_missing_fmu_variable_is_reported(tmp_path):
    text = DEFAULT_SCENARIO.read_text()
    text = text.replace("[robots.operator]", '[robots.ports]\nv = "speed"\n[robots.operator]', 1)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    msg = str(info.value)
    assert "'speed'" in msg and "robot1" in msg and "Unicycle.fmu" in msg


def test_plots_are_written(paper):
    out, _, _ = paper
    assert main(["plot", str(out)]) == 0
    for f in ("fig9_velocities.png", "fig10_force.png", "fig11_trajectories.png"):
        assert (out / f).stat().st_size > 10_000


def test_batched_plant_calls_equal_one_by_one_and_fmi3_equals_fmi2(tmp_path):
    """The C loop over the plants makes the same FMI calls: results are identical, FMI 2 or 3."""
    from orchestrator import fastcall
    from orchestrator.fmu import FMUCache
    from orchestrator.master import Master
    from orchestrator.run import build_units

    assert fastcall.library() is not None  # CI has a C compiler: the fast path must be tested
    text = DEFAULT_SCENARIO.read_text()
    parts = text.split("[[robots]]")
    for i in (2, 4):  # robots 2 and 4 on the FMI 3.0 FMU: a mixed fleet
        parts[i] = parts[i].replace("{fmus}/2.0/", "{fmus}/3.0/")
        assert "{fmus}/3.0/" in parts[i]
    mixed = tmp_path / "mixed.toml"
    mixed.write_text("[[robots]]".join(parts))
    runs = {}
    for label, path, fast in (("fast", DEFAULT_SCENARIO, True), ("slow", DEFAULT_SCENARIO, False),
                              ("mixed", mixed, True)):
        sc = load_scenario(path, t_end=15.0)
        cache = FMUCache()
        units, bus = build_units(sc, cache, fast=fast)
        assert any(type(u).__name__ == "FMUFleet" for u in units) == fast
        runs[label] = Master(units, bus, sc.h).run(sc.n_steps)
        cache.close()
        assert runs[label].error is None
    assert np.array_equal(runs["fast"].signals, runs["slow"].signals)
    assert np.array_equal(runs["fast"].signals, runs["mixed"].signals)


def test_no_result_depends_on_the_order_of_the_robots(tmp_path):
    """The paper scenario with its robots listed in reverse gives the same run, permuted, bit for bit."""
    text = DEFAULT_SCENARIO.read_text()
    head, *robots = text.split("[[robots]]")
    robots = [r if r.endswith("\n") else r + "\n" for r in robots]
    order = [2, 0, 3, 1]
    shuffled = tmp_path / "shuffled.toml"
    shuffled.write_text(head + "[[robots]]" + "[[robots]]".join(robots[i] for i in order))
    a = simulate(load_scenario(DEFAULT_SCENARIO, t_end=25.0))
    b = simulate(load_scenario(shuffled, t_end=25.0))
    assert a.error is None and b.error is None
    assert b.robot_names == [a.robot_names[i] for i in order]
    assert np.array_equal(a.signals[:, order], b.signals)
