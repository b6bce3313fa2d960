"""The C kernel equals the numpy reference (lvca.reference) to the last bit.

On crowds large enough for the kernel's grid and pruning to skip most
pairs, ``lvca_filter`` must still return the all-pairs reference's v_new,
and the unpruned diagnostics must return the reference's situations, pair
bounds and binding neighbours. Comparisons are of the bytes.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import lvca
from lvca import _kernel, reference
from lvca.filter import _checked


def crowd(n, seed, *, density=0.25, speeds=(0.0, 0.5), v_ref=0.5, radius=0.5, v_max=0.5, tau=5.0):
    """The benchmark's crowd: one robot per 1/density m^2, random headings and speeds."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(n / density)
    P = rng.uniform(0.0, side, (n, 2))
    th = rng.uniform(-math.pi, math.pi, n)
    v = rng.uniform(*speeds, n)
    vr = np.full(n, v_ref) if np.isscalar(v_ref) else rng.uniform(*v_ref, n)
    r = radius if np.isscalar(radius) else rng.uniform(*radius, n)
    return P, th, v, vr, r, v_max, tau


def assert_same_bits(args, diagnostics=True):
    """lvca_filter (and the diagnostics) against the reference; the reference's v_new."""
    ref = reference.diagnose(*_checked(*args))
    got = lvca.lvca_filter(*args)
    assert got.tobytes() == ref[3].tobytes(), np.flatnonzero(got != ref[3])
    if diagnostics:
        d = lvca.lvca_filter_diagnostics(*args)
        for name, a, b in zip(("situation", "pair_bound", "binding", "v_new"),
                              (d.situation, d.pair_bound, d.binding, d.v_new), ref):
            assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), (name, np.argwhere(a != b)[:5])
    return ref[3]


def evaluated_share(args):
    """Share of the n (n - 1) / 2 pairs the last lvca_filter evaluated in full."""
    lvca.lvca_filter(*args)
    n = len(args[0])
    return _kernel.evaluated() / (n * (n - 1) / 2)


CROWDS = {
    "benchmark": dict(),
    "dense, overlapping": dict(density=1.5),
    "reversing and mixed commands": dict(speeds=(-0.5, 0.5), v_ref=(-0.6, 0.6)),
    "per-robot radii": dict(radius=(0.2, 0.7)),
    "short horizon": dict(tau=1.0),
    "long horizon": dict(tau=30.0, density=0.05),
    "fast": dict(speeds=(0.0, 2.0), v_ref=2.0, v_max=2.0),
    "sparse": dict(density=0.02),
}


@pytest.mark.parametrize("name", CROWDS)
@pytest.mark.parametrize("n, seed", [(200, 1), (350, 2), (600, 3)])
def test_kernel_equals_reference_on_crowds(name, n, seed):
    args = crowd(n, seed, **CROWDS[name])
    v_new = assert_same_bits(args, diagnostics=n < 600)
    assert np.sum(v_new != args[3]) > n // 50  # the crowd does interact
    assert evaluated_share(args) < 0.25  # and the kernel pruned most pairs


def test_large_crowd():
    args = crowd(3000, 11)
    assert_same_bits(args, diagnostics=False)
    assert evaluated_share(args) < 0.01


def test_far_in_in_pairs_are_not_pruned_away():
    """The spec's pruning bound (gap > (v_max + |v_j|) tau) fails in shared mode.

    i creeps at 0.05 m/s toward j, 20 m away and coming at 0.5 m/s: in-in,
    u_i = (t_c / tau) |v_i| = (19 / 0.55 / 5) * 0.05 = 0.345 m/s < v_ref.
    Around them a crowd of 300 robots; only the kernel's walk along i's ray
    (beyond the 6 m of the near-pair search) finds j.
    """
    P, th, v, vr, r, vm, tau = crowd(300, 9, density=0.02)
    P[0], th[0], v[0] = (0.0, -50.0), 0.0, 0.05
    P[1], th[1], v[1] = (20.0, -50.0), math.pi, 0.5
    args = (P, th, v, vr, r, vm, tau)
    d = lvca.lvca_filter_diagnostics(*args)
    assert d.situation[0, 1] == lvca.Situation.IN_IN and d.binding[0] == 1
    assert d.v_new[0] == pytest.approx(19 / 0.55 / 5 * 0.05, rel=1e-12)
    assert lvca.lvca_filter(*args)[0] == d.v_new[0]
    assert_same_bits(args)
    assert evaluated_share(args) < 0.05


