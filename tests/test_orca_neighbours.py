"""ORCA under RVO2's neighbour rule (``neighbor_dist``, ``max_neighbors``; lvca/orca/neighbours.py).

The neighbours each agent gets, in order, are checked against a brute-force port of RVO2's
``Agent::insertAgentNeighbor`` (its strict range test, its insertion sort, its shrinking
range once the list is full), fed the agents in index order, or in a random order where no
two distances tie (RVO2's k-D tree visits them in an order of its own). The C kernel equals
the numpy reference to the last bit under the rule as without it; the exact all-neighbours
mode is the default and stays the old call.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from lvca.errors import InputError
from lvca.orca import orca_velocities, orca_velocities_reference

from test_orca import random_scene, scenes
from test_orca_kernel import assert_same_bits, crowd


def rvo2_neighbours_brute(pos, i, neighbor_dist, max_neighbors, order=None):
    """RVO2's Agent::computeNeighbors + insertAgentNeighbor for agent i, line by line, visiting
    the agents in ``order`` (default: by index). ``max_neighbors`` None: no limit."""
    limit = math.inf if max_neighbors is None else max_neighbors
    if limit == 0:  # RVO2 skips the query when maxNeighbors_ is 0
        return []
    range_sq = neighbor_dist * neighbor_dist
    found = []  # (distSq, agent), sorted
    for j in (range(len(pos)) if order is None else order):
        if j == i:
            continue
        dx, dy = float(pos[i][0]) - float(pos[j][0]), float(pos[i][1]) - float(pos[j][1])
        dist_sq = dx * dx + dy * dy
        if dist_sq < range_sq:
            if len(found) < limit:
                found.append((dist_sq, j))
            k = len(found) - 1
            while k != 0 and dist_sq < found[k - 1][0]:
                found[k] = found[k - 1]
                k -= 1
            found[k] = (dist_sq, j)
            if len(found) == limit:
                range_sq = found[-1][0]
    return [j for _, j in found]


def agent_neighbours(diag):
    """Each agent's neighbours in the order of its half-planes (no obstacles)."""
    return [hp.neighbours.tolist() for hp in diag.half_planes]


def check_rule(scene, neighbor_dist, max_neighbors, order=None):
    """Kernel == reference (bits) and both == the brute force; returns the diagnostics."""
    _, diag = assert_same_bits(**scene, neighbor_dist=neighbor_dist, max_neighbors=max_neighbors)
    pos = np.asarray(scene["positions"], dtype=float)
    want = [rvo2_neighbours_brute(pos, i, neighbor_dist, max_neighbors, order) for i in range(len(pos))]
    assert agent_neighbours(diag) == want
    return diag


RULES = [(3.5, 10), (1.0, 10), (3.5, 1), (3.5, None), (math.inf, 3), (0.0, 5), (2.0, 0), (1e300, None)]


@pytest.mark.parametrize("neighbor_dist, max_neighbors", RULES)
def test_random_scenes_follow_rvo2s_rule(neighbor_dist, max_neighbors):
    rng = np.random.default_rng(22)
    for _ in range(150):
        check_rule(random_scene(rng), neighbor_dist, max_neighbors)


@pytest.mark.parametrize("n, seed", [(60, 1), (300, 2)])
@pytest.mark.parametrize("neighbor_dist, max_neighbors", [(3.5, 10), (2.0, 3), (5.0, None), (math.inf, 4)])
def test_crowds_on_the_grid_follow_rvo2s_rule(n, seed, neighbor_dist, max_neighbors):
    scene = dict(zip(("positions", "velocities", "preferred", "radius", "v_max", "tau", "time_step"),
                     crowd(n, seed, density=0.25, radius=(0.2, 0.6))))
    # no two distances of a random crowd tie: RVO2's tree may visit the agents in any order
    order = np.random.default_rng(seed).permutation(n).tolist()
    diag = check_rule(scene, neighbor_dist, max_neighbors, order)
    counts = np.diff(diag.offsets)
    if max_neighbors is not None:
        assert counts.max() <= max_neighbors
    if max_neighbors is None or max_neighbors > 3:
        assert counts.max() > 1 and diag.fallback.any()  # the programs were exercised


