"""NH-ORCA (lvca.nhorca, the nh-orca block): its guarantees, and the method in runs, compare and sweeps."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import linprog, minimize

import orchestrator as oc
from lvca import nhorca
from lvca.orca import det
from models import build
from orchestrator.avoidance import NHORCABlock
from orchestrator.cli import DEFAULT_SCENARIO, main
from orchestrator.run import read_signals

ROOT = Path(__file__).resolve().parent.parent
# (T s, epsilon m, v_max m/s, omega_max rad/s): the defaults, a quick turner, a slow one, a tight error
PARAMETERS = [(0.5, 0.1, 0.5, 1.0), (0.2, 0.05, 1.0, 3.0), (1.0, 0.3, 0.5, 0.5), (0.5, 0.01, 2.0, 10.0)]


@pytest.fixture(scope="module", autouse=True)
def fmus():
    build.ensure_built(quiet=True)


def inside(poly, heading, reverse, velocities, tol=1e-12):
    p, d = poly.lines_at(heading, reverse)
    viol = d[None, :, 0] * (p[None, :, 1] - velocities[:, None, 1]) - d[None, :, 1] * (p[None, :, 0] - velocities[:, None, 0])
    return (viol <= tol).all(axis=1)


def unicycle_error(u, theta0, v, omega, turn, extra=1.0):
    """Largest distance (m) between the unicycle under (v, omega) for ``turn`` s, then (|u|, 0)
    along its new heading for ``extra`` s, and the holonomic motion u t; integrated by scipy."""
    def f(t, s, vv, ww):
        return [vv * math.cos(s[2]), vv * math.sin(s[2]), ww]

    arc = solve_ivp(f, (0.0, turn), [0.0, 0.0, theta0], args=(v, omega), rtol=1e-11, atol=1e-12,
                    t_eval=np.linspace(0.0, turn, 201))
    speed = math.copysign(math.hypot(*u), v) if v != 0.0 else math.hypot(*u)
    line = solve_ivp(f, (turn, turn + extra), arc.y[:, -1], args=(speed, 0.0), rtol=1e-11, atol=1e-12,
                     t_eval=np.linspace(turn, turn + extra, 21))
    t = np.concatenate([arc.t, line.t])
    xy = np.concatenate([arc.y[:2], line.y[:2]], axis=1).T
    return float(np.hypot(*(xy - t[:, None] * np.asarray(u)).T).max())


# --------------------------------------------------------------------------
# The tracking controller and P^AHV
# --------------------------------------------------------------------------

@pytest.mark.parametrize("T, eps, v_max, omega_max", PARAMETERS)
def test_velocities_in_the_polygon_are_tracked_within_epsilon(T, eps, v_max, omega_max):
    rng = np.random.default_rng(int(1000 * T + 100 * eps))
    poly = nhorca.ahv_polygon(T, eps, v_max, omega_max)
    for reverse in (False, True):
        theta = rng.uniform(-math.pi, math.pi)
        cand = rng.uniform(-v_max, v_max, (5000, 2))
        u_all = cand[inside(poly, theta, reverse, cand)][:25]
        assert len(u_all) >= 5
        v, w = nhorca.tracking_commands(u_all, np.full(len(u_all), theta), np.full(len(u_all), reverse),
                                        T, omega_max, v_max)
        assert (np.abs(v) <= v_max).all() and (np.abs(w) <= omega_max).all()
        assert ((v <= 0) if reverse else (v >= 0)).all()
        for u, vi, wi in zip(u_all, v, w):
            back = math.pi if reverse else 0.0
            theta_h = math.remainder(math.atan2(u[1], u[0]) - theta - back, 2 * math.pi)
            turn = max(T, abs(theta_h) / omega_max)
            assert wi * turn == pytest.approx(theta_h, abs=1e-12)  # heading of u reached at T_i
            err = unicycle_error(u, theta, vi, wi, turn)
            assert err <= eps * (1 + 1e-7), (u, err)
            assert err == pytest.approx(float(nhorca.tracking_error(math.hypot(*u), theta_h, T, omega_max)),
                                        abs=1e-8)


@pytest.mark.parametrize("T, eps, v_max, omega_max", PARAMETERS)
def test_the_polygon_is_convex_inside_the_trackable_set_and_reaches_its_bound(T, eps, v_max, omega_max):
    poly = nhorca.ahv_polygon(T, eps, v_max, omega_max)
    angles = np.linspace(-math.pi, math.pi, 4001)
    u = np.column_stack([np.cos(angles), np.sin(angles)])
    # the polygon's reach along each angle, by bisection on membership (independent of its lines' algebra)
    lo, hi = np.zeros(len(angles)), np.full(len(angles), v_max * 1.01)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        ok = inside(poly, 0.0, False, u * mid[:, None])
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    allowed = nhorca.max_trackable_speed(angles, T, eps, v_max, omega_max)
    assert (lo <= allowed * (1 + 1e-9)).all()
    # a vertex where the error bound binds is tracked with error epsilon * scale: the bound is tight
    tight = (allowed < v_max * 0.99)
    assert tight.any() and (lo[tight] / allowed[tight]).max() > 0.999
    # convex: the midpoint of any two members is a member
    rng = np.random.default_rng(7)
    members = (u * lo[:, None])[rng.integers(0, len(angles), (2000, 2))] * 0.999999
    assert inside(poly, 0.0, False, members.mean(axis=1), tol=1e-12).all()
    assert nhorca.ahv_polygon(T, eps, 0.0, omega_max) is None


def test_arc_speed_and_error_formulas():
    # v* minimises the end-of-arc distance: brute force over the arc speed
    for theta_h in (0.3, 1.2, -2.5, 3.0):
        T = 0.7
        speeds = np.linspace(0.0, 1.0, 100001)
        a = speeds * T / theta_h
        end = np.column_stack([a * math.sin(theta_h), a * (1 - math.cos(theta_h))])
        target = T * np.array([math.cos(theta_h), math.sin(theta_h)])
        best = speeds[np.argmin(np.hypot(*(end - target).T))]
        assert float(nhorca.arc_speed_factor(theta_h)) == pytest.approx(best, abs=2e-5)
    assert float(nhorca.arc_speed_factor(0.0)) == 1.0 and float(nhorca.arc_speed_factor(math.pi)) < 1e-15


# --------------------------------------------------------------------------
# NH-ORCA on random scenes
# --------------------------------------------------------------------------

def random_scene(rng, n):
    pos = rng.uniform(-1.8, 1.8, (n, 2))
    theta = rng.uniform(-math.pi, math.pi, n)
    speed = rng.uniform(0.0, 0.5, n)
    vel = speed[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    goal_dir = -pos / np.maximum(np.hypot(*pos.T), 1e-9)[:, None]  # everyone at the centre: conflicts
    pref = rng.uniform(0.2, 0.5, n)[:, None] * goal_dir
    return pos, vel, pref, theta, rng.random(n) < 0.2


def test_the_chosen_velocity_is_optimal_inside_the_polygon_and_the_half_planes_or_the_fallback():
    T, eps, v_max, omega_max = PARAMETERS[0]
    poly = nhorca.ahv_polygon(T, eps, v_max, omega_max)
    rng = np.random.default_rng(3)
    fallbacks = feasible = 0
    for _ in range(40):
        n = int(rng.integers(2, 7))
        pos, vel, pref, theta, reverse = random_scene(rng, n)
        res = nhorca.nh_orca_velocities(pos, vel, pref, theta, reverse, np.full(n, 0.35), eps, [poly] * n,
                                        np.full(n, v_max), 5.0, 0.01)
        for i in range(n):
            u = res.velocities[i]
            hp = res.half_planes[i]
            hard_p, hard_d = poly.lines_at(theta[i], bool(reverse[i]))
            assert (det(hard_d, hard_p - u) <= 1e-9).all()  # always trackable
            soft = hp.violation(u)
            normal = np.column_stack([hp.directions[:, 1], -hp.directions[:, 0]])
            offset = (normal * hp.points).sum(axis=1)
            hard_n = np.column_stack([hard_d[:, 1], -hard_d[:, 0]])
            hard_b = (hard_n * hard_p).sum(axis=1)
            if not res.fallback[i]:
                feasible += 1
                assert soft.max(initial=0.0) <= 1e-9
                cons = {"type": "ineq", "fun": lambda x: np.concatenate([offset - normal @ x, hard_b - hard_n @ x])}
                ref = minimize(lambda x: np.sum((x - pref[i]) ** 2), np.zeros(2), constraints=[cons],
                               method="SLSQP", options={"ftol": 1e-14, "maxiter": 500})
                assert np.hypot(*(u - pref[i])) <= np.hypot(*(ref.x - pref[i])) + 1e-6
            else:
                fallbacks += 1
                # the 3-D LP: min t with normal.v - offset <= t, hard lines strict
                a = np.vstack([np.column_stack([normal, -np.ones(len(offset))]),
                               np.column_stack([hard_n, np.zeros(len(hard_b))])])
                lp = linprog([0, 0, 1], A_ub=a, b_ub=np.concatenate([offset, hard_b]),
                             bounds=[(None, None)] * 3, method="highs")
                assert lp.status == 0 and lp.fun > 0
                assert res.violation[i] == pytest.approx(lp.fun, abs=1e-7)
            if res.preferred_free[i]:
                assert (hp.violation(pref[i]) <= 0).all()
    assert feasible > 20 and fallbacks > 0


def test_the_block_passes_commands_through_without_conflict_and_respects_the_limits():
    from orchestrator.units import Bus

    bus = Bus(["a", "b", "c"])
    block = NHORCABlock([0.5] * 3, [0.5] * 3, 5.0, T=0.5, epsilon=0.1, omega_max=1.0)
    block.start(bus, 0.01, 0.0)
    rng = np.random.default_rng(11)
    acted = 0
    for _ in range(60):
        bus["x"][:], bus["y"][:] = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        bus["theta"][:] = rng.uniform(-math.pi, math.pi, 3)
        bus["v"][:] = rng.uniform(0, 0.5, 3)
        bus["v_ref"][:], bus["omega_ref"][:] = rng.uniform(-0.5, 0.5, 3), rng.uniform(-1, 1, 3)
        block.step(0, 0.0)
        same = (bus["v_filter"] == bus["v_ref"]) & (bus["omega_filter"] == bus["omega_ref"])
        acted += int((~same).sum())
        assert (np.abs(bus["v_filter"]) <= 0.5).all() and (np.abs(bus["omega_filter"]) <= 1.0).all()
        # it never drives a robot against its operator's direction of travel
        assert (bus["v_filter"] * bus["v_ref"] >= 0).all()
    assert acted > 10
    bus["x"][:], bus["y"][:] = [-10.0, 0.0, 10.0], [0.0, 10.0, 0.0]  # far apart: no conflict
    bus["v_ref"][:], bus["omega_ref"][:] = [0.3, -0.2, 0.5], [0.4, -0.9, 0.0]
    block.step(0, 0.0)
    assert np.array_equal(bus["v_filter"], bus["v_ref"]) and np.array_equal(bus["omega_filter"], bus["omega_ref"])


def test_static_obstacles_are_hard_like_the_polygon():
    from lvca import Obstacles

    T, eps, v_max, omega_max = PARAMETERS[0]
    poly = nhorca.ahv_polygon(T, eps, v_max, omega_max)
    obstacles = Obstacles.from_shapes(circles=[((0.0, 0.0), 0.3)], segments=[((-3.0, 1.2), (3.0, 1.2))])
    rng = np.random.default_rng(5)
    hard_held = relaxed = 0
    for _ in range(40):
        n = int(rng.integers(1, 5))
        pos, vel, pref, theta, reverse = random_scene(rng, n)
        pos[:, 1] = np.minimum(pos[:, 1], 0.55)  # below the wall, some within reach of it
        res = nhorca.nh_orca_velocities(pos, vel, pref, theta, reverse, np.full(n, 0.35), eps, [poly] * n,
                                        np.full(n, v_max), 5.0, 0.01, obstacles)
        for i in range(n):
            u, hp = res.velocities[i], res.half_planes[i]
            hard_p, hard_d = poly.lines_at(theta[i], bool(reverse[i]))
            assert (det(hard_d, hard_p - u) <= 1e-9).all()
            obstacle = hp.neighbours < 0
            viol = hp.violation(u)
            if not res.fallback[i]:
                assert viol.max(initial=0.0) <= 1e-9
                continue
            # hard obstacle lines, unless they alone leave nothing of the polygon
            hard_n = np.column_stack([hard_d[:, 1], -hard_d[:, 0]])
            obst_n = np.column_stack([hp.directions[obstacle, 1], -hp.directions[obstacle, 0]])
            obst_b = (obst_n * hp.points[obstacle]).sum(axis=1)
            alone = linprog([0, 0], A_ub=np.vstack([hard_n, obst_n]),
                            b_ub=np.concatenate([(hard_n * hard_p).sum(axis=1), obst_b]),
                            bounds=[(None, None)] * 2, method="highs")
            if alone.status == 0:
                hard_held += 1
                assert viol[obstacle].max(initial=0.0) <= 1e-9
            else:
                relaxed += 1
    assert hard_held > 0
    block = NHORCABlock([0.5], [0.5], 5.0, obstacles=obstacles)
    assert block.obstacles is obstacles


def test_a_robot_passes_the_corridor_pillar_at_safety_radius_plus_epsilon():
    import tomllib

    spec = tomllib.loads((ROOT / "scenarios" / "corridor_pillar.toml").read_text(encoding="utf-8"))
    spec["filter"]["method"], spec["t_end"] = "nh-orca", 14.0  # the pillar is passed at about 11 s
    result = oc.simulate(oc.load_scenario(spec, base_dir=ROOT / "scenarios"))
    obstacles = result.summary()["obstacles"]
    assert result.completed and obstacles["contacts"]["events"] == 0
    robot = spec["robots"][0]
    # the footprint keeps safety_radius + epsilon - footprint_radius from the pillar (0.2 m), to ~1 mm
    assert obstacles["min_clearance"] == pytest.approx(robot["safety_radius"] + 0.1 - robot["footprint_radius"],
                                                       abs=2e-3)
    assert result["robot1", "x"][-1] > 1.0  # past the pillar


# --------------------------------------------------------------------------
# In runs: a head-on pair, the paper's four robots, a sweep
# --------------------------------------------------------------------------

def test_a_head_on_pair_passes_by_turning():
    # 0.1 m off the line: exactly on it, ORCA's half-planes only slow both down (the cut-off
    # circle is hit straight on) until rounding breaks the symmetry
    def robot(name, x0, y0, theta0):
        return {"name": name, "fmu": "{fmus}/2.0/Unicycle.fmu", "safety_radius": 0.5, "footprint_radius": 0.3,
                "parameters": {"x0": x0, "y0": y0, "theta0": theta0},
                "operator": {"type": "scripted", "v_ref": {"type": "step", "t": 1.0, "value": 0.4},
                             "omega_ref": 0.0}}
    spec = {"name": "straight", "h": 0.01, "t_end": 16.0, "filter": {"method": "nh-orca"},
            "robots": [robot("west", -3.0, 0.0, 0.0), robot("east", 3.0, 0.1, math.pi)]}
    result = oc.simulate(spec)
    assert result.completed and result.summary()["footprint_overlaps"]["count"] == 0
    gap = np.hypot(result["west", "x"] - result["east", "x"], result["west", "y"] - result["east", "y"])
    assert gap.min() > 2 * (0.5 + 0.1) - 0.01  # the enlarged discs (safety radius + epsilon) kept apart
    assert result["west", "x"][-1] > 2.0 and result["east", "x"][-1] < -2.0  # they passed each other
    assert np.abs(result["west", "omega_new"] - result["west", "omega_ref"]).max() > 0.1
    assert np.abs(result["west", "v_new"]).max() <= 0.5 + 1e-12


def test_compare_on_the_paper_scenario_nh_orca_turns_lvca_does_not(tmp_path):
    out = tmp_path / "cmp"
    assert main(["compare", str(DEFAULT_SCENARIO), "--methods", "lvca,nh-orca", "--out", str(out), "--quiet"]) == 0
    table = json.loads((out / "comparison.json").read_text())
    assert table["nh-orca"]["overlap events"] == 0 and table["lvca"]["overlap events"] == 0
    assert table["nh-orca"]["ω dev. max"] > 0.1 and table["lvca"]["ω dev. max"] == 0
    assert "| nh-orca |" in (out / "comparison.md").read_text()
    sig = read_signals(out / "nh-orca" / "signals.csv")
    for r in ("robot1", "robot2", "robot3", "robot4"):
        acted = sig[f"{r}.omega_new"] != sig[f"{r}.omega_ref"]
        assert (np.abs(sig[f"{r}.omega_new"][acted]) <= 1.0 + 1e-12).all()
        assert (np.abs(sig[f"{r}.v_new"]) <= 0.5 + 1e-12).all()
    lv = read_signals(out / "lvca" / "signals.csv")
    assert all(np.array_equal(lv[f"{r}.omega_new"], lv[f"{r}.omega_ref"]) for r in ("robot1", "robot2"))


def test_the_loader_checks_the_nh_keys_through_the_cli(tmp_path):
    text = DEFAULT_SCENARIO.read_text(encoding="utf-8").replace(
        "[filter]\n", '[filter]\nmethod = "nh-orca"\nnh_T = -0.5\nnh_epsilon = 0\n', 1)
    path = tmp_path / "bad.toml"
    path.write_text(text.replace('fmu = "{fmus}', f'fmu = "{ROOT}/fmus'), encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--out", str(tmp_path / "r")],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert "filter.nh_T" in done.stderr and "-0.5" in done.stderr and "filter.nh_epsilon" in done.stderr


def test_a_tiny_sweep_accepts_nh_orca(tmp_path):
    path = tmp_path / "nh.jsonl"
    done = subprocess.run([sys.executable, "-m", "orchestrator.cli", "sweep", "--episodes", "1", "--robots", "2",
                           "--t-end", "6", "--arena", "5", "--methods", "lvca,nh-orca", "--workers", "1",
                           "--quiet", "--results", str(path)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    records = [json.loads(line) for line in path.read_text().splitlines()[1:]]
    assert sorted(r["method"] for r in records) == ["lvca", "nh-orca"]
    assert all(r.get("error") is None for r in records)
    assert "nh-orca" in done.stdout


def test_a_robot_with_v_max_zero_is_given_the_zero_velocity():
    poly = nhorca.ahv_polygon(0.5, 0.1, 0.5, 1.0)
    res = nhorca.nh_orca_velocities([[0.0, 0.0], [1.5, 0.0]], [[0.0, 0.0], [-0.4, 0.0]], [[0.3, 0.0], [-0.4, 0.0]],
                                    [0.0, math.pi], [False, False], [0.5, 0.5], 0.1, [None, poly], [0.0, 0.5],
                                    5.0, 0.01)
    assert np.array_equal(res.velocities[0], [0.0, 0.0]) and not res.preferred_free.any()
    assert res.violation[0] > 0 and res.velocities[1][0] > -0.4  # the other one yields
