"""ORCA baseline (lvca.orca): its own guarantees, symmetry, a circle swap, heading tracking."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings, strategies as st
from scipy.optimize import linprog, nnls

from lvca.orca import (
    _ignorable_pairs,
    heading_tracking,
    lp1_on_line,
    lp2_disc,
    lp3_min_violation,
    orca_half_planes,
    orca_velocities,
    orca_velocities_reference,
)

FEASIBLE_TOL = 1e-9  # m/s
POLYGON_SIDES = 256


# -- helpers ------------------------------------------------------------------

def random_scene(rng, n=None):
    """A crowded random scene: overlaps, fast neighbours and infeasible programs are common."""
    n = int(rng.integers(2, 8)) if n is None else n
    box = rng.uniform(1.0, 6.0)
    per_agent = rng.random() < 0.5
    radius = rng.uniform(0.2, 0.6, n) if per_agent else float(rng.uniform(0.2, 0.6))
    v_max = rng.uniform(0.2, 2.0, n) if per_agent else float(rng.uniform(0.2, 2.0))
    vm = np.broadcast_to(v_max, (n,))

    def vectors(scale):
        angle = rng.uniform(0.0, 2.0 * np.pi, n)
        length = rng.uniform(0.0, 1.0, n) * scale
        return length[:, None] * np.column_stack((np.cos(angle), np.sin(angle)))

    return dict(positions=rng.uniform(0.0, box, (n, 2)),
                velocities=vectors(1.5 * vm),
                preferred=vectors(2.0 * vm),
                radius=radius, v_max=v_max,
                tau=float(rng.choice([0.5, 2.0, 5.0, np.inf])),
                time_step=float(rng.choice([0.05, 0.1, 0.25])))


def min_max_violation_polygon(points, directions, v_max, inscribed):
    """min over a K-gon of the largest violation, by linprog (m/s).

    The inscribed polygon lies inside the disc, so its optimum bounds the disc's
    from above; the circumscribed one bounds it from below.
    """
    m = len(points)
    # violation_k(v) = det(d_k, p_k) + d_k.y v_x - d_k.x v_y <= delta
    A = np.column_stack((directions[:, 1], -directions[:, 0], -np.ones(m)))
    b = -(directions[:, 0] * points[:, 1] - directions[:, 1] * points[:, 0])
    angle = 2 * np.pi * np.arange(POLYGON_SIDES) / POLYGON_SIDES
    if inscribed:
        angle = angle + np.pi / POLYGON_SIDES
        reach = v_max * math.cos(math.pi / POLYGON_SIDES)
    else:
        reach = v_max
    A_disc = np.column_stack((np.cos(angle), np.sin(angle), np.zeros(POLYGON_SIDES)))
    res = linprog([0.0, 0.0, 1.0], A_ub=np.vstack((A, A_disc)),
                  b_ub=np.concatenate((b, np.full(POLYGON_SIDES, reach))),
                  bounds=[(None, None)] * 3, method="highs",
                  options=dict(primal_feasibility_tolerance=1e-10,
                               dual_feasibility_tolerance=1e-10))
    assert res.status == 0, res.message
    return res.fun


def assert_closest_point(v, preferred, half_planes, v_max):
    """KKT certificate: preferred - v is a non-negative mix of the active constraints' outward normals."""
    gap = preferred - v
    scale = 1.0 + np.linalg.norm(preferred) + v_max
    normals = []
    if len(half_planes.neighbours):
        active = half_planes.violation(v) > -1e-7 * scale
        d = half_planes.directions[active]
        normals.extend(np.column_stack((d[:, 1], -d[:, 0])))
    speed = np.linalg.norm(v)
    if v_max == 0.0:
        return  # the disc is a single point
    if speed >= v_max - 1e-12 * (1.0 + v_max):
        normals.append(v / speed)
    if not normals:
        np.testing.assert_allclose(v, preferred, atol=1e-12)
        return
    _, residual = nnls(np.array(normals).T, gap)
    assert residual <= 1e-7 * scale, (v, preferred, residual)


