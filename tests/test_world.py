"""The static world of a scenario: [[obstacles]] and arena, parsed, refused, measured and drawn."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path as MplPath

import lvca
from lvca.obstacles import MIN_SEGMENT
from orchestrator.errors import ScenarioError
from orchestrator import load_scenario
from orchestrator.scenario import dumps
from orchestrator.scenario.world import (ARENA_KEYS, OBSTACLE_KEYS, WALL_NAMES, Arena, Shape, World,
                                         parse_world, polygon_crossing, read_world, world_toml)
from orchestrator.stall import nearest_obstacle_ahead
from orchestrator.summary import SummaryBuilder, obstacle_report
from orchestrator.units import COLUMN, SIGNALS

ROOT = Path(__file__).resolve().parents[1]
FMU = "{fmus}/2.0/Unicycle.fmu"


def _robot(name, x0, y0, goal=None, **kw):
    r = {"name": name, "fmu": FMU, "operator": {"type": "scripted", "v_ref": 0.0},
         "parameters": {"x0": x0, "y0": y0}, **kw}
    if goal is not None:
        r["goal"] = goal
    return r


def _scenario(obstacles=(), arena=None, robots=None, **kw):
    d = {"robots": robots or [_robot("a", -3.0, 0.0, goal=[3.0, 0.0])], "obstacles": list(obstacles), **kw}
    if arena is not None:
        d["arena"] = arena
    return d


def _problems(d) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        load_scenario(d, check_fmus=False)
    return [str(p) for p in info.value.problems]


def test_shapes_become_the_filters_obstacles_with_names():
    sc = load_scenario(_scenario(
        [{"name": "pillar", "center": [0, 1.5], "radius": 0.4}, {"a": [-1, -2], "b": [1, -2]},
         {"name": "box", "points": [[1, 1], [2, 1], [2, 2]]}],
        arena={"x": [-4, 4], "y": [-3, 3], "walls": True}), check_fmus=False)
    assert sc.world.names == ["pillar", "obstacles[1]", "box", *WALL_NAMES]
    assert isinstance(sc.obstacles, lvca.Obstacles)
    assert sc.obstacles.circles.tolist() == [[0.0, 1.5, 0.4]]
    # the segment, the walls, then the triangle's three edges
    assert len(sc.obstacles.segments) == 1 + 4 + 3
    assert sc.obstacles.labels[:6] == ("pillar", "obstacles[1]", *WALL_NAMES)
    assert sc.obstacles.labels[6:] == ("box.edge[0]", "box.edge[1]", "box.edge[2]")
    assert {sc.world.entry_name(label) for label in sc.obstacles.labels} == set(sc.world.names)
    assert sc.arena == Arena((-4.0, 4.0), (-3.0, 3.0), True)
    walls = {s.name: s.points for s in sc.world.shapes if s.kind == "wall"}
    assert walls["arena.left"] == ((-4.0, -3.0), (-4.0, 3.0)) and walls["arena.top"] == ((-4.0, 3.0), (4.0, 3.0))


def test_world_toml_gives_the_world_back():
    import tomllib

    sc = load_scenario(_scenario(
        [{"name": "pillar", "center": [0, 1.5], "radius": 0.4}, {"a": [-1, -2], "b": [1, -2.5]},
         {"name": "box", "points": [[1, 1], [2, 1], [2, 2]]}], arena={"x": [-4, 4], "y": [-3, 3], "walls": True}),
        check_fmus=False)
    problems = []

    class C:
        def add(self, *problem):
            problems.append(problem)

        def unknown(self, table, known, prefix):
            problems.extend(k for k in table if k not in known)

    again = parse_world(tomllib.loads("\n".join(world_toml(sc.world))), C())
    assert not problems and again.shapes == sc.world.shapes and again.arena == sc.arena
    assert world_toml(World()) == []


def test_no_obstacles_is_an_empty_world_and_an_arena_without_walls_adds_none():
    sc = load_scenario(_scenario(), check_fmus=False)
    assert len(sc.obstacles) == 0 and sc.arena is None and len(sc.world) == 0
    sc = load_scenario(_scenario(arena={"x": [-4, 4], "y": [-4, 4]}), check_fmus=False)
    assert len(sc.obstacles) == 0 and sc.arena.walls is False


def test_every_world_key_has_a_type_a_unit_and_a_meaning():
    for key in {**OBSTACLE_KEYS, **ARENA_KEYS}.values():
        assert key.type and key.doc
    assert all(OBSTACLE_KEYS[k].unit == "m" for k in ("center", "radius", "a", "b", "points"))


def test_bad_shapes_are_refused_naming_the_entry():
    problems = _problems(_scenario([
        {"name": "flat", "a": [1, 1], "b": [1, 1]},
        {"name": "bow", "points": [[0, 0], [1, 1], [1, 0], [0, 1]]},
        {"points": [[0, 0], [1, 0]]},
        {"center": [0, 5], "radius": 0},
        {"center": [0, 5], "a": [1, 1], "b": [2, 2]},
        {"name": "flat", "center": [9, 9], "radius": 1.0, "colour": "red"},
        {"name": "fold", "points": [[5, 5], [6, 5], [5.5, 5]]},
    ], arena={"x": [4, -4], "y": [-4, 4], "walls": "yes"}))
    text = "\n".join(problems)
    assert "obstacles[0].b = [1, 1]: obstacle 'flat': equals a: a degenerate segment" in text
    assert "obstacles[1].points" in text and "obstacle 'bow': the polygon crosses itself: edge 0" in text
    assert "obstacles[2].points = [[0, 0], [1, 0]]: a polygon needs at least 3 points, got 2" in text
    assert "obstacles[3].radius = 0: must be a number > 0 in m" in text
    assert "obstacles[4] = " in text and "got keys of circle and segment" in text
    assert "obstacles[5].name = 'flat': is the name of another obstacle" in text
    assert "obstacles[5].colour" in text
    assert "obstacles[6].points" in text and "'fold': the polygon crosses itself" in text
    assert "arena.x = [4, -4]: must be [x_min, x_max] in m with x_min < x_max" in text
    assert "arena.walls = 'yes': must be true or false" in text


def test_a_robot_starting_or_ending_in_an_obstacle_is_refused():
    pillar = {"name": "pillar", "center": [0.0, 0.0], "radius": 0.5}
    box = {"name": "box", "points": [[2, -1], [4, -1], [4, 1], [2, 1]]}
    robots = [_robot("in", 0.7, 0.0, goal=[3.0, 0.0]),  # footprint 0.3 m: 0.1 m into the pillar; goal in the box
              _robot("free", -3.0, 0.0, goal=[-2.0, 2.0]),
              _robot("out", 5.0, 3.0)]
    problems = _problems(_scenario([pillar, box], {"x": [-4, 4], "y": [-4, 4], "walls": True}, robots))
    assert len(problems) == 3
    assert ("robots[0].parameters = {'x0': 0.7, 'y0': 0.0}: robot 'in' starts at [0.7, 0.0] m, where its "
            "footprint (radius 0.3 m) overlaps obstacle 'pillar' by 0.1 m") in problems[0]
    assert "robots[0].goal = [3.0, 0.0]: robot 'in' has its goal at [3.0, 0.0] m" in problems[1]
    assert "overlaps obstacle 'box' by 1.3 m" in problems[1]  # 1 m inside, plus the footprint radius
    assert "robots[2].parameters" in problems[2] and "outside the arena with walls" in problems[2]


def test_a_start_from_the_fmus_default_is_checked_too():
    # the Unicycle starts at (0, 0) unless told otherwise
    robot = {"name": "a", "fmu": FMU, "operator": {"type": "scripted", "v_ref": 0.0}}
    with pytest.raises(ScenarioError, match=r"robots\[0\].parameters = \{'x0': 0.0, 'y0': 0.0\}: robot 'a' starts"):
        load_scenario({"robots": [robot], "obstacles": [{"center": [0.2, 0.0], "radius": 0.2}]}, base_dir=ROOT)


def test_the_cli_refuses_a_bad_world_with_exit_status_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(dumps(_scenario([{"name": "pillar", "center": [-3.0, 0.2], "radius": 0.3},
                                    {"name": "bow", "points": [[0, 0], [1, 1], [1, 0], [0, 1]]}])))
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(bad), "--quiet"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    assert "robots[0].parameters" in proc.stderr and "overlaps obstacle 'pillar'" in proc.stderr
    assert "obstacles[1].points" in proc.stderr and "crosses itself" in proc.stderr
    assert str(bad) in proc.stderr


# --------------------------------------------------------------------------
# Geometry against brute force
# --------------------------------------------------------------------------

coord = st.floats(-5, 5, allow_nan=False)
point = st.tuples(coord, coord)


def _dense(shape: Shape, n=4000) -> np.ndarray:
    """Points along the shape's boundary, every few mm."""
    if shape.kind == "circle":
        a = np.linspace(0, 2 * np.pi, n)
        return np.array(shape.points[0]) + shape.radius * np.column_stack([np.cos(a), np.sin(a)])
    pts = np.array(shape.points)
    ends = list(zip(pts, np.roll(pts, -1, axis=0))) if shape.kind == "polygon" else [(pts[0], pts[1])]
    s = np.linspace(0, 1, n)[:, None]
    return np.vstack([a + s * (b - a) for a, b in ends])


