"""The summary of a large fleet (orchestrator.proximity.FleetPairs) against a brute force over
every pair (numpy): each robot's closest approach and smallest separation, the 100 closest pairs
and every contact are the same; summary.json stays O(robots) bytes; a small fleet lists every
pair as before."""
from __future__ import annotations

import json

import numpy as np
import pytest

from orchestrator import load_scenario
from orchestrator.proximity import TOP_PAIRS, AllPairs, Contacts, FleetPairs
from orchestrator.scenario.layouts import place, scenario_text
from orchestrator.live.session import robot_result
from orchestrator.summary import SummaryBuilder, finish, robot_contact_events, robot_min_separation
from orchestrator.units import COLUMN, SIGNALS


def crowd(n: int, m: int, seed: int, arena: float = 35.0):
    """Random walks of ``n`` robots for ``m`` rows (h = 0.01 s, up to 1.5 m/s, turning), with
    some starting on top of each other, and footprints of 0.2 ... 0.4 m."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(-arena / 2, arena / 2, size=(n, 2))
    q = min(10, n // 2)
    p[1:2 * q:2] = p[0:2 * q - 1:2] + rng.normal(scale=0.3, size=(q, 2))  # close starts, some overlapping
    heading = rng.uniform(-np.pi, np.pi, n)
    speed = rng.uniform(0, 1.5, n)
    turn = rng.normal(scale=2.0, size=(m, n)).cumsum(axis=0) * 0.01
    v = speed * np.stack([np.cos(heading + turn), np.sin(heading + turn)], axis=-1).transpose(2, 0, 1)
    xy = p.T[:, None, :] + np.concatenate([np.zeros((2, 1, n)), np.cumsum(v[:, :-1] * 0.01, axis=1)], axis=1)
    return xy[0], xy[1], rng.uniform(0.2, 0.4, n)


def brute(x, y, foot, times):
    """Every pair's closest approach and contacts, and each robot's closest approach."""
    n = x.shape[1]
    i, j = np.triu_indices(n, 1)
    d2 = (x[:, j] - x[:, i]) ** 2 + (y[:, j] - y[:, i]) ** 2
    k = d2.argmin(axis=0)
    d = np.sqrt(d2[k, np.arange(len(i))])
    c = foot[i] + foot[j]
    contacts = Contacts(len(i))
    contacts.update(times, d2 < c**2)
    robot_d = np.full(n, np.inf)
    robot_sep = np.full(n, np.inf)
    for who in (i, j):
        np.minimum.at(robot_d, who, d)
        np.minimum.at(robot_sep, who, -(c - d))
    return i, j, d, times[k], c, contacts, robot_d, robot_sep


@pytest.mark.parametrize("seed", [1, 2])
def test_fleet_figures_equal_a_brute_force_over_all_pairs(seed):
    n, m, h = 300, 150, 0.01
    x, y, foot = crowd(n, m, seed)
    times = np.arange(m) * h
    names = [f"r{q}" for q in range(n)]
    fleet = FleetPairs(foot, names, h)
    for lo, hi in [(0, 1), (1, 40), (40, 41), (41, 150)]:  # blocks of any length, one row too
        fleet.update(times[lo:hi], x[lo:hi], y[lo:hi])
    i, j, d, t, c, contacts, robot_d, robot_sep = brute(x, y, foot, times)

    assert np.array_equal(fleet.robot_d, robot_d) and np.array_equal(fleet.robot_sep, robot_sep)
    for r in range(n):  # the first row at which the robot is closest, and to whom
        mine = np.flatnonzero((i == r) | (j == r))
        at = mine[d[mine] == robot_d[r]]
        assert fleet.robot_t[r] == t[at].min()
        assert fleet.robot_near[r] in {int(i[q]) if j[q] == r else int(j[q]) for q in at[t[at] == t[at].min()]}

    got = fleet.result()
    order = np.lexsort((np.arange(len(d)), d))[:TOP_PAIRS]
    want = [{"pair": [names[i[q]], names[j[q]]], "min_distance": float(d[q]), "time": float(t[q]),
             "min_separation": float(-(c[q] - d[q]))} for q in order]
    assert got["pairs"] == want
    assert got["min_distance"] == d.min() and got["min_separation"] == (-(c - d)).min()

    touched = np.flatnonzero(contacts.steps)
    assert len(touched) > 5  # the crowd has contacts to compare
    o = got["footprint_overlaps"]
    assert o["count"] == len(touched) and o["events"] == contacts.events.sum()
    assert o["steps"] == contacts.steps.sum() and o["max_depth"] == (c - d)[touched].max()
    deepest = sorted(touched, key=lambda q: (-(c[q] - d[q]), q))[:TOP_PAIRS]  # the deepest listed
    assert [p["pair"] for p in o["pairs"]] == [[names[i[q]], names[j[q]]] for q in deepest]
    assert [(p["events"], p["steps"], p["first_time"]) for p in o["pairs"]] == \
        [(int(contacts.events[q]), int(contacts.steps[q]), float(contacts.first[q])) for q in deepest]
    events = np.zeros(n, dtype=np.int64)
    for who in (i, j):
        np.add.at(events, who, contacts.events)
    assert np.array_equal(fleet.robot_events, events)
    # the first row's overlaps, in pair order
    hit0 = (x[0, j] - x[0, i]) ** 2 + (y[0, j] - y[0, i]) ** 2 < c**2
    assert [(a, b) for a, b, _ in fleet.start_overlaps] == [(names[i[q]], names[j[q]]) for q in np.flatnonzero(hit0)]
    assert fleet.screened < len(i) * m / 10  # it followed the pairs within range, not all of them


def test_a_small_fleet_lists_every_pair_as_before():
    """At most TOP_PAIRS pairs: AllPairs, whose pairs FleetPairs agrees with on the closest."""
    n, m, h = 14, 200, 0.01
    x, y, foot = crowd(n, m, 3, arena=4.0)
    times = np.arange(m) * h
    names = [f"r{q}" for q in range(n)]
    every = AllPairs(foot, names)
    every.update(times, x, y)
    got = every.result()
    assert len(got["pairs"]) == n * (n - 1) // 2 <= TOP_PAIRS
    i, j, d, t, c, contacts, _, _ = brute(x, y, foot, times)
    assert [p["min_distance"] for p in got["pairs"]] == d.tolist()
    assert got["footprint_overlaps"]["count"] == np.count_nonzero(contacts.steps)
    fleet = FleetPairs(foot, names, h)  # fewer than TOP_PAIRS pairs: it follows them all
    fleet.update(times, x, y)
    closest = sorted(got["pairs"], key=lambda p: p["min_distance"])
    assert fleet.result()["pairs"] == closest
    assert fleet.result()["footprint_overlaps"]["count"] == got["footprint_overlaps"]["count"]


def fleet_scenario(tmp_path, n: int):
    text = scenario_text("random", place("random", n, 35.0, seed=4), name="crowd", command="test")
    path = tmp_path / "crowd.toml"
    path.write_text(text)
    return load_scenario(path, check_fmus=False)


def test_summary_json_of_a_300_robot_crowd_is_o_of_n_bytes(tmp_path):
    sc = fleet_scenario(tmp_path, 300)
    n, m = len(sc.robots), 120
    assert n == 300 and SummaryBuilder(sc)._pairs.__class__ is FleetPairs
    x, y, _ = crowd(n, m, 5)
    rows = np.zeros((m, n, len(SIGNALS)))
    rows[:, :, COLUMN["x"]], rows[:, :, COLUMN["y"]] = x, y
    builder = SummaryBuilder(sc)
    builder.update(np.arange(m) * sc.h, rows)
    s = finish(builder, sc.n_steps, 1.0, None)
    size = len(json.dumps(s, indent=2))
    assert len(s["pairs"]) == TOP_PAIRS and s["pairs_note"]
    assert size < 1200 * n + 300 * TOP_PAIRS, size  # all 44850 pairs took some 185 bytes each: 8.3 MB
    entry = s["robots"]["robot1"]
    assert entry["min_separation"] == pytest.approx(entry["min_distance"] - 2 * sc.robots[0].footprint_radius)
    assert s["min_separation"] == min(r["min_separation"] for r in s["robots"].values())
    # the readers take a robot's own figures where the pairs are cut, the pairs where they are not
    s["rows_written"] = m
    for name, r in s["robots"].items():
        assert robot_min_separation(s, name) == r["min_separation"]
        assert robot_contact_events(s, name) == r["contact_events"]
    assert robot_result(s, "robot1")["min_separation_m"] == entry["min_separation"]
    small = {"robots": {"a": {}, "b": {}, "c": {}},
             "pairs": [{"pair": ["a", "b"], "min_separation": -0.02}, {"pair": ["a", "c"], "min_separation": 0.4},
                       {"pair": ["b", "c"], "min_separation": None}],
             "footprint_overlaps": {"pairs": [{"pair": ["a", "b"], "events": 3}]}}
    assert [robot_min_separation(small, r) for r in "abc"] == [-0.02, -0.02, 0.4]
    assert [robot_contact_events(small, r) for r in "abc"] == [3, 3, 0]