def test_far_in_in_across_a_sparse_crowd():
    """Many slow robots heading at fast ones far away, in a crowd with coarse cells."""
    P, th, v, vr, r, vm, tau = crowd(400, 13, density=0.01)
    v[::3] = 0.02
    P[0] = (-3000.0, 4000.0)  # an outlier coarsens the grid
    assert_same_bits((P, th, v, vr, r, vm, tau))


def test_outlier_makes_a_coarse_grid():
    P, th, v, vr, r, vm, tau = crowd(400, 7)
    P[0] = (5000.0, -3000.0)
    v[1:20] = 1e-4  # slow robots search far along their rays
    assert_same_bits((P, th, v, vr, r, vm, tau))


def test_crowd_within_one_horizon_visits_all_pairs():
    args = crowd(300, 6, density=8.0)
    assert_same_bits(args)


def test_infinite_horizon_prunes_nothing_by_distance():
    args = crowd(220, 5, tau=math.inf)
    assert_same_bits(args)


@pytest.mark.parametrize("n", [2, 47, 48, 49, 50, 120])
def test_around_the_grid_threshold(n):
    for seed in range(5):
        assert_same_bits(crowd(n, 100 + seed, density=1.0, speeds=(-0.5, 0.5), v_ref=(-0.6, 0.6)))


def test_small_scenes_equal_the_reference():
    rng = np.random.default_rng(12)
    for k in range(400):
        n = int(rng.integers(1, 17))
        args = (rng.uniform(-3, 3, (n, 2)), rng.uniform(-math.pi, math.pi, n), rng.uniform(-0.5, 0.5, n),
                rng.uniform(-0.6, 0.6, n), rng.uniform(0.2, 0.6, n) if k % 2 else 0.5, 0.5,
                [0.5, 5.0, math.inf][k % 3])
        assert_same_bits(args)


def test_headings_come_from_the_kernel():
    """The reference's cos and sin are the kernel's (one libm call site)."""
    theta = np.random.default_rng(1).uniform(-10, 10, 1000)
    hx, hy = _kernel.headings(theta)
    rb = reference.robots(theta, np.ones(1000), np.ones(1000), np.ones(1000))
    assert rb.hx.tobytes() == hx.tobytes() and rb.hy.tobytes() == hy.tobytes()
    assert np.allclose(hx, np.cos(theta), rtol=0, atol=1e-15) and np.allclose(hy, np.sin(theta), rtol=0, atol=1e-15)
    assert _kernel.headings(theta.reshape(10, 100))[0].shape == (10, 100)


def test_tolerances_match():
    from lvca import geometry

    assert _kernel.TOL == geometry.TOL


# ---- pairs placed at the edges of the pruning margins -------------------------------------
#
# Each scene hides binding neighbours where a pruning test decides: near the search
# radius r1 (6 m here), across the cells' row and column ranges, at the end of the far
# in-in walk along a ray and at the edge of its strip. A pruning that skipped any of them
# would change v_new; each test also checks that the scene does bind there.

def _edge_crowd(n, seed, side=60.0):
    """A sparse background crowd (tau = 5 s, r = 0.5 m, |v| <= 0.5 m/s): the grid path."""
    rng = np.random.default_rng(seed)
    return (rng.uniform(0.0, side, (n, 2)), rng.uniform(-math.pi, math.pi, n), rng.uniform(0.0, 0.5, n),
            np.full(n, 0.5), 0.5, 0.5, 5.0), rng


def _assert_binds(args, pairs, least):
    """The kernel equals the reference, and at least `least` of the (i, j) pairs bind i."""
    assert_same_bits(args, diagnostics=False)
    d = lvca.lvca_filter_diagnostics(*args)
    binding = sum(int(d.binding[i] == j) for i, j in pairs)
    assert binding >= least, (binding, len(pairs))


@pytest.mark.parametrize("seed", range(8))
def test_ray_mode_neighbours_near_the_search_radius(seed):
    """In-out pairs whose gap is just below (u_i + |v_j|) tau: near r1, in every direction.

    j comes toward i but its ray misses i by 1.02 R (so j does not head toward i), i
    heads straight at j: i adapts in ray mode, and the bound binds up to a centre
    distance of almost 6 m = r1.
    """
    args, rng = _edge_crowd(200, 40 + seed)
    P, th, v = args[0], args[1], args[2]
    pairs = []
    for k in range(60):
        i, j = 2 * k, 2 * k + 1
        a = rng.uniform(-math.pi, math.pi)
        d = rng.uniform(5.0, 5.95)
        P[i] = rng.uniform(8.0, 52.0, 2)
        P[j] = P[i] + d * np.array([math.cos(a), math.sin(a)])
        th[i], v[i] = a, 0.5
        th[j], v[j] = a + math.pi + math.asin(1.02 / d), 0.5
        pairs.append((i, j))
    _assert_binds(args, pairs, least=30)