def check_guarantees(scene):
    """Run ORCA on a scene and check every agent; return (feasible, fallback) counts."""
    new, diag = orca_velocities(**scene)
    n = len(scene["positions"])
    v_max = np.broadcast_to(scene["v_max"], (n,))
    assert new.shape == (n, 2) and np.all(np.isfinite(new))
    assert np.all(np.linalg.norm(new, axis=1) <= v_max * (1 + 1e-9) + 1e-300)
    counts = [0, 0]
    for i in range(n):
        hp = diag.half_planes[i]
        violation = hp.violation(new[i]) if len(hp.neighbours) else np.zeros(0)
        worst = max(0.0, violation.max()) if violation.size else 0.0
        assert diag.violation[i] == pytest.approx(worst, abs=1e-15)
        if not diag.fallback[i]:
            counts[0] += 1
            assert worst <= FEASIBLE_TOL
            assert_closest_point(new[i], scene["preferred"][i], hp, v_max[i])
        else:
            counts[1] += 1
            upper = min_max_violation_polygon(hp.points, hp.directions, v_max[i], True)
            lower = min_max_violation_polygon(hp.points, hp.directions, v_max[i], False)
            # Ours is the disc's optimum: no worse than any point of the inner polygon...
            assert worst <= upper + 1e-8, (worst, upper)
            # ...and the program really was infeasible.
            assert worst >= lower - 1e-8 and worst > 0.0
    return counts


# -- the guarantees of the method --------------------------------------------------

def test_random_scenes_meet_half_planes_or_minimal_violation():
    rng = np.random.default_rng(20240611)
    totals = np.zeros(2, dtype=int)
    for _ in range(250):
        totals += check_guarantees(random_scene(rng))
    # Both branches must have been exercised, or the test proves nothing.
    assert totals[0] > 200 and totals[1] > 20, totals


@st.composite
def scenes(draw):
    n = draw(st.integers(1, 6))
    coord = st.floats(-3.0, 3.0, allow_nan=False)
    speed = st.floats(-2.0, 2.0, allow_nan=False)
    rows = lambda elem: st.lists(st.tuples(elem, elem), min_size=n, max_size=n)  # noqa: E731
    return dict(positions=np.array(draw(rows(coord))),
                velocities=np.array(draw(rows(speed))),
                preferred=np.array(draw(rows(speed))),
                radius=np.array(draw(st.lists(st.floats(0.1, 1.0), min_size=n, max_size=n))),
                v_max=draw(st.one_of(st.just(0.0), st.floats(0.05, 2.0))),
                tau=draw(st.sampled_from([0.2, 1.0, 5.0, math.inf])),
                time_step=draw(st.sampled_from([0.01, 0.1])))


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
def test_hypothesis_scenes_meet_guarantees(scene):
    check_guarantees(scene)


def test_far_neighbours_leave_the_preferred_velocity_clamped():
    rng = np.random.default_rng(3)
    n = 9
    grid = 100.0 * np.array([(i, j) for i in range(3) for j in range(3)], dtype=float)
    preferred = rng.uniform(-3.0, 3.0, (n, 2))
    new, diag = orca_velocities(grid, rng.uniform(-0.7, 0.7, (n, 2)), preferred,
                                0.5, 1.0, 5.0, 0.05)
    speed = np.linalg.norm(preferred, axis=1, keepdims=True)
    np.testing.assert_allclose(new, preferred * np.minimum(1.0, 1.0 / speed), atol=1e-12)
    assert not diag.fallback.any()
    assert all(len(hp.neighbours) == 0 for hp in diag.half_planes)


def test_a_non_binding_neighbour_changes_nothing():
    # 20 m apart, moving apart: the half-plane exists but does not bind.
    positions = np.array([[0.0, 0.0], [20.0, 0.0]])
    velocities = np.array([[-0.5, 0.0], [0.5, 0.0]])
    preferred = np.array([[-0.8, 0.3], [0.2, -0.9]])
    new, diag = orca_velocities(positions, velocities, preferred, 0.5, 1.0, 5.0, 0.05)
    assert [len(hp.neighbours) for hp in diag.half_planes] == [1, 1]
    np.testing.assert_array_equal(new, preferred)


