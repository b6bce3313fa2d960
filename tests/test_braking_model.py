"""analysis.braking: the plant's braking model, measured as a black box, and its use in lvca analyze.

The braking is measured under the safe variant's hold (docs/method.md, "The hold"): the command
u = -k_d·v (|u| <= v_max) until |v| <= 2·creep + 0.01·v_max, then the anchor. Independent
solutions: a first-order lag T under that sampled command, solved exactly over each step
(KinematicLag with its acceleration limit lifted: about T·v / (1 + k_d)); the unicycle straight,
torque-limited down to the speed where its PI command falls under the limit, then a lag; two
robots cut head-on at the edge of their discs, each held by the filter in its own FMU run and
put face to face here, stay apart.
"""
from __future__ import annotations

import json
import math
import textwrap

import numpy as np
import pytest

from analysis import braking, fleet_report, safety
from analysis.braking import experiments, startup
import lvca
from lvca.safe_reference import HOLD_KD_MAX, HOLD_KP

#: the hold's gain the measurement of a lagging plant uses (lvca.safe_reference.hold_gain: T >> h)
HOLD_KD = HOLD_KD_MAX
from analysis.braking import BrakingModel, auto_braking, load_braking, measure_braking
from analysis.cli import main
from analysis.drive import Driver
from analysis.errors import AnalysisError
from analysis.fleet import cases_from_fmu, cases_from_scenario
from models.build import ensure_built, fmu_path

KL_PORTS = ('{ v_ref = "speed_cmd", omega_ref = "yaw_rate_cmd", x = "pos_x", y = "pos_y", theta = "heading", '
            'v = "speed", omega = false }')
KL_TABLE = """[robots.ports]
v_ref = "speed_cmd"
omega_ref = "yaw_rate_cmd"
x = "pos_x"
y = "pos_y"
theta = "heading"
v = "speed"
omega = false
"""
T_LAG = 0.3  # s, KinematicLag's T_v


@pytest.fixture(scope="module", autouse=True)
def built():
    ensure_built(quiet=True)


def _kl_case(**parameters):
    return cases_from_fmu(str(fmu_path("KinematicLag", 2)), KL_PORTS, parameters)[0]


@pytest.fixture(scope="module")
def lag_model():
    case = _kl_case(T_v=T_LAG, a_max=1e4)  # the acceleration limit lifted: a pure first-order lag
    with Driver(case.spec, case.h) as driver:
        return measure_braking(driver, 0.5, 1.0, 6)


def held_lag_stop(v0: float, T: float, h: float, v_max: float, creep: float = 0.0) -> float:
    """m: the path of a first-order lag v' = (u - v)/T (s) from v0 (m/s), straight, under the hold
    sampled every h (s), solved exactly over each step of constant u; the path counted as the
    measurement counts it (experiments._brake_cut: until |v| has stayed under the stop threshold
    for CONFIRM s, checked every BRAKE_CHUNK s, plus what travels beyond the creep after that)."""
    settle, authority = 2.0 * creep + 0.01 * v_max, max(4.0 * creep, 0.05 * v_max)
    threshold = max(experiments.STOP_FRACTION * v_max, experiments.CREEP_BAND * creep)
    chunk, confirm = round(experiments.BRAKE_CHUNK / h), round(experiments.CONFIRM / h)
    decay = math.exp(-h / T)
    x, v, anchor = 0.0, v0, None
    speeds = [v0]
    while True:
        for _ in range(chunk):
            if anchor is None and abs(v) <= settle:
                anchor = x
            if anchor is None:
                u = min(max(-HOLD_KD * v, -v_max), v_max)
            else:
                u = min(max(-HOLD_KP * (x - anchor) - HOLD_KD * v, -authority), authority)
            x, v = x + u * h + (v - u) * T * (1.0 - decay), u + (v - u) * decay
            speeds.append(v)
        a = np.abs(speeds)
        above = np.nonzero(a >= threshold)[0]
        stop = int(above[-1]) + 1 if above.size else 0
        if len(a) - 1 - stop >= confirm:
            def path(s):
                return h * (s.sum() - 0.5 * (s[0] + s[-1])) if len(s) > 1 else 0.0
            return float(path(a[:stop + 1]) + path(np.maximum(a[stop:] - creep, 0.0)))