@pytest.mark.parametrize("seed, near, far", [(s, 3.5, 4.8) for s in range(4)] + [(s, 5.8, 6.6) for s in range(4)])
def test_in_in_neighbours_across_the_rows_and_columns_of_cells(seed, near, far):
    """Slow robots meeting fast ones head-on. 3.5-4.8 m apart only the near-pair search
    (stage 1) finds them, wherever they fall in the cells' row and column ranges; 5.8-6.6 m
    apart, around r1 = 6 m, stage 1 or the start of the far in-in walk."""
    args, rng = _edge_crowd(150, 60 + seed)
    P, th, v = args[0], args[1], args[2]
    pairs = []
    for k in range(30):
        i, j = 2 * k, 2 * k + 1
        a = rng.uniform(-math.pi, math.pi)
        d = rng.uniform(near, far)
        off = rng.uniform(-0.9, 0.9)  # lateral offset of j from i's ray, below R = 1 m
        P[i] = rng.uniform(8.0, 52.0, 2)
        P[j] = P[i] + d * np.array([math.cos(a), math.sin(a)]) + off * np.array([-math.sin(a), math.cos(a)])
        th[i], v[i] = a, 0.05
        th[j], v[j] = a + math.pi, 0.5
        pairs.append((i, j))
    _assert_binds(args, pairs, least=20)


@pytest.mark.parametrize("lateral", [0.0, 0.6, 0.97])
@pytest.mark.parametrize("heading", [0.0, 0.3, math.pi / 4, 1.2, math.pi / 2, 2.5, -0.7, -2.9])
def test_far_in_in_at_the_end_of_the_walk(heading, lateral):
    """i creeps at 0.05 m/s toward j coming at 0.5 m/s: u_i < v_ref = 0.5 up to a gap of
    tau v_ref (|v_i| + |v_j|) / |v_i| = 27.5 m (head-on), the walk's reach. Pairs just
    inside and just outside that gap (to contact), off i's ray by up to R, along several
    headings."""
    P, th, v, vr, r, vm, tau = crowd(200, 17, density=0.03)
    h = np.array([math.cos(heading), math.sin(heading)])
    nrm = np.array([-h[1], h[0]])
    pairs = []
    for k, scale in enumerate((0.98, 0.995, 0.9999, 1.0001, 1.005)):
        i, j = 2 * k, 2 * k + 1
        gap = 27.5 * scale
        P[i] = (-200.0 + 60.0 * k, -200.0 - 60.0 * k)
        P[j] = P[i] + (gap + math.sqrt(1.0 - lateral**2)) * h + lateral * nrm  # contact after `gap`
        th[i], v[i] = heading, 0.05
        th[j], v[j] = heading + math.pi, 0.5
        pairs.append((i, j))
    args = (P, th, v, vr, r, vm, tau)
    assert_same_bits(args, diagnostics=False)
    d = lvca.lvca_filter_diagnostics(*args)
    assert [d.binding[i] == j for i, j in pairs] == [True, True, True, False, False]


def test_the_narrow_screening_gives_the_same_bits():
    """The kernel screens four pairs at a time with AVX2 where the CPU has it, else two
    (SSE2): the narrow variant, forced by LVCA_KERNEL_LANES=2 in a fresh process, must
    equal the reference too, on the pruning-edge scenes and the crowds above."""
    import os
    import subprocess
    import sys

    code = (
        "import sys; sys.path.insert(0, 'tests'); import test_lvca_kernel as t\n"
        "for seed in range(3):\n"
        "    t.test_ray_mode_neighbours_near_the_search_radius(seed)\n"
        "    t.test_in_in_neighbours_across_the_rows_and_columns_of_cells(seed, 3.5, 4.8)\n"
        "    t.test_in_in_neighbours_across_the_rows_and_columns_of_cells(seed, 5.8, 6.6)\n"
        "for h in (0.3, 2.5):\n"
        "    t.test_far_in_in_at_the_end_of_the_walk(h, 0.6)\n"
        "for name in t.CROWDS:\n"
        "    t.assert_same_bits(t.crowd(300, 4, **t.CROWDS[name]), diagnostics=False)\n"
        "t.test_far_in_in_across_a_sparse_crowd(); t.test_outlier_makes_a_coarse_grid()\n"
        "print('ok')\n")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True,
                         env={**os.environ, "LVCA_KERNEL_LANES": "2"})
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
