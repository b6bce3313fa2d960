"""The master with mock units: time grid, call order, snapshot semantics, errors."""
from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.errors import FMUError, LVCAError, SourceError
from orchestrator.master import Interrupted, Master
from orchestrator.units import COLUMN, Bus, DelayBlock, HapticBlock, SourcesBlock, Unit


class MockPlant(Unit):
    """A kinematic unicycle advanced by exact integration of constant (v, omega)."""

    advances_time = True

    def __init__(self, name, row, log, x0=0.0, fail_at=None, nan_at=None):
        self.name, self.row, self.log = name, row, log
        self.state = [x0, 0.0, 0.0]
        self.fail_at, self.nan_at = fail_at, nan_at
        self.stopped = False
        self.times = []

    def start(self, bus, h, t0):
        self.bus, self.h = bus, h
        self.log.append(("start", self.name))

    def read(self, k):
        self.log.append(("read", self.name, k))
        d = self.bus.data[self.row]
        d[COLUMN["x"]], d[COLUMN["y"]], d[COLUMN["theta"]] = self.state
        d[COLUMN["v"]] = math.nan if k == self.nan_at else d[COLUMN["v_new"]]
        d[COLUMN["omega"]] = d[COLUMN["omega_new"]]

    def step(self, k, t):
        self.log.append(("step", self.name, k))
        self.times.append(t)
        if k == self.fail_at:
            raise FMUError(f"robot {self.name!r} doStep returned Error at t = {t} s")
        d = self.bus.data[self.row]
        self.state[0] += d[COLUMN["v_new"]] * self.h

    def stop(self):
        self.stopped = True


class LoggingBlock(Unit):
    def __init__(self, name, log, fn=None):
        self.name, self.log, self.fn = name, log, fn
        self.stopped = False

    def start(self, bus, h, t0):
        self.bus = bus

    def step(self, k, t):
        self.log.append(("step", self.name, k))
        if self.fn:
            self.fn(self.bus, k, t)

    def stop(self):
        self.stopped = True


class ConstantSource:
    def __init__(self, v, w=0.0, nan_at=None):
        self.v, self.w, self.nan_at = v, w, nan_at
        self.calls = []

    def reset(self, h):
        self.calls.clear()

    def step(self, k, t, x, y, theta, v, omega, force):
        self.calls.append((k, t, x, force))
        if k == self.nan_at:
            return math.nan, 0.0
        return self.v, self.w


def passthrough(bus, k, t):
    bus["v_new"][:] = bus["v_ref"]
    bus["omega_new"][:] = bus["omega_ref"]


def make(n_steps=10, h=0.1, t0=0.0, **plant_kw):
    log = []
    bus = Bus(["a", "b"])
    plants = [MockPlant("a", 0, log, **plant_kw), MockPlant("b", 1, log, x0=5.0)]
    sources = SourcesBlock([ConstantSource(0.5), ConstantSource(-0.5)])
    blocks = [sources, LoggingBlock("filter", log, passthrough)]
    # plants first in the list: the master must still step the blocks first
    master = Master(plants + blocks, bus, h, t0)
    return master, log, plants, sources


@pytest.mark.parametrize("h,n", [(0.01, 1000), (0.001, 3000), (0.1, 7)])
def test_time_grid_is_integer_steps_times_h(h, n):
    master, _, plants, _ = make(n_steps=n, h=h, t0=3.0)
    result = master.run(n)
    assert result.completed
    assert len(result.times) == n + 1
    assert np.array_equal(result.times, 3.0 + np.arange(n + 1) * h)
    # what the plants were told is the same grid, exactly, never accumulated
    assert plants[0].times == [3.0 + k * h for k in range(n)]
    assert result.times[-1] == 3.0 + n * h


def test_call_order_per_step():
    master, log, _, _ = make()
    master.run(2)
    steps = [e for e in log if e[0] != "start"]
    per_step = [
        ("read", "a", 0), ("read", "b", 0), ("step", "filter", 0), ("step", "a", 0), ("step", "b", 0),
        ("read", "a", 1), ("read", "b", 1), ("step", "filter", 1), ("step", "a", 1), ("step", "b", 1),
        # the last point is read and computed, but the plants do not advance past t_end
        ("read", "a", 2), ("read", "b", 2), ("step", "filter", 2),
    ]
    assert steps == per_step


def test_record_holds_snapshot_and_commands_of_the_same_point():
    master, _, _, _ = make(h=0.1)
    result = master.run(5)
    x = result.signal("x")[:, 0]
    # plant a starts still (commands reach it at k = 0) and then moves 0.5 m/s * 0.1 s per step
    assert np.allclose(x, 0.05 * np.arange(6))
    assert np.all(result.signal("v_new")[:, 0] == 0.5)
    assert np.all(result.signal("v_ref")[:, 1] == -0.5)


