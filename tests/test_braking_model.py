"""analysis.braking: the plant's braking model, measured as a black box, and its use in lvca analyze.

Independent solutions: a first-order lag v' = -v/T stops within the path ∫ v e^{-t/T} dt = T·v
(KinematicLag with its acceleration limit lifted); two robots cut head-on at the edge of their
discs, driven as separate FMU runs and put face to face here, stay apart.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from analysis import braking, safety
from analysis.braking import experiments, startup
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


def test_first_order_lag_stops_within_T_times_v(lag_model):
    m = lag_model
    for table in (m.forward_distance_m, m.reverse_distance_m):
        for v, d in zip(m.speeds_m_s[1:], table[1:]):
            assert d == pytest.approx(T_LAG * v, rel=0.01)
    for v, d in zip(m.speeds_m_s, np.maximum(m.forward_distance_m, m.reverse_distance_m)):
        assert m.stopping_distance(v) >= d
    # tight, not just safe: the margin (2 % + 1 mm, the 1 mm binding at the lowest grid speed)
    assert m.lag_s <= 1.03 * T_LAG + 0.001 / m.speeds_m_s[1] and m.decel_m_s2 > 10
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
    # straight, the table is the lag distance of the cut (0.386 m from 0.5 m/s); turning costs more
    assert straight.forward_distance_m[-1] == pytest.approx(0.389, abs=0.01)
    assert turning.forward_distance_m[-1] > 2 * straight.forward_distance_m[-1]


def test_two_robots_cut_head_on_at_the_disc_edge_stay_apart():
    """Face to face at the recommended radius, both at v_max, both cut at once (each its own FMU run)."""
    case = _kl_case()  # the default acceleration limit binds
    footprint = 0.3
    with Driver(case.spec, case.h) as driver:
        model = measure_braking(driver, 0.5, 1.0, 6)
        radius = model.radius(footprint, 0.5)
        n = 500
        runs = []
        for pattern in ("zero", "square"):
            w = braking.omega_pattern(pattern, 1.0, 0, 2 * n, case.h)
            runs.append(driver.run(np.concatenate((np.full(n, 0.5), np.zeros(n))), np.concatenate((np.zeros(n), w[n:]))))
    a, b = runs
    # A from the origin along +x at the cut, B from 2·radius along -x, each run mirrored onto that line
    pa = np.column_stack((a.x - a.x[n], a.y - a.y[n]))[n:]
    pb = np.column_stack((2 * radius - (b.x - b.x[n]), -(b.y - b.y[n])))[n:]
    gap = np.min(np.hypot(*(pa - pb).T))
    assert gap >= 2 * footprint
    assert gap < 2 * footprint + 0.1  # the radius is not wildly more than it takes


def _scenario(tmp_path, name, radius, site="robot", delay=0.0, links=None):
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
        h = 0.01
        t_end = 1.0
        delay = {delay!r}
        [filter]
        site = "{site}"
        """) + "".join(robots)
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_analyze_counts_the_delays_and_the_site_once_per_case(tmp_path, capsys):
    case = _kl_case()
    with Driver(case.spec, case.h) as driver:
        bare = measure_braking(driver, 0.5, 1.0).radius(0.3, 0.5)  # without any delay
    radius = round(bare + 0.05, 6)  # enough without delay, not with 0.2 s (0.1 m at 0.5 m/s)
    links = {1: "{ command = { delay = 0.1 }, feedback = { delay = 0.1 } }",
             2: "{ command = { delay = 0.1, jitter = 0.05 } }"}
    operator = _scenario(tmp_path, "operator", radius, site="operator", links=links)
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
    robot_site = _scenario(tmp_path, "robot", radius, site="robot", links=links)
    top = _scenario(tmp_path, "top", radius, delay=0.2)
    assert main([str(top), "--out", str(tmp_path / "b")]) == 0
    top_robots = json.loads((tmp_path / "b" / "analysis.json").read_text())["robots"]
    assert not top_robots["r1"]["suffices"]  # the equivalent top-level delay says TOO SMALL, as r2 above
    assert top_robots["r1"]["recommended_safety_radius_m"] == pytest.approx(robots["r2"]["recommended_safety_radius_m"])
    assert "TOO SMALL" in capsys.readouterr().out
    cases = cases_from_scenario(robot_site)
    assert len(cases) == 1 and [r.delay for r in cases[0].robots] == [0.0] * 5


def test_lvca_analyze_fmu_writes_the_braking_entry_and_names_the_plant(tmp_path):
    result = subprocess.run([sys.executable, "-m", "orchestrator.cli", "analyze", "--fmu", str(fmu_path("KinematicLag", 2)),
                             "--ports", KL_PORTS, "--out", str(tmp_path)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "braking while turning B = " in result.stdout
    report = (tmp_path / "report.md").read_text()
    assert "Plant of plant" not in report and "## Plant `KinematicLag.fmu`" in report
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


def test_auto_braking_caches_by_plant(tmp_path, monkeypatch):
    from orchestrator.scenario import load_scenario

    monkeypatch.setenv("LVCA_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(startup, "_MEMORY", {})
    monkeypatch.setattr(startup, "_MEASURED", {})
    sc = load_scenario(_scenario(tmp_path, "auto", 0.6, site="operator",
                                 links={1: "{ command = { delay = 0.1 } }"}))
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
    text = _scenario(tmp_path, "other", 0.6).read_text().replace("start_heading = 90.0", "start_heading = 90.0\nT_v = 0.2")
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
