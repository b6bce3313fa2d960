"""The safe variant's C kernel (lvca/csrc/lvca_safe.c) equals its numpy reference
(lvca.safe_reference.solve) to the last bit, through lvca.lvca_filter_safe_diagnostics.

Every output is compared by its bytes (v_new, mode, share, bound), and so is the hold's state
(anchor, anchored) after each step: the scenes run several steps with the state carried, the
kernel and the reference each keeping their own. Small scenes come from hypothesis (every pair
evaluated); crowds from 33 robots on go through the kernel's scan, which skips the pairs that
cannot bind, and must still give the all-pairs reference's bits.
"""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lvca
from lvca import _kernel, safe_reference
from lvca.safe import MODES, Braking, HoldState

SETTINGS = settings(max_examples=300, deadline=None)


def _mix(floats, *special):
    return st.one_of(floats, st.sampled_from(special))


coordinate = _mix(st.floats(-3.0, 3.0), 0.0, 0.5, 1.0, -1.0)
heading = _mix(st.floats(-4.0, 4.0), 0.0, math.pi / 2, math.pi, -math.pi / 2)
speed = _mix(st.floats(-0.6, 0.6), 0.0, 0.5, -0.5, 0.01)
command = _mix(st.floats(-0.6, 0.6), 0.0, 0.5, -0.5)


@st.composite
def obstacle_sets(draw):
    """None, or a few circles and segments (a segment never shorter than 1 nm)."""
    if draw(st.booleans()):
        return None
    circles = [[draw(coordinate), draw(coordinate), draw(st.floats(0.01, 1.0))]
               for _ in range(draw(st.integers(0, 3)))]
    segments = []
    for _ in range(draw(st.integers(0, 3))):
        a = [draw(coordinate), draw(coordinate)]
        b = [draw(coordinate), draw(coordinate)]
        if math.hypot(b[0] - a[0], b[1] - a[1]) < 1e-6:
            b[0] += 0.5
        segments.append(a + b)
    return lvca.Obstacles(np.array(circles).reshape(-1, 3), np.array(segments).reshape(-1, 4))


@st.composite
def safe_scenes(draw, n_max=12, n_min=0):
    """(args of lvca_filter_safe without state, omega per robot, steps, initial hold state)."""
    n = draw(st.integers(n_min, n_max))
    P = np.array([[draw(coordinate), draw(coordinate)] for _ in range(n)]).reshape(n, 2)
    for i in range(1, n):  # coincident robots
        if draw(st.integers(0, 5)) == 0:
            P[i] = P[draw(st.integers(0, i - 1))]
    th = np.array([draw(heading) for _ in range(n)])
    v = np.array([draw(speed) for _ in range(n)])
    v_ref = np.array([draw(command) for _ in range(n)])
    radius = draw(_mix(st.floats(0.1, 0.8), 0.5))
    v_max = np.array([draw(st.sampled_from([0.5, 0.5, 1.0, 0.0, -0.0])) for _ in range(n)])  # -0.0: a valid 0
    tau = draw(st.sampled_from([5.0, 1.0, math.inf]))
    h = draw(st.sampled_from([0.01, 0.05, 0.1]))
    footprint = np.array([draw(_mix(st.floats(0.05, 0.5), 0.2)) for _ in range(n)])

    def per_robot(strategy):
        return np.array([draw(strategy) for _ in range(n)])

    braking = Braking(lag=per_robot(_mix(st.floats(0.0, 0.5), 0.0)),
                      decel=per_robot(_mix(st.floats(0.2, 5.0), math.inf)),
                      delay=per_robot(_mix(st.floats(0.0, 0.2), 0.0)),
                      creep=per_robot(_mix(st.floats(0.0, 0.03), 0.0)))
    omega = per_robot(_mix(st.floats(-1.0, 1.0), 0.0))
    anchored = np.array([draw(st.booleans()) for _ in range(n)], dtype=bool)
    anchor = P + np.array([[draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.05, 0.05))]
                           for _ in range(n)]).reshape(n, 2)
    args = (P, th, v, v_ref, radius, v_max, tau, h, footprint, braking)
    return args, draw(obstacle_sets()), omega, draw(st.integers(1, 4)), anchor, anchored