def test_held_lag_stop_is_the_sampled_hold():
    """The independent solution itself: about T·v / (1 + k_d) below the command's limit v_max / k_d,
    where the lag is T / (1 + k_d); far less than a zero command's T·v; longer once u saturates."""
    T, h, v_max = T_LAG, 0.01, 0.5
    for v in (0.1, 0.2, 0.25):
        assert held_lag_stop(v, T, h, v_max) == pytest.approx(T * v / (1 + HOLD_KD), rel=0.05)
    assert held_lag_stop(0.5, T, h, v_max) > 0.5 * T / (1 + HOLD_KD) * 1.1
    assert held_lag_stop(0.5, T, h, v_max) < 0.5 * T / 2


def test_first_order_lag_stops_as_the_hold_law_says(lag_model):
    m = lag_model
    h = m.h_s
    assert h == 0.01
    expected = [held_lag_stop(v, T_LAG, h, 0.5) for v in m.speeds_m_s]
    for table in (m.forward_distance_m, m.reverse_distance_m):
        for v, d, want in zip(m.speeds_m_s[1:], table[1:], expected[1:]):
            assert d == pytest.approx(want, rel=0.01), v
            assert d < T_LAG * v  # the hold stops sooner than the paper's zero command
    for v, d in zip(m.speeds_m_s, np.maximum(m.forward_distance_m, m.reverse_distance_m)):
        assert m.stopping_distance(v) >= d
    # tight, not just safe: the margin (3 % + 1 mm, the 1 mm binding at the lowest grid speed) on the
    # lag, the slope of the unsaturated hold, and at v_max, where the saturated command sets the
    # quadratic term (in between the fit lag·v + v²/(2·decel) must bend over the kink at v_max/k_d)
    v1 = m.speeds_m_s[1]
    assert m.lag_s <= 1.03 * expected[1] / v1 + 0.001 / v1 and m.decel_m_s2 > 10
    assert m.stopping_distance(0.5) <= 1.03 * expected[-1] + 0.001
    assert m.creep_m_s < 1e-9 and m.creep_drift_10s_m < 1e-9  # a kinematic yaw does not push v
    again = BrakingModel.from_json(json.loads(json.dumps(m.to_json())))
    assert again.stopping_distance(0.37) == m.stopping_distance(0.37) and again.decel_m_s2 == m.decel_m_s2


def test_unicycle_table_grows_with_speed_and_creeps_only_when_turning():
    case = cases_from_scenario("scenarios/paper_four_robots.toml", "robot1")[0]
    with Driver(case.spec, case.h) as driver:
        turning = measure_braking(driver, 0.5, 1.0, 5)
        straight = measure_braking(driver, 0.5, 0.0, 5)
    for m in (turning, straight):
        for table in (m.forward_distance_m, m.reverse_distance_m, m.forward_time_s):
            assert all(b >= a for a, b in zip(table, table[1:]))
        for v, f, r in zip(m.speeds_m_s, m.forward_distance_m, m.reverse_distance_m):
            assert m.stopping_distance(v) >= max(f, r)
    assert turning.creep_m_s > 0.01 and turning.creep_drift_10s_m > 0.05
    assert straight.creep_m_s < 1e-6 and straight.creep_drift_10s_m < 1e-6
    # straight, under the hold u = -k_d v (at most v_max): the wheel torques stay at their limit,
    # deceleration a = 2 tau_max / (r_w m), down to the speed v1 where the PI's command
    # Kp_v (1 + k_d) v falls under the limit 2 tau_max / r_w, then a lag m / (Kp_v (1 + k_d)):
    # (v^2 - v1^2) / (2 a) + v1 m / (Kp_v (1 + k_d)) (0.346 m from 0.5 m/s; with k_d = 0, a zero
    # command, the same gives the 0.387 m the paper's cut takes); turning costs more
    mass, r_w, tau_max, kp = (float(case.spec.parameters[k]) for k in ("m", "r_w", "tau_max", "Kp_v"))
    force, v0 = 2 * tau_max / r_w, 0.5
    v1 = force / (kp * (1 + HOLD_KD))
    want = (v0 ** 2 - v1 ** 2) / (2 * force / mass) + v1 * mass / (kp * (1 + HOLD_KD))
    assert straight.forward_distance_m[-1] == pytest.approx(want, abs=0.01)
    assert turning.forward_distance_m[-1] > 2 * straight.forward_distance_m[-1]