@settings(max_examples=60, deadline=None)
@given(st.lists(point, min_size=20, max_size=20), st.floats(0.1, 2), point, point,
       st.lists(st.floats(0.5, 3), min_size=5, max_size=5), point)
def test_distances_match_dense_sampling(queries, radius, a, b, rays, centre):
    # a star-shaped polygon (corners at increasing angles) is simple
    angles = np.sort(np.random.default_rng(len(queries)).uniform(0, 2 * np.pi, 5))
    corners = tuple((centre[0] + r * math.cos(t), centre[1] + r * math.sin(t)) for r, t in zip(rays, angles))
    shapes = [Shape("c", "circle", (a,), radius), Shape("p", "polygon", corners)]
    if math.dist(a, b) >= MIN_SEGMENT:  # shorter segments are refused as degenerate
        shapes.append(Shape("s", "segment", (a, b)))
    world = World(tuple(shapes))
    d = world.distances(queries)
    for k, shape in enumerate(shapes):
        dense = _dense(shape)
        brute = np.hypot(*(np.array(queries)[:, None, :] - dense[None]).transpose(2, 0, 1)).min(axis=1)
        if shape.kind == "circle":
            inside = np.hypot(*(np.array(queries) - a).T) < radius
        elif shape.kind == "polygon":
            inside = MplPath(np.array(corners)).contains_points(queries)
        else:
            inside = np.zeros(len(queries), bool)
        near_edge = brute < 1e-6
        assert np.all((np.abs(d[:, k]) - brute <= 1e-9) & (brute - np.abs(d[:, k]) < 0.01))
        assert np.all(((d[:, k] < 0) == inside) | near_edge)
        # the nearest point is on the shape and at that distance
        for q, p in zip(queries[:3], [world.nearest_points(q)[k] for q in queries[:3]]):
            assert abs(math.hypot(p[0] - q[0], p[1] - q[1]) - abs(world.distances([q])[0, k])) < 1e-9


