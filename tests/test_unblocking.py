"""The human operator's unblocking (docs/operators.md, "Unblocking").

The sweep's stuck case — a robot parked at its goal on another's path — as a
two-robot LVCA run; the law itself on a fixed pose, from its definition; the
old model (patience = inf) against commands recorded before unblocking existed;
parameter validation, also through the CLI.
"""
from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator import operators
from orchestrator.api import simulate
from orchestrator.operators import HumanOperator, HumanParameters, build_source

ROOT = Path(__file__).resolve().parent.parent
H = 0.01
GOAL = (2.0, 0.3)  # the mover's goal, just left of the line through the parked robot


def stuck_case(operator: dict, t_end: float = 25.0) -> dict:
    """A robot driving from (-3, 0) to GOAL through a robot parked at its goal (0, 0), as in the
    sweep's arena episodes: Unicycles, safety radius 0.5 m, footprint 0.3 m, LVCA with tau = 5 s."""
    def robot(name, start, goal, seed):
        return {"name": name, "fmu": "{fmus}/2.0/Unicycle.fmu", "safety_radius": 0.5, "footprint_radius": 0.3,
                "v_max": 0.5, "goal": list(goal), "parameters": {"x0": start[0], "y0": start[1], "theta0": 0.0},
                "operator": {"type": "human", "seed": seed, **operator}}
    return {"name": "stuck", "h": H, "t_end": t_end, "start_delay": 0.0, "goal_tolerance": 0.2,
            "filter": {"method": "lvca", "tau": 5.0, "k_v": 25.0},
            "robots": [robot("mover", (-3.0, 0.0), GOAL, 1), robot("parked", (0.0, 0.0), (0.0, 0.0), 2)]}


def check_lvca_kept_omega_and_no_collision(result) -> None:
    for name in result.robots:
        assert np.max(np.abs(result.signal(name, "omega_new") - result.signal(name, "omega_ref"))) == 0.0
    gap = np.hypot(result.signal("mover", "x") - result.signal("parked", "x"),
                   result.signal("mover", "y") - result.signal("parked", "y"))
    assert gap.min() > 0.6  # the two footprints (0.3 m each) never touch


def test_a_robot_parked_on_the_path_blocks_the_old_model_for_good():
    result = simulate(stuck_case({"patience": math.inf}))
    assert result.completed
    summary = result.summary()["robots"]["mover"]
    assert summary["completion_time"] is None and summary["final_distance_to_goal"] > 2.0
    assert summary["stalled"]
    check_lvca_kept_omega_and_no_collision(result)


def test_with_the_default_unblocking_the_robot_drives_round_and_arrives():
    result = simulate(stuck_case({}))
    assert result.completed
    summary = result.summary()["robots"]["mover"]
    assert summary["completion_time"] is not None and summary["completion_time"] < 25.0
    check_lvca_kept_omega_and_no_collision(result)
    # round the parked robot on the right (the veer side): below it as it passes x = 0
    x, y = result.signal("mover", "x"), result.signal("mover", "y")
    assert y[np.argmin(np.abs(x))] < -0.5


def test_the_c_models_run_the_stuck_case_as_the_python_models(monkeypatch):
    if operators._operators is None:
        pytest.fail("orchestrator._operators is not built: python setup.py build_ext --inplace")
    c = simulate(stuck_case({}, t_end=20.0))
    monkeypatch.setattr(operators, "_operators", None)
    py = simulate(stuck_case({}, t_end=20.0))
    assert c.data.tobytes() == py.data.tobytes()


# -- the law on a fixed pose ---------------------------------------------------------------

def offsets(forces, **kw) -> np.ndarray:
    """Offset of θ_des from the bearing at each call, on a robot at rest at the origin facing the goal
    far along x: with K_θ = 1 and no saturation, ω_ref = −offset."""
    params = dict(goal=(1000.0, 0.0), k_theta=1.0, omega_max=100.0, reaction_delay=0.0,
                  noise_v=0.0, noise_omega=0.0)
    params.update(kw)
    op = HumanOperator(HumanParameters(**params), v_max=0.5)
    op.reset(H)
    return np.array([-op.step(k, k * H, 0.0, 0.0, 0.0, 0.0, 0.0, f)[1] for k, f in enumerate(forces)])


