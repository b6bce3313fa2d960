"""The filter against the brute-force reference of tests/_lvca_reference.py.

Thousands of small random scenes, which together cover every situation, every
bound (ray mode through the cap and both legs, shared mode, the overlap rule,
robots at rest, equal speeds, coincident robots) and tau = inf. The coverage
is asserted, so a generator that drifts away from a case fails the test.
"""
from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

import lvca
from lvca import geometry as G
from _lvca_reference import (IN_IN, IN_OUT, OUT_IN, OUT_OUT, OVERLAP, Scene, brute_bounds, refine,
                             situation_and_task)

S_MAX = 1.0  # bounds above this are compared as "more than any command"
STEP = 2e-3
TOL = 1e-7


def random_scene(rng, k):
    n = int(rng.integers(2, 6))
    side = rng.choice([2.0, 4.0, 8.0])
    pos = rng.uniform(-side / 2, side / 2, (n, 2))
    speeds = rng.uniform(-0.6, 0.6, n)
    speeds[rng.random(n) < 0.15] = 0.0  # robots at rest
    v_ref = rng.uniform(-0.7, 0.7, n)
    v_ref[rng.random(n) < 0.1] = 0.0
    headings = rng.uniform(-math.pi, math.pi, n)
    if k % 7 == 0:
        speeds[:] = abs(speeds[0])  # equal speeds: the tie rule
    if k % 11 == 0 and n >= 2:
        pos[1] = pos[0]  # coincident robots
    if k % 5 == 0:
        # aim robot 0 at robot 1, so that heading-toward cases are common
        d = pos[1] - pos[0]
        headings[0] = math.atan2(d[1], d[0]) + rng.uniform(-0.3, 0.3)
        if k % 10 == 0:
            headings[1] = headings[0] + math.pi + rng.uniform(-0.3, 0.3)
    radius = rng.uniform(0.2, 0.6, n)
    tau = [1.0, 3.0, 5.0, math.inf][k % 4]
    return Scene(pos, headings, speeds, v_ref, radius, rng.uniform(0.3, 0.7, n), tau)


@pytest.fixture(scope="module")
def compared():
    rng = np.random.default_rng(2024)
    scenes = [random_scene(rng, k) for k in range(2400)]
    sits, tasks = [], []
    for k, sc in enumerate(scenes):
        n = len(sc.speeds)
        for i in range(n):
            for j in range(n):
                if i != j:
                    s, t = situation_and_task(sc, k, i, j)
                    sits.append(s)
                    tasks.append(t)
    brute = brute_bounds(tasks, S_MAX, STEP)
    diags = [lvca.lvca_filter_diagnostics(*sc.args()) for sc in scenes]
    closed = np.array([diags[t.scene].pair_bound[t.i, t.j] for t in tasks])
    # chords shorter than the scan step: a finer scan around the closed form
    rays = np.array([t.kind in ("ray", "shared") for t in tasks])
    missed = np.flatnonzero(rays & (closed < S_MAX) & ~(brute <= closed + TOL))
    for n in missed:
        t = tasks[n]
        brute[n] = min(brute[n], refine(np.array([t.a]), np.array([t.b]), np.array([t.p]), np.array([t.R]),
                                        t.tau, np.array([closed[n]]), 2 * STEP, STEP / 2000)[0])
    return scenes, diags, sits, tasks, brute, closed


def test_situations_match(compared):
    scenes, diags, sits, tasks, _, _ = compared
    got = [int(diags[t.scene].situation[t.i, t.j]) for t in tasks]
    assert got == sits


def test_pair_bounds_match(compared):
    _, _, _, tasks, brute, closed = compared
    b = np.where(brute <= S_MAX, brute, np.inf)
    c = np.where(closed <= S_MAX, closed, np.inf)
    assert np.array_equal(np.isinf(b), np.isinf(c))
    finite = np.isfinite(b)
    worst = np.max(np.abs(b[finite] - c[finite]))
    assert worst < TOL, worst