def _held_after_cut(driver, n: int, omega: np.ndarray, model: BrakingModel, v_max: float) -> np.ndarray:
    """x, y (m) at t_n .. t_2n: v_max straight for n steps, then the robot held by the safe filter
    (v_ref = 0, alone, with the model's creep) step by step while omega_ref follows ``omega``."""
    braking_of_one = lvca.Braking(lag=model.lag_s, decel=model.decel_m_s2, creep=model.creep_m_s)
    state = lvca.HoldState(1)
    with driver.session() as session:
        session.advance(np.full(n, v_max), np.zeros(n), record=False)
        poses = []
        for k in range(n):
            x, y, theta = session.pose
            poses.append((x, y))
            u = lvca.lvca_filter_safe(np.array([[x, y]]), np.array([theta]), np.array([session.v]), np.zeros(1),
                                      1.0, v_max, 1.0, driver.h, 0.3, braking_of_one, state)
            session.advance(u, omega[n + k:n + k + 1], record=False)
        poses.append(session.pose[:2])
    return np.array(poses)


def test_two_robots_cut_head_on_at_the_disc_edge_stay_apart():
    """Face to face at the recommended radius, both at v_max, both cut at once and held by the safe
    filter, the command the braking was measured under (each its own FMU run)."""
    case = _kl_case()  # the default acceleration limit binds
    footprint = 0.3
    with Driver(case.spec, case.h) as driver:
        model = measure_braking(driver, 0.5, 1.0, 6)
        radius = model.radius(footprint, 0.5)
        n = 500
        runs = []
        for pattern in ("zero", "square"):
            w = braking.omega_pattern(pattern, 1.0, 0, 2 * n, case.h)
            runs.append(_held_after_cut(driver, n, np.concatenate((np.zeros(n), w[n:])), model, 0.5))
    a, b = runs
    # A from the origin along +x at the cut, B from 2·radius along -x, each run mirrored onto that line
    pa = a - a[0]
    pb = np.column_stack((2 * radius - (b[:, 0] - b[0, 0]), -(b[:, 1] - b[0, 1])))
    gap = np.min(np.hypot(*(pa - pb).T))
    assert gap >= 2 * footprint
    assert gap < 2 * footprint + 0.1  # the radius is not wildly more than it takes


def _scenario(tmp_path, name, radius, site="robot", delay=0.0, links=None, h=0.01):
    """Five KinematicLags on one plant (the start and ``links``, the delays, differ), at step ``h`` (s)."""
    robots = []
    for i in range(5):
        link = (links or {}).get(i)
        robots.append(textwrap.dedent(f"""
            [[robots]]
            name = "r{i + 1}"
            fmu = "{{fmus}}/2.0/KinematicLag.fmu"
            safety_radius = {radius!r}
            footprint_radius = 0.3
            v_max = 0.5
            goal = [{i}.0, 3.0]
            """) + (f"delays = {link}\n" if link else "") + textwrap.dedent(f"""
            [robots.parameters]
            start_x = {i}.0
            start_y = 0.0
            start_heading = 90.0
            [robots.operator]
            type = "scripted"
            v_ref = 0.0
            omega_ref = 0.0
            """) + KL_TABLE)
    text = textwrap.dedent(f"""
        name = "{name}"
        h = {h!r}
        t_end = 1.0
        delay = {delay!r}
        [filter]
        site = "{site}"
        """) + "".join(robots)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


#: s: the step of the counting tests below (every delay of theirs is a multiple of it; 5x the default,
#: for fewer FMU steps: what they check is which delays are counted, not the plant's numbers)
COARSE_H = 0.05


