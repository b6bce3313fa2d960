"""Properties of the LVCA filter (docs/method.md design rules), checked with hypothesis."""
from __future__ import annotations

import math

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

import lvca
from lvca import Situation, reference
from lvca.filter import _checked

PI = math.pi
SETTINGS = settings(max_examples=250, deadline=None)


def _mix(floats, *special):
    return st.one_of(floats, st.sampled_from(special))


coordinate = _mix(st.floats(-4.0, 4.0), 0.0, 0.5, 1.0, -1.0, 2.0, 3.0)
heading = _mix(st.floats(-PI, PI), 0.0, PI / 2, PI, -PI / 2, PI / 4)
speed = _mix(st.floats(-0.6, 0.6), 0.0, 0.3, -0.3, 0.5)
radius = _mix(st.floats(0.05, 0.8), 0.5)
v_max = _mix(st.floats(0.0, 0.8), 0.5, 0.0)
tau = _mix(st.floats(0.1, 20.0), 5.0, math.inf)


@st.composite
def scenes(draw, n_max=6):
    n = draw(st.integers(1, n_max))
    P = np.array([[draw(coordinate), draw(coordinate)] for _ in range(n)])
    th = np.array([draw(heading) for _ in range(n)])
    v = np.array([draw(speed) for _ in range(n)])
    v_ref = np.array([draw(speed) for _ in range(n)])
    if draw(st.booleans()):
        r, vm = draw(radius), draw(v_max)
    else:
        r = np.array([draw(radius) for _ in range(n)])
        vm = np.array([draw(v_max) for _ in range(n)])
    return P, th, v, v_ref, r, vm, draw(tau)


def per_robot(x, n):
    return np.broadcast_to(np.asarray(x, dtype=float), (n,))


@SETTINGS
@given(scenes())
def test_never_faster_than_commanded_nor_the_other_way(scene):
    v_ref = scene[3]
    v_new = lvca.lvca_filter(*scene)
    assert np.all(np.isfinite(v_new))
    assert np.all(np.abs(v_new) <= np.abs(v_ref))
    assert np.all((np.sign(v_new) == np.sign(v_ref)) | (v_new == 0))


@SETTINGS
@given(scenes())
def test_command_passes_when_no_pair_binds(scene):
    n = len(scene[1])
    v_ref, vm = scene[3], per_robot(scene[5], n)
    d = lvca.lvca_filter_diagnostics(*scene)
    free = (d.pair_bound.min(axis=1, initial=math.inf) >= np.abs(v_ref)) & (np.abs(v_ref) <= vm)
    assert np.array_equal(d.v_new[free], v_ref[free] + 0.0)
    assert np.all(d.binding[free] == -1)


@SETTINGS
@given(scenes(), st.randoms(use_true_random=False))
def test_reordering_the_robots_reorders_v_new(scene, rnd):
    P, th, v, v_ref, r, vm, t = scene
    n = len(th)
    perm = list(range(n))
    rnd.shuffle(perm)
    # out-out ties make the lower index the obstacle: keep tied robots in order
    slots = {}
    for pos, i in enumerate(perm):
        slots.setdefault(abs(v[i]), []).append(pos)
    for s, positions in slots.items():
        members = sorted(perm[pos] for pos in positions)
        for pos, i in zip(positions, members):
            perm[pos] = i
    perm = np.array(perm)
    r_p = r[perm] if np.ndim(r) else r
    vm_p = vm[perm] if np.ndim(vm) else vm
    out = lvca.lvca_filter(P[perm], th[perm], v[perm], v_ref[perm], r_p, vm_p, t)
    assert out.tobytes() == lvca.lvca_filter(*scene)[perm].tobytes()


_AROUND = 1e-9 * np.array([(math.cos(k * PI / 4), math.sin(k * PI / 4)) for k in range(8)])