def test_held_force_turns_after_the_patience_to_the_veer_side_then_the_other():
    n_patience = 200  # 2 s of the default patience: blocked calls 1..200 are within it
    u = offsets([-5.0] * 2000)
    habit = 0.8  # veer_max at |f| >= f_sat
    assert np.all(u[:n_patience] == habit)
    step = 0.5 * H  # unblock_rate·h
    # from the call after the patience on: up at 0.5 rad/s from the habit to π/2, where the
    # last part-step lands ...
    k_max = int(np.argmax(u == math.pi / 2))
    assert k_max - (n_patience - 1) == math.ceil((math.pi / 2 - habit) / step)
    up = np.diff(u[n_patience - 1:k_max + 1])
    assert np.allclose(up[:-1], step, atol=1e-12) and 0 < up[-1] <= step
    # ... held there for another patience (200 more calls) while still blocked, then down at the
    # same rate to −π/2 on the other side
    assert np.all(u[k_max:k_max + 201] == math.pi / 2)
    k_min = int(np.argmax(u == -math.pi / 2))
    assert k_min - (k_max + 200) == math.ceil(math.pi / step)
    down = np.diff(u[k_max + 200:k_min + 1])
    assert np.allclose(down[:-1], -step, atol=1e-12) and -step <= down[-1] < 0
    assert np.all(u[k_min:k_min + 201] == -math.pi / 2) and u[k_min + 202] > -math.pi / 2


def test_free_for_the_release_time_the_turn_goes_back_to_the_habit():
    forces = [-5.0] * 400 + [0.0] * 1000
    u = offsets(forces)
    k_free = 400
    turned = u[k_free - 1]
    assert turned > 0.8
    # held while the release time (2 s) runs, then back at 0.5 rad/s to the habit, 0 without force
    assert np.all(u[k_free:k_free + 199] == turned)
    assert np.allclose(np.diff(u[k_free + 198:k_free + 198 + int(turned / (0.5 * H))]), -0.5 * H, atol=1e-12)
    assert np.all(u[-200:] == 0.0)


def test_a_force_below_the_threshold_never_unblocks():
    forces = [-2.9] * 3000
    assert np.all(offsets(forces) == 0.8 * 2.9 / 5.0)
    assert offsets([-3.1] * 3000).max() == pytest.approx(math.pi / 2)


def test_a_left_veer_turns_left_first():
    u = offsets([-5.0] * 700, veer_max=-0.4)
    assert np.all(u[:200] == -0.4) and u.min() == -math.pi / 2 and u.max() == -0.4


def test_patience_inf_is_the_model_before_unblocking_bit_for_bit():
    rows = np.loadtxt(ROOT / "tests" / "data" / "human_operator_without_unblocking.csv", delimiter=",",
                      comments="#", skiprows=3)

    def drive(**kw):
        op = HumanOperator(HumanParameters(goal=(4.0, 1.0), seed=7, **kw), v_max=0.5)
        op.reset(H)
        out, theta = [], 0.0
        for k, f, _, _ in rows:
            v, w = op.step(int(k), k * H, 0.0, 0.0, theta, 0.0, 0.0, float(f))
            theta += H * w
            out.append((v, w))
        return np.array(out)

    assert drive(patience=math.inf).tobytes() == np.ascontiguousarray(rows[:, 2:]).tobytes()
    assert not np.array_equal(drive(), rows[:, 2:])  # the default does turn on this drive


# -- validation ----------------------------------------------------------------------------

@pytest.mark.parametrize("key, value, words", [
    ("patience", -1.0, "inf to switch unblocking off"),
    ("patience", math.nan, ">= 0"),
    ("unblock_max", 0.0, "(0, π]"),
    ("unblock_max", 4.0, "(0, π]"),
    ("unblock_rate", 0.0, "positive"),
    ("unblock_force", -1.0, ">= 0"),
    ("unblock_release", math.inf, ">= 0"),
])
def test_bad_unblocking_parameters_are_named(tmp_path, key, value, words):
    source, problems = build_source({"type": "human", key: value}, scenario_file=tmp_path / "s.toml",
                                    key="robots[0].operator", v_max=0.5, goal_default=(1.0, 0.0))
    assert source is None and len(problems) == 1
    assert problems[0].key == f"robots[0].operator.{key}" and words in problems[0].message
    with pytest.raises(ValueError, match=key):
        HumanParameters(goal=(0.0, 0.0), **{key: value})


def test_patience_inf_in_a_scenario_file_and_a_bad_value_through_the_cli(tmp_path):
    import tomllib
    from orchestrator import load_scenario

    text = (ROOT / "scenarios" / "paper_four_robots.toml").read_text(encoding="utf-8")
    assert text.count("\npatience = inf") == 4  # the paper's operators: no unblocking turn
    text = re.sub(r"\npatience = [^\n]*", "", text)
    scenario = tmp_path / "s.toml"
    # every robot's operator table gets the key, after its type line
    scenario.write_text(text.replace('type = "human"', 'type = "human"\npatience = inf'), encoding="utf-8")
    loaded = load_scenario(scenario)
    humans = [r for r in tomllib.loads(text)["robots"] if r["operator"]["type"] == "human"]
    assert [r.operator["patience"] for r in loaded.robots if r.operator["type"] == "human"] == \
        [math.inf] * len(humans)
    scenario.write_text(text.replace('type = "human"', 'type = "human"\npatience = -2'), encoding="utf-8")
    run = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(scenario), "--out",
                          str(tmp_path / "run")], capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 2
    assert "operator.patience = -2" in run.stderr and "inf to switch unblocking off" in run.stderr
