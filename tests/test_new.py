"""lvca new: each layout's file loads, has the geometry asked for, uses [defaults] and runs; impossible
requests and existing files are refused with exit status 2."""
from __future__ import annotations

import itertools
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.cli import main
from orchestrator.run import simulate
from orchestrator import load_scenario
from orchestrator.scenario.layouts import MARGIN, LayoutError, place

ROOT = Path(__file__).resolve().parent.parent
R_SAFE = 0.5
NEED = 2 * R_SAFE + MARGIN


def _new(tmp_path, *args, name="s.toml"):
    out = tmp_path / name
    assert main(["new", *args, "-o", str(out)]) == 0
    return out, load_scenario(out)


def _starts_goals(sc):
    starts = np.array([[r.plant.parameters["x0"], r.plant.parameters["y0"]] for r in sc.robots])
    goals = np.array([r.goal for r in sc.robots])
    return starts, goals


def _check_common(path, sc, n):
    """n robots, apart, facing their goals, goals opposite, shared keys in [defaults], 1 s runs."""
    starts, goals = _starts_goals(sc)
    assert len(sc.robots) == n and sc.robot_names == [f"robot{i + 1}" for i in range(n)]
    for a, b in itertools.combinations(range(n), 2):
        assert np.hypot(*(starts[a] - starts[b])) >= NEED - 1e-6
    np.testing.assert_allclose(goals, -starts, atol=1e-6)
    for r, s, g in zip(sc.robots, starts, goals):
        if np.hypot(*(g - s)) > 0:
            heading = np.array([math.cos(r.plant.parameters["theta0"]), math.sin(r.plant.parameters["theta0"])])
            np.testing.assert_allclose(heading, (g - s) / np.hypot(*(g - s)), atol=1e-6)
    raw = tomllib.loads(path.read_text())
    assert {"fmu", "safety_radius", "v_max", "operator"} <= set(raw["defaults"])
    assert all("fmu" not in robot and "v_max" not in robot for robot in raw["robots"])
    assert path.read_text().count("# ") >= 10  # commented for the person who edits it
    result = simulate(load_scenario(path, t_end=1.0))
    assert result.error is None and result.rows == round(1.0 / sc.h) + 1
    return starts, goals


def test_corners_is_the_paper_s_square(tmp_path):
    path, sc = _new(tmp_path, "corners")
    starts, _ = _check_common(path, sc, 4)
    np.testing.assert_allclose(starts, [[3.5, 3.5], [-3.5, 3.5], [-3.5, -3.5], [3.5, -3.5]])
    paper = load_scenario(ROOT / "scenarios" / "paper_four_robots.toml")
    for mine, theirs in zip(sc.robots, paper.robots):
        assert mine.goal == theirs.goal
        assert math.isclose(mine.plant.parameters["theta0"], theirs.plant.parameters["theta0"], abs_tol=1e-6)


def test_circle_of_six(tmp_path):
    path, sc = _new(tmp_path, "circle", "--robots", "6", "--radius", "4", "--operator", "scripted")
    starts, _ = _check_common(path, sc, 6)
    np.testing.assert_allclose(np.hypot(starts[:, 0], starts[:, 1]), 4.0, atol=1e-6)
    angles = np.sort(np.mod(np.arctan2(starts[:, 1], starts[:, 0]), 2 * math.pi))
    np.testing.assert_allclose(np.diff(np.r_[angles, angles[0] + 2 * math.pi]), 2 * math.pi / 6, atol=1e-6)


def test_grid_of_five(tmp_path):
    path, sc = _new(tmp_path, "grid", "--robots", "5", "--spacing", "2.5")
    starts, _ = _check_common(path, sc, 5)
    # a 2 x 3 grid filled row by row: the lattice x in {-2.5, 0, 2.5}, y in {1.25, -1.25}
    cells = {(x, y) for x in (-2.5, 0.0, 2.5) for y in (1.25, -1.25)}
    assert {tuple(np.round(s, 6)) for s in starts} < cells
    assert min(np.hypot(*(a - b)) for a, b in itertools.combinations(starts, 2)) == pytest.approx(2.5)


def test_random_is_seeded_inside_the_arena(tmp_path):
    path, sc = _new(tmp_path, "random", "--robots", "7", "--arena", "9", "--seed", "3", "--operator", "scripted")
    starts, _ = _check_common(path, sc, 7)
    assert np.all(np.abs(starts) <= 4.5)
    again, _ = _new(tmp_path, "random", "--robots", "7", "--arena", "9", "--seed", "3", "--operator", "scripted",
                    name="again.toml")
    other, _ = _new(tmp_path, "random", "--robots", "7", "--arena", "9", "--seed", "4", name="other.toml")
    body = lambda p: p.read_text().split("\nname = ", 1)[1].split("\n", 1)[1]  # noqa: E731  (the name differs)
    assert body(again) == body(path) and body(other) != body(path)


