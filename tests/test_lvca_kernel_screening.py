"""The kernel's screening skips only pairs that cannot bind: hypothesis against the reference.

The kernel (lvca/csrc/lvca_kernel.c) decides before evaluating a pair which of
its tasks can lower a running bound: its situation (the in_cone tests of the
pair code), the one adapter of a ray-mode pair (the out-out tie rule on equal
speeds included), the test of finiteness only for inputs near overflow. Each
scene here is drawn where those decisions are close: dense crowds on the grid
path, equal speeds, coincident robots, v_ref = 0 and negative v_ref, pairs at
the screening radius and at exactly R from a ray, magnitudes on both sides of
the bound for the finiteness test. v_new must equal the all-pairs numpy
reference (lvca.reference) byte for byte.
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import lvca
from lvca import _kernel, reference
from lvca.filter import _checked

SETTINGS = settings(max_examples=40, deadline=None)


def assert_equals_reference(args):
    ref = reference.diagnose(*_checked(*args))[3]
    got = lvca.lvca_filter(*args)
    assert got.tobytes() == ref.tobytes(), np.flatnonzero(got != ref)[:10]
    return got


@st.composite
def dense_crowds(draw):
    """50-160 robots (the grid path) at 1-6 robots per m^2, with speeds and commands from
    small sets (ties, v_ref = 0, reversing), some robots on top of others."""
    n = draw(st.integers(50, 160))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    side = math.sqrt(n / draw(st.sampled_from([1.0, 2.5, 6.0])))
    P = rng.uniform(0.0, side, (n, 2))
    k = draw(st.integers(0, n // 5))  # coincident robots: copies of others' positions
    P[rng.choice(n, k, replace=False)] = P[rng.choice(n, k)]
    th = rng.uniform(-math.pi, math.pi, n)
    speeds = draw(st.sampled_from([(0.0, 0.5), (0.1, 0.3, 0.5), (-0.4, 0.0, 0.4), (0.25,)]))
    v = rng.choice(np.array(speeds, dtype=float), n)
    commands = draw(st.sampled_from([(0.5,), (0.0, 0.5), (-0.5, 0.0, 0.3, 0.5), (-0.3,)]))
    v_ref = rng.choice(np.array(commands, dtype=float), n)
    r = draw(st.sampled_from([0.5, 0.25])) if draw(st.booleans()) else rng.uniform(0.1, 0.6, n)
    return P, th, v, v_ref, r, 0.5, draw(st.sampled_from([1.0, 5.0, math.inf]))


@SETTINGS
@given(dense_crowds())
def test_dense_crowds_equal_the_reference(args):
    assert_equals_reference(args)


# pairs placed on the screening's decisions, in a sparse crowd (tau = 5 s, r = 0.5 m, R = 1 m,
# |v| <= 0.5 m/s: the search radius is R + (v_max + max |v|) tau = 6 m)

def _background(n, seed):
    rng = np.random.default_rng(seed)
    return (rng.uniform(0.0, 80.0, (n, 2)), rng.uniform(-math.pi, math.pi, n), rng.uniform(0.0, 0.5, n),
            np.full(n, 0.5), 0.5, 0.5, 5.0), rng


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.sampled_from([-2e-6, -1e-9, 0.0, 1e-9, 2e-6, 1e-3]),
       st.sampled_from([0.5, 0.0, -0.5, 0.2]))
def test_pairs_at_the_screening_radius(seed, rel, command):
    """i heads straight at j; j comes toward i or crosses: centre distances at 6 m (the
    search radius) and at R + (|v_ref_i| + |v_j|) tau (the ray-mode reach), times 1 + rel."""
    args, rng = _background(120, seed)
    P, th, v, v_ref = args[0], args[1], args[2], args[3]
    for k in range(30):
        i, j = 2 * k, 2 * k + 1
        a = rng.uniform(-math.pi, math.pi)
        v[j] = rng.choice([0.5, 0.25, 0.0])
        v_ref[i] = command if k % 2 else 0.5
        d = 6.0 if k % 3 == 0 else 1.0 + (abs(v_ref[i]) + v[j]) * 5.0
        d = max(d, 1.0) * (1.0 + rel)
        P[i] = rng.uniform(10.0, 70.0, 2)
        P[j] = P[i] + d * np.array([math.cos(a), math.sin(a)])
        th[i], v[i] = a, rng.choice([0.5, 0.05])
        th[j] = a + math.pi + rng.choice([0.0, 0.1, -0.3, math.pi / 2])
    assert_equals_reference(args)


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.sampled_from([1.0, 2.0, 0.5]), st.booleans())
def test_partners_exactly_R_off_the_ray(seed, scale, same_speed):
    """j at exactly R from i's ray (|t* v_i - p|^2 = R^2 in floating point: the closed
    cone's edge), i along an axis, so that both the in-cone test and the tie rule decide."""
    args, rng = _background(100, seed)
    P, th, v, v_ref = args[0], args[1], args[2], args[3]
    for k in range(40):
        i, j = 2 * k, 2 * k + 1
        axis = k % 4
        along = float(rng.choice([1.5, 2.0, 3.0, 4.0, 5.5])) * scale
        off = (1.0 if k % 2 else -1.0) * np.array([0.0, 1.0]) if axis % 2 == 0 else np.array([1.0, 0.0])
        h = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]][axis])
        P[i] = np.round(rng.uniform(10.0, 70.0, 2))
        P[j] = P[i] + along * h + off  # R = 1 m exactly off the ray
        th[i] = [0.0, math.pi / 2, math.pi, -math.pi / 2][axis]
        v[i] = 0.5
        v[j] = 0.5 if same_speed else float(rng.choice([0.0, 0.3, 0.5]))
        th[j] = th[i] + float(rng.choice([math.pi, 0.0, math.pi / 2]))
    got = assert_equals_reference(args)
    assert np.sum(got != v_ref) > 0


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.sampled_from([1e30, 1e39, 1e40, 1e41, 1e80, 1e150, 1e160, 1e300]))
def test_magnitudes_around_the_finiteness_bound(seed, scale):
    """The screening tests its sums for finiteness only when some input exceeds 1e40 in
    magnitude; a crowd scaled to either side (and to overflow) still equals the reference."""
    rng = np.random.default_rng(seed)
    n = 60
    side = math.sqrt(n / 1.5)
    P = rng.uniform(0.0, side, (n, 2)) * scale
    th = rng.uniform(-math.pi, math.pi, n)
    v = rng.uniform(-0.5, 0.5, n) * scale
    v_ref = rng.choice([-0.5, 0.0, 0.5], n) * scale
    args = (P, th, v, v_ref, 0.5 * scale, 0.5 * scale, 5.0)
    assert_equals_reference(args)