# found by hypothesis: the ray grazes the apex of VO^inf within 1e-16 m/s
_APEX = (np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 1.75]]), np.array([0.0, 0.0, 0.0, PI]),
         np.array([0.0, 0.0, 0.5, 0.0]), np.array([0.0, 0.0, 0.0, -0.5]), 0.5, 0.5, math.inf)


@SETTINGS
@given(scenes())
@example(_APEX)
def test_safety_certificate_in_ray_mode(scene):
    """Where i adapts in ray mode, v_new_i h_i - v_j is outside the interior of VO^tau.

    "Interior" with a tolerance: w is a violation when the eight points at
    1e-9 m/s around it are all in VO^tau (VO^tau is convex, so w is then at
    least that deep inside). Rounding may leave w on the boundary, or in a
    sliver of one ulp near the apex, but never deeper.
    """
    P, th, v, v_ref, r, vm, t = scene
    n = len(th)
    r = per_robot(r, n)
    d = lvca.lvca_filter_diagnostics(*scene)
    h = np.column_stack((np.cos(th), np.sin(th)))
    for i in range(n):
        for j in range(n):
            s = d.situation[i, j]
            ray = s == Situation.IN_OUT or (s == Situation.OUT_OUT and (
                abs(v[i]) < abs(v[j]) or (abs(v[i]) == abs(v[j]) and i > j)))
            if not ray:
                continue
            w = d.v_new[i] * h[i] - v[j] * h[j]
            around = lvca.vo_contains(w + _AROUND, np.broadcast_to(P[j] - P[i], (8, 2)), r[i] + r[j], t)
            assert not around.all(), (i, j, w)


# found by hypothesis: a tiny command (cap ~ 1e-308) next to a barely moving
# obstacle; the pruning margin must cover the entry tests' own slack
_TINY = (np.array([[0.0, 0.0], [0.0, 0.0], [-1.0, 2.0], [1.0, 1.0], [0.0, 0.0], [0.0, 0.0]]),
         np.array([0.0, 0.0, 3.0, 2.0, 0.0, 0.0]),
         np.array([0.0, 0.0, 0.0, -1.25476293e-121, 0.0, 0.0]),
         np.array([0.0, 0.0, -2.34694608e-308, 0.0, 0.0, 0.0]), 0.5, 0.5, math.inf)


@SETTINGS
@given(scenes(n_max=8))
@example(_TINY)
def test_kernel_gives_the_reference_bits(scene):
    ref = reference.diagnose(*_checked(*scene))
    d = lvca.lvca_filter_diagnostics(*scene)
    assert d.situation.tobytes() == ref[0].tobytes()
    assert d.pair_bound.tobytes() == ref[1].tobytes()
    assert d.binding.tobytes() == ref[2].tobytes()
    assert d.v_new.tobytes() == ref[3].tobytes()
    assert lvca.lvca_filter(*scene).tobytes() == ref[3].tobytes()


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(49, 160), st.sampled_from([0.01, 0.1, 0.25, 1.5]),
       st.sampled_from([0.5, 5.0, 30.0, math.inf]), st.booleans())
def test_pruned_kernel_gives_the_reference_bits(seed, n, density, tau, mixed):
    """Crowds past the kernel's all-pairs threshold: the grid, the screening, the far in-in walk."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(n / density)
    P = rng.uniform(0.0, side, (n, 2))
    th = rng.uniform(-PI, PI, n)
    v = rng.uniform(-0.6, 0.6, n) if mixed else rng.uniform(0.0, 0.5, n)
    v[rng.random(n) < 0.2] = rng.uniform(0.0, 0.02)  # slow robots look far along their rays
    v_ref = rng.uniform(-0.7, 0.7, n) if mixed else np.full(n, 0.5)
    r = rng.uniform(0.1, 0.7, n) if mixed else 0.5
    scene = (P, th, v, v_ref, r, rng.uniform(0.2, 0.8, n), tau)
    assert lvca.lvca_filter(*scene).tobytes() == reference.diagnose(*_checked(*scene))[3].tobytes()