def test_a_scripted_robot_s_command_covers_its_distance(tmp_path):
    """The two ramps of a scripted robot integrate to the distance to its goal (trapezoids, fine step)."""
    _, sc = _new(tmp_path, "circle", "--robots", "3", "--radius", "2.5", "--operator", "scripted")
    dt = 1e-3
    times = np.arange(0.0, sc.t_end + dt / 2, dt)
    for robot in sc.robots:
        robot.source.reset(dt)
        v = np.array([robot.source.step(k, t, 0, 0, 0, 0, 0, 0)[0] for k, t in enumerate(times)])
        distance = math.dist(robot.goal, (robot.plant.parameters["x0"], robot.plant.parameters["y0"]))
        assert np.trapezoid(v, times) == pytest.approx(distance, abs=1e-3)
        assert v[-1] == pytest.approx(0.0, abs=1e-12) and v.max() <= robot.v_max


@settings(max_examples=200, deadline=None)
@given(st.integers(1, 40), st.floats(0.2, 8.0), st.floats(0.1, 1.0))
def test_circle_is_refused_exactly_when_robots_would_be_too_close(n, radius, safety):
    need = 2 * safety + MARGIN
    chords = [math.dist((radius * math.cos(2 * math.pi * i / n), radius * math.sin(2 * math.pi * i / n)),
                        (radius * math.cos(2 * math.pi * j / n), radius * math.sin(2 * math.pi * j / n)))
              for i, j in itertools.combinations(range(n), 2)]
    feasible = min(chords, default=math.inf) >= need
    if abs(min(chords, default=math.inf) - need) < 1e-5:
        return  # the border itself depends on the coordinates' rounding
    try:
        placed = place("circle", n, radius, safety_radius=safety)
    except LayoutError as exc:
        assert not feasible
        # what the message asks for works, and no more robots than it says fit
        asked = float(str(exc).split("--radius ")[2].split(" ")[0])
        place("circle", n, asked, safety_radius=safety)
        fit = int(str(exc).split("at most ")[1].split(" ")[0])
        place("circle", fit, radius, safety_radius=safety)
        with pytest.raises(LayoutError):
            place("circle", fit + 1, radius, safety_radius=safety)
    else:
        assert feasible and len(placed) == n


@pytest.mark.parametrize("args, words", [
    (["circle", "--robots", "30", "--radius", "4"], ["--radius 5.8 or more", "at most 20 robots"]),
    (["grid", "--robots", "9", "--spacing", "1.1"], ["--spacing 1.2 or more"]),
    (["random", "--robots", "40", "--arena", "5"], ["larger --arena", "fewer robots"]),
    (["corners", "--robots", "5"], ["--robots 4 or fewer"]),
    (["corners", "--arena", "1"], ["--arena 1.2 or more"]),
    (["grid", "--radius", "3"], ["--radius is not an option of the grid layout", "--spacing"]),
    (["circle", "--robots", "0"], ["at least 1"]),
    (["circle", "--radius", "-1"], ["positive"]),
    (["circle", "--name", ".hidden"], ["--name '.hidden'"]),
])
def test_impossible_requests_are_refused(tmp_path, capsys, args, words):
    out = tmp_path / "x.toml"
    assert main(["new", *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lvca new: ") and all(w in err for w in words), err
    assert not out.exists()


def test_the_random_layout_s_advice_works():
    with pytest.raises(LayoutError) as info:
        place("random", 40, 5.0)
    arena = float(str(info.value).split("larger --arena (")[1].split(" ")[0])
    assert len(place("random", 40, arena)) == 40


def test_an_existing_file_is_kept_unless_force(tmp_path):
    out = tmp_path / "mine.toml"
    out.write_text("# my work\n")
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "new", "circle", "-o", str(out)],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "--force" in proc.stderr and out.read_text() == "# my work\n"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "new", "circle", "-o", str(out), "--force"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0 and "lvca run" in proc.stderr
    assert load_scenario(out).name == "mine"


def test_stdout_and_a_user_fmu_relative_to_the_output_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["new", "grid", "--robots", "2"]) == 0
    text = capsys.readouterr().out
    assert tomllib.loads(text)["name"] == "grid2"
    plant = tmp_path / "plants" / "my.fmu"
    assert main(["new", "grid", "--robots", "2", "--fmu", "plants/my.fmu", "-o", "sub/dir/s.toml"]) == 0
    raw = tomllib.loads((tmp_path / "sub" / "dir" / "s.toml").read_text())
    assert raw["defaults"]["fmu"] == "../../plants/my.fmu"
    sc = load_scenario(tmp_path / "sub" / "dir" / "s.toml", check_fmus=False)
    assert sc.robots[0].plant.fmu == plant
