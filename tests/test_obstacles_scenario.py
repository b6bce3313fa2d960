"""Whole runs among static obstacles: a corridor with a pillar, a walled room, a robot held by a wall.

Each is checked from summary.json and, by brute force, from the recorded signals: the distance
of every footprint to every obstacle, computed here from the scenario's own numbers.
"""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from orchestrator.output import read_signals
from orchestrator.run import run_to_folder
from orchestrator import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _segment_distance(x, y, a, b):
    """Distance (m) of the points (x, y) to the segment ab, by projection."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    t = np.clip(((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(x - ax - t * dx, y - ay - t * dy)


def _clearances(scenario, sig) -> dict[tuple[str, str], np.ndarray]:
    """(robot, obstacle) -> footprint clearance per recorded row (m), from the scenario file's numbers."""
    raw = __import__("tomllib").loads(scenario.text)
    shapes = {}
    for entry in raw.get("obstacles", []):
        if "center" in entry:
            shapes[entry["name"]] = ("circle", entry["center"], entry["radius"])
        else:
            shapes[entry["name"]] = ("segment", entry["a"], entry["b"])
    if raw.get("arena", {}).get("walls"):
        (x0, x1), (y0, y1) = raw["arena"]["x"], raw["arena"]["y"]
        shapes.update({"arena.left": ("segment", (x0, y0), (x0, y1)), "arena.right": ("segment", (x1, y0), (x1, y1)),
                       "arena.bottom": ("segment", (x0, y0), (x1, y0)), "arena.top": ("segment", (x0, y1), (x1, y1))})
    out = {}
    for r in scenario.robots:
        x, y = sig[f"{r.name}.x"], sig[f"{r.name}.y"]
        for name, (kind, p, q) in shapes.items():
            d = np.hypot(x - p[0], y - p[1]) - q if kind == "circle" else _segment_distance(x, y, p, q)
            out[(r.name, name)] = d - r.footprint_radius
    return out


def _run(scenario, folder):
    result, _ = run_to_folder(scenario, folder)
    assert result.error is None
    return json.loads((folder / "summary.json").read_text()), read_signals(folder)


def test_corridor_pillar_lvca_drives_round_the_pillar_without_contact_and_omega_untouched(tmp_path):
    scenario = load_scenario(ROOT / "scenarios" / "corridor_pillar.toml")
    s, sig = _run(scenario, tmp_path / "lvca")
    clear = _clearances(scenario, sig)
    brute = min(c.min() for c in clear.values())
    assert brute > 0.05  # the footprint stays well off the pillar and the walls
    o = s["obstacles"]
    assert o["contacts"] == {"events": 0, "steps": 0, "max_depth": 0.0, "robots": []}
    # every step is summarised, the recorded rows are every step here: the same minimum
    assert o["min_clearance"] == pytest.approx(brute, abs=1e-9)
    assert o["obstacle"] == "pillar" == min(clear, key=lambda k: clear[k].min())[1]
    robot = s["robots"]["robot1"]
    assert robot["completion_time"] is not None  # it got round
    assert np.abs(sig["robot1.omega_new"] - sig["robot1.omega_ref"]).max() == 0.0
    assert s["max_abs_omega_new_minus_omega_ref"] == 0.0
    # LVCA had to act: it cut v, and the operator felt it
    assert (np.abs(sig["robot1.v_ref"]) - np.abs(sig["robot1.v_new"])).max() > 0.1
    assert np.abs(sig["robot1.force"]).max() > 1.0
    # the robot passes the pillar on its right: it veered off its straight line y = -0.2
    k = np.argmin(np.abs(sig["robot1.x"]))
    assert sig["robot1.y"][k] < -0.2 - 0.3

    # without avoidance the same operator drives into the pillar
    plain = replace(scenario, filter=replace(scenario.filter, method="none"))
    s_none, sig_none = _run(plain, tmp_path / "none")
    hit = _clearances(plain, sig_none)[("robot1", "pillar")] < 0
    c = s_none["obstacles"]["contacts"]
    assert c["events"] == np.count_nonzero(hit[1:] & ~hit[:-1]) + hit[0] >= 1
    assert c["steps"] == hit.sum() > 0 and c["robots"] == ["robot1"]
    assert s_none["robots"]["robot1"]["obstacle_contacts"]["max_depth"] == pytest.approx(
        -_clearances(plain, sig_none)[("robot1", "pillar")].min())