def test_analyze_counts_the_delays_and_the_site_once_per_case(tmp_path, capsys):
    case = _kl_case()
    with Driver(case.spec, COARSE_H) as driver:
        bare = measure_braking(driver, 0.5, 1.0).radius(0.3, 0.5)  # without any delay, at the scenarios' h
    radius = round(bare + 0.05, 6)  # enough without delay, not with 0.2 s (0.1 m at 0.5 m/s)
    links = {1: "{ command = { delay = 0.1 }, feedback = { delay = 0.1 } }",
             2: "{ command = { delay = 0.1, jitter = 0.05 } }"}
    operator = _scenario(tmp_path, "operator", radius, site="operator", links=links, h=COARSE_H)
    before = safety.analyses
    assert main([str(operator), "--out", str(tmp_path / "a")]) == 0
    assert safety.analyses == before + 1  # five robots that differ in start pose and delays: one analysis
    robots = json.loads((tmp_path / "a" / "analysis.json").read_text())["robots"]
    assert robots["r1"]["suffices"] and not robots["r2"]["suffices"]
    assert robots["r2"]["braking"]["delay_s"] == pytest.approx(0.2)
    assert robots["r3"]["braking"]["delay_s"] == pytest.approx(0.15)  # the jitter's worst
    assert robots["r2"]["recommended_safety_radius_m"] == pytest.approx(robots["r1"]["recommended_safety_radius_m"]
                                                                        + 0.5 * 0.2)
    for r in robots.values():  # the former keys stay
        assert {"lag_distance_m", "recommended_safety_radius_m", "max_v_for_radius_mps", "verdict", "loops",
                "deceleration_limit_mps2", "delay_s"} <= set(r)
        b = r["braking"]
        assert len(b["speeds_m_s"]) == braking.SPEEDS and set(b["model"]) == {"lag_s", "decel_m_s2", "creep_m_s",
                                                                               "delay_s"}
    report = (tmp_path / "a" / "report.md").read_text()
    assert "### Braking" in report and "site operator" in report and "command 0.1 s, feedback 0.1 s" in report
    # the same 0.2 s at site robot: not counted, the filter cuts on the true state there
    robot_site = _scenario(tmp_path, "robot", radius, site="robot", links=links, h=COARSE_H)
    top = _scenario(tmp_path, "top", radius, delay=0.2, h=COARSE_H)
    # analysis.json's content without its figures (the command line wrote them above)
    top_robots = json.loads(json.dumps(fleet_report.to_json([safety.analyse_case(c) for c in cases_from_scenario(top)],
                                                            str(top))))["robots"]
    assert not top_robots["r1"]["suffices"]  # the equivalent top-level delay says TOO SMALL, as r2 above
    assert top_robots["r1"]["recommended_safety_radius_m"] == pytest.approx(robots["r2"]["recommended_safety_radius_m"])
    assert "TOO SMALL" in capsys.readouterr().out
    cases = cases_from_scenario(robot_site)
    assert len(cases) == 1 and [r.delay for r in cases[0].robots] == [0.0] * 5


def test_lvca_analyze_fmu_writes_the_braking_entry_and_names_the_plant(tmp_path, capsys):
    # in this process (the exit status of a real lvca analyze process: tests/test_analysis_blackbox.py)
    from orchestrator.cli import main as lvca

    assert lvca(["analyze", "--fmu", str(fmu_path("KinematicLag", 2)), "--ports", KL_PORTS,
                 "--step", str(COARSE_H), "--out", str(tmp_path)]) == 0, capsys.readouterr().err
    assert "braking while turning B = " in capsys.readouterr().out
    report = (tmp_path / "report.md").read_text()
    assert "Plant of plant" not in report and "## Plant KinematicLag (`KinematicLag.fmu`)" in report
    assert "braking" in json.loads((tmp_path / "analysis.json").read_text())["robots"]["plant"]


def _write(path, data):
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


