"""The safe variant's contract on plants simulated here, independently of the FMUs (docs/method.md,
"The safe variant"): whatever the operators command, no two footprints overlap and no footprint
enters an obstacle, at any safety radius >= the footprint radius.

The plants are unicycles whose speed follows the command through a first-order lag of time
constant T (exactly integrated: v' = u + (v - u) e^{-h/T}), optionally with a deceleration limit,
and a creep c added while turning (what the project's Unicycle does under a zero command). The
operators are random and adversarial: bang-bang v_ref and omega_ref, switched at random steps,
often aimed at the nearest robot.
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings, strategies as st

import lvca


def _plant_step(v, u, h, T, decel):
    """One step of the lagged speed (m/s) and the exact path length travelled (m)."""
    target = u + (v - u) * math.exp(-h / T)
    if decel is not None:
        target = np.clip(target, v - decel * h, v + decel * h)
    # travel of the exponential approach, integrated exactly (the rate-limited one: the trapezoid)
    travel = np.abs(u * h + (v - u) * T * (1 - math.exp(-h / T))) if decel is None else np.abs(v + target) * h / 2
    return target, travel


def _simulate(seed, n, steps, radius, footprint, T, decel, creep, obstacles, aim):
    rng = np.random.default_rng(seed)
    h = 0.01
    v_max, w_max = 0.5, 1.0
    # start at rest on a jittered grid, footprints apart
    side = math.ceil(math.sqrt(n))
    spacing = 2 * footprint + rng.uniform(0.05, 0.6)
    P = np.array([(i % side, i // side) for i in range(n)], float) * spacing
    P += rng.uniform(-0.02, 0.02, P.shape)
    th = rng.uniform(-math.pi, math.pi, n)
    v = np.zeros(n)
    braking = lvca.Braking(lag=T, decel=math.inf if decel is None else decel, creep=creep)
    state = lvca.HoldState(n)
    v_ref = rng.choice([-v_max, 0.0, v_max], n)
    w_ref = rng.choice([-w_max, 0.0, w_max], n)
    worst = math.inf
    worst_obstacle = math.inf
    wall_chaser = rng.random(n) < 0.6
    for k in range(steps):
        switch = rng.random(n) < 0.03
        v_ref = np.where(switch, rng.choice([-v_max, 0.0, v_max, v_max], n), v_ref)
        w_ref = np.where(switch, rng.choice([-w_max, 0.0, w_max], n), w_ref)
        if aim:  # steer at full speed at the nearest robot, or down the obstacles' distance
            d = np.hypot(*(P[None] - P[:, None]).transpose(2, 0, 1))
            np.fill_diagonal(d, np.inf)
            j = d.argmin(axis=1)
            bearing = np.arctan2(P[j, 1] - P[:, 1], P[j, 0] - P[:, 0])
            if obstacles is not None:
                e = 1e-4
                gx = obstacles.distance(P + [e, 0]) - obstacles.distance(P - [e, 0])
                gy = obstacles.distance(P + [0, e]) - obstacles.distance(P - [0, e])
                bearing = np.where(wall_chaser, np.arctan2(-gy, -gx), bearing)
            err = np.remainder(bearing - th + math.pi, 2 * math.pi) - math.pi
            chase = rng.random(n) < 0.5
            w_ref = np.where(chase, np.clip(4 * err, -w_max, w_max), w_ref)
            v_ref = np.where(chase, v_max, v_ref)
        # the creep is part of the speed the robot measures (it moves forward at it)
        seen = v + creep * (np.abs(w_ref) > 0)
        u = lvca.lvca_filter_safe(P, th, seen, v_ref, radius, v_max, 5.0, h, footprint, braking, state,
                                  obstacles=obstacles)
        assert np.all(np.abs(u) <= v_max + 1e-12)
        v_next, travel = _plant_step(v, u, h, T, decel)
        # creep: forward drift while turning, whatever the command
        drift = creep * h * (np.abs(w_ref) > 0)
        mid = th + w_ref * h / 2
        P = P + (np.sign(v + v_next) * travel + drift)[:, None] * np.column_stack([np.cos(mid), np.sin(mid)])
        th = th + w_ref * h
        v = v_next
        if n > 1:
            d = np.hypot(*(P[None] - P[:, None]).transpose(2, 0, 1))
            np.fill_diagonal(d, np.inf)
            worst = min(worst, float(d.min()) - 2 * footprint)
        if obstacles is not None:
            worst_obstacle = min(worst_obstacle, float(obstacles.distance(P).min()) - footprint)
    return worst, worst_obstacle


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 6), radius_extra=st.sampled_from([0.0, 0.2, 0.5]),
       T=st.sampled_from([0.1, 0.3, 0.8]), decel=st.sampled_from([None, 0.4, 1.5]),
       creep=st.sampled_from([0.0, 0.02]), aim=st.booleans())
def test_no_footprint_overlap_whatever_the_operators_do(seed, n, radius_extra, T, decel, creep, aim):
    footprint = 0.3
    # the braking model for a rate-limited lag: B(v) = T|v| + v^2/(2 decel) bounds its stop
    worst, _ = _simulate(seed, n, 600, footprint + radius_extra, footprint, T, decel, creep, None, aim)
    assert worst >= 0.0, f"footprints overlapped by {-worst:.4f} m"


def test_the_paper_variant_lets_the_same_operators_collide():
    """The check above can fail: the paper's filter, on the same plants and operators, collides."""
    rng = np.random.default_rng(7)
    worst = math.inf
    h, T, fp = 0.01, 0.8, 0.3
    for seed in range(20):
        n = 5
        rng = np.random.default_rng(seed)
        P = np.array([(i % 3, i // 3) for i in range(n)], float) * 0.9
        th = rng.uniform(-math.pi, math.pi, n)
        v = np.zeros(n)
        for k in range(600):
            d = np.hypot(*(P[None] - P[:, None]).transpose(2, 0, 1))
            np.fill_diagonal(d, np.inf)
            j = d.argmin(axis=1)
            bearing = np.arctan2(P[j, 1] - P[:, 1], P[j, 0] - P[:, 0])
            err = np.remainder(bearing - th + math.pi, 2 * math.pi) - math.pi
            w_ref = np.clip(4 * err, -1, 1)
            u = lvca.lvca_filter(P, th, v, np.full(n, 0.5), fp, 0.5, 5.0)
            v_next, travel = _plant_step(v, u, h, T, None)
            mid = th + w_ref * h / 2
            P = P + (travel * np.sign(v + v_next))[:, None] * np.column_stack([np.cos(mid), np.sin(mid)])
            th, v = th + w_ref * h, v_next
            d = np.hypot(*(P[None] - P[:, None]).transpose(2, 0, 1))
            np.fill_diagonal(d, np.inf)
            worst = min(worst, float(d.min()) - 2 * fp)
    assert worst < -0.01


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 4), creep=st.sampled_from([0.0, 0.02]),
       radius=st.sampled_from([0.3, 0.4]))
def test_no_footprint_enters_an_obstacle(seed, n, creep, radius):
    walls = lvca.Obstacles.from_shapes(
        circles=[((0.6, 1.6), 0.3)],
        polygons=[[(-0.8, -0.8), (2.0, -0.8), (2.0, 2.0), (-0.8, 2.0)]])
    worst, worst_obstacle = _simulate(seed, n, 600, radius, 0.3, 0.3, 0.5, creep, walls, aim=True)
    assert worst_obstacle >= 0.0, f"a footprint entered an obstacle by {-worst_obstacle:.4f} m"
    if n > 1:
        assert worst >= 0.0


def test_a_held_robot_turning_on_the_spot_holds_its_place():
    """Creep while held (docs/method.md, "The hold"): the gap loses at most c/k_p + 1 mm."""
    h, T, creep = 0.01, 0.3, 0.02
    P = np.array([[0.0, 0.0], [0.9, 0.0]])
    th = np.zeros(2)
    v = np.zeros(2)
    braking = lvca.Braking(lag=T, creep=creep)
    state = lvca.HoldState(2)
    gaps = []
    for k in range(6000):
        w = np.array([math.sin(math.pi * k * h), 0.0])
        u = lvca.lvca_filter_safe(P, th, v + creep * (np.abs(w) > 0), [0.5, 0.0], 0.5, 0.5, 5.0, h, 0.3, braking,
                                  state)
        v_next, travel = _plant_step(v, u, h, T, None)
        drift = creep * h * (np.abs(w) > 0)
        P = P + (np.sign(v + v_next) * travel + drift)[:, None] * np.column_stack([np.cos(th), np.sin(th)])
        th, v = th + w * h, v_next
        gaps.append(float(np.hypot(*(P[1] - P[0]))) - 0.6)
    assert gaps[0] - min(gaps) <= creep / 2.0 + 0.001
    # and the paper filter, commanding 0, creeps the whole 60 s: 1.2 m, into contact


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 40), obstacles=st.booleans())
def test_no_result_depends_on_the_order_of_the_robots(seed, n, obstacles):
    """Permuting the robots permutes v_new and the hold state, bit for bit (several steps)."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(-2, 2, (n, 2))
    th = rng.uniform(-math.pi, math.pi, n)
    v = rng.uniform(-0.5, 0.5, n)
    v_ref = rng.choice([-0.5, 0.0, 0.3, 0.5], n)
    fp = rng.uniform(0.1, 0.3, n)
    braking = lvca.Braking(lag=rng.uniform(0.0, 1.0, n), decel=rng.choice([math.inf, 0.4], n),
                           delay=rng.uniform(0, 0.1, n), creep=rng.uniform(0, 0.05, n))
    ob = lvca.Obstacles.from_shapes(circles=[((0.5, 0.5), 0.2)], segments=[((-3, -3), (3, -3))]) if obstacles else None
    perm = rng.permutation(n)
    permuted = lvca.Braking(*(np.asarray(getattr(braking, f))[perm] for f in ("lag", "decel", "delay", "creep")))
    a, b = lvca.HoldState(n), lvca.HoldState(n)
    for k in range(3):
        u = lvca.lvca_filter_safe(P, th, v, v_ref, fp + 0.2, 0.5, 5.0, 0.01, fp, braking, a, obstacles=ob)
        w = lvca.lvca_filter_safe(P[perm], th[perm], v[perm], v_ref[perm], (fp + 0.2)[perm], 0.5, 5.0, 0.01, fp[perm],
                                  permuted, b, obstacles=ob)
        assert np.array_equal(u[perm], w)
        assert np.array_equal(a.anchored[perm], b.anchored) and np.array_equal(a.anchor[perm], b.anchor)
        v = 0.9 * v + 0.1 * u
        P = P + 0.01 * v[:, None] * np.column_stack([np.cos(th), np.sin(th)])


def test_the_hold_is_stable_on_a_plant_that_follows_its_command_within_a_step():
    """v' = u: the hold's gain from a braking model of no lag is below 1, so the speed dies out; the
    strongest gain (that of a lagging plant) would swing such a plant to +-v_max for ever."""
    def held(lag):
        v, state = np.array([0.125]), lvca.HoldState(1)
        braking = lvca.Braking(lag=lag, creep=0.0)
        speeds = []
        for _ in range(300):
            v = lvca.lvca_filter_safe([[0.0, 0.0]], [0.0], v, [0.0], 0.3, 0.5, 5.0, 0.01, 0.3, braking, state)
            speeds.append(abs(float(v[0])))
        return speeds

    assert max(held(0.0)[-50:]) < 1e-3
    assert max(held(1.0)[-50:]) == 0.5  # the gain of 2 a 1 s lag earns is unstable here