def test_the_figures_and_the_comparison_show_the_obstacles(tmp_path):
    from orchestrator.compare import compare_methods
    from orchestrator.plots import animate_run, plot_run

    summaries = compare_methods(ROOT / "scenarios" / "corridor_pillar.toml", tmp_path, methods=("lvca", "none"))
    table = json.loads((tmp_path / "comparison.json").read_text())
    assert table["lvca"]["obstacle contacts"] == 0 and table["none"]["obstacle contacts"] >= 1
    assert table["lvca"]["min obstacle clearance"] == summaries["lvca"]["obstacles"]["min_clearance"] > 0
    assert "| obstacle contacts | min obstacle clearance [m] |" in (tmp_path / "comparison.md").read_text()
    # one robot: no pair, but the clearance to the obstacles has its figure
    written = {p.name for p in plot_run(tmp_path / "lvca")}
    assert {"fig11_trajectories.png", "fig_min_separation.png"} <= written
    assert animate_run(tmp_path / "lvca", fps=2, max_duration=2)["frames"] == 4


def test_room_walls_eight_robots_swap_without_wall_contact_or_collision(tmp_path):
    scenario = load_scenario(ROOT / "scenarios" / "room_walls.toml")
    assert len(scenario.robots) == 8 and scenario.arena.walls
    s, sig = _run(scenario, tmp_path / "room")
    clear = _clearances(scenario, sig)
    walls = [c for (robot, name), c in clear.items() if name.startswith("arena.")]
    assert min(c.min() for c in walls) > 0
    assert min(c.min() for c in clear.values()) == pytest.approx(s["obstacles"]["min_clearance"], abs=1e-9)
    assert s["obstacles"]["contacts"]["events"] == 0
    assert all(r["obstacle_contacts"]["steps"] == 0 for r in s["robots"].values())
    # no two footprints overlap, by brute force over all pairs and rows
    names = scenario.robot_names
    pos = np.stack([np.column_stack([sig[f"{n}.x"], sig[f"{n}.y"]]) for n in names], axis=1)
    d = np.hypot(*(pos[:, :, None, :] - pos[:, None, :, :]).transpose(3, 0, 1, 2))
    d[:, np.eye(8, dtype=bool)] = np.inf
    assert d.min() > 2 * 0.3
    assert s["footprint_overlaps"]["events"] == 0
    assert all(r["completion_time"] is not None for r in s["robots"].values())  # all swapped
    assert s["max_abs_omega_new_minus_omega_ref"] == 0.0


def test_a_robot_held_by_a_wall_is_stalled_behind_it(tmp_path):
    # LVCA lets it close in on the wall as v <= (distance - safety radius) / tau: held within seconds
    robot = {"name": "pusher", "fmu": "{fmus}/2.0/Unicycle.fmu", "parameters": {"x0": 1.0, "y0": 0.0},
             "operator": {"type": "scripted", "v_ref": 0.4, "omega_ref": 0.0}}
    scenario = load_scenario({"t_end": 10.0, "filter": {"tau": 1.0}, "robots": [robot], "arena": {"x": [-2, 2], "y": [-2, 2], "walls": True},
                              "obstacles": [{"name": "post", "center": [-1.2, 1.2], "radius": 0.2}]}, base_dir=ROOT)
    s, sig = _run(scenario, tmp_path / "wall")
    stall = s["robots"]["pusher"]["stall"]
    assert s["robots"]["pusher"]["stalled"] and stall["binding"] == "arena.right"
    assert stall["binding_kind"] == "obstacle"
    k = int(round(stall["start"] / scenario.h))
    assert stall["distance"] == pytest.approx(2.0 - sig["pusher.x"][k], abs=1e-9)
    assert s["obstacles"]["contacts"]["events"] == 0
    assert s["obstacles"]["robot"] == "pusher" and s["obstacles"]["obstacle"] == "arena.right"
    assert 0 < s["obstacles"]["min_clearance"] == pytest.approx(2.0 - sig["pusher.x"].max() - 0.3, abs=1e-9)
    assert math.isclose(s["max_abs_omega_new_minus_omega_ref"], 0.0)