grid_point = st.tuples(st.integers(-3, 3), st.integers(-3, 3)).map(lambda p: (p[0] / 2, p[1] / 2))


@settings(max_examples=80, deadline=None)
@given(st.lists(grid_point, min_size=3, max_size=7))
def test_polygon_crossing_matches_a_brute_force_of_all_edge_pairs(pts):
    def meet(p1, p2, p3, p4):
        # by linear algebra: p1 + s (p2 - p1) = p3 + t (p4 - p3), s and t in [0, 1];
        # parallel segments meet when one's end lies on the other
        d1, d2, r = np.subtract(p2, p1), np.subtract(p4, p3), np.subtract(p3, p1)
        m = np.column_stack([d1, -d2])
        if abs(np.linalg.det(m)) > 1e-12:
            s_, t_ = np.linalg.solve(m, r)
            return -1e-12 <= s_ <= 1 + 1e-12 and -1e-12 <= t_ <= 1 + 1e-12
        on = World((Shape("s", "segment", (p3, p4)),), ).distances([p1, p2]).min() < 1e-12 or \
            World((Shape("s", "segment", (p1, p2)),)).distances([p3, p4]).min() < 1e-12
        return bool(on)

    n = len(pts)
    if len(set(pts)) < n:
        assert polygon_crossing(pts) is not None  # a repeated corner: an edge of length 0 or a touch
        return
    edges = [(pts[i], pts[(i + 1) % n]) for i in range(n)]
    crossing = polygon_crossing(pts)
    nonadjacent = [(i, j) for i in range(n) for j in range(i + 1, n) if not (j == i + 1 or (i == 0 and j == n - 1))]
    brute = [(i, j) for i, j in nonadjacent if meet(*edges[i], *edges[j])]
    # adjacent edges fold back when one's far end lies on the other
    def on(q, p1, p2):
        return World((Shape("s", "segment", (p1, p2)),)).distances([q])[0, 0] < 1e-12

    folds = [i for i in range(n) if on(pts[i], pts[(i + 1) % n], pts[(i + 2) % n])
             or on(pts[(i + 2) % n], pts[(i + 1) % n], pts[i])]
    assert (crossing is None) == (not brute and not folds)
    if crossing in nonadjacent:
        assert crossing in brute


