"""lvca analyze --haptic (analysis/haptic/, docs/haptics.md): the analysis against the project's
own simulation of the wall case, against a brute-force simulation of the linear loop, and the
command line's haptic.json and its refusals."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import orchestrator as oc
from analysis.cli import main as analyze
from analysis.haptic.arms import LITERATURE, parse_arm, parse_arm_range
from analysis.haptic.analyse import analyse_arm
from analysis.haptic.loop import HandleLoop
from analysis.haptic.setup import robot_loop
from analysis.errors import AnalysisError

H = 0.01  # s
#: The operator model's handle with its own arm (docs/operators.md): m_d, b_h + b_d, k_h, g.
DEFAULT = HandleLoop(0.2, 11.0, 200.0, 10.0, H)


def wall(each_way: float, k_v: float = 25.0, site: str = "robot", operator: dict | None = None,
         t_end: float = 30.0) -> dict:
    """The wall case: one Unicycle pushed straight at a wall segment by the human model."""
    op = {"type": "human", "seed": 1, "veer_max": 0.0, "patience": math.inf, "noise_v": 0.0, "noise_omega": 0.0}
    if operator is not None:
        op = operator
    robot = {"name": "r", "fmu": "{fmus}/2.0/Unicycle.fmu", "safety_radius": 0.4, "footprint_radius": 0.3,
             "v_max": 0.5, "goal": [4.0, 0.0], "parameters": {"x0": 0.0, "y0": 0.0, "theta0": 0.0},
             "operator": op,
             "delays": {"command": {"delay": each_way}, "feedback": {"delay": each_way}}}
    return {"name": "wall", "h": H, "t_end": t_end,
            "filter": {"variant": "paper", "tau": 5.0, "k_v": k_v, "site": site},
            "obstacles": [{"name": "wall", "a": [2.0, -3.0], "b": [2.0, 3.0]}], "robots": [robot]}


def _frequency(x: np.ndarray, h: float) -> float:
    """Mean frequency (Hz) of the upward zero crossings of x minus its mean."""
    s = np.signbit(x - x.mean())
    up = np.nonzero(s[:-1] & ~s[1:])[0]
    assert len(up) >= 3, "no oscillation"
    return (len(up) - 1) / ((up[-1] - up[0]) * h)


# -- the analysis against the run ---------------------------------------------------------------

@pytest.mark.parametrize("each_way", [0.05, 0.1, 0.2])
def test_simulation_settles_below_and_oscillates_above_the_bound(each_way):
    n = 2 * round(each_way / H)
    bound = DEFAULT.max_stable_k_v(n)
    predicted = DEFAULT.oscillation_hz(bound, n)
    below = oc.simulate(wall(each_way, 0.8 * bound))
    above = oc.simulate(wall(each_way, 1.25 * bound))
    assert below.error is None and above.error is None
    late = below.time >= 20.0
    # pressed on the wall (x = 2 − safety radius); above the bound the swinging force pushes the
    # handle back so far that the robot backs off the wall between the cuts
    assert below["r", "x"][late].min() == pytest.approx(1.6, abs=0.05)
    cut = above["r", "v_filter"][late] < above["r", "v_ref"][late] - 1e-9
    assert 0.2 < cut.mean() < 0.9
    f_below, f_above = below["r", "force"][late], above["r", "force"][late]
    assert np.std(f_below) < 0.05  # N: settled
    assert f_below.mean() < -3.0  # N: and still pushing on the wall
    assert np.std(f_above) > 2.0  # N: a sustained oscillation
    # the issue asks for ±10 %; the runs agree within 1 %
    assert _frequency(f_above, H) == pytest.approx(predicted, rel=0.03)


_LAG = {"fmu": "{fmus}/3.0/KinematicLag.fmu", "parameters": {"start_x": 0.0, "start_y": 0.0, "start_heading": 0.0},
        "ports": {"v_ref": "speed_cmd", "omega_ref": "yaw_rate_cmd", "x": "pos_x", "y": "pos_y", "theta": "heading",
                  "v": "speed", "omega": False}}


@pytest.mark.parametrize("case", ["command only", "feedback only", "top-level delay", "foreign plant", "site operator"])
def test_the_loop_is_the_round_trip_of_the_force(case):
    # only command + feedback delay at site "robot" enters the force loop: not their split, not
    # the top-level delay (filter -> actuators), not the plant; at site "operator" none does
    spec = wall(0.05)
    n = 10
    robot = spec["robots"][0]
    if case == "command only":
        robot["delays"] = {"command": {"delay": 0.1}}
    elif case == "feedback only":
        robot["delays"] = {"feedback": {"delay": 0.1}}
    elif case == "top-level delay":
        spec["delay"] = 0.2
    elif case == "foreign plant":
        robot.update(_LAG)
    else:
        spec["filter"]["site"] = "operator"
        robot["delays"] = {"command": {"delay": 0.2}, "feedback": {"delay": 0.2}}
        n = 0
    scenario = oc.load_scenario(spec, check_fmus=False)
    assert robot_loop(scenario, "r").round_trip_steps() == n
    bound = DEFAULT.max_stable_k_v(n)
    spec["filter"]["k_v"] = 1.25 * bound
    r = oc.simulate(spec)
    assert r.error is None
    force = r["r", "force"][r.time >= 20.0]
    assert np.std(force) > 2.0
    assert _frequency(force, H) == pytest.approx(DEFAULT.oscillation_hz(bound, n), rel=0.03)


def test_the_issues_figures():
    # issue 20: ~0.1 s round trip at k_v = 25; delay independent below ~20 (default arm) and ~9
    # (literature arm); oscillation at 3.1, 1.9, 1.1, 0.47 Hz at 50, 100, 200, 500 ms each way
    assert DEFAULT.delay_limit_continuous(25.0) == pytest.approx(0.104, abs=0.002)
    assert DEFAULT.delay_limit_steps(25.0) == 9  # stable at 90 ms round trip, not at 100 ms
    assert DEFAULT.delay_independent_k_v() == pytest.approx(20.0, rel=1e-6)  # k_h/g
    lit = HandleLoop(0.2 + LITERATURE.mass, 1.0 + LITERATURE.damping, LITERATURE.stiffness, 10.0, H)
    assert lit.delay_independent_k_v_continuous() == pytest.approx(9.26, abs=0.01)
    for each_way, hz in ((0.05, 3.1), (0.1, 1.9), (0.2, 1.1), (0.5, 0.47)):
        n = 2 * round(each_way / H)
        assert DEFAULT.oscillation_hz(DEFAULT.max_stable_k_v(n), n) == pytest.approx(hz, rel=0.05)


def test_hands_off_without_delay_is_colgate_and_schenkels_sampled_spring():
    # hands off, no delay: only the held force destabilises the handle; Colgate & Schenkel's
    # b > K·h/2 for a sampled spring gives k_v < 2·b_d/(g·h) = 20 N·s/m at the defaults
    hands_off = HandleLoop(0.2, 1.0, 0.0, 10.0, H)
    assert hands_off.max_stable_k_v(0) == pytest.approx(2 * 1.0 / (10.0 * H), rel=0.02)
    assert hands_off.max_stable_k_v_continuous(0.0) == (None, None)
    assert hands_off.delay_independent_k_v() == 0.0
    assert hands_off.delay_limit_steps(25.0) == -1  # unstable at k_v = 25 without delay


# -- the discrete bound against a brute-force simulation of the linear loop ----------------------

def _brute_force(loop: HandleLoop, k_v: float, n: int, steps: int = 4000, sub: int = 200) -> np.ndarray:
    """q_k of the linear loop, the handle integrated by RK4 in ``sub`` sub-steps per step with
    the force of q_{k−n} held: no matrix exponential, no polynomial."""
    m, b, k, g = loop.mass, loop.damping, loop.stiffness, loop.g
    dt = loop.h / sub
    q, v = 1e-3, 0.0
    history = [q] * (n + 1)
    out = np.empty(steps)
    for i in range(steps):
        f = -k_v * g * history[-(n + 1)]

        def acc(q_, v_):
            return (f - b * v_ - k * q_) / m

        for _ in range(sub):
            k1q, k1v = v, acc(q, v)
            k2q, k2v = v + 0.5 * dt * k1v, acc(q + 0.5 * dt * k1q, v + 0.5 * dt * k1v)
            k3q, k3v = v + 0.5 * dt * k2v, acc(q + 0.5 * dt * k2q, v + 0.5 * dt * k2v)
            k4q, k4v = v + dt * k3v, acc(q + dt * k3q, v + dt * k3v)
            q += dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        history.append(q)
        history.pop(0)
        out[i] = q
    return out


@pytest.mark.parametrize("loop,n", [(DEFAULT, 10), (DEFAULT, 40),
                                    (HandleLoop(0.754, 7.45, 135.0, 10.0, H), 6),
                                    (HandleLoop(0.2, 1.0, 0.0, 10.0, H), 0)])
def test_discrete_bound_against_brute_force(loop, n):
    bound = loop.max_stable_k_v(n)
    # the envelope of the last 500 steps against that of the 500 after the start
    for factor, grows in ((0.97, False), (1.03, True)):
        q = _brute_force(loop, factor * bound, n, steps=3000, sub=20)
        early, late = np.abs(q[200:700]).max(), np.abs(q[-500:]).max()
        assert (late > early) == grows, (factor, early, late)
    q = _brute_force(loop, 1.03 * bound, n, steps=3000, sub=20)
    assert _frequency(q[-1500:], loop.h) == pytest.approx(loop.oscillation_hz(bound, n), rel=0.02)


@pytest.mark.parametrize("loop", [DEFAULT, HandleLoop(0.754, 7.45, 135.0, 10.0, H),
                                  HandleLoop(0.2, 1.0, 0.0, 10.0, H), HandleLoop(1.0, 3.0, 50.0, 10.0, H)])
def test_crossing_bound_agrees_with_bisection_on_the_roots(loop):
    # two methods: the unit-circle crossings of K = −z^N d(z)/n(z), and bisection on numpy's roots
    for n in (0, 1, 5, 10, 20, 40):
        k, hz = loop.bound(n)
        assert k == pytest.approx(loop.max_stable_k_v_roots(n), rel=1e-6)
        assert hz == pytest.approx(loop.oscillation_hz(k, n), rel=1e-5)


def test_continuous_bound_is_the_limit_of_fine_steps():
    # the exact discrete loop at a small step tends to the continuous one with the same round trip
    t = 0.1  # s
    k_c, f_c = DEFAULT.max_stable_k_v_continuous(t)
    fine = HandleLoop(0.2, 11.0, 200.0, 10.0, 0.001)
    n = round(t / fine.h)
    assert fine.max_stable_k_v(n) == pytest.approx(k_c, rel=0.01)
    assert fine.oscillation_hz(fine.max_stable_k_v(n), n) == pytest.approx(f_c, rel=0.01)
    # and the crossing condition itself: |P(jω)| = K at ω = 2π f_c
    w = 2 * math.pi * f_c
    assert abs(200 - 0.2 * w * w + 11j * w) / 10 == pytest.approx(k_c, rel=1e-9)


# -- the command line ----------------------------------------------------------------------------

def _toml(tmp_path, spec) -> str:
    path = tmp_path / "wall.toml"
    path.write_text(oc.scenario_to_toml(spec), encoding="utf-8")
    return str(path)


def test_cli_writes_haptic_json(tmp_path, capsys):
    scenario = _toml(tmp_path, wall(0.025))
    out = tmp_path / "out"
    assert analyze([scenario, "--haptic", "--out", str(out)]) == 0
    doc = json.loads((out / "haptic.json").read_text())
    r = doc["robots"]["r"]
    for key in ("delay_limit_s", "delay_independent_k_v", "stability", "each_way", "plant",
                "delay_independent_k_v_continuous", "delay_limit_round_trip_s", "literature"):
        assert key in r, key
    assert r["site"] == "robot" and "feedback channel" in r["each_way"]
    rows = r["stability"]
    assert [row["delay_each_way_nominal_s"] for row in rows[:7]] == [0.0, 0.01, 0.025, 0.05, 0.1, 0.2, 0.5]
    assert rows[2]["delay_each_way_s"] == pytest.approx(0.03)  # 25 ms runs as 30 ms at h = 10 ms
    own = [row for row in rows if row.get("scenario")]
    assert len(own) == 1 and own[0]["round_trip_steps"] == 6
    for row in rows:
        assert set(row) >= {"delay_each_way_s", "max_stable_k_v", "max_stable_k_v_continuous", "oscillation_hz"}
    assert rows[0]["max_stable_k_v_continuous"] is None  # no delay: the continuous loop never crosses
    assert r["delay_limit_round_trip_s"] == pytest.approx(0.09)
    assert r["stable_at_scenario_delay"] is True
    assert r["delay_independent_k_v"] == pytest.approx(20.0, rel=1e-5)
    assert (out / "haptic_r.png").stat().st_size > 1000
    report = (out / "report.md").read_text()
    assert "## Haptic loop" in report and "haptic_r.png" in report
    # a second run replaces its section in place
    assert analyze([scenario, "--haptic", "--arm", "literature", "--out", str(out)]) == 0
    assert (out / "report.md").read_text().count("## Haptic loop") == 1


def test_cli_step_arm_range_and_device(tmp_path):
    spec = wall(0.05)
    spec["haptic"] = {"device": {"f_max": 8.0}}  # no rate: the force travels (with one: tests/test_haptic_local.py)
    out = tmp_path / "out"
    assert analyze([_toml(tmp_path, spec), "--haptic", "--step", "0.005", "--arm-range", "K=100:200:2",
                    "--out", str(out)]) == 0
    r = json.loads((out / "haptic.json").read_text())["robots"]["r"]
    assert r["h_s"] == 0.005 and r["stability"][-1]["round_trip_steps"] == 20  # 50 ms each way at 5 ms
    assert r["haptic"]["f_max_N"] == 8.0 and "saturates" in r["haptic"]["note"]
    worst = r["arm_range"]
    assert worst["arms"] == 2 and worst["delay_independent_k_v"]["arm"]["K_N_per_m"] == 100.0
    assert "arm range, worst" in (out / "report.md").read_text()


def test_site_operator_keeps_the_force_loop_local(tmp_path):
    scenario = oc.load_scenario(wall(0.2, site="operator"), check_fmus=False)
    rl = robot_loop(scenario, "r")
    doc = analyse_arm(rl, rl.default_arm())
    assert {row["round_trip_steps"] for row in doc["stability"]} == {0}
    assert doc["delay_limit_s"] is None and doc["delay_limit"].startswith("unbounded")
    assert doc["stability"][-1]["delay_each_way_s"] == pytest.approx(0.2)


def test_the_operators_own_parameters_set_the_loop():
    op = {"type": "human", "m_d": 0.3, "k_h": 150.0, "b_h": 20.0, "b_d": 2.0, "g": 8.0}
    rl = robot_loop(oc.load_scenario(wall(0.05, operator=op), check_fmus=False), "r")
    doc = analyse_arm(rl, rl.default_arm())
    assert doc["loop"] == {"mass_kg": 0.3, "damping_N_s_per_m": 22.0, "stiffness_N_per_m": 150.0,
                           "g_per_s": 8.0, "h_s": H, "analysed": "robot"}
    # an arm this damped has min |P(jω)| at ω = 0: the bound is k_h/g
    assert doc["delay_independent_k_v_continuous"] == pytest.approx(150.0 / 8.0)
    # --arm M,B,K: M adds to the handle's mass, b_d stays the device's
    loop = rl.loop(parse_arm("0.5,3,100", rl.default_arm()))
    assert (loop.mass, loop.damping, loop.stiffness) == (0.8, 5.0, 100.0)


def test_jitter_adds_a_worst_case_entry_and_a_buffer_holds_it():
    spec = wall(0.05)
    spec["robots"][0]["delays"] = {"command": {"delay": 0.05, "jitter": 0.02}, "feedback": {"delay": 0.05}}
    rl = robot_loop(oc.load_scenario(spec, check_fmus=False), "r")
    rows = analyse_arm(rl, rl.default_arm())["stability"]
    assert [r["round_trip_steps"] for r in rows if r.get("scenario") or r.get("jitter")] == [10, 12]
    spec["robots"][0]["delays"]["command"]["buffer"] = True  # held at delay + jitter (docs/delays.md)
    rl = robot_loop(oc.load_scenario(spec, check_fmus=False), "r")
    rows = analyse_arm(rl, rl.default_arm())["stability"]
    assert [r["round_trip_steps"] for r in rows if r.get("scenario") or r.get("jitter")] == [12]


def test_a_scripted_operator_gets_the_default_arm(tmp_path):
    spec = wall(0.05, operator={"type": "scripted", "v_ref": 0.3})
    scenario = oc.load_scenario(spec, check_fmus=False)
    rl = robot_loop(scenario, "r")
    assert not rl.modelled and rl.default_arm().stiffness == 200.0
    assert analyze([_toml(tmp_path, spec), "--haptic", "--out", str(tmp_path / "o")]) == 0
    doc = json.loads((tmp_path / "o" / "haptic.json").read_text())
    assert "HumanParameters defaults" in doc["robots"]["r"]["arm_from"]


def test_unknown_robot_exits_2(tmp_path, capsys):
    assert analyze([_toml(tmp_path, wall(0.05)), "--haptic", "--robot", "nobody", "--out", str(tmp_path)]) == 2
    assert "'nobody'" in capsys.readouterr().err


@pytest.mark.parametrize("args,named", [
    (["--arm", "1,2"], "'1,2'"), (["--arm", "heavy"], "'heavy'"), (["--arm", "0.5,-1,3"], "'-1'"),
    (["--arm", "0.5,nan,3"], "'nan'"), (["--arm-range", "M=3:1"], "'M=3:1'"),
    (["--arm-range", "X=1:2"], "'X=1:2'"), (["--arm-range", "K=1:2:1"], "'K=1:2:1'"),
    (["--v-max", "1"], "--v-max"),
])
def test_bad_arm_values_exit_2_naming_the_value(tmp_path, capsys, args, named):
    assert analyze([str(tmp_path / "never_read.toml"), "--haptic", *args, "--out", str(tmp_path)]) == 2
    assert named in capsys.readouterr().err


def test_arms_and_the_worst_case_over_a_range():
    default = HandleLoop(0.2, 11.0, 200.0, 10.0, H)
    base = parse_arm("default", LITERATURE)
    assert parse_arm("hands_off", base).stiffness == 0.0
    arm = parse_arm("0.554,6.45,135", base)
    assert (arm.mass, arm.damping, arm.stiffness) == (0.554, 6.45, 135.0)
    grid = parse_arm_range("M=0.3:0.8,K=50:300:2", base)
    assert len(grid) == 3 * 1 * 2 and {a.damping for a in grid} == {6.45}
    with pytest.raises(AnalysisError):
        parse_arm_range("M=1,M=2", base)
    # the worst case is the smallest bound over the grid, each arm analysed alone
    scenario = oc.load_scenario(wall(0.05), check_fmus=False)
    rl = robot_loop(scenario, "r")
    from analysis.haptic.analyse import worst_case

    worst = worst_case(rl, grid)
    singles = [analyse_arm(rl, a) for a in grid]
    for i, row in enumerate(worst["stability"]):
        assert row["max_stable_k_v"] == min(s["stability"][i]["max_stable_k_v"] for s in singles)
    assert worst["delay_independent_k_v"]["value"] == min(s["delay_independent_k_v"] for s in singles)
    assert default.delay_independent_k_v() > worst["delay_independent_k_v"]["value"]