def test_ignorable_pairs_contain_the_whole_speed_disc():
    rng = np.random.default_rng(11)
    skipped = 0
    for _ in range(200):
        scene = random_scene(rng, n=6)
        scene["positions"] = scene["positions"] * rng.uniform(1.0, 8.0)
        pos, vel = scene["positions"], scene["velocities"]
        n = len(pos)
        r = np.broadcast_to(scene["radius"], (n,))
        vm = np.broadcast_to(scene["v_max"], (n,))
        if math.isinf(scene["tau"]):
            continue
        rel = pos[None] - pos[:, None]
        dist = np.linalg.norm(rel, axis=2)
        mask = _ignorable_pairs(dist, r[:, None] + r[None], np.linalg.norm(vel, axis=1), vm,
                                1.0 / scene["tau"])
        np.fill_diagonal(mask, False)
        for i, j in zip(*np.nonzero(mask)):
            p, d = orca_half_planes(rel[i, j][None], (vel[i] - vel[j])[None], vel[i][None],
                                    np.array([r[i] + r[j]]), 1.0 / scene["tau"],
                                    1.0 / scene["time_step"])
            # Largest violation over the disc |v| <= v_max_i.
            assert d[0, 0] * p[0, 1] - d[0, 1] * p[0, 0] + vm[i] <= 1e-12
            skipped += 1
    assert skipped > 100


def test_infinite_horizon_is_the_limit_of_long_horizons():
    rng = np.random.default_rng(5)
    for _ in range(50):
        scene = random_scene(rng)
        scene["tau"] = math.inf
        at_inf, _ = orca_velocities(**scene)
        scene["tau"] = 1e9
        long, _ = orca_velocities(**scene)
        np.testing.assert_allclose(at_inf, long, atol=1e-6)


def test_infinite_horizon_sees_far_head_on_agents():
    positions = np.array([[0.0, 0.0], [60.0, 0.2]])
    velocities = np.array([[1.0, 0.0], [-1.0, 0.0]])
    finite, _ = orca_velocities(positions, velocities, velocities, 0.5, 1.0, 5.0, 0.05)
    np.testing.assert_array_equal(finite, velocities)
    infinite, _ = orca_velocities(positions, velocities, velocities, 0.5, 1.0, math.inf, 0.05)
    assert np.abs(infinite - velocities).max() > 1e-3


# -- symmetry and reciprocity ---------------------------------------------------

def permuted(scene, order):
    out = dict(scene)
    for key in ("positions", "velocities", "preferred"):
        out[key] = scene[key][order]
    for key in ("radius", "v_max"):
        if np.ndim(scene[key]):
            out[key] = np.asarray(scene[key])[order]
    return out


def test_relabelling_agents_relabels_the_result():
    rng = np.random.default_rng(7)
    for trial in range(60):
        scene = random_scene(rng)
        n = len(scene["positions"])
        swap = np.arange(n)
        swap[[0, 1]] = [1, 0]
        for order in (swap, rng.permutation(n)):
            base, base_diag = orca_velocities(**scene)
            moved, moved_diag = orca_velocities(**permuted(scene, order))
            np.testing.assert_allclose(moved, base[order], rtol=0, atol=1e-12)
            np.testing.assert_array_equal(moved_diag.fallback, base_diag.fallback[order])


def in_vo_distance(w, p, R, tau):
    """min over t in [0, tau] of |t w - p| - R (m), for w of shape (..., 2): <= 0 inside VO^tau."""
    w = np.asarray(w, dtype=float)
    ww = np.sum(w * w, axis=-1)
    t = np.clip(np.sum(w * p, axis=-1) / np.where(ww > 0, ww, 1.0), 0.0, tau)
    return np.linalg.norm(t[..., None] * w - p, axis=-1) - R


@pytest.mark.parametrize("offset", [0.3, -0.4, 1e-3])
def test_head_on_pair_shares_the_avoidance(offset):
    positions = np.array([[0.0, 0.0], [4.0, offset]])
    velocities = np.array([[1.0, 0.0], [-1.0, 0.0]])
    new, diag = orca_velocities(positions, velocities, velocities, 0.5, 2.0, 5.0, 0.05)
    change = new - velocities
    assert not diag.fallback.any()
    assert np.linalg.norm(change[0]) > 0.05
    np.testing.assert_allclose(change[0], -change[1], atol=1e-12)
    # Together the two halves put the relative velocity on the VO boundary.
    gap = in_vo_distance(new[0] - new[1], positions[1] - positions[0], 1.0, 5.0)
    assert gap == pytest.approx(0.0, abs=1e-9)


