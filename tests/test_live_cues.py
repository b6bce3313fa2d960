"""The operators' cues (orchestrator/live/cues.py): what slows a robot and which side is free,
the goal distance and arrival, the footprint overlaps; checked against brute force, against
the LVCA filter itself, and in the server's state frames; and their cost at 20 robots."""
from __future__ import annotations

import asyncio
import math
import threading
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lvca
from orchestrator.live.board import Board, LiveLimits
from orchestrator.live.client import Station
from orchestrator.live.cues import SLOWED, Cues
from orchestrator.live.info import run_info
from orchestrator.live.protocol import SCHEMAS
from orchestrator.live.server import LiveServer
from orchestrator import load_scenario
from orchestrator.units import COLUMN, SIGNALS

ROOT = Path(__file__).resolve().parents[1]
STATE = jsonschema.Draft202012Validator(SCHEMAS["state"])


def _info(n: int, footprint: float = 0.3, safety: float = 0.5, shapes=(), goals=None, tolerance: float = 0.2,
          method: str = "lvca") -> dict:
    return {"goal_tolerance": tolerance, "filter": {"method": method, "tau": 5.0, "k_v": 25.0},
            "robots": [{"name": f"r{i}", "footprint_radius": footprint, "safety_radius": safety, "v_max": 0.5,
                        "goal": None if goals is None else goals[i]} for i in range(n)],
            "world": {"arena": None, "shapes": list(shapes)}}


def _rows(poses, v=None, v_ref=None, v_new=None) -> np.ndarray:
    n = len(poses)
    d = np.zeros((n, len(SIGNALS)))
    d[:, [COLUMN["x"], COLUMN["y"], COLUMN["theta"]]] = poses
    for key, values in (("v", v), ("v_ref", v_ref), ("v_new", v_new)):
        if values is not None:
            d[:, COLUMN[key]] = values
    return d


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5)), min_size=2, max_size=7),
       st.floats(0.05, 0.5))
def test_overlaps_are_every_pair_closer_than_two_footprints(points, radius):
    cues = Cues(_info(len(points), footprint=radius))
    cues.update(1, _rows([(x, y, 0.0) for x, y in points]))
    for i, (xi, yi) in enumerate(points):
        brute = [f"r{j}" for j, (xj, yj) in enumerate(points) if j != i and math.hypot(xi - xj, yi - yj) < 2 * radius]
        assert cues.you(i)["overlap"] == brute


def test_an_obstacle_overlap_is_named_after_the_robots():
    post = {"name": "post", "kind": "circle", "points": [[1.0, 0.0]], "radius": 0.3}
    cues = Cues(_info(2, shapes=[post]))
    cues.update(1, _rows([(0.45, 0.0, 0.0), (0.0, 0.35, 0.0)]))  # clearance 0.25 - 0.3 < 0; pair 0.57 m apart
    assert cues.you(0)["overlap"] == ["r1", "post"]
    assert cues.you(1)["overlap"] == ["r0"]


def test_goal_distance_and_arrival_which_stays():
    cues = Cues(_info(2, goals=[[3.0, 4.0], None], tolerance=0.25))
    cues.update(1, _rows([(0.0, 0.0, 0.0), (1.0, 1.0, 0.0)]))
    assert cues.you(0)["goal_distance"] == pytest.approx(5.0) and not cues.you(0)["arrived"]
    assert cues.you(1)["goal_distance"] is None and not cues.robot(1)["arrived"]
    cues.update(2, _rows([(3.0, 3.8, 0.0), (1.0, 1.0, 0.0)]))  # 0.2 m away, within 0.25
    assert cues.you(0)["arrived"] and cues.robot(0)["arrived"]
    cues.update(3, _rows([(3.0, 2.0, 0.0), (1.0, 1.0, 0.0)]))  # driven away again: it has arrived
    assert cues.you(0)["arrived"] and cues.you(0)["goal_distance"] == pytest.approx(2.0)
    cues.update(0, _rows([(0.0, 0.0, 0.0), (1.0, 1.0, 0.0)]))  # k back to 0: a new run
    assert not cues.you(0)["arrived"]