def test_simple_and_crossing_polygons():
    assert polygon_crossing([(0, 0), (2, 0), (2, 2), (0, 2)]) is None
    assert polygon_crossing([(0, 0), (2, 0), (0, 2), (2, 2)]) == (1, 3)
    star = [(math.cos(t), math.sin(t)) for t in np.arange(5) * 4 * math.pi / 5]  # a pentagram
    assert polygon_crossing(star) is not None
    assert polygon_crossing([(0, 0), (2, 0), (1, 0), (1, 1)]) is not None  # an edge folding back
    assert polygon_crossing([(0, 0), (2, 0), (2, 2), (1, 0)]) is not None  # a corner on an edge


# --------------------------------------------------------------------------
# The summary's clearances, the stall's obstacle ahead, the figures
# --------------------------------------------------------------------------

def _rows(paths: np.ndarray) -> np.ndarray:
    """Rows (m, n, signals) of robots at ``paths`` (m, n, 2)."""
    rows = np.zeros((*paths.shape[:2], len(SIGNALS)))
    rows[:, :, COLUMN["x"]], rows[:, :, COLUMN["y"]] = paths[..., 0], paths[..., 1]
    return rows


def test_summary_clearances_and_contacts_against_brute_force():
    sc = load_scenario(_scenario([{"name": "pillar", "center": [0.0, 0.0], "radius": 0.5}],
                                 {"x": [-4, 4], "y": [-4, 4], "walls": True},
                                 [_robot("a", -3.0, 0.0), _robot("b", 0.0, 3.0)]), check_fmus=False)
    t = np.arange(1001) * 0.01
    # a crosses the pillar's footprint zone twice (out to x = 3 and back), b goes up into the top wall
    xa = -3.0 + 6.0 * np.sin(np.pi * t / 10.0)
    ya = np.zeros_like(t) + 0.1
    yb = 3.0 + 0.9 * t / 10.0
    paths = np.stack([np.column_stack([xa, ya]), np.column_stack([np.zeros_like(t) + 1.0, yb])], axis=1)
    warnings = []
    builder = SummaryBuilder(sc, warn=warnings.append)
    for lo in range(0, len(t), 137):  # blocks that cut a contact in two
        builder.update(t[lo:lo + 137], _rows(paths[lo:lo + 137]))
    s = builder.result()
    clear_a = np.hypot(xa, ya) - 0.5 - 0.3
    clear_b = np.minimum(4.0 - yb, np.hypot(1.0, yb) - 0.5) - 0.3
    for name, clear in (("a", clear_a), ("b", clear_b)):
        hit = clear < 0
        r = s["robots"][name]
        assert r["obstacle_clearance"]["min"] == pytest.approx(clear.min(), abs=1e-12)
        assert r["obstacle_clearance"]["time"] == pytest.approx(t[np.argmin(clear)])
        assert r["obstacle_contacts"]["steps"] == hit.sum()
        assert r["obstacle_contacts"]["events"] == np.count_nonzero(hit[1:] & ~hit[:-1]) + hit[0]
        assert r["obstacle_contacts"]["max_depth"] == pytest.approx(max(0.0, -clear.min()))
    assert s["robots"]["a"]["obstacle_contacts"]["events"] == 2
    assert s["robots"]["a"]["obstacle_clearance"]["obstacle"] == "pillar"
    assert s["robots"]["b"]["obstacle_clearance"]["obstacle"] == "arena.top"
    assert s["robots"]["b"]["obstacle_contacts"]["events"] == 1
    o = s["obstacles"]
    assert o["contacts"]["events"] == 3 and o["contacts"]["robots"] == ["a", "b"]
    assert o["robot"] == "a" and o["min_clearance"] == pytest.approx(clear_a.min())
    assert not warnings and "start_obstacle_overlaps" not in s
    report = obstacle_report({**s, "obstacles": o})
    assert "obstacle contacts: 3 event(s)" in report[0] and report[1].startswith("  a: 2 obstacle contact(s)")