def test_half_planes_of_a_pair_are_point_symmetric():
    rng = np.random.default_rng(2)
    p = rng.uniform(-3, 3, (500, 2))
    v_i, v_j = rng.uniform(-1, 1, (2, 500, 2))
    R = rng.uniform(0.2, 2.0, 500)
    for inv_tau in (0.0, 0.5):
        pts_ij, dir_ij = orca_half_planes(p, v_i - v_j, v_i, R, inv_tau, 10.0)
        pts_ji, dir_ji = orca_half_planes(-p, v_j - v_i, v_j, R, inv_tau, 10.0)
        np.testing.assert_allclose(pts_ij - v_i, -(pts_ji - v_j), atol=1e-12)
        np.testing.assert_allclose(dir_ij, -dir_ji, atol=1e-12)


def vo_boundary_samples(p, R, tau, count=20000):
    """Dense points on the boundary of VO^tau: the near arc of the cut-off circle and the legs."""
    c, rho = p / tau, R / tau
    phi = np.linspace(0.0, 2 * np.pi, count)
    circle = c + rho * np.column_stack((np.cos(phi), np.sin(phi)))
    arc = circle[(circle - c) @ c <= -rho * rho + 1e-12]
    dist = np.linalg.norm(p)
    beta = math.asin(R / dist)
    start = math.sqrt(dist * dist - R * R) / tau
    mu = start + np.linspace(0.0, 20.0, count)
    legs = []
    for sign in (1.0, -1.0):
        a = math.atan2(p[1], p[0]) + sign * beta
        legs.append(mu[:, None] * np.array([math.cos(a), math.sin(a)]))
    return np.vstack([arc] + legs)


def test_half_plane_moves_the_relative_velocity_to_the_nearest_vo_boundary_point():
    rng = np.random.default_rng(9)
    grid = np.linspace(-8.0, 8.0, 801)
    W = np.stack(np.meshgrid(grid, grid), -1).reshape(-1, 2)
    checked = 0
    while checked < 40:
        p = rng.uniform(-4, 4, 2)
        R = rng.uniform(0.3, 1.5)
        if np.linalg.norm(p) < 1.05 * R:
            continue
        tau = float(rng.choice([1.0, 2.0, 5.0]))
        w_rel = rng.uniform(-3, 3, 2)
        point, direction = orca_half_planes(p[None], w_rel[None], np.zeros((1, 2)),
                                            np.array([R]), 1.0 / tau, 20.0)
        u = 2.0 * point[0]
        nearest = np.linalg.norm(vo_boundary_samples(p, R, tau) - w_rel, axis=1).min()
        assert np.linalg.norm(u) == pytest.approx(nearest, abs=2e-3)
        assert in_vo_distance(w_rel + u, p, R, tau) == pytest.approx(0.0, abs=1e-9)
        # The whole VO lies on the excluded (right) side of the line through w + u.
        normal = np.array([-direction[0, 1], direction[0, 0]])
        inside = in_vo_distance(W, p, R, tau) <= 0
        assert ((W[inside] - (w_rel + u)) @ normal).max() <= 1e-9
        checked += 1


def test_overlapping_agents_separate_within_one_step():
    positions = np.array([[0.0, 0.0], [0.7, 0.1]])
    dt = 0.05
    for velocities in (np.zeros((2, 2)), np.array([[0.5, 0.0], [-0.5, 0.0]])):
        new, diag = orca_velocities(positions, velocities, -velocities + [[1, 0], [-1, 0]],
                                    0.5, 20.0, 5.0, dt)
        assert not diag.fallback.any()
        after = (positions[1] + new[1] * dt) - (positions[0] + new[0] * dt)
        assert np.linalg.norm(after) >= 1.0 - 1e-9


def test_coincident_agents_get_opposite_finite_velocities():
    positions = np.zeros((2, 2))
    new, _ = orca_velocities(positions, np.zeros((2, 2)), np.zeros((2, 2)), 0.5, 30.0, 5.0, 0.05)
    assert np.all(np.isfinite(new))
    np.testing.assert_allclose(new[0], -new[1], atol=1e-12)
    assert np.linalg.norm(new[0] - new[1]) * 0.05 >= 1.0 - 1e-9


# -- circle swaps ------------------------------------------------------------------

