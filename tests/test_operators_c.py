"""The human-operator model in C (orchestrator._operators) against the Python class, bit for bit.

HumanOperator is the reference; ``human_fleet`` steps many of them in C. On
random parameters and random trajectories every command and, after
``sync()``, every piece of state must be identical (``repr`` equality, so
-0.0 and 0.0 differ), including the generators' states.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings, strategies as st

from orchestrator import operators
from orchestrator.errors import SourceError
from orchestrator.operators import HumanOperator, HumanParameters, human_fleet
from orchestrator.units import COLUMN, SIGNALS

pytestmark = pytest.mark.skipif(operators._operators is None, reason="orchestrator._operators is not built")

ROOT = Path(__file__).resolve().parent.parent
COLUMNS = tuple(COLUMN[s] for s in ("x", "y", "theta", "force", "v_ref", "omega_ref"))
STATE = ("_started", "_k_prev", "_calls", "_q", "_qd", "_q_star", "_v_star", "_ring_x", "_ring_y",
         "_ring_theta", "_ring_force", "_ring_i", "_target_i", "_done", "_nv", "_nw", "_noise_m",
         "_normal_i", "_blocked", "_free", "_held", "_unblocking", "_turn", "_turn_side")


def same(a, b) -> bool:
    """Bit-identical floats (or containers of them): repr tells -0.0 from 0.0."""
    return repr(a) == repr(b)


def assert_same_state(py: HumanOperator, c: HumanOperator) -> None:
    for name in STATE:
        assert same(getattr(py, name), getattr(c, name)), name
    # the C model may hold the block it drew, Python the same block: same numbers from the index on
    assert same(py._normals[py._normal_i:], c._normals[c._normal_i:])
    assert py._rng.bit_generator.state == c._rng.bit_generator.state


def make(params: HumanParameters, v_max: float, h: float) -> HumanOperator:
    op = HumanOperator(params, v_max=v_max)
    op.reset(h)
    return op


class Pair:
    """n Python models and their n twins in one C fleet, on one bus."""

    def __init__(self, params: list[HumanParameters], v_max: list[float], h: float, rows=None):
        self.py = [make(p, v, h) for p, v in zip(params, v_max)]
        self.twins = [make(p, v, h) for p, v in zip(params, v_max)]
        n = len(params)
        self.rows = list(range(n)) if rows is None else rows
        self.data = np.zeros((max(self.rows) + 1 if self.rows else 1, len(SIGNALS)))
        self.fleet = human_fleet(self.twins, self.rows, self.data, COLUMNS)

    def step(self, k: int, inputs: list[tuple[float, float, float, float]]) -> None:
        d = self.data
        for r, (x, y, th, f) in zip(self.rows, inputs):
            d[r, COLUMN["x"]], d[r, COLUMN["y"]], d[r, COLUMN["theta"]], d[r, COLUMN["force"]] = x, y, th, f
        bad_c = self.fleet.step(k)
        bad_py = -1
        for i, (op, (x, y, th, f)) in enumerate(zip(self.py, inputs)):
            v, w = op.step(k, k * 0.01, x, y, th, 0.0, 0.0, f)
            assert same(v, float(d[self.rows[i], COLUMN["v_ref"]])), (k, i, "v_ref")
            assert same(w, float(d[self.rows[i], COLUMN["omega_ref"]])), (k, i, "omega_ref")
            if not (math.isfinite(v) and math.isfinite(w)):
                bad_py = i
                break
        assert bad_c == bad_py

    def check_state(self) -> None:
        self.fleet.sync()
        for py, c in zip(self.py, self.twins):
            assert_same_state(py, c)


# -- strategies ---------------------------------------------------------------

coord = st.floats(-20.0, 20.0, allow_nan=False)
point = st.tuples(coord, coord)


@st.composite
def parameters(draw):
    kw = dict(
        goal=draw(point),
        waypoints=tuple(draw(st.lists(point, max_size=4))),
        waypoint_tolerance=draw(st.sampled_from([0.3, 1.0, 3.0, 1e-3])),
        goal_tolerance=draw(st.sampled_from([0.05, 0.0, 0.5, 2.0])),
        slow_radius=draw(st.sampled_from([1.0, 0.1, 5.0, 30.0])),
        k_theta=draw(st.sampled_from([1.5, 0.0, 10.0, 0.3])),
        omega_max=draw(st.sampled_from([1.0, 0.2, 5.0])),
        veer_max=draw(st.sampled_from([0.8, 0.0, -0.5, 3.0])),
        f_sat=draw(st.sampled_from([5.0, 0.5, 50.0])),
        g=draw(st.sampled_from([10.0, 1.0, 37.5])),
        q_max=draw(st.sampled_from([0.05, 0.001, 0.5])),
        m_d=draw(st.sampled_from([0.2, 0.05, 2.0])),
        k_h=draw(st.sampled_from([200.0, 20.0, 2000.0])),
        b_h=draw(st.sampled_from([10.0, 0.0, 40.0, 0.4])),
        b_d=draw(st.sampled_from([1.0, 0.0, 3.0])),
        reaction_delay=draw(st.sampled_from([0.2, 0.0, 0.004, 0.05])),
        noise_v=draw(st.sampled_from([0.01, 0.0, 0.3])),
        noise_omega=draw(st.sampled_from([0.02, 0.0, 0.5])),
        noise_tau=draw(st.sampled_from([0.1, 0.0, 1.0])),
        noise_step=draw(st.sampled_from([0.01, 0.001, 0.003, 0.05])),
        seed=draw(st.integers(0, 2**32)),
        # short patience and release times, so that the 1-120 steps turn and release
        unblock_force=draw(st.sampled_from([2.0, 0.0, 10.0])),
        patience=draw(st.sampled_from([3.0, math.inf, 0.0, 0.02, 0.3])),
        unblock_max=draw(st.sampled_from([math.pi / 2, 0.3, math.pi])),
        unblock_rate=draw(st.sampled_from([0.5, 5.0, 100.0])),
        unblock_release=draw(st.sampled_from([2.0, 0.0, 0.05])),
    )
    return HumanParameters(**kw)


force = st.one_of(st.just(0.0), st.just(-0.0), st.floats(-60.0, 60.0, allow_nan=False),
                  st.sampled_from([1e3, -1e3, 5.0, -5.0]))


@st.composite
def runs(draw):
    """Parameters of 1-3 models, a step, a first k, and per-step inputs along paths to the targets."""
    n = draw(st.integers(1, 3))
    params = [draw(parameters()) for _ in range(n)]
    v_max = [draw(st.sampled_from([0.5, 0.0, 2.0])) for _ in range(n)]
    h = draw(st.sampled_from([0.01, 0.001, 0.02, 0.05, 0.0025, 0.013]))
    k0 = draw(st.integers(0, 1000))
    steps = draw(st.integers(1, 120))
    rng = np.random.default_rng(draw(st.integers(0, 2**32)))
    inputs = []
    for p in params:
        # a path from somewhere through the waypoints to the goal, with jitter: targets get reached
        stops = [tuple(rng.uniform(-20, 20, 2))] + list(p.waypoints) + [p.goal]
        s = np.linspace(0.0, len(stops) - 1, steps)
        xy = np.array([np.interp(s, range(len(stops)), [q[c] for q in stops]) for c in (0, 1)]).T
        xy += rng.normal(0.0, 0.05, xy.shape) * rng.integers(0, 2)
        theta = rng.uniform(-7.0, 7.0) + np.cumsum(rng.normal(0.0, 0.3, steps))
        forces = [draw(force) for _ in range(min(steps, 8))]
        f = np.array([forces[j % len(forces)] for j in range(steps)])
        inputs.append([(float(a), float(b), float(c), float(d)) for (a, b), c, d in zip(xy, theta, f)])
    return params, v_max, h, k0, [list(row) for row in zip(*inputs)]


# -- the comparison -----------------------------------------------------------

# 100 random runs of up to 3 models and 120 steps (each a few tens of ms), besides the explicit example
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(runs())
@example((  # the defaults on the paper's first robot, at h = 1 ms
    [HumanParameters(goal=(-3.5, -3.5), seed=1)], [0.5], 0.001, 300,
    [[(3.5 - 0.001 * j, 3.5 - 0.001 * j, -2.356194490192345, -0.0 if j % 7 else -3.0)] for j in range(200)]))
def test_c_model_equals_python_model_bit_for_bit(run):
    params, v_max, h, k0, inputs = run
    pair = Pair(params, v_max, h)
    for j, row in enumerate(inputs):
        pair.step(k0 + j, row)
    pair.check_state()


@settings(max_examples=60, deadline=None)
@given(runs(), st.integers(0, 120))
def test_python_and_c_can_take_turns(run, switch):
    """C continues a model Python stepped, and Python one C stepped (through sync)."""
    params, v_max, h, k0, inputs = run
    py = [make(p, v, h) for p, v in zip(params, v_max)]
    other = [make(p, v, h) for p, v in zip(params, v_max)]
    data = np.zeros((len(params), len(SIGNALS)))
    for j, row in enumerate(inputs):
        k = k0 + j
        expected = [op.step(k, 0.0, x, y, th, 0.0, 0.0, f) for op, (x, y, th, f) in zip(py, row)]
        if j == switch:  # from here on C, on the state Python left
            fleet = human_fleet(other, range(len(other)), data, COLUMNS)
        if j < switch:
            got = [op.step(k, 0.0, x, y, th, 0.0, 0.0, f) for op, (x, y, th, f) in zip(other, row)]
        else:
            for i, (x, y, th, f) in enumerate(row):
                data[i, COLUMNS[:4]] = x, y, th, f
            fleet.step(k)
            got = [(float(data[i, COLUMNS[4]]), float(data[i, COLUMNS[5]])) for i in range(len(row))]
        assert same(expected, got), (j, k)
    if switch < len(inputs):
        fleet.sync()
    # and Python goes on from the state C wrote back
    k = k0 + len(inputs)
    for a, b in zip(py, other):
        assert_same_state(a, b)
        assert same(a.step(k, 0.0, 1.0, 2.0, 0.5, 0.0, 0.0, -1.0), b.step(k, 0.0, 1.0, 2.0, 0.5, 0.0, 0.0, -1.0))


def test_rows_are_any_rows_of_the_bus():
    params = [HumanParameters(goal=(5.0, 1.0), seed=s) for s in (3, 4)]
    pair = Pair(params, [0.5, 0.5], 0.01, rows=[3, 1])
    for k in range(50):
        pair.step(k, [(0.01 * k, 0.0, 0.1, -1.0), (0.0, 0.02 * k, -0.1, 0.0)])
    pair.check_state()
    assert not pair.data[[0, 2]].any()  # other rows untouched


def test_non_finite_commands_name_the_first_model_and_stop_the_fleet():
    params = [HumanParameters(goal=(5.0, 1.0), seed=s, reaction_delay=0.0) for s in (1, 2, 3)]
    pair = Pair(params, [0.5, 0.5, 0.5], 0.01)
    pair.step(0, [(0.0, 0.0, 0.0, 0.0)] * 3)
    # an infinite force throws the handle to NaN (inf - inf) on the second model
    pair.step(1, [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, math.inf), (0.0, 0.0, 0.0, 0.0)])


def test_called_out_of_sequence_raises_source_error():
    op = make(HumanParameters(goal=(1.0, 1.0)), 0.5, 0.01)
    data = np.zeros((1, len(SIGNALS)))
    fleet = human_fleet([op], [0], data, COLUMNS)
    fleet.step(5)
    with pytest.raises(SourceError, match="called at step 7 after step 5"):
        fleet.step(7)


def test_a_domain_error_is_python_s():
    """math.remainder(inf, tau) raises ValueError in Python; so does the C model."""
    p = HumanParameters(goal=(1.0, 1.0), veer_max=-1.5e308, reaction_delay=0.0)
    py, c = make(p, 0.5, 0.01), make(p, 0.5, 0.01)
    fleet = human_fleet([c], [0], np.full((1, len(SIGNALS)), -1.5e308), COLUMNS)
    with pytest.raises(ValueError, match="math domain error"):
        py.step(0, 0.0, -1.5e308, -1.5e308, -1.5e308, 0.0, 0.0, -1.5e308)
    with pytest.raises(ValueError, match="math domain error"):
        fleet.step(0)


def test_fleet_refuses_unreset_or_repeated_models():
    op = HumanOperator(HumanParameters(goal=(1.0, 1.0)), v_max=0.5)
    data = np.zeros((2, len(SIGNALS)))
    with pytest.raises(SourceError, match="before reset"):
        human_fleet([op], [0], data, COLUMNS)
    op.reset(0.01)
    with pytest.raises(ValueError, match="once"):
        human_fleet([op, op], [0, 1], data, COLUMNS)
    with pytest.raises(IndexError):
        human_fleet([op], [2], data, COLUMNS)


@pytest.mark.parametrize("y, x", [(2.0, 0.0), (-2.0, -0.0), (0.0, -3.0), (-0.0, -3.0), (0.0, 3.0),
                                  (-0.0, 2.0), (1e-300, -1.0)])
def test_bearing_special_cases_as_python(y, x):
    """Zero differences in the bearing atan2(dy, dx): signed zeros and pi, as math.atan2 gives them."""
    p = HumanParameters(goal=(x, y), reaction_delay=0.0, noise_v=0.0, noise_omega=0.0, goal_tolerance=0.0,
                        k_theta=1.0, omega_max=10.0)
    pair = Pair([p], [0.5], 0.01)
    pair.step(0, [(0.0, 0.0, 0.3, 0.0)])
    pair.step(1, [(-0.0, -0.0, -0.3, -0.0)])
    pair.check_state()


def test_a_co_simulation_is_the_same_with_the_c_models_and_the_python_models():
    """The paper's scenario through the master: SourcesBlock with the fleet, and with each
    model called in Python, give the same rows bit for bit, and leave the same model states."""
    from orchestrator.fmu import FMUCache
    from orchestrator.master import Master
    from orchestrator.run import build_units
    from orchestrator import load_scenario
    from orchestrator.units import SourcesBlock

    results = []
    for compiled in (True, False):
        scenario = load_scenario(ROOT / "scenarios" / "paper_four_robots.toml", h=0.01, t_end=12.0)
        cache = FMUCache()
        try:
            units, bus = build_units(scenario, cache)
            units[0] = SourcesBlock(units[0].sources, t_start=units[0].t_start, compiled=compiled)
            result = Master(units, bus, scenario.h).run(scenario.n_steps)
        finally:
            cache.close()
        assert result.error is None
        assert (units[0]._fleet is not None) == compiled
        results.append((result.signals, [r.source for r in scenario.robots]))
    (a, ops_c), (b, ops_py) = results
    assert a.tobytes() == b.tobytes()
    for c, py in zip(ops_c, ops_py):
        assert_same_state(py, c)


@pytest.mark.parametrize("compiled", [True, False])
def test_sources_block_names_the_robot_whose_model_gives_non_finite_commands(compiled):
    """The same SourceError with the fleet as with the models called one by one."""
    from orchestrator.operators import ScriptedSource, Constant
    from orchestrator.units import Bus, SourcesBlock

    bus = Bus(["a", "b", "c"])
    sources = [ScriptedSource([Constant(0.1)], v_max=0.5),
               make(HumanParameters(goal=(5.0, 0.0), reaction_delay=0.0), 0.5, 0.01),
               make(HumanParameters(goal=(0.0, 5.0), reaction_delay=0.0), 0.5, 0.01)]
    block = SourcesBlock(sources, compiled=compiled)
    block.start(bus, 0.01, 0.0)
    assert (block._fleet is not None) == compiled
    block.step(0, 0.0)
    bus["force"][2] = math.inf  # inf - inf in the handle: NaN commands for robot c
    with pytest.raises(SourceError, match=r"robot 'c' returned v_ref=nan, omega_ref=.* \(step 1\)"):
        block.step(1, 0.01)
    assert bus["v_ref"][0] == 0.1
    block.stop()
