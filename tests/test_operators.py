"""Operator sources (docs/operators.md, sources 1-3)."""
from __future__ import annotations

import dataclasses
import math
import pathlib

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from orchestrator.errors import Problem, ScenarioError, SourceError
from orchestrator.operators import (
    COMPONENT_PARAMETERS,
    PARAMETERS,
    Constant,
    HumanOperator,
    HumanParameters,
    OperatorSource,
    Ramp,
    RecordedSource,
    ScriptedSource,
    Sine,
    Step,
    build_source,
    read_recorded_csv,
    write_recorded_csv,
)

V_MAX = 0.5
QUIET = dict(noise_v=0.0, noise_omega=0.0)


def human(h=0.01, v_max=V_MAX, **kw) -> HumanOperator:
    kw.setdefault("goal", (100.0, 0.0))
    src = HumanOperator(HumanParameters(**kw), v_max=v_max)
    src.reset(h)
    return src


def drive(src, n, state=(0.0, 0.0, 0.0), forces=None, k0=0, h=0.01, states=None):
    """Call a source n times on a fixed state (or per-step ``states``); return an (n, 2) array."""
    out = np.empty((n, 2))
    for j in range(n):
        x, y, th = state if states is None else states[j]
        f = 0.0 if forces is None else forces[j]
        out[j] = src.step(k0 + j, (k0 + j) * h, x, y, th, 0.0, 0.0, f)
    return out


def cut_loop(src, n, v_cut, k_v, h):
    """Close the haptic loop on a fixed state: v_new = min(v_ref, v_cut), f = -k_v(v_ref - v_new)."""
    force = 0.0
    v_ref = 0.0
    for k in range(n):
        v_ref, _ = src.step(k, k * h, 0.0, 0.0, 0.0, 0.0, 0.0, force)
        v_new = min(v_ref, v_cut)
        force = -k_v * (v_ref - v_new)
    return v_ref, force


# -- the handle --------------------------------------------------------------

@pytest.mark.parametrize("h", [0.01, 0.001])
def test_equilibrium_sits_55_6_percent_toward_v_new(h):
    # At rest: k_h(q* - q) + f = 0, f = -k_v(g q - v_new), v* = g q*
    # => v* - v_ref = (g k_v / k_h)(v_ref - v_new): a fraction a/(1+a) of the gap.
    p = HumanParameters(goal=(100.0, 0.0), veer_max=0.0, **QUIET)
    a = p.g * 25.0 / p.k_h
    # a cut held for 5 s would make the operator turn round it: the handle alone here
    src = human(h, veer_max=0.0, patience=math.inf, **QUIET)
    v_ref, _ = cut_loop(src, int(round(5.0 / h)), v_cut=0.2, k_v=25.0, h=h)
    v_star = src.intended_speed
    assert v_star == V_MAX
    fraction = (v_star - v_ref) / (v_star - 0.2)
    assert fraction == pytest.approx(a / (1 + a), abs=1e-3)
    assert a / (1 + a) == pytest.approx(0.5556, abs=1e-4)


def test_without_feedback_v_ref_settles_at_v_star():
    # Heading 1 rad off the bearing: v* = v_max cos(1) stays inside the workspace.
    src = human(goal=(100.0, 0.0), veer_max=0.0, **QUIET)
    v_ref, _ = cut_loop(src, 500, v_cut=0.2, k_v=0.0, h=0.01)
    assert src.intended_speed == V_MAX
    assert v_ref == pytest.approx(V_MAX, abs=1e-9)
    src = human(**QUIET)
    out = drive(src, 500, state=(0.0, 0.0, 1.0))
    assert src.intended_speed == pytest.approx(V_MAX * math.cos(1.0), rel=1e-12)
    assert out[-1, 0] == pytest.approx(V_MAX * math.cos(1.0), abs=1e-9)