def circle_swap(n, v_max, steps, r=0.5, circle=5.0, tau=5.0, dt=0.05):
    """Integrate a swap with p += v dt; return (min distance per step, goal distances, fallbacks)."""
    angle = 2 * np.pi * np.arange(n) / n
    start = circle * np.column_stack((np.cos(angle), np.sin(angle)))
    goal = -start
    x, v = start.copy(), np.zeros((n, 2))
    v_max = np.broadcast_to(v_max, (n,))
    closest = np.empty(steps)
    fallbacks = 0
    for k in range(steps):
        to_goal = goal - x
        distance = np.linalg.norm(to_goal, axis=1)
        preferred = to_goal * np.minimum(1.0, v_max / np.maximum(distance, 1e-12))[:, None]
        v, diag = orca_velocities(x, v, preferred, r, v_max, tau, dt)
        fallbacks += int(diag.fallback.sum())
        x = x + v * dt
        gaps = np.linalg.norm(x[:, None] - x[None], axis=2)
        np.fill_diagonal(gaps, np.inf)
        closest[k] = gaps.min()
    return closest, np.linalg.norm(goal - x, axis=1), fallbacks


def test_circle_swap_with_mixed_speeds_reaches_every_goal_without_collision():
    # Different speed limits break the symmetry that deadlocks ORCA (next test).
    n, dt = 8, 0.05
    closest, remaining, _ = circle_swap(n, np.linspace(0.5, 1.0, n), steps=int(35.0 / dt), dt=dt)
    assert closest.min() >= 1.0 - 1e-6
    assert remaining.max() < 0.2


@pytest.mark.parametrize("n", [8, 16])
def test_symmetric_circle_swap_never_collides_but_deadlocks(n):
    closest, remaining, fallbacks = circle_swap(n, 1.0, steps=600)
    assert fallbacks == 0
    assert closest.min() >= 1.0 - 1e-6
    # ORCA's known deadlock under exact symmetry: the agents close into a ring
    # and stop. A baseline that passes through has changed behaviour.
    assert remaining.min() > 5.0


# -- the linear programs ------------------------------------------------------------

def lines(*pairs):
    pts = np.array([p for p, _ in pairs], dtype=float)
    dirs = np.array([d for _, d in pairs], dtype=float)
    return pts, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def test_lp1_projects_onto_the_line_within_earlier_lines_and_disc():
    # y >= 0 (left of +x), then x <= 0.2 (left of +y).
    pts, dirs = lines(((0.0, 0.0), (0.0, 1.0)), ((0.0, 0.0), (1.0, 0.0)))
    ok, v = lp1_on_line(pts, dirs, 1, 1.0, np.array([0.5, -1.0]))
    assert ok
    np.testing.assert_allclose(v, [0.0, 0.0], atol=1e-15)
    pts, dirs = lines(((0.2, 0.0), (0.0, 1.0)), ((0.0, 0.0), (1.0, 0.0)))
    ok, v = lp1_on_line(pts, dirs, 1, 1.0, np.array([0.5, -1.0]))
    np.testing.assert_allclose(v, [0.2, 0.0], atol=1e-15)
    ok, v = lp1_on_line(pts, dirs, 1, 1.0, np.array([1.0, 0.0]), optimise_direction=True)
    np.testing.assert_allclose(v, [0.2, 0.0], atol=1e-15)
    ok, v = lp1_on_line(pts, dirs, 1, 1.0, np.array([-1.0, 0.0]), optimise_direction=True)
    np.testing.assert_allclose(v, [-1.0, 0.0], atol=1e-15)


def test_lp1_reports_a_line_outside_the_disc_or_excluded_by_a_parallel_line():
    pts, dirs = lines(((0.0, 2.0), (1.0, 0.0)))
    assert lp1_on_line(pts, dirs, 0, 1.0, np.zeros(2)) == (False, None)
    # y >= 0.5 then y <= 0.2 (left of -x through (0, 0.2)).
    pts, dirs = lines(((0.0, 0.5), (1.0, 0.0)), ((0.0, 0.2), (-1.0, 0.0)))
    assert lp1_on_line(pts, dirs, 1, 1.0, np.zeros(2)) == (False, None)