def test_snapshot_is_frozen_and_order_free():
    """A block reads every robot's state from the same snapshot, whatever the order."""
    seen = []

    def peek(bus, k, t):
        seen.append(bus["x"].copy())
        passthrough(bus, k, t)

    def run(order):
        log = []
        names = ["a", "b"] if order == 0 else ["b", "a"]
        bus = Bus(names)
        x0 = {"a": 0.0, "b": 5.0}
        plants = [MockPlant(n, i, log, x0=x0[n]) for i, n in enumerate(names)]
        sources = SourcesBlock([ConstantSource({"a": 0.5, "b": -0.5}[n]) for n in names])
        return Master([sources, LoggingBlock("f", log, peek)] + plants, bus, 0.1).run(4)

    r0, r1 = run(0), run(1)
    assert np.array_equal(r0.signals[:, 0], r1.signals[:, 1])
    assert np.array_equal(r0.signals[:, 1], r1.signals[:, 0])
    # every snapshot seen by the filter equals what was recorded for that step
    assert np.array_equal(np.array(seen[:5]), r0.signal("x"))


def test_sources_gated_by_start_delay_and_see_previous_force():
    log = []
    bus = Bus(["a"])
    src = ConstantSource(0.3)

    def force(bus, k, t):
        passthrough(bus, k, t)
        bus["force"][:] = 10.0 + k

    master = Master([SourcesBlock([src], t_start=0.3), LoggingBlock("f", log, force), MockPlant("a", 0, log)], bus, 0.1)
    result = master.run(6)
    assert [c[0] for c in src.calls] == [3, 4, 5, 6]
    assert [c[1] for c in src.calls] == [k * 0.1 for k in (3, 4, 5, 6)]
    # the force a source perceives is the one computed at the previous point
    assert [c[3] for c in src.calls] == [12.0, 13.0, 14.0, 15.0]
    assert np.array_equal(result.signal("v_ref")[:, 0], [0, 0, 0, 0.3, 0.3, 0.3, 0.3])


def test_failing_plant_stops_run_and_keeps_rows():
    master, _, plants, _ = make(fail_at=4)
    result = master.run(10)
    assert isinstance(result.error, FMUError)
    assert "'a'" in str(result.error)
    # rows 0..4 are kept: row 4 holds the commands the failing step was given
    assert len(result.times) == 5
    assert not result.completed
    assert all(p.stopped for p in plants)


def test_nan_plant_output_names_robot_signal_and_time():
    master, _, _, _ = make(nan_at=3)
    result = master.run(10)
    assert isinstance(result.error, FMUError)
    msg = str(result.error)
    assert "'a'" in msg and "'v'" in msg and "t = 0.3 s" in msg
    assert len(result.times) == 3


def test_nan_from_source_is_a_source_error():
    log = []
    bus = Bus(["a"])
    master = Master([SourcesBlock([ConstantSource(0.3, nan_at=2)]), LoggingBlock("f", log, passthrough),
                     MockPlant("a", 0, log)], bus, 0.1)
    result = master.run(10)
    assert isinstance(result.error, SourceError)
    assert "'a'" in str(result.error) and "t=0.2" in str(result.error)
    assert len(result.times) == 2


def test_unexpected_exception_is_wrapped_with_unit_and_time():
    log = []
    bus = Bus(["a"])

    def boom(bus, k, t):
        if k == 3:
            raise ZeroDivisionError("bad")
        passthrough(bus, k, t)

    master = Master([LoggingBlock("filter", log, boom), MockPlant("a", 0, log)], bus, 0.5)
    result = master.run(10)
    assert isinstance(result.error, LVCAError)
    assert "'filter'" in str(result.error) and "t = 1.5 s" in str(result.error)
    assert isinstance(result.error.__cause__, ZeroDivisionError)


def test_ctrl_c_is_an_interruption_with_rows_kept():
    log = []
    bus = Bus(["a"])

    def interrupt(bus, k, t):
        if k == 5:
            raise KeyboardInterrupt
        passthrough(bus, k, t)

    blk = LoggingBlock("f", log, interrupt)
    plant = MockPlant("a", 0, log)
    result = Master([blk, plant], bus, 0.1).run(10)
    assert isinstance(result.error, Interrupted)
    assert len(result.times) == 5
    assert plant.stopped and blk.stopped


def test_delay_block_shifts_by_whole_steps():
    bus = Bus(["a"])
    delay = DelayBlock(0.3)
    delay.start(bus, 0.1, 0.0)
    out = []
    for k in range(8):
        bus["v_filter"][:] = k + 1.0
        bus["omega_filter"][:] = -(k + 1.0)
        delay.step(k, k * 0.1)
        out.append((bus["v_new"][0], bus["omega_new"][0]))
    assert out == [(0, 0)] * 3 + [(k + 1.0, -(k + 1.0)) for k in range(5)]
    with pytest.raises(ValueError, match="whole number of steps"):
        DelayBlock(0.25).start(bus, 0.1, 0.0)


def test_haptic_block_is_eq_14():
    bus = Bus(["a", "b"])
    bus["v_ref"][:] = [0.5, -0.4]
    bus["v_filter"][:] = [0.2, -0.1]
    blk = HapticBlock(25.0)
    blk.start(bus, 0.01, 0.0)
    blk.step(0, 0.0)
    assert np.allclose(bus["force"], [-25 * 0.3, 25 * 0.3])