@pytest.mark.parametrize("h", [0.01, 0.001, 0.02])  # 0.02 s: h*omega_n > 0.5, always sub-stepped
def test_handle_matches_solve_ivp_for_a_force_profile(h):
    solve_ivp = pytest.importorskip("scipy.integrate").solve_ivp
    p = HumanParameters(goal=(100.0, 0.0), veer_max=0.0, **QUIET)
    src = human(h, veer_max=0.0, **QUIET)
    theta = 1.2  # v* = 0.5 cos(1.2) = 0.18 m/s, q* = 0.018 m: well inside the workspace
    n = int(round(2.0 / h))
    t = np.arange(n) * h
    forces = 1.5 * np.sin(2 * np.pi * 1.3 * t) + np.where(t > 0.7, -1.0, 0.0)
    forces[0] = 0.0
    out = drive(src, n, state=(0.0, 0.0, theta), forces=forces, h=h)
    q_star = V_MAX * math.cos(theta) / p.g

    def rhs(_t, s, f, qs):
        return [s[1], (p.k_h * (qs - s[0]) - (p.b_h + p.b_d) * s[1] + f) / p.m_d]

    state = [0.0, 0.0]
    q_ref = [0.0]
    for k in range(1, n):
        # interval [t_{k-1}, t_k]: the force passed at call k, the intent of call k-1
        sol = solve_ivp(rhs, (t[k - 1], t[k]), state, args=(forces[k], q_star), rtol=1e-12, atol=1e-14,
                        method="DOP853")
        state = sol.y[:, -1]
        q_ref.append(state[0])
    assert np.max(np.abs(np.asarray(q_ref) - out[:, 0] / p.g)) < 1e-10
    assert np.max(np.abs(q_ref)) < p.q_max