def test_lp2_finds_the_corner_and_reports_the_failing_line():
    # y >= 0.3 and x <= -0.2: preferred (1, -1) projects onto the corner.
    pts, dirs = lines(((0.0, 0.3), (1.0, 0.0)), ((-0.2, 0.0), (0.0, 1.0)))
    v, failed = lp2_disc(pts, dirs, 2.0, np.array([1.0, -1.0]))
    assert failed is None
    np.testing.assert_allclose(v, [-0.2, 0.3], atol=1e-15)
    # Adding y <= 0 makes it infeasible at line 2; the partial result meets lines 0-1.
    pts, dirs = lines(((0.0, 0.3), (1.0, 0.0)), ((-0.2, 0.0), (0.0, 1.0)),
                      ((0.0, 0.0), (-1.0, 0.0)))
    v, failed = lp2_disc(pts, dirs, 2.0, np.array([1.0, -1.0]))
    assert failed == 2
    np.testing.assert_allclose(v, [-0.2, 0.3], atol=1e-15)


def test_lp3_splits_an_empty_strip_and_respects_the_disc():
    # y >= 0.5 and y <= -0.5: the best is y = 0, 0.5 m/s short of each.
    pts, dirs = lines(((0.0, 0.5), (1.0, 0.0)), ((0.0, -0.5), (-1.0, 0.0)))
    v, failed = lp2_disc(pts, dirs, 2.0, np.array([0.3, 1.0]))
    v, worst = lp3_min_violation(pts, dirs, failed, 2.0, v)
    assert worst == pytest.approx(0.5, abs=1e-12)
    assert v[1] == pytest.approx(0.0, abs=1e-12)
    # y >= 3 with |v| <= 1: the best is (0, 1), 2 m/s short.
    pts, dirs = lines(((0.0, 3.0), (1.0, 0.0)))
    v, failed = lp2_disc(pts, dirs, 1.0, np.zeros(2))
    assert failed == 0
    v, worst = lp3_min_violation(pts, dirs, failed, 1.0, v)
    np.testing.assert_allclose(v, [0.0, 1.0], atol=1e-12)
    assert worst == pytest.approx(2.0, abs=1e-12)


def test_lp1_takes_a_zero_width_segment_as_a_point():
    # On the line x = 0 (direction +y): y >= x gives t >= 0, and x + y <= -1e-16 gives
    # t <= -1e-16: empty by 1e-16, within the 1e-12 slack of the parallel test, so
    # the one point between them.
    pts, dirs = lines(((0.0, 0.0), (1.0, 1.0)), ((0.0, -1e-16), (-1.0, 1.0)),
                      ((0.0, 0.0), (0.0, 1.0)))
    ok, v = lp1_on_line(pts, dirs, 2, 2.0, np.array([1.0, 1.0]))
    assert ok
    np.testing.assert_allclose(v, [0.0, -0.5e-16], atol=1e-17)
    # a real gap (above the slack) stays infeasible
    pts, dirs = lines(((0.0, 0.0), (1.0, 1.0)), ((0.0, -1e-9), (-1.0, 1.0)),
                      ((0.0, 0.0), (0.0, 1.0)))
    assert lp1_on_line(pts, dirs, 2, 2.0, np.array([1.0, 1.0])) == (False, None)


@pytest.mark.parametrize("solve", [orca_velocities, orca_velocities_reference])
def test_zero_width_feasible_set_is_not_a_fallback(solve):
    """issue 13 item 9: agent 0's feasible set is one point, t_low - t_high = 6.1e-16.

    Taken for empty, it made the 3-D fallback choose (0.772, -0.636), 1.0 from the
    preferred velocity; the optimum is (0.5, -0.5), as RVO2 and SLSQP find.
    """
    f32 = lambda a: np.asarray(np.float32(a), dtype=float)  # noqa: E731
    new, diag = solve(f32([(1.2, 0), (0, 1.2), (1.2, 1.2), (0, 2.4), (3.6, 2.4)]),
                      f32([(1, 0), (0, -1), (0, -1), (0, -1), (0, -1)]),
                      f32([(0, 0), (-1, 0), (0, -1), (0, 0), (1, 0)]),
                      float(np.float32(0.5)), 1.0, 5.0, float(np.float32(0.1)))
    assert not diag.fallback[0]
    np.testing.assert_allclose(new[0], [0.5, -0.5], atol=1e-12)
    assert diag.violation[0] <= 1e-12


# -- input validation -------------------------------------------------------------