def _same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def reference_pass(args, obstacles, state, v_paper):
    """safe_reference.solve on lvca_filter_safe's arguments (the state updated in place)."""
    P, th, v, vr, r, vm, tau, h, fp, braking = args
    n = len(P)
    lag, decel, delay, creep = braking.arrays(n)
    return safe_reference.solve(np.asarray(P, float), np.asarray(th, float), np.asarray(v, float),
                                np.asarray(vr, float), np.broadcast_to(np.asarray(vm, float), (n,)).astype(float),
                                np.abs(v_paper), float(h), np.broadcast_to(np.asarray(fp, float), (n,)).astype(float),
                                lag, decel, delay, creep, state.anchor, state.anchored,
                                obstacles if obstacles is not None and len(obstacles) else None)


def run_both(args, obstacles, omega, steps, anchor=None, anchored=None):
    """The kernel and the reference over `steps` steps, each with its own state; every output and
    the states compared by their bytes at each step. The robots move by their own v_new (and a
    lag on v), so that the holds engage and release. Returns the kernel's diagnostics per step."""
    P, th, v, vr, r, vm, tau, h, fp, braking = args
    n = len(P)
    kernel_state, ref_state = HoldState(n), HoldState(n)
    if anchor is not None:
        for s in (kernel_state, ref_state):
            s.anchor[:] = anchor
            s.anchored[:] = anchored
    P, th, v = (np.array(a, dtype=float) for a in (P, th, v))
    out = []
    for k in range(steps):
        step_args = (P, th, v, vr, r, vm, tau, h, fp, braking)
        d = lvca.lvca_filter_safe_diagnostics(*step_args, state=kernel_state, obstacles=obstacles)
        ref = reference_pass(step_args, obstacles, ref_state, d.v_paper)
        for name, got, want in zip(("v_new", "mode", "share", "bound"), (d.v_new, d.mode, d.share, d.bound), ref):
            assert _same(got, want), (k, name, got, want)
        assert _same(kernel_state.anchor, ref_state.anchor), k
        assert _same(kernel_state.anchored, ref_state.anchored), k
        assert _same(lvca.lvca_filter_safe(*step_args, state=HoldState(n), obstacles=obstacles),
                     reference_pass(step_args, obstacles, HoldState(n), d.v_paper)[0])
        out.append(d)
        hx, hy = _kernel.headings(th)
        P = P + h * np.stack([d.v_new * hx, d.v_new * hy], axis=1)
        th = th + h * omega
        v = v + 0.5 * (d.v_new - v)
    return out


@SETTINGS
@given(safe_scenes())
def test_kernel_gives_the_reference_bits(scene):
    args, obstacles, omega, steps, anchor, anchored = scene
    run_both(args, obstacles, omega, steps, anchor, anchored)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.large_base_example])
@given(safe_scenes(n_min=_kernel.SAFE_SCAN_MIN, n_max=_kernel.SAFE_SCAN_MIN + 12))
def test_scanned_scenes_give_the_reference_bits(scene):
    """Dense scenes from 33 robots on: the kernel's scan must skip only what cannot bind."""
    args, obstacles, omega, steps, anchor, anchored = scene
    run_both(args, obstacles, omega, steps, anchor, anchored)


