"""lvca analyze as a black box: any plant FMU driven through its ports, identified and judged.

Reference values come from the plants' equations, not from the analysis: a
first-order lag y' = (u - y)/T stopped from v0 travels T·(v0 - v_stop) until its
speed falls to v_stop; a speed cap v_limit makes a step of a > v_limit deviate by
1 - v_limit/a from the linear response; the Unicycle's black-box model is checked
against the white-box PID + unicycle model of analysis.linear, and its lag
distance against docs/control.md's figure. The identification itself is checked on
responses simulated with scipy (cont2discrete + dlsim), independently of the
analysis' own discretisation.
"""
from __future__ import annotations

import json
import subprocess
import sys

import math

import numpy as np
import pytest
from scipy import signal

from analysis.blackbox import STOPPED, analyse_loop, measure_lag
from analysis.braking import BrakingModel
from analysis.cli import main
from analysis.drive import Driver
from analysis.errors import AnalysisError
from analysis.fleet import RobotCase, cases_from_fmu, cases_from_scenario
from analysis.identify import POINT, STEP_MEAN, STRUCTURES, discrete_response, identify
from analysis.plant_fmu import Ports
from analysis.report import FIGURES
from analysis.safety import max_speed_for_radius
from lvca.safe_reference import HOLD_KD_MAX
from models.build import ensure_built, fmu_path
from tests._analysis_fmus import FOREIGN_PORTS, TAU_TURN, TAU_YAW_SPEED, YAW_PORTS, kinematic_yaw_fmu, speed_lag_fmu
from tests._foreign_fmus import LAG_PORTS, co_simulation_flag, pythonfmu_plant, replace_co_simulation, rewrite_fmu

#: KinematicLag's documented lags (docs/fmus.md, "Plant FMU"), s
T_V, T_W = 0.3, 0.1
LAG_TABLE = "{ " + ", ".join(f'{r} = "{v}"' for r, v in LAG_PORTS.items()) + ", omega = false }"