def good_inputs(n=4):
    rng = np.random.default_rng(0)
    return dict(positions=rng.uniform(0, 10, (n, 2)), velocities=np.zeros((n, 2)),
                preferred=np.ones((n, 2)), radius=0.5, v_max=1.0, tau=5.0, time_step=0.05)


@pytest.mark.parametrize("field, index, value", [
    ("positions", 0, np.inf), ("velocities", 2, np.nan), ("preferred", 3, -np.inf)])
def test_non_finite_vectors_name_field_and_robot(field, index, value):
    inputs = good_inputs()
    inputs[field][index, 1] = value
    with pytest.raises(ValueError, match=rf"{field}\[{index}\] \(robot {index}\)"):
        orca_velocities(**inputs)


@pytest.mark.parametrize("field", ["radius", "v_max"])
def test_non_finite_parameters_name_field_and_robot(field):
    inputs = good_inputs()
    inputs[field] = np.array([0.5, 0.5, np.nan, 0.5])
    with pytest.raises(ValueError, match=rf"{field}\[2\] \(robot 2\)"):
        orca_velocities(**inputs)


def test_mismatched_shapes_give_both_shapes():
    inputs = good_inputs()
    inputs["velocities"] = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"\(3, 2\).*\(4, 2\)"):
        orca_velocities(**inputs)
    inputs = good_inputs()
    inputs["radius"] = np.full(3, 0.5)
    with pytest.raises(ValueError, match=r"\(3,\).*\(4, 2\)"):
        orca_velocities(**inputs)
    inputs = good_inputs()
    inputs["positions"] = np.zeros((4, 3))
    with pytest.raises(ValueError, match=r"\(4, 3\)"):
        orca_velocities(**inputs)


@pytest.mark.parametrize("field, value", [
    ("tau", 0.0), ("tau", np.nan), ("time_step", np.inf), ("time_step", -0.1),
    ("radius", 0.0), ("v_max", -1.0)])
def test_out_of_range_parameters_are_rejected(field, value):
    inputs = good_inputs()
    inputs[field] = value
    with pytest.raises(ValueError, match=field):
        orca_velocities(**inputs)


def test_empty_and_single_agent_scenes():
    new, diag = orca_velocities(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2)),
                                0.5, 1.0, 5.0, 0.05)
    assert new.shape == (0, 2) and diag.half_planes == ()
    new, diag = orca_velocities([[0, 0]], [[0, 0]], [[3.0, 4.0]], 0.5, 1.0, math.inf, 0.05)
    np.testing.assert_allclose(new, [[0.6, 0.8]])


# -- heading tracking -----------------------------------------------------------------

def track(vx, vy, theta=0.0, v_max=1.0, omega_max=2.0, k_theta=1.5):
    return heading_tracking((vx, vy), theta, 0.0, v_max, omega_max, k_theta)


def test_heading_tracking_law_values():
    v, omega = track(0.8, 0.0)
    assert (v, omega) == (pytest.approx(0.8), 0.0)
    s, e = 0.6, math.radians(30)
    v, omega = track(s * math.cos(e), s * math.sin(e))
    assert v == pytest.approx(s * math.cos(e), rel=1e-12)
    assert omega == pytest.approx(1.5 * e, rel=1e-12)


def test_heading_tracking_sign_conventions():
    # Counter-clockwise is positive: a velocity to the left turns left.
    assert track(0.5, 0.2)[1] > 0
    assert track(0.5, -0.2)[1] < 0
    # Heading 350 deg, velocity at 10 deg: a 20 deg left turn, not 340 deg right.
    v, omega = track(math.cos(math.radians(10)), math.sin(math.radians(10)),
                     theta=math.radians(350), omega_max=10.0)
    assert omega == pytest.approx(1.5 * math.radians(20), rel=1e-9)
    assert v == pytest.approx(math.cos(math.radians(20)), rel=1e-9)


def test_heading_tracking_stops_when_the_velocity_is_not_in_front():
    for degrees in (90.0, 120.0, -135.0, 180.0):
        e = math.radians(degrees)
        v, omega = track(math.cos(e), math.sin(e))
        assert v == pytest.approx(0.0, abs=1e-15)
        assert abs(omega) == pytest.approx(2.0)  # clamped at omega_max