def crowd(n, seed, *, density=0.25, walls=False, circles=0):
    """A random crowd of n robots (one per 1/density m^2) with mixed braking models, and
    obstacles: the arena's four walls and a few circles when asked."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(n / density)
    P = rng.uniform(0.0, side, (n, 2))
    th = rng.uniform(-math.pi, math.pi, n)
    v = rng.uniform(-0.5, 0.5, n)
    v_ref = rng.choice([-0.5, 0.0, 0.3, 0.5, 0.5], n)
    v_max = np.full(n, 0.5)
    footprint = rng.uniform(0.1, 0.35, n)
    braking = Braking(lag=rng.uniform(0.0, 0.4, n), decel=np.where(rng.random(n) < 0.3, math.inf,
                                                                    rng.uniform(0.3, 4.0, n)),
                      delay=rng.choice([0.0, 0.05, 0.2], n), creep=rng.choice([0.0, 0.01, 0.02], n))
    omega = rng.uniform(-1.0, 1.0, n)
    args = (P, th, v, v_ref, 0.5, v_max, 5.0, 0.05, footprint, braking)
    ob = None
    if walls or circles:
        segs = [[0, 0, side, 0], [side, 0, side, side], [side, side, 0, side], [0, side, 0, 0]] if walls else []
        c = np.column_stack([rng.uniform(0, side, (circles, 2)), rng.uniform(0.2, 1.0, circles)])
        ob = lvca.Obstacles(c.reshape(-1, 3), np.array(segs, float).reshape(-1, 4))
    return args, ob, omega


@pytest.mark.parametrize("n, seed, kw", [
    (200, 1, dict()),
    (200, 2, dict(density=1.0, walls=True, circles=5)),  # dense, overlapping, in an arena
    (_kernel.SAFE_SCAN_MIN, 3, dict(density=1.0)),  # the smallest scanned crowd
    (_kernel.SAFE_SCAN_MIN - 1, 4, dict(density=1.0)),
    (120, 5, dict(density=0.02, circles=3)),  # sparse
])
def test_crowd_gives_the_reference_bits(n, seed, kw):
    args, ob, omega = crowd(n, seed, **kw)
    out = run_both(args, ob, omega, 3)
    modes = np.concatenate([d.mode for d in out])
    assert len(set(modes.tolist())) >= 4, np.bincount(modes)  # the crowd does exercise the pass
    if n >= _kernel.SAFE_SCAN_MIN:
        assert _kernel.safe_evaluated() < 0.5 * n * (n - 1)


def test_large_crowd_scans_few_pairs():
    args, ob, omega = crowd(1000, 7, walls=True)
    run_both(args, ob, omega, 1)
    assert _kernel.safe_evaluated() < 0.02 * 1000 * 999


def test_one_robot_far_out_makes_no_difference():
    """A robot 1e6 m away: the others' shares are set by their neighbours; the scan stops early."""
    args, ob, omega = crowd(80, 8)
    args[0][0] = (1e6, -1e6)
    run_both(args, ob, omega, 2)


@pytest.mark.parametrize("case", ["infinite stopping distance", "far coordinates", "infinite reserve"])
def test_every_pair_when_a_share_may_be_nan(case):
    """An infinite stopping distance (a deceleration of 1e-320 m/s^2), a reserve overflowing to
    inf, or coordinates beyond 1e150 m make NaN shares possible, whose minimum is NaN: the kernel
    must then evaluate every pair, as the reference does, and give its NaNs."""
    args, ob, omega = crowd(60, 9, density=1.0)
    P, th, v, vr, r, vm, tau, h, fp, braking = args
    lag, decel, delay, creep = (np.array(a) for a in braking.arrays(60))
    if case == "infinite stopping distance":
        decel[3] = 1e-320
    elif case == "infinite reserve":
        delay[5] = 1e308
        vm = vm.copy()
        vm[5] = 10.0
    else:
        P[7] = (3e150, 1.0)
    args = (P, th, v, vr, r, vm, tau, h, fp, Braking(lag, decel, delay, creep))
    with np.errstate(all="ignore"):  # the reference's overflows
        out = run_both(args, ob, omega, 1)
    assert _kernel.safe_evaluated() == 60 * 59
    if case == "infinite stopping distance":
        assert np.isnan(out[0].share).any()
    if case == "infinite reserve":
        assert np.isneginf(out[0].share).any()