def test_coincident_robots_on_the_grid_path():
    """Groups of robots at one point, each with its own heading and command."""
    rng = np.random.default_rng(3)
    centres = rng.uniform(0.0, 30.0, (20, 2))
    P = np.repeat(centres, 4, axis=0)
    n = len(P)
    th = rng.uniform(-math.pi, math.pi, n)
    v = rng.choice([0.0, 0.2, 0.5, -0.3], n)
    v_ref = rng.choice([0.5, 0.0, -0.5], n)
    got = assert_equals_reference((P, th, v, v_ref, 0.5, 0.5, 5.0))
    assert np.any(got[v_ref != 0] == 0)  # heading into a partner on the same point: stop


def test_headings_equal_libm_cos_and_sin():
    """The kernel's headings (sincos where glibc has it) are math.cos and math.sin, bit for bit."""
    rng = np.random.default_rng(5)
    theta = np.concatenate([rng.uniform(-10.0, 10.0, 4000), rng.uniform(-1e6, 1e6, 2000),
                            [0.0, -0.0, math.pi, -math.pi, 1e22, -1e300, 5e-324, 1.5707963267948966]])
    hx, hy = _kernel.headings(theta)
    assert hx.tobytes() == np.array([math.cos(t) for t in theta]).tobytes()
    assert hy.tobytes() == np.array([math.sin(t) for t in theta]).tobytes()