def test_load_braking_reads_each_robot_and_names_what_is_missing(tmp_path, lag_model):
    entry = lag_model.to_json()
    good = _write(tmp_path / "analysis.json", {"robots": {"a": {"braking": entry}, "b": {"braking": entry}}})
    models = load_braking(good, ["a", "b"])
    assert models["a"].lag_s == lag_model.lag_s and models["b"].creep_m_s == lag_model.creep_m_s
    with pytest.raises(AnalysisError, match=r"robot 'c' is missing.*lvca analyze SCENARIO"):
        load_braking(good, ["a", "c"])
    with pytest.raises(AnalysisError, match="cannot read"):
        load_braking(tmp_path / "none.json", ["a"])
    with pytest.raises(AnalysisError, match="not an analysis.json"):
        load_braking(_write(tmp_path / "x.json", [1, 2]), ["a"])
    old = _write(tmp_path / "old.json", {"robots": {"a": {"lag_distance_m": 0.3}}})
    with pytest.raises(AnalysisError, match=r"old.json.*robot 'a'.*robots.a.braking is missing"):
        load_braking(old, ["a"])
    broken = dict(entry, model={k: v for k, v in entry["model"].items() if k != "lag_s"})
    bad = _write(tmp_path / "bad.json", {"robots": {"a": {"braking": broken}}})
    with pytest.raises(AnalysisError, match=r"bad.json.*robot 'a'.*model.lag_s is missing"):
        load_braking(bad, ["a"])


def test_the_braking_cache_lives_in_the_per_user_cache_of_lvca_cosim(tmp_path, monkeypatch):
    """One cache folder for the project (FMUs, compiled loop, braking), so a user clears one folder."""
    from models.paths import user_cache_dir

    monkeypatch.delenv("LVCA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert startup.cache_dir() == user_cache_dir() / "braking"
    monkeypatch.setenv("LVCA_CACHE_DIR", str(tmp_path / "own"))
    assert startup.cache_dir() == tmp_path / "own"


def test_auto_braking_caches_by_plant(tmp_path, monkeypatch):
    from orchestrator import load_scenario

    monkeypatch.setenv("LVCA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(startup, "_MEMORY", {})
    monkeypatch.setattr(startup, "_MEASURED", {})
    sc = load_scenario(_scenario(tmp_path, "auto", 0.6, site="operator",
                                 links={1: "{ command = { delay = 0.1 } }"}, h=COARSE_H))
    count = experiments.measurements
    first = auto_braking(sc, sc.robots)
    assert experiments.measurements == count + 1  # five robots, one plant: r2 differs only in its delay
    assert first["r2"].delay_s == pytest.approx(0.1) and first["r1"].delay_s == 0.0
    assert first["r2"].lag_s == first["r1"].lag_s
    assert len(list((tmp_path / "cache").glob("*.json"))) == 2  # one file per key: the delays are in it
    assert auto_braking(sc, sc.robots)["r3"] is first["r3"]  # in memory
    monkeypatch.setattr(startup, "_MEMORY", {})
    monkeypatch.setattr(startup, "_MEASURED", {})
    again = auto_braking(sc, sc.robots)  # from disk, as a new process would
    assert experiments.measurements == count + 1
    assert again["r4"].to_json() == first["r4"].to_json()
    text = _scenario(tmp_path, "other", 0.6, h=COARSE_H).read_text().replace("start_heading = 90.0", "start_heading = 90.0\nT_v = 0.2")
    (tmp_path / "other.toml").write_text(text)
    changed = load_scenario(tmp_path / "other.toml")
    assert braking.cache_key(changed, changed.robots[0]) != braking.cache_key(sc, sc.robots[0])
    assert braking.cache_key(sc, sc.robots[0]) == braking.cache_key(sc, sc.robots[3])  # only the start differs
    auto_braking(changed, changed.robots[:1])
    assert experiments.measurements == count + 2
    for file in (tmp_path / "cache").glob("*.json"):  # a torn cache file is measured again
        file.write_text("{", encoding="utf-8")
    monkeypatch.setattr(startup, "_MEMORY", {})
    monkeypatch.setattr(startup, "_MEASURED", {})
    assert auto_braking(sc, sc.robots[:1])["r1"].to_json() == first["r1"].to_json()
    assert experiments.measurements == count + 3
    rewritten = tmp_path / "cache" / f"{braking.cache_key(sc, sc.robots[0])}.json"
    assert BrakingModel.from_json(json.loads(rewritten.read_text())).lag_s == first["r1"].lag_s  # rewritten whole
    assert math.isfinite(first["r1"].lag_s)