def test_strided_and_listed_inputs():
    """Views with strides, lists, and a state whose arrays were replaced give the same bits."""
    args, ob, omega = crowd(50, 10, density=1.0)
    P, th, v, vr, r, vm, tau, h, fp, braking = args
    wide = np.zeros((50, 4))
    wide[:, 1:3] = P
    want = lvca.lvca_filter_safe(*args, state=HoldState(50), obstacles=ob)
    got = lvca.lvca_filter_safe(wide[:, 1:3], np.repeat(th, 2)[::2], list(v), vr, r, vm, tau, h, fp, braking,
                                state=HoldState(50), obstacles=ob)
    assert _same(got, want)
    state = HoldState(50)
    state.anchor = state.anchor.tolist()
    state.anchored = np.zeros((50, 1), bool)[:, 0]
    assert _same(lvca.lvca_filter_safe(*args, state=state, obstacles=ob), want)
    assert state.anchor.flags.c_contiguous and state.anchored.flags.c_contiguous


def test_modes_are_numbered_alike():
    assert [getattr(safe_reference, m.upper()) for m in MODES] == list(range(len(MODES)))


@pytest.mark.parametrize("change, words", [
    (dict(footprint=[0.2, -0.1]), "footprint[1] = -0.1 m (robot 1)"),
    (dict(footprint=["a", "b"]), "footprint must be real numbers"),
    (dict(footprint=[0.2, 0.2, 0.2]), "footprint has shape (3,)"),
    (dict(h=0.0), "h = 0.0 s"),
    (dict(h="fast"), "h = 'fast'"),
    (dict(braking=Braking(decel=[1.0, 0.0])), "braking.decel[1] = 0.0"),
    (dict(braking=Braking(lag=math.nan)), "braking.lag[0] = nan"),
    (dict(braking=Braking(creep="x")), "braking.creep must be numbers"),
    (dict(braking=Braking(delay=[0.0, 0.0, 0.0])), "braking.delay has shape (3,)"),
    (dict(speeds=[0.0, math.inf]), "speeds[1] = inf"),
    (dict(state=HoldState(3)), "state must be an lvca.HoldState for 2 robots"),
])
def test_input_errors_name_the_field(change, words):
    kw = dict(positions=[[0.0, 0.0], [1.0, 0.0]], headings=[0.0, math.pi], speeds=[0.0, 0.0], v_ref=[0.5, 0.5],
              radius=0.5, v_max=0.5, tau=5.0, h=0.05, footprint=0.2, braking=Braking())
    kw.update(change)
    with pytest.raises(lvca.InputError) as err:
        lvca.lvca_filter_safe(**kw)
    assert words in str(err.value)


def test_kernel_returns_none_for_the_slow_path():
    """solve_safe takes the fast kind of input only, and checks every value: None otherwise (for
    lvca.safe to word the error), with the state left as it was."""
    P, one = np.zeros((2, 2)), np.zeros(2)
    good = [P, one, one, one, 0.5, one, 0.05, 0.2, 0.0, math.inf, 0.0, 0.0, np.zeros((2, 2)), np.zeros(2, bool),
            None, None]
    assert _kernel.solve_safe(*good) is not None
    bad = [(4, np.full(2, math.nan)), (6, 0.0), (7, 0.0), (8, -1.0), (9, 0.0), (10, math.inf), (11, math.nan),
           (12, np.zeros((2, 2), np.float32)), (13, np.zeros(2)), (0, P.tolist()), (7, [0.2, 0.2]),
           (14, np.zeros((1, 3))), (1, np.zeros(3))]
    for k, value in bad:
        args = list(good)
        args[k] = value
        state = (args[12].copy(), args[13].copy())
        assert _kernel.solve_safe(*args) is None, k
        assert _same(state[0], args[12]) and _same(state[1], args[13])


def test_no_robots_in_a_fresh_process():
    """0 robots as the first call of a process (the paper kernel's workspace was not yet allocated)."""
    code = ("import numpy as np, lvca; e = np.zeros((0, 2)); z = np.zeros(0); "
            "print(lvca.lvca_filter(e, z, z, z, 0.5, 0.5, 5.0).shape, "
            "lvca.lvca_filter_safe(e, z, z, z, 0.5, 0.5, 5.0, 0.05, 0.2, lvca.Braking()).shape)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "(0,) (0,)"