def test_heading_tracking_clamps_and_zero_velocity():
    assert track(3.0, 0.0)[0] == 1.0
    assert track(0.0, 0.0, theta=2.0) == (0.0, 0.0)
    assert track(1e-12, 1e-12, theta=2.0) == (0.0, 0.0)
    v, omega = track(0.0, 1.0, omega_max=0.25)
    assert omega == 0.25


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-10, 10)),
                min_size=1, max_size=8),
       st.floats(0.0, 2.0), st.floats(0.0, 3.0), st.floats(0.0, 5.0))
# exactly 90 degrees off, where cos(pi/2) = 6.1e-17 once made a tiny forward speed
@example([(0.0, 1.0, 0.0), (1.0, 0.0, math.pi / 2), (0.0, -2.0, 0.0)], 1.0, 1.0, 1.0)
def test_heading_tracking_vectorised_bounds(rows, v_max, omega_max, k_theta):
    data = np.array(rows)
    v, omega = heading_tracking(data[:, :2], data[:, 2], np.zeros(len(data)), v_max,
                                omega_max, k_theta)
    assert v.shape == omega.shape == (len(data),)
    assert np.all((v >= 0) & (v <= v_max))
    assert np.all(np.abs(omega) <= omega_max)
    error = np.angle(np.exp(1j * (np.arctan2(data[:, 1], data[:, 0]) - data[:, 2])))
    moving = np.hypot(data[:, 0], data[:, 1]) >= 1e-9
    # Forward speed only when the velocity is in front: exactly none from 90 degrees off
    # (the band excludes the last bits in which two ways of wrapping an angle differ)
    assert np.all(v[moving & (np.abs(error) >= np.pi / 2 + 1e-12)] == 0)
    assert np.all(v[moving & (np.abs(error) < np.pi / 2 - 1e-12)] > 0) or v_max == 0
    expected = np.clip(k_theta * error, -omega_max, omega_max)
    close_to_pi = np.abs(np.abs(error) - np.pi) < 1e-9  # either turn is right there
    np.testing.assert_allclose(omega[moving & ~close_to_pi], expected[moving & ~close_to_pi],
                               atol=1e-9)
    assert np.all(omega[~moving] == 0) and np.all(v[~moving] == 0)


def test_heading_tracking_validates_inputs():
    with pytest.raises(ValueError, match=r"theta\[1\] \(robot 1\)"):
        heading_tracking(np.ones((3, 2)), [0.0, np.nan, 0.0], 0.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"\(2,\).*\(3, 2\)"):
        heading_tracking(np.ones((3, 2)), [0.0, 0.0], 0.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match=r"velocity_xy\[0\]"):
        heading_tracking([[np.inf, 0.0]], 0.0, 0.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="omega_max"):
        heading_tracking(np.ones((3, 2)), 0.0, 0.0, 1.0, -1.0, 1.0)


@pytest.mark.parametrize("velocity,theta", [((0.0, 1.0), 0.0), ((1.0, 0.0), math.pi / 2),
                                            ((0.0, -2.0), 0.0), ((1.0, 0.0), -math.pi / 2)])
def test_heading_tracking_stops_exactly_at_ninety_degrees(velocity, theta):
    """cos(pi/2) = 6.1e-17 in floating point: the law itself must make that a stop."""
    v, omega = heading_tracking(np.array(velocity), theta, 0.0, 1.0, 1.0, 1.0)
    assert v == 0.0 and abs(omega) == 1.0


def test_a_zero_speed_limit_gives_exactly_zero():
    """Found by the hypothesis test: with v_max = 0 and two agents on one spot, a line's
    intersection with the speed disc missed the origin by 5e-10 m/s; the result is now put
    back on the disc, in the kernel and in the reference alike."""
    scene = dict(positions=np.array([[-2.0, 0.0], [2.0, -1.0], [0.0, 0.0], [-2.0, 0.0], [0.0, 2.0]]),
                 velocities=np.array([[0.0, 0.0], [0.0, -0.9933722631327024], [-0.9933722641275557, 0.0],
                                      [0.0, 0.0], [0.0, 1.0]]),
                 preferred=np.zeros((5, 2)), radius=np.ones(5), v_max=0.0, tau=np.inf, time_step=0.01)
    check_guarantees(scene)
    assert np.all(orca_velocities(**scene)[0] == 0.0)
    assert np.array_equal(orca_velocities(**scene)[0], orca_velocities_reference(**scene)[0])