@pytest.mark.parametrize("h", [0.01, 0.001])
def test_handle_limited_to_workspace(h):
    p = HumanParameters(goal=(100.0, 0.0), g=5.0, veer_max=0.0, **QUIET)
    src = human(h, g=5.0, veer_max=0.0, **QUIET)  # the veer would move q*
    theta = 1.2  # q* = v_max cos(1.2)/g = 0.036 m, inside the workspace
    n = int(round(1.0 / h))
    forces = [0.0] + [60.0] * (n - 1) + [-60.0] * n + [0.0] * n
    q, v_ref = [], []
    for k, f in enumerate(forces):
        v_ref.append(src.step(k, k * h, 0.0, 0.0, theta, 0.0, 0.0, f)[0])
        q.append(src.handle_position)
    q = np.asarray(q)
    assert np.all(np.abs(q) <= p.q_max)
    assert np.all(q[n // 2:n] == p.q_max)  # on the stop and stays there: velocity zeroed
    assert np.all(q[n + n // 2:2 * n] == -p.q_max)
    assert v_ref[n - 1] == p.g * p.q_max  # 0.25 m/s < v_max: the stop, not the v_max clamp
    assert q[-1] == pytest.approx(V_MAX * math.cos(theta) / p.g, abs=1e-9)  # released, back at q*
    # The stop absorbed the velocity: released, the handle moves off as from rest at -q_max.
    solve_ivp = pytest.importorskip("scipy.integrate").solve_ivp
    q_star = V_MAX * math.cos(theta) / p.g
    t = np.arange(1, n + 1) * h
    sol = solve_ivp(lambda _t, s: [s[1], (p.k_h * (q_star - s[0]) - (p.b_h + p.b_d) * s[1]) / p.m_d],
                    (0.0, t[-1]), [-p.q_max, 0.0], t_eval=t, rtol=1e-12, atol=1e-14, method="DOP853")
    assert np.max(np.abs(q[2 * n:] - sol.y[0])) < 1e-9


# -- intent and the veer habit -------------------------------------------------

@pytest.mark.parametrize("force, expected_veer", [(0.0, 0.0), (-2.5, 0.4), (2.5, 0.4), (-5.0, 0.8), (-50.0, 0.8)])
def test_veer_is_to_the_right_and_grows_with_force(force, expected_veer):
    src = human(reaction_delay=0.0, omega_max=10.0, **QUIET)
    _, omega_ref = src.step(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, force)
    # right = clockwise = negative yaw rate; K_theta = 1.5 1/s
    assert omega_ref == pytest.approx(-1.5 * expected_veer, abs=1e-12)
    assert src.intended_speed == pytest.approx(V_MAX * math.cos(expected_veer), abs=1e-12)


def test_turn_rate_is_clamped_and_follows_the_wrapped_heading_error():
    src = human(reaction_delay=0.0, goal=(-1.0, 0.01), **QUIET)  # bearing just under pi
    _, w = src.step(0, 0.0, 0.0, 0.0, -3.0, 0.0, 0.0, 0.0)
    # error = wrap(pi - 0.01 + 3) = -0.153 rad: turn right, not the long way
    assert w == pytest.approx(1.5 * math.remainder(math.atan2(0.01, -1.0) + 3.0, math.tau), abs=1e-12)
    assert w < 0
    assert src.intended_speed == pytest.approx(V_MAX * math.cos(w / 1.5), abs=1e-12)
    src = human(reaction_delay=0.0, goal=(0.0, 10.0), **QUIET)
    _, w = src.step(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert w == 1.0  # K_theta pi/2 clamped to omega_max


@pytest.mark.parametrize("theta, factor", [(0.0, 1.0), (math.pi / 3, 0.5), (2.0, 0.0), (math.pi, 0.0)])
def test_intended_speed_follows_cos_of_heading_error(theta, factor):
    src = human(reaction_delay=0.0, **QUIET)
    src.step(0, 0.0, 0.0, 0.0, theta, 0.0, 0.0, 0.0)
    assert src.intended_speed == pytest.approx(V_MAX * factor, abs=1e-12)


def test_slows_near_the_goal_and_stops_inside_the_tolerance():
    src = human(reaction_delay=0.0, goal=(0.3, 0.0), **QUIET)
    src.step(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert src.intended_speed == pytest.approx(V_MAX * 0.3 / 1.0, abs=1e-12)  # slow_radius 1 m
    _, w = src.step(1, 0.01, 0.26, 0.02, 1.0, 0.0, 0.0, -5.0)  # 0.045 m from the goal
    assert src.intended_speed == 0.0 and w == 0.0
    # done is latched: drifting off the goal later does not restart the task
    _, w = src.step(2, 0.02, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    assert src.intended_speed == 0.0 and w == 0.0


def test_waypoints_are_visited_in_order():
    src = human(reaction_delay=0.0, goal=(0.0, 5.0), waypoints=[(5.0, 0.0), (5.0, 5.0)], **QUIET)
    _, w = src.step(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert src.target_index == 0 and w == 0.0  # heading straight at (5, 0)
    _, w = src.step(1, 0.01, 4.8, 0.0, 0.0, 0.0, 0.0, 0.0)  # within 0.3 m: on to (5, 5)
    assert src.target_index == 1 and w == 1.0
    assert src.intended_speed == pytest.approx(V_MAX * math.cos(math.atan2(5.0, 0.2)), abs=1e-12)
    _, w = src.step(2, 0.02, 5.0, 4.9, 0.0, 0.0, 0.0, 0.0)  # on to the goal, which lies behind
    assert src.target_index == 2
    assert src.intended_speed == 0.0  # turn first
    assert w == 1.0


# -- reaction delay ---------------------------------------------------------------

def _pose_track(n):
    t = np.arange(n) * 0.01
    return [(0.3 * tt, 0.1 * math.sin(tt), 0.4 * math.sin(1.7 * tt)) for tt in t]


@pytest.mark.parametrize("h, delay", [(0.01, 0.2), (0.001, 0.2), (0.01, 0.05)])
def test_reaction_delay_shifts_the_response_by_whole_steps(h, delay):
    n_delay = round(delay / h)
    n = 3 * n_delay + 50
    states = _pose_track(n)
    delayed = drive(human(h, reaction_delay=delay, seed=7), n, states=states, h=h)
    # Before the buffer fills the operator perceives the first sample, so the
    # delayed run equals an undelayed run on the track padded with that sample.
    padded = [states[0]] * n_delay + states[: n - n_delay]
    undelayed = drive(human(h, reaction_delay=0.0, seed=7), n, states=padded, h=h)
    assert np.array_equal(delayed, undelayed)

    # A heading step at call K shows in omega_ref at K + round(delay/h), exactly.
    K = n_delay + 10
    steps = [(0.0, 0.0, 0.0)] * K + [(0.0, 0.0, 0.3)] * (n - K)
    base = drive(human(h, reaction_delay=delay, **QUIET), n, h=h)
    moved = drive(human(h, reaction_delay=delay, **QUIET), n, states=steps, h=h)
    first = np.flatnonzero(moved[:, 1] != base[:, 1])[0]
    assert first == K + n_delay


def test_force_moves_the_handle_at_once_but_the_veer_after_the_delay():
    h, n_delay, K, n = 0.01, 20, 30, 80
    forces = np.where(np.arange(n) >= K, -3.0, 0.0)
    base = drive(human(h, **QUIET), n, h=h)
    pushed = drive(human(h, **QUIET), n, forces=forces, h=h)
    assert np.flatnonzero(pushed[:, 0] != base[:, 0])[0] == K  # mechanical: no reaction delay
    assert np.flatnonzero(pushed[:, 1] != base[:, 1])[0] == K + n_delay  # perceived: delayed


# -- noise and determinism ----------------------------------------------------------

def test_same_seed_same_run_different_seed_different_run_and_reset_restarts():
    states = _pose_track(400)
    forces = -np.abs(np.sin(np.arange(400) * 0.05)) * 4
    a = drive(human(seed=3), 400, states=states, forces=forces)
    b = drive(human(seed=3), 400, states=states, forces=forces)
    c = drive(human(seed=4), 400, states=states, forces=forces)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, 0], c[:, 0]) and not np.array_equal(a[:, 1], c[:, 1])
    src = human(seed=3)
    drive(src, 123, states=states, forces=forces)
    src.reset(0.01)
    assert np.array_equal(drive(src, 400, states=states, forces=forces), a)
    quiet = drive(human(**QUIET), 400, states=states, forces=forces)
    assert np.max(np.abs(a - quiet)) < 0.2  # small


@pytest.mark.parametrize("h", [0.01, 0.001])
def test_noise_statistics_do_not_depend_on_the_step(h):
    src = human(h, goal=(1000.0, 0.0), noise_v=0.01, noise_omega=0.02, noise_tau=0.1, seed=11)
    n = int(round(200.0 / h))
    nv = np.empty(n)
    nw = np.empty(n)
    for k in range(n):
        v_ref, w = src.step(k, k * h, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0)
        nv[k] = v_ref - src.params.g * src.handle_position
        nw[k] = w - 1.5 * -0.5
    assert np.std(nv) == pytest.approx(0.01, rel=0.15)
    assert np.std(nw) == pytest.approx(0.02, rel=0.15)
    lag = int(round(0.1 / h))  # correlation exp(-1) one correlation time apart
    assert np.corrcoef(nv[:-lag], nv[lag:])[0, 1] == pytest.approx(math.exp(-1), abs=0.1)


def test_noise_realisation_does_not_depend_on_the_step():
    def noise(h, t_end=3.0):
        src = human(h, goal=(1000.0, 0.0), seed=9)
        n = int(round(t_end / h))
        out = []
        for k in range(n):
            v_ref, w = src.step(k, k * h, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0)
            out.append((v_ref - src.params.g * src.handle_position, w))
        return np.asarray(out)

    coarse, fine = noise(0.01), noise(0.001)
    # both differences are the noise up to the rounding of g*q + n - g*q
    assert np.allclose(fine[::10], coarse, rtol=0, atol=1e-15)
    assert np.array_equal(fine[3::10, 1], coarse[:, 1])  # held for 10 fine steps
    assert np.std(coarse[:, 0]) > 0.001


# -- call contract ---------------------------------------------------------------------

def test_first_call_at_any_k_and_calls_must_be_consecutive():
    a = drive(human(), 100, states=_pose_track(100), k0=0)
    src = human()
    b = drive(src, 100, states=_pose_track(100), k0=300)
    assert np.array_equal(a, b)  # internal clock starts at the first call
    with pytest.raises(SourceError, match="step 402 after step 399"):
        src.step(402, 4.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    fresh = HumanOperator(HumanParameters(goal=(1.0, 1.0)), v_max=V_MAX)
    with pytest.raises(SourceError, match="before reset"):
        fresh.step(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_outputs_are_plain_floats_and_sources_satisfy_the_protocol():
    sources = [human(), ScriptedSource([Constant(0.1)], [Constant(0.2)], v_max=V_MAX),
               RecordedSource([0.0, 1.0], [0.1, 0.2], [0.3, 0.4])]
    for src in sources:
        assert isinstance(src, OperatorSource)
        src.reset(0.01)
        v, w = src.step(5, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        assert type(v) is float and type(w) is float


# -- closed loop on a kinematic robot ---------------------------------------------

def unicycle_run(src, start, h=0.01, t_end=40.0, record=None):
    """A unicycle with a 0.5 s speed lag, 0.37 m/s^2 acceleration limit and 0.1 s turn lag."""
    x, y, th = start
    v = w = 0.0
    for k in range(int(round(t_end / h))):
        t = k * h
        v_ref, w_ref = src.step(k, t, x, y, th, v, w, 0.0)
        if record is not None:
            record.append((t, v_ref, w_ref))
        x += h * v * math.cos(th)
        y += h * v * math.sin(th)
        th += h * w
        v += h * max(-0.37, min(0.37, (v_ref - v) / 0.5))
        w += h * (w_ref - w) / 0.1
    return x, y


@pytest.mark.parametrize("theta0", [-3 * math.pi / 4, math.pi / 4])
def test_closed_loop_robot_reaches_its_goal(theta0):
    goal = (-3.5, -3.5)
    src = human(goal=goal, seed=1)
    x, y = unicycle_run(src, (3.5, 3.5, theta0))
    assert math.hypot(x - goal[0], y - goal[1]) < 0.2
    # slow_radius leaves the lagging robot time to stop on the goal, not past it
    assert math.hypot(x - goal[0], y - goal[1]) < src.params.goal_tolerance


# -- recorded commands ----------------------------------------------------------------

def test_zoh_replay_holds_the_last_row_robustly_to_float_times():
    src = RecordedSource([0.0, 0.3, 0.6], [1.0, 2.0, 3.0], [-1.0, -2.0, -3.0])
    src.reset(0.01)
    at = lambda t: src.step(0, t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert at(-1.0) == (1.0, -1.0)  # before the first row: the first row
    assert at(0.0) == (1.0, -1.0)
    assert at(0.29) == (1.0, -1.0)
    assert at(3 * 0.1) == (2.0, -2.0)  # 0.30000000000000004
    assert at(0.3 - 1e-12) == (2.0, -2.0)  # a float time just under the row counts as reached
    assert at(0.3 - 1e-6) == (1.0, -1.0)
    assert at(0.59) == (2.0, -2.0)
    assert at(99.0) == (3.0, -3.0)


def test_linear_replay_interpolates_and_hits_rows_exactly():
    src = RecordedSource([0.0, 0.3, 0.6], [1.0, 2.0, 0.0], [0.0, 0.3, 0.1], interpolation="linear")
    src.reset(0.01)
    at = lambda t: src.step(0, t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert at(0.15) == pytest.approx((1.5, 0.15), abs=1e-15)
    assert at(0.45) == pytest.approx((1.0, 0.2), abs=1e-15)
    assert at(0.3 - 1e-12) == (2.0, 0.3)
    assert at(0.3) == (2.0, 0.3)
    assert at(-5.0) == (1.0, 0.0)
    assert at(5.0) == (0.0, 0.1)


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite, finite), min_size=1, max_size=30))
def test_csv_round_trip_is_bit_identical(tmp_path_factory, rows):
    times = sorted({r[0] for r in rows})
    v = [r[1] for r in rows][: len(times)]
    w = [r[2] for r in rows][: len(times)]
    path = tmp_path_factory.mktemp("csv") / "c.csv"
    write_recorded_csv(path, np.asarray(times), np.asarray(v), w)  # numpy scalars too
    t2, v2, w2 = read_recorded_csv(path)
    same = lambda a, b: [x.hex() for x in map(float, a)] == [x.hex() for x in b]
    assert same(times, t2) and same(v, v2) and same(w, w2)


@pytest.mark.parametrize("h", [0.01, 0.001])
def test_replaying_a_human_run_reproduces_its_commands_bit_identically(tmp_path, h):
    record = []
    unicycle_run(human(h, goal=(-1.0, 2.0), seed=5), (0.0, 0.0, 0.0), h=h, t_end=5.0, record=record)
    times, v_ref, omega_ref = map(list, zip(*record))
    (tmp_path / "commands").mkdir()
    write_recorded_csv(tmp_path / "commands" / "r.csv", times, v_ref, omega_ref)
    replay, problems = build_source({"type": "recorded", "file": "commands/r.csv"},
                                    scenario_file=tmp_path / "s.toml", key="robots[0].operator", v_max=V_MAX)
    assert problems == []
    replay.reset(h)
    for k, (t, v, w) in enumerate(record):
        assert replay.step(k, k * h, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0) == (v, w)


# -- scripted signals -------------------------------------------------------------------

def test_scripted_components_give_exact_values():
    src = ScriptedSource(
        [Constant(0.1), Step(1.0, 0.2), Ramp(2.0, 4.0, -0.2), Sine(0.05, 0.5, math.pi / 2, 5.0)],
        [Step(0.3, 0.7), Sine(1.0, 0.25)],
        v_max=V_MAX,
    )
    src.reset(0.01)
    at = lambda t: src.step(0, t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert at(0.0) == (0.1, 0.0)
    assert at(0.29) == (0.1, math.sin(2 * math.pi * 0.25 * 0.29))
    assert at(1.0)[0] == 0.1 + 0.2
    assert at(3.0)[0] == 0.1 + 0.2 - 0.1
    assert at(4.0)[0] == 0.1 + 0.2 - 0.2
    assert at(10.0)[0] == pytest.approx(0.1 + 0.2 - 0.2 + 0.05 * math.sin(2 * math.pi * 0.5 * 5.0 + math.pi / 2),
                                        abs=0.0)
    assert at(5.0)[0] == pytest.approx(0.1 + 0.05, abs=1e-16)  # sine starts at t_start with its phase
    assert at(3 * 0.1)[1] == 0.7 + math.sin(2 * math.pi * 0.25 * 3 * 0.1)  # 0.30000000000000004 >= 0.3
    assert at(0.3 - 1e-12)[1] == 0.7 + math.sin(2 * math.pi * 0.25 * (0.3 - 1e-12))


def test_scripted_v_ref_is_clamped_to_v_max_but_omega_is_not():
    src = ScriptedSource([Constant(2.0)], [Constant(-3.0)], v_max=V_MAX)
    src.reset(0.01)
    assert src.step(0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) == (V_MAX, -3.0)
    src = ScriptedSource([Step(0.0, -2.0)], v_max=V_MAX)
    assert src.step(0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) == (-V_MAX, 0.0)
    src, problems = build_source({"type": "scripted", "v_ref": {"type": "step", "t": 1, "value": 0.1}},
                                 scenario_file=pathlib.Path("s.toml"), key="r", v_max=0.0)
    assert problems == [] and src.step(0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) == (0.0, 0.0)


def test_build_scripted_from_toml_table(tmp_path):
    spec = {"type": "scripted", "v_ref": [{"type": "constant", "value": 0.1},
                                          {"type": "ramp", "t_start": 1, "t_end": 2, "value": 0.2}],
            "omega_ref": 0.25}
    src, problems = build_source(spec, scenario_file=tmp_path / "s.toml", key="robots[0].operator", v_max=V_MAX)
    assert problems == []
    src.reset(0.01)
    assert src.step(0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) == (0.1 + 0.1, 0.25)


# -- build_source problem reporting ----------------------------------------------------------

def build(spec, tmp_path, **kw):
    kw.setdefault("v_max", V_MAX)
    return build_source(spec, scenario_file=tmp_path / "scen.toml", key="robots[2].operator", **kw)


def test_every_problem_of_a_human_spec_is_reported(tmp_path):
    spec = {"type": "human", "kh": 200, "k_h": -1.0, "m_d": "heavy", "seed": 1.5,
            "waypoints": [[1, 2], [3]], "reaction_delay": float("nan")}
    src, problems = build(spec, tmp_path)
    assert src is None
    keys = {p.key: p for p in problems}
    assert set(keys) == {f"robots[2].operator.{k}" for k in
                         ("kh", "k_h", "m_d", "seed", "waypoints", "reaction_delay", "goal")}
    assert "did you mean 'k_h'?" in keys["robots[2].operator.kh"].message
    assert keys["robots[2].operator.k_h"].value == -1.0
    assert ">= 0" in keys["robots[2].operator.k_h"].message  # 0 is hands off (docs/operators.md)
    assert keys["robots[2].operator.goal"].value is None
    assert all(p.file == str(tmp_path / "scen.toml") for p in problems)
    assert all(isinstance(p, Problem) for p in problems)


def test_goal_comes_from_the_scenario_unless_given(tmp_path):
    src, problems = build({"type": "human"}, tmp_path, goal_default=(1.0, 2.0))
    assert problems == [] and src.params.goal == (1.0, 2.0)
    src, problems = build({"type": "human", "goal": [3, 4], "seed": 2}, tmp_path, goal_default=(1.0, 2.0))
    assert problems == [] and src.params.goal == (3.0, 4.0) and src.params.seed == 2


def test_type_problems(tmp_path):
    _, problems = build({"type": "humna"}, tmp_path)
    assert len(problems) == 1 and "did you mean 'human'?" in problems[0].message
    _, problems = build({}, tmp_path)
    assert problems[0].key == "robots[2].operator.type" and problems[0].value is None
    _, problems = build("human", tmp_path)
    assert problems[0].key == "robots[2].operator"


def test_scripted_spec_problems_are_all_reported(tmp_path):
    spec = {"type": "scripted", "v_ref": [{"type": "stpe", "t": 1, "value": 1},
                                          {"type": "ramp", "t_start": 2, "t_end": 1, "value": 1},
                                          {"type": "step", "t": "soon", "value": 1, "hight": 2}],
            "omega_ref": "fast", "omega": 1}
    _, problems = build(spec, tmp_path)
    keys = [p.key for p in problems]
    k = "robots[2].operator."
    assert sorted(keys) == sorted([k + "omega", k + "v_ref[0].type", k + "v_ref[1].t_end", k + "v_ref[2].hight",
                                   k + "v_ref[2].t", k + "omega_ref"])
    assert "did you mean 'step'?" in problems[keys.index(k + "v_ref[0].type")].message
    assert "did you mean 'omega_ref'?" in problems[keys.index(k + "omega")].message


def test_bad_csv_lines_are_reported_with_file_line_and_value(tmp_path):
    (tmp_path / "rec.csv").write_text(
        "# recorded by hand\ntime,v_ref,omega_ref\n0.0,0.1,0.0\n0.1,abc,0.0\n0.1,0.2,0.0\n0.05,0.2,0.0\n"
        "0.3,0.2\n0.4,inf,0\n0.5,0.1,0.2\n")
    _, problems = build({"type": "recorded", "file": "rec.csv", "interpolation": "cubic"}, tmp_path)
    csv_file = str(tmp_path / "rec.csv")
    by_line = {p.message.split(":")[0]: p for p in problems if p.file == csv_file}
    assert set(by_line) == {"line 4", "line 6", "line 7", "line 8"}
    assert by_line["line 4"].value == "abc" and "v_ref" in by_line["line 4"].message
    assert by_line["line 6"].value == "0.05" and "increasing" in by_line["line 6"].message
    assert by_line["line 7"].value == "0.3,0.2"
    assert by_line["line 8"].value == "inf"
    assert all(p.key == "robots[2].operator.file" for p in by_line.values())
    others = [p for p in problems if p.file != csv_file]
    assert [p.key for p in others] == ["robots[2].operator.interpolation"]


def test_missing_or_empty_csv_and_bad_header(tmp_path):
    _, problems = build({"type": "recorded", "file": "nope.csv"}, tmp_path)
    assert len(problems) == 1 and "not found" in problems[0].message
    assert problems[0].file == str(tmp_path / "nope.csv") and problems[0].value == "nope.csv"
    (tmp_path / "h.csv").write_text("t,v,w\n0,0,0\n")
    _, problems = build({"type": "recorded", "file": "h.csv"}, tmp_path)
    assert len(problems) == 1 and "header" in problems[0].message and "line 1" in problems[0].message
    (tmp_path / "e.csv").write_text("")
    _, problems = build({"type": "recorded", "file": "e.csv"}, tmp_path)
    assert len(problems) == 1 and "empty" in problems[0].message
    _, problems = build({"type": "recorded"}, tmp_path)
    assert problems[0].key == "robots[2].operator.file" and problems[0].value is None
    with pytest.raises(ScenarioError):
        read_recorded_csv(tmp_path / "h.csv")


def test_many_bad_lines_are_capped_with_a_count(tmp_path):
    (tmp_path / "bad.csv").write_text("time,v_ref,omega_ref\n" + "x,0,0\n" * 50)
    _, problems = build({"type": "recorded", "file": "bad.csv"}, tmp_path)
    assert len(problems) == 21 and "30 more" in problems[-1].message


# -- documentation -----------------------------------------------------------------------

def test_every_parameter_is_documented_with_unit_and_default():
    fields = {f.name: f for f in dataclasses.fields(HumanParameters)}
    assert set(PARAMETERS["human"]) == set(fields)
    doc = HumanParameters.__doc__
    for name, (default, unit, description) in PARAMETERS["human"].items():
        assert f"\n    {name} :" in doc, name
        assert isinstance(unit, str) and description
        if name not in ("goal", "waypoints"):
            assert default == fields[name].default
    assert set(PARAMETERS) == {"recorded", "scripted", "human", "adversarial"}
    for table in [*PARAMETERS.values(), *COMPONENT_PARAMETERS.values()]:
        for name, (_default, unit, description) in table.items():
            assert "|" not in unit + description, name  # rendered into Markdown tables
    assert set(COMPONENT_PARAMETERS) == {"constant", "step", "ramp", "sine"}
    # the documented defaults are what build_source uses
    src, _ = build_source({"type": "human", "goal": [0, 0]}, scenario_file=pathlib.Path("s.toml"),
                          key="r", v_max=V_MAX)
    assert src.params == HumanParameters(goal=(0.0, 0.0))
    spec = {"type": "human", "goal": [0, 0], "k_h": 200, "g": 10, "seed": 0}
    src, _ = build_source(spec, scenario_file=pathlib.Path("s.toml"), key="r", v_max=V_MAX)
    assert src.params == HumanParameters(goal=(0.0, 0.0)) and type(src.params.k_h) is float
    assert PARAMETERS["human"]["veer_max"][0] == 0.8 and PARAMETERS["human"]["f_sat"][0] == 5.0