def test_v_new_matches(compared):
    scenes, diags, _, tasks, brute, _ = compared
    bound = {}
    for t, u in zip(tasks, brute):
        bound[t.scene, t.i] = min(bound.get((t.scene, t.i), math.inf), u)
    for k, sc in enumerate(scenes):
        n = len(sc.speeds)
        u = np.array([min(abs(sc.v_ref[i]), sc.v_max[i], bound[k, i]) for i in range(n)])
        expected = np.sign(sc.v_ref) * u
        got = lvca.lvca_filter(*sc.args())
        assert np.array_equal(got, diags[k].v_new)
        assert np.allclose(got, expected, rtol=0, atol=TOL), (k, got, expected)


def test_every_case_was_covered(compared):
    scenes, _, sits, tasks, brute, closed = compared
    by_situation = Counter(sits)
    assert all(by_situation[s] >= 300 for s in (OUT_OUT, IN_OUT, OUT_IN, IN_IN, OVERLAP)), by_situation
    kinds = Counter()
    for t, u, c in zip(tasks, brute, closed):
        finite = u <= S_MAX
        sc = scenes[t.scene]
        binds = u < min(abs(sc.v_ref[t.i]), sc.v_max[t.i])
        kinds[t.kind, "binding" if binds else "free", "inf" if t.tau == math.inf else "finite"] += 1
        if t.kind == "overlap":
            kinds["overlap", "stop" if c == 0 else ("free" if math.isinf(c) else "follow")] += 1
        if t.kind == "ray" and finite and t.tau != math.inf:
            kinds["ray", _piece(t)] += 1
        if t.kind == "ray" and scenes[t.scene].speeds[t.j] == 0:
            kinds["ray", "static obstacle"] += 1
        if t.kind == "ray" and scenes[t.scene].speeds[t.i] == 0:
            kinds["ray", "adapter at rest"] += 1
        if t.kind == "ray" and abs(scenes[t.scene].speeds[t.i]) == abs(scenes[t.scene].speeds[t.j]):
            kinds["ray", "equal speeds"] += 1
        if t.kind == "overlap" and np.all(scenes[t.scene].positions[t.i] == scenes[t.scene].positions[t.j]):
            kinds["overlap", "coincident"] += 1
    # (with tau = inf an in-in pair always stops both: lambda_lim = t_c / inf = 0)
    wanted = [(kind, bind, tau) for kind in ("ray", "shared") for bind in ("binding", "free")
              for tau in ("finite", "inf") if (kind, bind, tau) != ("shared", "free", "inf")]
    wanted += [("overlap", "stop"), ("overlap", "free"), ("overlap", "follow"), ("ray", "cap"),
               ("ray", "left"), ("ray", "right"), ("ray", "static obstacle"), ("ray", "adapter at rest"),
               ("ray", "equal speeds"), ("overlap", "coincident")]
    low = {w: kinds[w] for w in wanted if kinds[w] < 30}
    assert not low, low


def _piece(t):
    a, b, p = (np.array([x]) for x in (t.a, t.b, t.p))
    R = np.array([t.R])
    px, py, d2 = p[:, 0], p[:, 1], (p * p).sum(axis=1)
    tol = G.TOL * (np.abs(a).sum() + np.abs(b).sum())
    with np.errstate(all="ignore"):
        left, right = G.leg_entries_xy(a[:, 0], a[:, 1], b[:, 0], b[:, 1], px, py, R, d2, np.sqrt(d2 - R * R),
                                       t.tau, tol)
        cap = G.cap_entry_xy(a[:, 0], a[:, 1], b[:, 0], b[:, 1], px, py, R, R * R, t.tau, tol)
    values = [np.nan_to_num(x, nan=np.inf)[0] for x in (left, right, cap)]
    return ("left", "right", "cap")[int(np.argmin(values))]