def _filtered(poses, v_ref, safety=0.5, obstacles=None):
    """Rows whose v_new is LVCA's own cut of v_ref (robots moving at v_ref)."""
    P = np.array([p[:2] for p in poses], dtype=float)
    th = np.array([p[2] for p in poses], dtype=float)
    v_ref = np.asarray(v_ref, dtype=float)
    r = np.full(len(poses), safety)
    v_new = lvca.lvca_filter(P, th, v_ref, v_ref, r, np.full(len(poses), 0.5), 5.0, obstacles=obstacles)
    return _rows(poses, v=v_ref, v_ref=v_ref, v_new=v_new)


@pytest.mark.parametrize("dy, side", [(0.15, "right"), (-0.15, "left")])
def test_a_robot_cut_by_a_neighbour_names_it_and_the_side_away_from_it(dy, side):
    # r0 drives east at 0.5 m/s toward r1, which stands 1.6 m ahead, a little to its left (dy > 0)
    cues = Cues(_info(3))
    rows = _filtered([(0.0, 0.0, 0.0), (1.6, dy, math.pi), (-3.0, 3.0, 0.0)], [0.5, 0.0, 0.0])
    assert rows[0, COLUMN["v_new"]] < 0.5 - SLOWED  # the filter does cut it
    cues.update(5, rows)
    you = cues.you(0)
    assert you["slowed_by"] == {"name": "r1", "kind": "robot"} and you["free_side"] == side
    assert cues.you(2)["slowed_by"] is None and cues.you(2)["free_side"] is None  # not commanded: not slowed


def test_driving_backwards_the_sides_are_those_of_the_motion():
    # r0 faces west but reverses east toward r1, which is on its left seen along the motion (north)
    cues = Cues(_info(2))
    rows = _rows([(0.0, 0.0, math.pi), (1.5, 0.15, 0.0)], v=[-0.5, 0.0], v_ref=[-0.5, 0.0], v_new=[-0.1, 0.0])
    cues.update(5, rows)
    assert cues.you(0)["slowed_by"] == {"name": "r1", "kind": "robot"} and cues.you(0)["free_side"] == "right"


def test_a_robot_cut_by_a_wall_names_the_wall():
    wall = {"name": "north", "kind": "wall", "points": [[-3.0, 1.0], [3.0, 1.0]], "radius": 0.0}
    info = _info(1, shapes=[wall])
    cues = Cues(info)
    from orchestrator.live.cues import world_of

    rows = _filtered([(0.2, 0.3, math.pi / 2 - 0.2)], [0.5], obstacles=world_of(info).obstacles)
    assert rows[0, COLUMN["v_new"]] < 0.5 - SLOWED
    cues.update(5, rows)
    you = cues.you(0)
    # heading a little right of north: the wall's nearest point lies to the left of the motion
    assert you["slowed_by"] == {"name": "north", "kind": "obstacle"} and you["free_side"] == "right"


def test_a_braking_hold_against_the_command_is_slowed_and_a_blocker_dead_ahead_leaves_the_freer_side():
    # r1 dead ahead of r0 (on its line); r2 on r0's left, behind: the right is freer. r0's v_new is
    # the safe hold's reverse command, |v_new| = |v_ref|: a cut to 0 all the same
    cues = Cues(_info(3, method="orca"))
    rows = _rows([(0.0, 0.0, 0.0), (1.5, 0.0, 0.0), (-0.2, 0.8, 0.0)], v_ref=[0.4, 0, 0], v_new=[-0.4, 0, 0])
    cues.update(1, rows)
    assert cues.you(0)["slowed_by"] == {"name": "r1", "kind": "robot"} and cues.you(0)["free_side"] == "right"
    rows[2, COLUMN["y"]] = -0.8  # now r2 is on the right: the left is freer
    cues.update(2, rows)
    assert cues.you(0)["free_side"] == "left"


def test_without_lvca_the_nearest_thing_ahead_is_named():
    cues = Cues(_info(3, method="orca"))
    rows = _rows([(0.0, 0.0, 0.0), (2.0, -0.3, 0.0), (1.0, 0.2, 0.0)], v_ref=[0.4, 0, 0], v_new=[0.1, 0, 0])
    cues.update(1, rows)
    assert cues.you(0)["slowed_by"] == {"name": "r2", "kind": "robot"} and cues.you(0)["free_side"] == "right"
    rows[0, COLUMN["v_new"]] = 0.4 - SLOWED / 2  # cut by less than SLOWED: not slowed
    cues.update(2, rows)
    assert cues.you(0)["slowed_by"] is None