def test_a_start_overlap_found_at_the_first_row_is_warned_and_kept():
    sc = load_scenario(_scenario([{"name": "pillar", "center": [0.0, 0.0], "radius": 0.5}]), check_fmus=False)
    warnings = []
    builder = SummaryBuilder(sc, warn=warnings.append)
    builder.update(np.array([0.0]), _rows(np.array([[[0.6, 0.0]]])))  # a plant that started elsewhere
    s = builder.result()
    assert s["start_obstacle_overlaps"] == [{"robot": "a", "obstacle": "pillar", "depth": pytest.approx(0.2)}]
    assert "robot 'a' starts with its footprint overlapping obstacle 'pillar' by 0.2 m" in warnings[0]


def test_a_scenario_without_obstacles_has_no_obstacle_figures():
    sc = load_scenario(_scenario(), check_fmus=False)
    builder = SummaryBuilder(sc)
    builder.update(np.array([0.0]), _rows(np.array([[[0.0, 0.0]]])))
    s = builder.result()
    assert "obstacles" not in s and "obstacle_clearance" not in s["robots"]["a"] and obstacle_report(s) == []


def test_nearest_obstacle_ahead():
    world = World((Shape("front", "circle", ((3.0, 0.0),), 0.5), Shape("behind", "segment", ((-1, -1), (-1, 1))),
                   Shape("far", "circle", ((6.0, 0.0),), 0.5)))
    assert nearest_obstacle_ahead(world, np.zeros(2), 0.0, 0.5) == "front"
    assert nearest_obstacle_ahead(world, np.zeros(2), 0.0, -0.5) == "behind"  # reversing
    assert nearest_obstacle_ahead(world, np.zeros(2), math.pi / 2, 0.5) == "front"  # its near side is ahead
    assert nearest_obstacle_ahead(World((world.shapes[1],)), np.zeros(2), 0.0, 0.5) is None


def test_a_stall_is_blamed_on_the_obstacle_lvca_binds_not_on_a_nearer_one_beside_the_path():
    from orchestrator.stall import binding_neighbour

    world = [{"name": "wall", "a": [1.0, -2.0], "b": [1.0, 2.0]}, {"name": "post", "center": [0.3, 0.75], "radius": 0.05}]
    sc = load_scenario(_scenario(world, robots=[_robot("a", 0.0, 0.0)]), check_fmus=False)
    snap = _rows(np.zeros((1, 1, 2)))[0]
    snap[0, COLUMN["v"]], snap[0, COLUMN["v_ref"]] = 0.3, 0.4  # heading +x, toward the wall
    # the post is nearer (0.76 m) and ahead, but 0.75 m off the path: only the wall bounds v
    assert nearest_obstacle_ahead(sc.world, np.zeros(2), 0.0, 0.4) == "post"
    assert binding_neighbour(snap, 0, sc) == ("wall", pytest.approx(1.0))
    # without LVCA's diagnostics (ORCA) the nearest obstacle ahead is named
    orca = load_scenario(_scenario(world, robots=[_robot("a", 0.0, 0.0)], filter={"method": "orca"}), check_fmus=False)
    assert binding_neighbour(snap, 0, orca) == ("post", pytest.approx(math.hypot(0.3, 0.75) - 0.05))


def test_read_world_and_the_drawing(tmp_path):
    import matplotlib.pyplot as plt

    from orchestrator.plots.obstacles import draw_obstacles, extent

    assert len(read_world(tmp_path / "missing.toml")) == 0
    (tmp_path / "scenario.toml").write_text(dumps(_scenario(
        [{"name": "pillar", "center": [0, 1.5], "radius": 0.4}, {"name": "box", "points": [[1, 1], [2, 1], [2, 2]]},
         {"name": "bar", "a": [-1, -2], "b": [1, -2]}], {"x": [-4, 4], "y": [-3, 3], "walls": True})))
    world = read_world(tmp_path / "scenario.toml")
    fig, ax = plt.subplots()
    artists = draw_obstacles(ax, world)
    assert [a.get_gid() for a in artists] == [f"obstacle:{n}" for n in world.names]
    assert extent(world).tolist() == [-4.0, 4.0, -3.0, 3.0]
    plt.close(fig)
    (tmp_path / "scenario.toml").write_text(dumps(_scenario([{"a": [0, 0], "b": [0, 0]}])))
    with pytest.raises(ScenarioError, match="degenerate"):
        read_world(tmp_path / "scenario.toml")
