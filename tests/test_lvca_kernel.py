"""The execution paths agree to the last bit, on crowds large enough to prune."""
from __future__ import annotations

import math

import numpy as np
import pytest

import lvca
from lvca import filter as F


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


def assert_same_bits(args, paths=("all_pairs", "pruned")):
    reference = lvca.lvca_filter_diagnostics(*args).v_new
    for path in paths:
        got = lvca.lvca_filter_path(path, *args)
        assert got.tobytes() == reference.tobytes(), (path, np.flatnonzero(got != reference))
    return reference


CROWDS = {
    "benchmark": dict(),
    "dense, overlapping": dict(density=1.5),
    "reversing and mixed commands": dict(speeds=(-0.5, 0.5), v_ref=(-0.6, 0.6)),
    "per-robot radii": dict(radius=(0.2, 0.7)),
    "short horizon": dict(tau=1.0),
    "long horizon": dict(tau=30.0, density=0.05),
    "fast": dict(speeds=(0.0, 2.0), v_ref=2.0, v_max=2.0),
}


@pytest.mark.parametrize("name", CROWDS)
@pytest.mark.parametrize("n, seed", [(200, 1), (350, 2), (600, 3)])
def test_pruned_equals_all_pairs(name, n, seed):
    v_new = assert_same_bits(crowd(n, seed, **CROWDS[name]))
    assert np.sum(v_new != crowd(n, seed, **CROWDS[name])[3]) > n // 20  # the crowd does interact


def test_far_in_in_pairs_are_not_pruned_away():
    """The spec's pruning bound (gap > (v_max + |v_j|) tau) fails in shared mode.

    i creeps at 0.05 m/s toward j, 20 m away and coming at 0.5 m/s: in-in,
    u_i = (t_c / tau) |v_i| = (19 / 0.55 / 5) * 0.05 = 0.345 m/s < v_ref.
    Around them, a crowd of 300 robots makes the pruned path the default.
    """
    P, th, v, vr, r, vm, tau = crowd(300, 9, density=0.02)
    P[0], th[0], v[0] = (0.0, -50.0), 0.0, 0.05
    P[1], th[1], v[1] = (20.0, -50.0), math.pi, 0.5
    args = (P, th, v, vr, r, vm, tau)
    assert lvca.choose_path(300, tau) == "pruned"
    d = lvca.lvca_filter_diagnostics(*args)
    assert d.situation[0, 1] == lvca.Situation.IN_IN and d.binding[0] == 1
    assert d.v_new[0] == pytest.approx(19 / 0.55 / 5 * 0.05, rel=1e-12)
    assert_same_bits(args)


def test_chunked_all_pairs_equal_one_chunk(monkeypatch):
    args = crowd(250, 4, density=1.0)
    one = lvca.lvca_filter_path("all_pairs", *args)
    monkeypatch.setattr(F, "CHUNK_PAIRS", 997)
    assert lvca.lvca_filter_path("all_pairs", *args).tobytes() == one.tobytes()
    assert lvca.lvca_filter_path("pruned", *args).tobytes() == one.tobytes()
    assert lvca.lvca_filter_diagnostics(*args).v_new.tobytes() == one.tobytes()


def test_infinite_horizon_uses_all_pairs():
    args = crowd(220, 5, tau=math.inf)
    assert lvca.choose_path(220, math.inf) == "all_pairs"
    assert_same_bits(args)


def test_too_dense_for_pruning_falls_back(monkeypatch):
    monkeypatch.setattr(F, "PRUNED_MAX_PAIRS", 100)
    assert_same_bits(crowd(300, 6))


def test_outlier_makes_a_coarse_grid():
    P, th, v, vr, r, vm, tau = crowd(400, 7)
    P[0] = (5000.0, -3000.0)
    v[1:20] = 1e-4  # slow robots search far along their rays
    assert_same_bits((P, th, v, vr, r, vm, tau))


def test_scalar_path_equals_numpy_paths():
    rng = np.random.default_rng(12)
    for k in range(400):
        n = int(rng.integers(1, F.SCALAR_MAX_N + 1))
        args = (rng.uniform(-3, 3, (n, 2)), rng.uniform(-math.pi, math.pi, n), rng.uniform(-0.5, 0.5, n),
                rng.uniform(-0.6, 0.6, n), rng.uniform(0.2, 0.6, n) if k % 2 else 0.5, 0.5,
                [0.5, 5.0, math.inf][k % 3])
        assert_same_bits(args, paths=lvca.filter.PATHS)


def test_choose_path():
    assert lvca.choose_path(4, 5.0) == "scalar"
    assert lvca.choose_path(F.SCALAR_MAX_N + 1, 5.0) == "all_pairs"
    assert lvca.choose_path(F.PRUNED_MIN_N, 5.0) == "pruned"
    assert lvca.choose_path(10_000, math.inf) == "all_pairs"


def test_scalar_margins_mirror_the_vectorised_ones():
    from lvca import _scalar

    assert (_scalar._PRUNE_REL, _scalar._PRUNE_ABS) == (F.PRUNE_REL, F.PRUNE_ABS)