def test_cues_ask_the_diagnostics_once_per_state_whatever_the_stations(monkeypatch):
    """One state's cues for 20 robots, each driven by a station and all cut: the server sends 50
    a second, so the costly part, LVCA's diagnostics of the snapshot, runs once per state, not
    once per station (the time it takes is bench/bench_cues.py's, never a test's)."""
    import lvca

    calls = []
    real = lvca.lvca_filter_diagnostics
    monkeypatch.setattr(lvca, "lvca_filter_diagnostics", lambda *a, **kw: calls.append(1) or real(*a, **kw))
    rng = np.random.default_rng(4)
    n = 20
    poses = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(-math.pi, math.pi, n)])
    walls = [{"name": f"w{i}", "kind": "wall", "points": p, "radius": 0.0}
             for i, p in enumerate([[[-5, -5], [5, -5]], [[5, -5], [5, 5]], [[5, 5], [-5, 5]], [[-5, 5], [-5, -5]]])]
    cues = Cues(_info(n, shapes=walls, goals=[[0.0, 0.0]] * n))
    rows = _rows(poses, v=np.full(n, 0.5), v_ref=np.full(n, 0.5), v_new=np.full(n, 0.1))
    for k in range(1, 6):
        cues.update(k, rows)
        slowed = [cues.you(j)["slowed_by"] for j in range(n)]
        assert len(calls) == k, "the diagnostics ran more than once for one state"
    assert all(s is not None for s in slowed)  # every robot is cut: each has its cause


# -- in the server's states ---------------------------------------------------------------

class _Stepper:
    """Publishes a board's bus every 10 ms once started: the live robot moves at its command,
    cut to v_new = 0.1 m/s while it is ordered faster (a stand-in for the filter)."""

    def __init__(self, board: Board, poses):
        self.board = board
        self.data = np.zeros((len(board.robot_names), len(SIGNALS)))
        self.data[:, [COLUMN["x"], COLUMN["y"], COLUMN["theta"]]] = poses
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        b, d, k = self.board, self.data, 0
        b.publish(0, 0.0, d)
        t0 = b.wait_start()
        while not b.ended.is_set():
            k += 1
            b.ended.wait(max(0.0, t0 + k * 0.01 - b.clock()))
            v_ref, w = b.take("robot1", k, b.clock())
            d[0, [COLUMN["v_ref"], COLUMN["omega_ref"], COLUMN["v_new"], COLUMN["v"]]] = v_ref, w, min(v_ref, 0.1), 0.0
            b.publish(k, k * 0.01, d)


def test_the_state_carries_the_cues_and_says_stopped_while_the_command_is_zero():
    scenario = load_scenario(ROOT / "scenarios" / "paper_four_robots.toml")
    info = run_info(scenario)
    info["robots"][0]["live"] = True
    board = Board([r["name"] for r in info["robots"]], {"robot1": LiveLimits(0.5, 1.0)})
    # robot1 faces robot3 at 1.2 m, a little to its right
    stepper = _Stepper(board, [(0.0, 0.0, 0.0), (3.0, 3.0, 0.0), (1.2, -0.1, math.pi), (3.3, 3.2, 0.0)])
    stepper.thread.start()
    server = LiveServer(board, info, port=0)
    server.start()

    async def until(station, predicate):
        while True:
            m = await station.recv()
            assert m is not None
            if m["type"] == "state":
                STATE.validate(m)
                if predicate(m):
                    return m

    async def go():
        async with Station(server.url, "robot1") as one:
            await one.start()
            await one.command(0.0, 0.0)
            stopped = await until(one, lambda m: m["status"] == "running" and m["you"]["status"] != "idle")
            await one.command(0.4, 0.0)
            slowed = await until(one, lambda m: m["you"]["v_ref"] == 0.4)
            return stopped, slowed
    try:
        stopped, slowed = asyncio.run(asyncio.wait_for(go(), 30))
    finally:
        server.stop("test over")
        board.finish("test over")
        stepper.thread.join(5)
    assert stopped["you"]["status"] == "stopped" and stopped["you"]["slowed_by"] is None  # held at 0, not driving
    you = slowed["you"]
    assert you["status"] == "driving" and you["slowed_by"] == {"name": "robot3", "kind": "robot"}
    assert you["free_side"] == "left" and you["overlap"] == [] and not you["arrived"]
    assert you["goal_distance"] == pytest.approx(math.hypot(3.5, 3.5))
    assert [r["arrived"] for r in slowed["robots"]] == [False] * 4