def _png(path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


#: s: the fleet's step, twice the default (half the FMU steps; the figures below hold at it)
FLEET_H = 0.02


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """Two Unicycles with the same plant but different starts (one analysis) and a KinematicLag in its
    linear range. u2's radius covers the Unicycle's braking while turning (about 7.7 m at 0.5 m/s,
    docs/analysis.md "Braking"), u1's does not."""
    ensure_built(quiet=True)
    folder = tmp_path_factory.mktemp("fleet")
    lag_ports = "\n".join(f'{r} = "{v}"' for r, v in LAG_PORTS.items())
    robots = [("u1", "{fmus}/2.0/Unicycle.fmu", 0.5, "", ""),
              ("u2", "{fmus}/2.0/Unicycle.fmu", 9.0, "x0 = 2.0\ny0 = -1.5\ntheta0 = 2.5\n", ""),
              ("lag", "{fmus}/3.0/KinematicLag.fmu", 0.5, "a_max = 100.0\n", f"[robots.ports]\n{lag_ports}\nomega = false\n")]
    text = f'name = "analyze_fleet"\nh = {FLEET_H}\nt_end = 1.0\n'
    for name, fmu, radius, params, ports in robots:
        text += (f'[[robots]]\nname = "{name}"\nfmu = "{fmu}"\nsafety_radius = {radius}\nfootprint_radius = 0.3\n'
                 f"v_max = 0.5\n[robots.parameters]\n{params}{ports}"
                 '[robots.operator]\ntype = "human"\ngoal = [1.0, 1.0]\n')
    scenario = folder / "fleet.toml"
    scenario.write_text(text, encoding="utf-8")
    out = folder / "out"
    code = main([str(scenario), "--out", str(out), "--white-box-report"])
    return code, out, json.loads((out / "analysis.json").read_text(encoding="utf-8")), scenario


def test_a_scenario_gets_one_verdict_per_robot_and_one_analysis_per_distinct_plant(fleet):
    code, out, data, scenario = fleet
    assert code == 0
    assert set(data["robots"]) == {"u1", "u2", "lag"}
    assert set(data["plants"]) == {"u1", "lag"} and data["plants"]["u1"]["robots"] == ["u1", "u2"]
    for robot in data["robots"].values():
        for key in ("lag_distance_m", "recommended_safety_radius_m", "max_v_for_radius_mps"):
            assert np.isfinite(robot[key]), key
        for loop in ("v", "omega"):
            assert set(robot["loops"][loop]) == {"num", "den", "fit_error", "rise_time_s", "settling_time_s",
                                                 "overshoot_pct", "bandwidth_rad_s"}
    u1, u2 = data["robots"]["u1"], data["robots"]["u2"]
    # the same plant, judged against each robot's own radius
    assert u1["lag_distance_m"] == u2["lag_distance_m"]
    assert u1["verdict"] == "too small" and u2["verdict"] == "suffices"
    # footprint + B(v_max) + creep·T(v_max) (no delay): turning while braking costs more than the straight lag
    model = BrakingModel.from_json(u1["braking"])
    assert u1["recommended_safety_radius_m"] == pytest.approx(
        0.3 + model.stopping_distance(0.5) + model.creep_m_s * model.stopping_time(0.5))
    assert u1["recommended_safety_radius_m"] > 0.3 + u1["lag_distance_m"]
    assert u1["braking"] == u2["braking"]
    text = (out / "report.md").read_text(encoding="utf-8")
    for name in ("u1", "lag"):
        for kind in ("steps", "frequency", "lag", "braking"):
            assert _png(out / f"{name}_{kind}.png") and f"({name}_{kind}.png)" in text
    assert "White-box cross-check" in text and "lacks the docs/plant.md parameter" in text  # the KinematicLag's
    white = out / "white_box" / "u1"
    assert (white / "report.md").exists() and all(_png(white / f) for f in FIGURES)
    assert not (out / "white_box" / "lag").exists()
    # --robot keeps one robot; --v-max and --step change the plant case, hence the grouping key
    [only] = cases_from_scenario(scenario, "u2")
    assert [r.name for r in only.robots] == ["u2"] and only.v_max == 0.5
    cases = cases_from_scenario(scenario, v_max=0.25, h=0.05)
    assert [c.name for c in cases] == ["u1", "lag"] and all(c.v_max == 0.25 and c.h == 0.05 for c in cases)


def test_the_largest_v_max_is_where_footprint_plus_lag_fills_the_radius():
    """max_speed_for_radius on an analytic lag, T·(v - v_stop): below v_max, above it, and with a transport delay."""
    T, v_stop = 0.3, 0.005

    class Lag:
        def __init__(self, v):
            self.distance = T * (v - v_stop)

    for radius, delay in ((0.4, 0.0), (0.7, 0.0), (0.5, 0.1)):
        robot = RobotCase("r", radius, 0.3, 0.5, delay)
        best, top = max_speed_for_radius(Lag, robot)
        expected = (radius - 0.3 + T * v_stop) / (T + delay)  # 0.3 + T·(v - v_stop) + v·delay = radius
        assert top == 4 * 0.5 and best == pytest.approx(min(expected, top), rel=2e-3), (radius, delay)
    best, top = max_speed_for_radius(Lag, RobotCase("r", 2.0, 0.3, 0.5))
    assert best == top  # the radius holds beyond the search

def test_kinematic_lag_time_constants_within_2_percent(fleet):
    _, _, data, _ = fleet
    plant = data["plants"]["lag"]
    for loop, T in (("v", T_V), ("omega", T_W)):
        fit = plant["loops"][loop]
        assert fit["structure"] == "1st order" and len(fit["den"]) == 2
        assert fit["time_constants_s"][0] == pytest.approx(T, rel=0.02)
        assert fit["dc_gain"] == pytest.approx(1.0, rel=0.02)
        assert not fit["saturated"] and fit["linear_limit"] == fit["limit"]
    # omega comes from theta (omega = false): the model was compared with the step mean
    assert plant["loops"]["omega"]["measurement"] == STEP_MEAN and plant["loops"]["v"]["measurement"] == POINT
    robot = data["robots"]["lag"]
    v_max, v_stop = 0.5, STOPPED * 0.5
    assert robot["lag_distance_m"] == pytest.approx(T_V * (v_max - v_stop), rel=0.01)
    assert robot["verdict"] == "suffices"
    # footprint + B(v) = safety radius, B(v) >= the lag's path under the safe variant's hold, with the
    # fit's small margin. That hold, for a robot of v_max v: u = -v_max until v drops to v_max/k_d
    # (path T·v·((1 - 1/k_d) - ln(2 k_d / (k_d + 1)))), then u = -k_d·v, the lag T/(1 + k_d) (path
    # T·v / (k_d (1 + k_d))): β·T·v in all, β = 0.379 for k_d = 2
    kd = HOLD_KD_MAX  # the gain a lagging plant is measured (and held) with: hold_gain, T >> h
    beta = (1 - 1 / kd) - math.log(2 * kd / (kd + 1)) + 1 / (kd * (1 + kd))
    model = BrakingModel.from_json(robot["braking"])
    best = robot["max_v_for_radius_mps"]
    assert 0.3 + model.stopping_distance(best) == pytest.approx(0.5, abs=1e-3)
    assert 0.2 / (1.1 * beta * T_V) < best < 0.2 / (beta * T_V)
    assert not plant["deceleration_limited"]


def test_unicycle_black_box_agrees_with_the_white_box_model(fleet):
    """Tolerance: step responses within 0.05 % RMS of the step, bandwidths within 1 %.

    The FMU integrates the same linear loops with RK4 at 1 ms (docs/control.md: FMU vs linear
    model 5e-12 % and 8e-4 % of an unsaturated step), so an exact identification
    would agree to ~1e-3 %. What 10 s steps cannot pin down is the v loop's slow
    PI pole-zero pair (time constant 60 s, 0.8 % of the step): it moves the DC gain
    by up to 0.5 % and the overshoot, and stays below 0.05 % in the step RMS.
    """
    _, _, data, _ = fleet
    plant = data["plants"]["u1"]
    for loop in ("v", "omega"):
        white, black = plant["white_box"][loop], plant["loops"][loop]
        assert white["step_rms_pct"] < 0.05, loop
        assert white["bandwidth_ratio"] == pytest.approx(1.0, abs=0.01), loop
        assert black["dc_gain"] == pytest.approx(1.0, abs=0.005), loop
        assert black["rise_time_s"] == pytest.approx(white["rise_time_s"], rel=0.02), loop
        assert black["fit_error"] < 0.01 and black["sweep_error_pct"] < 0.1, loop
    # docs/control.md's 0.388 m is the farthest point; the 1 % stop ends ~2 mm before it
    assert plant["lag_distance_m"] == pytest.approx(0.388, abs=0.003)
    assert plant["white_box"]["lag_distance_m"] == pytest.approx(plant["lag_distance_m"], rel=0.02)
    # braking at the torque limit: a_max = 2·tau_max/(r_w·m)
    assert plant["deceleration_limit_mps2"] == pytest.approx(2 * 0.55 / (0.1 * 30), rel=1e-6)
    assert plant["deceleration_limited"]
    # the largest v_max for 0.5 m fills the radius with the braking model: footprint + B + creep·T
    u1 = data["robots"]["u1"]
    model, best = BrakingModel.from_json(u1["braking"]), u1["max_v_for_radius_mps"]

    def need(v):
        return 0.3 + model.stopping_distance(v) + model.creep_m_s * model.stopping_time(v)

    assert need(best) <= 0.5 < need(best * 1.01 + 1e-3)
    assert all(plant["loops"][k]["saturated"] for k in ("v", "omega"))  # the torque limit


def test_a_speed_cap_below_v_max_is_detected_as_saturation():
    ensure_built(quiet=True)
    v_limit = 0.3
    [case] = cases_from_fmu(fmu_path("KinematicLag", 2), LAG_TABLE, {"a_max": 100.0, "v_limit": v_limit})
    with Driver(case.spec, 0.01) as driver:
        loop = analyse_loop(driver, "v", 0.5)
        assert loop.saturated
        # a step a > v_limit settles at v_limit: it deviates by 1 - v_limit/a, 2 % at v_limit/0.98
        assert v_limit <= loop.linear_limit <= v_limit / 0.98
        for run in loop.runs:
            if run.amplitude > v_limit:
                assert run.deviation == pytest.approx(100 * (1 - v_limit / run.amplitude), rel=1e-3)
        assert loop.fit.time_constants[0] == pytest.approx(T_V, rel=0.02)  # fitted below the cap


def test_the_rate_limit_is_found_as_the_deceleration_limit():
    [case] = cases_from_fmu(fmu_path("KinematicLag", 2), LAG_TABLE)  # a_max = 0.5 m/s² by default
    with Driver(case.spec, 0.01) as driver:
        loop = analyse_loop(driver, "v", 0.5)
        lag = measure_lag(driver, 0.5, 10.0, 0.5)
    # the rate limit binds above a step of a_max·T_v = 0.15 m/s
    assert loop.saturated and 0.15 < loop.linear_limit < 0.25
    assert lag.peak_deceleration == pytest.approx(0.5, rel=1e-9)
    # braking at a_max down to a_max·T_v, then the lag: v²/(2a) - (a·T)²/(2a) + T·(a·T - v_stop)
    a, v_s = 0.5, 0.5 * T_V
    expected = (0.5 ** 2 - v_s ** 2) / (2 * a) + T_V * (v_s - STOPPED * 0.5)
    assert lag.distance == pytest.approx(expected, rel=0.01)


def test_a_foreign_fmu_is_analysed_through_its_ports(tmp_path, capsys):
    fmu = speed_lag_fmu(tmp_path)
    out = tmp_path / "out"
    # in this process (a real lvca analyze process's exit status: the static-gain test below)
    from orchestrator.cli import main as lvca

    code = lvca(["analyze", "--fmu", str(fmu), "--ports", FOREIGN_PORTS, "--param", "tau_speed=0.2", "--v-max", "0.4",
                 "--step", "0.02", "--out", str(out)])
    result = capsys.readouterr()
    assert code == 0, result.err
    data = json.loads((out / "analysis.json").read_text(encoding="utf-8"))
    plant, robot = data["plants"]["plant"], data["robots"]["plant"]
    assert plant["h_s"] == 0.02 and plant["v_max_mps"] == 0.4 and plant["parameters"] == {"tau_speed": 0.2}
    assert plant["loops"]["v"]["time_constants_s"][0] == pytest.approx(0.2, rel=0.02)
    assert plant["loops"]["omega"]["time_constants_s"][0] == pytest.approx(TAU_TURN, rel=0.02)
    assert robot["lag_distance_m"] == pytest.approx(0.2 * (0.4 - STOPPED * 0.4), rel=0.01)
    assert "none" in plant["white_box"]  # no docs/plant.md parameters: black box only
    assert "plant (SpeedLag.fmu)" in result.out


def test_bad_ports_and_missing_variables_exit_2_naming_them(tmp_path, capsys):
    ensure_built(quiet=True)
    lag = str(fmu_path("KinematicLag", 2))
    missing = LAG_TABLE.replace('v = "speed"', 'v = "velocity"')
    result = subprocess.run([sys.executable, "-m", "orchestrator.cli", "analyze", "--fmu", lag, "--ports", missing,
                             "--out", str(tmp_path / "a")], capture_output=True, text=True)
    assert result.returncode == 2
    assert "'velocity'" in result.stderr and "ports.v" in result.stderr and "speed" in result.stderr
    assert not (tmp_path / "a").exists()
    for argv, named in (  # named: what the message must contain(["--ports", "{ v_ref = 3"], "--ports"),
                        (["--ports", LAG_TABLE.replace('"speed_cmd"', "3")], "--ports v_ref"),
                        (["--ports", LAG_TABLE, "--param", "a_max"], "--param 'a_max'"),
                        (["--ports", LAG_TABLE, "--param", "a_mx=1"], "a_mx"),
                        (["--ports", str(tmp_path / "none.toml")], "none.toml"),
                        (["--ports", LAG_TABLE, "--v-max", "0"], "--v-max"),
                        (["--ports", LAG_TABLE, "--param", "T_v=-1"], "T_v = -1")):
        assert main(["--fmu", lag, *argv, "--out", str(tmp_path / "b")]) == 2, argv
        assert named in capsys.readouterr().err, argv
    me_only = rewrite_fmu(fmu_path("KinematicLag", 2), tmp_path / "ME.fmu",
                          xml=lambda text: replace_co_simulation(text, '<ModelExchange modelIdentifier="KinematicLag"/>'))
    assert main(["--fmu", str(me_only), "--ports", LAG_TABLE, "--out", str(tmp_path / "c")]) == 2
    assert "Model Exchange" in capsys.readouterr().err
    assert main(["--fmu", lag, "--ports", LAG_TABLE, "--param", "a_mx=1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "'a_mx'" in err and "a_max" in err  # the FMU's parameters are listed


def test_an_fmu_that_breaks_while_driven_exits_1_naming_the_variable(tmp_path, capsys):
    fmu = speed_lag_fmu(tmp_path)
    assert main(["--fmu", str(fmu), "--ports", FOREIGN_PORTS, "--param", "fail_after=0.5",
                 "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert "speed_kmh" in err and "nan" in err and "t = 0.5" in err


# -- the identification, against responses simulated independently with scipy -------------

@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")  # scipy's tf form of the reference
@pytest.mark.parametrize("num, den", [([2.0], [0.4, 1.0]), ([0.5, 2.0], [0.05, 0.3, 1.0]),
                                      ([1.0], [0.01, 0.06, 1.0])])
@pytest.mark.parametrize("measurement", [POINT, STEP_MEAN])
def test_identify_recovers_a_known_transfer_function(num, den, measurement):
    h = 0.01
    n = 600
    u = np.concatenate((np.full(n // 2, 1.0), np.zeros(n // 2 + 1)))
    if measurement == POINT:
        numd, dend, _ = signal.cont2discrete((num, den), h, method="zoh")
        _, y = signal.dlsim((numd[0], dend, h), u)
    else:  # the mean over each step: the integral of G(s)/s sampled, differenced, over h
        numd, dend, _ = signal.cont2discrete((num, np.polymul(den, [1.0, 0.0])), h, method="zoh")
        _, theta = signal.dlsim((numd[0], dend, h), u)
        y = np.concatenate(([0.0], np.diff(theta[:, 0]) / h))
    y = np.asarray(y, float).reshape(-1)
    # differencing the integral costs a few digits, in scipy's transfer-function form more than in ours
    np.testing.assert_allclose(discrete_response(num, den, h, u, measurement), y, atol=1e-12 if measurement == POINT else 1e-9)
    fit = identify([(np.arange(n + 1) * h, u, y)], h, 1.0, measurement)
    assert fit.fit_error < 1e-4
    expected = np.polydiv(num, [den[0]])[0], np.asarray(den) / den[0]
    np.testing.assert_allclose(np.trim_zeros(fit.num, "f"), np.trim_zeros(expected[0], "f"), rtol=1e-4)
    np.testing.assert_allclose(fit.den, expected[1], rtol=1e-4)


def _strict_json(path):
    """analysis.json read as strict JSON: a NaN or Infinity literal fails."""
    def refuse(constant):
        raise AssertionError(f"{path} holds the non-JSON literal {constant}")
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def test_a_heading_that_integrates_its_command_is_a_static_gain(tmp_path):
    """omega from theta of a heading that integrates omega_ref: omega_k = omega_ref_{k-1} exactly,
    no lag measurable at h. The speed lag beside it is a first order of T = 0.4 s."""
    fmu = kinematic_yaw_fmu(tmp_path)
    out = tmp_path / "out"
    result = subprocess.run([sys.executable, "-m", "orchestrator.cli", "analyze", "--fmu", str(fmu), "--ports",
                             YAW_PORTS, "--step", "0.05", "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "Warning" not in result.stderr, result.stderr  # no numpy warnings on the terminal
    data = _strict_json(out / "analysis.json")
    omega, v = data["robots"]["plant"]["loops"]["omega"], data["robots"]["plant"]["loops"]["v"]
    assert omega["den"] == [1.0] and omega["num"] == [pytest.approx(1.0, rel=1e-9)]
    assert omega["rise_time_s"] == 0 and omega["settling_time_s"] == 0 and omega["bandwidth_rad_s"] is None
    assert 0 <= omega["fit_error"] < 1e-6
    plant = data["plants"]["plant"]["loops"]
    assert plant["omega"]["structure"] == "static gain: no lag measurable at h = 0.05 s"
    assert plant["omega"]["time_constants_s"] == [] and plant["omega"]["sweep_error_pct"] < 1e-6
    assert plant["v"]["structure"] == "1st order" and v["den"][-1] == pytest.approx(1 / TAU_YAW_SPEED, rel=1e-6)
    assert "static gain: no lag measurable at h = 0.05 s" in result.stdout
    assert "static gain" in (out / "report.md").read_text(encoding="utf-8")


@pytest.mark.parametrize("measurement", [POINT, STEP_MEAN])
def test_identify_calls_a_one_step_delay_a_static_gain(measurement):
    """y_k = K·u_{k-1}: the limit T -> 0 of K/(T·s + 1) in both measurements."""
    h, K = 0.01, 0.8
    u = np.concatenate((np.full(100, 1.0), np.zeros(101)))
    y = K * np.concatenate(([0.0], u[:-1]))
    fit = identify([(np.arange(u.size) * h, u, y)], h, 1.0, measurement)
    assert list(fit.errors) == ["static gain"]  # within numerical noise: nothing more complex is fitted
    assert fit.static and fit.den == (1.0,) and fit.num[0] == pytest.approx(K, rel=1e-9)
    assert fit.time_constants == () and fit.fit_error < 1e-9
    np.testing.assert_allclose(discrete_response(fit.num, fit.den, h, u, measurement), y, atol=1e-12)
    # a lag of h/50: sampled at t_k it is the same samples (exp(-50) of the step), no lag measurable;
    # the mean over each step still sees it (its first sample is 2 % short), so it is identified
    lag = discrete_response([K], [h / 50, 1.0], h, u, measurement)
    fit = identify([(np.arange(u.size) * h, u, lag)], h, 1.0, measurement, structures=STRUCTURES[:2])
    if measurement == POINT:
        assert fit.static
    else:
        assert fit.structure == "1st order" and fit.time_constants[0] == pytest.approx(h / 50, rel=1e-6)


def test_robots_that_differ_only_in_their_start_share_one_analysis(tmp_path):
    ensure_built(quiet=True)
    ports = "\n".join(f'{r} = "{v}"' for r, v in LAG_PORTS.items())
    text = 'name = "starts"\nh = 0.01\nt_end = 1.0\n'
    for name, params in (("a", ""), ("b", "start_x = 3.0\nstart_y = -2.0\nstart_heading = 90.0\n"),
                         ("c", "start_x = 1.0\nT_v = 0.5\n")):
        text += (f'[[robots]]\nname = "{name}"\nfmu = "{{fmus}}/3.0/KinematicLag.fmu"\n[robots.parameters]\n{params}'
                 f'[robots.ports]\n{ports}\nomega = false\n[robots.operator]\ntype = "human"\ngoal = [1.0, 1.0]\n')
    scenario = tmp_path / "starts.toml"
    scenario.write_text(text, encoding="utf-8")
    cases = cases_from_scenario(scenario)
    # the start pose is no part of the dynamics; T_v is
    assert [[r.name for r in c.robots] for c in cases] == [["a", "b"], ["c"]]
    assert cases[0].spec.parameters == {}  # driven from the first robot's start


def test_a_scheduled_execution_only_fmu_is_named_as_such(tmp_path):
    from analysis.plant_fmu import simulate

    ensure_built(quiet=True)
    se_only = rewrite_fmu(fmu_path("KinematicLag", 3), tmp_path / "SE.fmu",
                          xml=lambda text: replace_co_simulation(text, '<ScheduledExecution modelIdentifier="KinematicLag"/>'))
    with pytest.raises(AnalysisError) as info:
        simulate(se_only, {}, 0.01, [0.1], [0.0], ports=Ports(names=LAG_PORTS), outputs=("x", "y", "theta", "v"))
    assert "implements Scheduled Execution, not Co-Simulation" in str(info.value)
    assert "Model Exchange" not in str(info.value)


def test_a_once_per_process_fmu_is_never_instantiated_twice_in_one_process(tmp_path, capsys):
    """The plant refuses a second instance in a process (as such an FMU may); each of the analysis'
    runs gets a forked child, so it completes. Both of its loops pass their command through: static gains."""
    once = pythonfmu_plant(tmp_path, "OnceAnalysed", once=True, refuse_second=True)
    out = tmp_path / "out"
    assert main(["--fmu", str(once), "--step", "0.1", "--out", str(out)]) == 0, capsys.readouterr().err
    data = _strict_json(out / "analysis.json")
    assert data["plants"]["plant"]["fmu_runs"] > 2
    robot = data["robots"]["plant"]
    assert all(robot["loops"][k]["den"] == [1.0] for k in ("v", "omega"))
    assert robot["lag_distance_m"] == 0.0  # v follows v_ref at once: no run-on after a cut


def test_fmu_names_the_project_fmus_as_a_scenario_does(tmp_path, capsys):
    ensure_built(quiet=True)
    [case] = cases_from_fmu("{fmus}/3.0/KinematicLag.fmu", LAG_TABLE)
    assert case.spec.fmu == fmu_path("KinematicLag", 3).resolve()
    assert main(["--fmu", "{fmus}/2.0/NoSuchPlant.fmu", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "NoSuchPlant.fmu" in err and "python -m models.build --where" in err and "or fix the path" in err


def test_a_flagged_fmu_runs_each_experiment_in_a_child_or_is_refused_without_fork(tmp_path, monkeypatch):
    """Our KinematicLag declared once-only: the runs in forked children give the same numbers;
    where no child can be forked the FMU is refused with the reason."""
    from orchestrator.avoidance.measure import child

    ensure_built(quiet=True)
    flagged = rewrite_fmu(fmu_path("KinematicLag", 2), tmp_path / "KinematicLag.fmu",
                          co_simulation_flag("canBeInstantiatedOnlyOncePerProcess", "true"))
    u = np.concatenate((np.full(50, 0.3), np.zeros(50)))
    records = []
    for fmu in (flagged, fmu_path("KinematicLag", 2)):
        [case] = cases_from_fmu(fmu, LAG_TABLE)
        with Driver(case.spec, 0.01) as driver:
            records.append(driver.run(u, 0.5 * u))
            assert driver.once == (fmu == flagged) and driver.runs == 1
    for name in ("x", "y", "theta", "v", "omega"):
        assert np.array_equal(getattr(records[0], name), getattr(records[1], name)), name
    monkeypatch.setattr(child, "can_fork", lambda: False)
    [case] = cases_from_fmu(flagged, LAG_TABLE)
    with Driver(case.spec, 0.01) as driver, pytest.raises(AnalysisError) as info:
        driver.run(u, u)
    assert "canBeInstantiatedOnlyOncePerProcess" in str(info.value) and "forked child" in str(info.value)
