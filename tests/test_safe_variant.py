"""The safe variant through the CLI, on the project's Unicycle FMU with its braking measured at
start-up (filter.braking = "auto"): the three mechanisms that let footprints overlap with the
paper's filter (docs/method.md, "The safe variant"), each scripted, against the paper variant;
contacts flagged in summary.json and the report; safety_radius = "auto"; bad keys."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from _in_process import lvca_main

PROJECT = Path(__file__).resolve().parents[1]


def lvca(*args, cwd=None):
    """``lvca ARGS`` in process (none of these cases is about the process): exit status, stdout, stderr."""
    return lvca_main(*args, cwd=cwd or PROJECT)


def _robot(name, x, y, theta, v_ref, omega_ref, extra=""):
    return f'''
[[robots]]
name = "{name}"
fmu = "{{fmus}}/2.0/Unicycle.fmu"
{extra}
[robots.parameters]
x0 = {x}
y0 = {y}
theta0 = {theta}
[robots.operator]
type = "scripted"
v_ref = {v_ref}
omega_ref = {omega_ref}
'''


def _scenario(tmp_path, name, variant, t_end, robots, start_delay=0.0):
    text = f'name = "{name}"\nh = 0.01\nt_end = {t_end}\nstart_delay = {start_delay}\n' \
           f'[filter]\nvariant = "{variant}"\n' + "".join(robots)
    path = tmp_path / f"{name}_{variant}.toml"
    path.write_text(text)
    return path


def _run(tmp_path, path):
    out = tmp_path / (path.stem + "_run")
    r = lvca("run", path, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    with open(out / "signals.csv", newline="") as f:
        rows = list(csv.reader(f))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    signals = {k: data[:, i] for i, k in enumerate(head)}
    return signals, json.loads((out / "summary.json").read_text()), r


def _gap(s, a="A", b="B", footprints=0.6):
    return np.hypot(s[f"{b}.x"] - s[f"{a}.x"], s[f"{b}.y"] - s[f"{a}.y"]) - footprints


CREEP = [_robot("A", 0.0, 0.0, 0.0, 0.5, '[{ type = "sine", amplitude = 1.0, frequency = 0.5 }]'),
         _robot("B", 0.9, 0.0, 0.0, 0.0, 0.0)]


def test_creep_while_held_loses_at_most_2_cm_in_60_s(tmp_path):
    """A held 0.9 m behind B at v_ref = 0.5 only turns (omega_ref a +-1 rad/s sine) for 60 s."""
    safe, summary, _ = _run(tmp_path, _scenario(tmp_path, "creep", "safe", 60.0, CREEP))
    gap = _gap(safe)
    assert gap[0] - gap.min() <= 0.02, f"the gap lost {gap[0] - gap.min():.4f} m"
    assert summary["footprint_overlaps"]["count"] == 0 and summary["variant"] == "safe"
    # omega is the operator's, untouched
    assert np.array_equal(safe["A.omega_filter"], safe["A.omega_ref"])
    paper, summary, r = _run(tmp_path, _scenario(tmp_path, "creep", "paper", 60.0, CREEP))
    assert _gap(paper).min() < 0, "the paper variant is expected to creep into contact"
    # every contact flagged: robots, time, depth, variant
    o = summary["footprint_overlaps"]
    assert o["variant"] == "paper" and o["pairs"][0]["pair"] == ["A", "B"]
    first = o["pairs"][0]["first_time"]
    assert abs(first - paper["time"][np.flatnonzero(_gap(paper) < 0)[0]]) < 1e-9
    assert abs(o["pairs"][0]["max_depth"] + _gap(paper).min()) < 1e-9
    assert "CONTACT A and B" in r.stdout and "'paper'" in r.stdout


def test_two_robots_cut_at_once_inside_the_disc(tmp_path):
    """Side by side 0.78 m apart (inside each other's 0.5 m disc), both driving +x, then both turn
    toward each other: with the paper's filter both are cut too late (out-out lets them run)."""
    turn_in = '[{ type = "step", t = 4.0, value = -1.0 }, { type = "step", t = 5.2, value = 1.0 }]'
    turn_in_b = '[{ type = "step", t = 4.0, value = 1.0 }, { type = "step", t = 5.2, value = -1.0 }]'
    robots = [_robot("A", 0.0, 0.39, 0.0, 0.5, turn_in), _robot("B", 0.0, -0.39, 0.0, 0.5, turn_in_b)]
    safe, summary, _ = _run(tmp_path, _scenario(tmp_path, "pair", "safe", 10.0, robots))
    assert _gap(safe).min() >= 0.0 and summary["footprint_overlaps"]["count"] == 0
    paper, _, _ = _run(tmp_path, _scenario(tmp_path, "pair", "paper", 10.0, robots))
    assert _gap(paper).min() < _gap(safe).min() - 0.05


def test_out_out_release_is_bounded_by_the_stop(tmp_path):
    """The out-out rule: A at rest just outside the safety distance behind B at rest: neither heads
    toward the other, equal speeds make the lower index (A) the obstacle, so B adapts and A is
    released to its full v_ref for the step (again each time its speed returns to 0). The safe
    variant's bound holds that release to what A can still stop from."""
    robots = [_robot("A", -0.05, 0.0, 0.0, 0.5, 0.0), _robot("B", 1.0, 0.0, 0.0, 0.0, 0.0)]
    paper, _, _ = _run(tmp_path, _scenario(tmp_path, "outout", "paper", 10.0, robots))
    assert paper["A.v_filter"][0] == 0.5, "the paper's out-out release was expected"
    safe, summary, _ = _run(tmp_path, _scenario(tmp_path, "outout", "safe", 10.0, robots))
    assert safe["A.v_filter"][0] < 0.5
    gap = _gap(safe)
    assert gap.min() >= 0.0 and summary["footprint_overlaps"]["count"] == 0


def test_safety_radius_auto_and_the_note_below_the_recommendation(tmp_path):
    robots = [_robot("A", 0.0, 0.0, 0.0, 0.0, 0.0, 'safety_radius = "auto"'),
              _robot("B", 3.0, 0.0, 0.0, 0.0, 0.0, "safety_radius = 0.31")]
    path = _scenario(tmp_path, "auto", "safe", 0.05, robots)
    out = tmp_path / "auto_run"
    r = lvca("run", path, "--out", out, "--quiet")
    assert r.returncode == 0, r.stderr
    replay = (out / "replay.toml").read_text()
    radii = [float(line.split("=")[1]) for line in replay.splitlines() if line.startswith("safety_radius")]
    assert radii[1] == 0.31 and radii[0] > 0.31
    assert f"robot 'B': safety_radius = 0.31 m is below the {radii[0]:.3f} m" in r.stderr
    assert "robot 'A'" not in r.stderr
    # the summary reports the radius the run used
    assert json.loads((out / "summary.json").read_text())["robots"]["A"]["safety_radius"] == radii[0]


def test_robots_below_the_same_recommendation_get_one_note(tmp_path):
    robots = [_robot("A", 0.0, 0.0, 0.0, 0.0, 0.0, "safety_radius = 0.31"),
              _robot("B", 3.0, 0.0, 0.0, 0.0, 0.0, "safety_radius = 0.31")]
    r = lvca("run", _scenario(tmp_path, "twice", "safe", 0.05, robots), "--out", tmp_path / "run", "--quiet")
    assert r.returncode == 0, r.stderr
    notes = [line for line in r.stderr.splitlines() if "is below the" in line]
    assert len(notes) == 1 and "robots 'A', 'B': safety_radius = 0.31 m" in notes[0], r.stderr


@pytest.mark.parametrize("filter_lines, key", [
    ('variant = "safer"', "filter.variant"),
    ('braking = "nowhere/analysis.json"', "filter.braking"),
    ('braking = 3', "filter.braking"),
])
def test_bad_filter_keys_exit_2_naming_the_key(tmp_path, filter_lines, key):
    path = tmp_path / "bad.toml"
    path.write_text(f'name = "bad"\nh = 0.01\nt_end = 1.0\n[filter]\n{filter_lines}\n'
                    + _robot("A", 0.0, 0.0, 0.0, 0.0, 0.0))
    r = lvca("run", path, "--out", tmp_path / "out", "--quiet")
    assert r.returncode == 2 and key in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def test_safety_radius_auto_needs_lvca(tmp_path):
    path = tmp_path / "orca.toml"
    path.write_text('name = "orca"\nh = 0.01\nt_end = 1.0\n[filter]\nmethod = "orca"\n'
                    + _robot("A", 0.0, 0.0, 0.0, 0.0, 0.0, 'safety_radius = "auto"'))
    r = lvca("run", path, "--out", tmp_path / "out", "--quiet")
    assert r.returncode == 2 and "robots[0].safety_radius" in r.stderr and "lvca" in r.stderr, r.stderr


def test_a_braking_file_without_the_robot_says_what_to_do(tmp_path):
    (tmp_path / "analysis.json").write_text(json.dumps({"robots": {"other": {}}}))
    path = tmp_path / "s.toml"
    path.write_text('name = "s"\nh = 0.01\nt_end = 1.0\n[filter]\nbraking = "analysis.json"\n'
                    + _robot("A", 0.0, 0.0, 0.0, 0.0, 0.0))
    r = lvca("run", path, "--out", tmp_path / "out", "--quiet")
    assert r.returncode == 2, r.stderr
    assert "robot 'A' has no braking model" in r.stderr and "lvca analyze" in r.stderr


def test_a_sweep_compares_the_variants_under_adversarial_operators(tmp_path):
    """KinematicLag robots (a plant that brakes while it turns) driven by adversarial operators in a
    dense walled arena: the safe variant keeps every footprint apart, the paper's filter does not."""
    lines = ['name = "dense"', "h = 0.01", "t_end = 15.0", "[filter]", "tau = 5.0",
             "[defaults]", 'fmu = "{fmus}/2.0/KinematicLag.fmu"', "safety_radius = 0.3", "footprint_radius = 0.3",
             "[defaults.ports]", 'v_ref = "speed_cmd"', 'omega_ref = "yaw_rate_cmd"', 'x = "pos_x"', 'y = "pos_y"',
             'theta = "heading"', 'v = "speed"', "omega = false"]
    for i in range(4):
        lines += ["[[robots]]", f'name = "r{i}"', f"goal = [{i - 1.5}, 0.0]", "[robots.parameters]",
                  f"start_x = {-1.2 + 0.8 * i}", "start_y = -1.0", "start_heading = 90.0",
                  "[robots.operator]", 'type = "adversarial"']
    lines += ["[arena]", "x = [-2.0, 2.0]", "y = [-2.0, 2.0]", "walls = true"]
    scenario = tmp_path / "dense.toml"
    scenario.write_text("\n".join(lines) + "\n")
    config = tmp_path / "sweep.toml"
    config.write_text('[randomize]\nstart_region = { x = [-1.5, 1.5], y = [-1.5, 1.5] }\noperator_type = "adversarial"\n')
    results = tmp_path / "results.jsonl"
    r = lvca("sweep", "--scenario", scenario, "--config", config, "--episodes", 6, "--methods", "lvca,lvca-paper",
             "--results", results, "--quiet", "--workers", 1)
    assert r.returncode == 0, r.stderr
    records = [json.loads(line) for line in results.read_text().splitlines()[1:]]
    safe = [x for x in records if x["method"] == "lvca"]
    paper = [x for x in records if x["method"] == "lvca-paper"]
    assert len(safe) == len(paper) == 6
    assert not any(x["collided"] for x in safe), [x["min_separation"] for x in safe]
    assert all((x.get("obstacle_contacts") or {}).get("events", 0) == 0 for x in safe)
    assert any(x["collided"] or (x.get("obstacle_contacts") or {}).get("events", 0) for x in paper)