def lattice_scene(draw_positions, rng):
    n = len(draw_positions)
    return dict(positions=np.asarray(draw_positions, dtype=float),
                velocities=rng.uniform(-1.0, 1.0, (n, 2)), preferred=rng.uniform(-1.0, 1.0, (n, 2)),
                radius=0.3, v_max=1.0, tau=2.0, time_step=0.1)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.integers(-3, 3), st.integers(-3, 3)), min_size=1, max_size=70),
       st.sampled_from([1.0, 2.0, 2.5, 3.0, math.sqrt(5.0), 10.0]), st.one_of(st.none(), st.integers(0, 6)),
       st.integers(0, 2**32 - 1))
def test_ties_on_a_lattice_go_by_index(points, neighbor_dist, max_neighbors, seed):
    # integer positions: equal squared distances everywhere, and agents exactly at the range
    # (excluded: RVO2's test is strict), and coincident agents (at distance 0)
    check_rule(lattice_scene(points, np.random.default_rng(seed)), neighbor_dist, max_neighbors)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), st.floats(0.0, 8.0), st.one_of(st.none(), st.integers(0, 8)))
def test_hypothesis_scenes_follow_rvo2s_rule(scene, neighbor_dist, max_neighbors):
    check_rule(scene, neighbor_dist, max_neighbors)


def test_range_is_strict_and_full_list_keeps_the_first_index():
    # agent 0 at the origin; 1 and 2 at distance 1 (tie), 3 exactly at the range 2
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [2.0, 0.0], [0.0, -1.5]])
    scene = lattice_scene(pos, np.random.default_rng(0))
    assert agent_neighbours(check_rule(scene, 2.0, None))[0] == [1, 2, 4]
    assert agent_neighbours(check_rule(scene, 2.0, 1))[0] == [1]
    assert agent_neighbours(check_rule(scene, 2.0 + 1e-15, None))[0] == [1, 2, 4, 3]


def test_all_neighbours_is_the_default_call():
    rng = np.random.default_rng(5)
    for _ in range(100):
        scene = random_scene(rng)
        a, da = orca_velocities(**scene)
        b, db = orca_velocities(**scene, neighbor_dist=math.inf, max_neighbors=None)
        assert a.tobytes() == b.tobytes() and da.points.tobytes() == db.points.tobytes()


def test_an_unlimited_rule_solves_the_same_program_as_all_neighbours():
    # every pair, none pruned and ordered by squared distance: the same feasible optimum, which
    # is unique, up to rounding (the pruned pairs cannot bind)
    rng = np.random.default_rng(8)
    checked = 0
    for _ in range(300):
        scene = random_scene(rng)
        exact, d_exact = orca_velocities(**scene)
        rule, d_rule = orca_velocities(**scene, neighbor_dist=math.inf, max_neighbors=10**6)
        feasible = ~d_exact.fallback & ~d_rule.fallback
        np.testing.assert_allclose(rule[feasible], exact[feasible], rtol=0, atol=1e-9)
        np.testing.assert_allclose(d_rule.violation, d_exact.violation, rtol=0, atol=1e-9)
        checked += int(feasible.sum())
    assert checked > 500


@pytest.mark.parametrize("kwargs, words", [
    (dict(neighbor_dist=-1.0), "neighbor_dist must be >= 0 m"),
    (dict(neighbor_dist=math.nan), "neighbor_dist must be >= 0 m"),
    (dict(neighbor_dist="far"), "neighbor_dist must be a number"),
    (dict(neighbor_dist=True), "neighbor_dist must be a number"),
    (dict(max_neighbors=-1), "max_neighbors must be an integer >= 0"),
    (dict(max_neighbors=2.5), "max_neighbors must be an integer >= 0 or None"),
    (dict(max_neighbors=True), "max_neighbors must be an integer >= 0 or None"),
])
@pytest.mark.parametrize("solver", [orca_velocities, orca_velocities_reference])
def test_bad_rules_name_the_parameter_and_value(solver, kwargs, words):
    scene = random_scene(np.random.default_rng(1))
    with pytest.raises(InputError, match=words) as info:
        solver(**scene, **kwargs)
    assert repr(next(iter(kwargs.values())))[:3] in str(info.value)


def test_numpy_numbers_take_the_fast_path_too():
    scene = random_scene(np.random.default_rng(2))
    a, _ = orca_velocities(**scene, neighbor_dist=3.5, max_neighbors=10)
    b, _ = orca_velocities(**scene, neighbor_dist=np.float64(3.5), max_neighbors=np.int64(10))
    c, _ = orca_velocities(**scene, neighbor_dist=7 // 2 + 0.5, max_neighbors=10)
    assert a.tobytes() == b.tobytes() == c.tobytes()
