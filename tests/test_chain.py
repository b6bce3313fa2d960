"""The C step (orchestrator.chain, csrc/step.c) against the Python master, its reference: the
same rows bit for bit (np.array_equal, NaN-aware) and the same errors, on every shipped
scenario, on variants that reach every block C takes (delay ring, device layer, links, the
paper filter with obstacles, method none) and those it calls back (ORCA, links, scripted and
local-device operators), on a foreign FMI 3.0 plant with its own names and units, and on a
plant that fails or diverges mid-run."""
from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from _foreign_fmus import SKID_PORTS, skidbot
from _fault_fmu import write_fault_scenario
from orchestrator import chain, load_scenario
from orchestrator.avoidance import prepare
from orchestrator.avoidance.lvca import LVCABlock
from orchestrator.fmu import FMUCache
from orchestrator.master import EndRun, Master, MemoryRecorder
from orchestrator.run import build_units
from orchestrator.units import Unit

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "scenarios").glob("**/*.toml"))
PAPER = tomllib.loads((ROOT / "scenarios" / "paper_four_robots.toml").read_text())


def _units(scenario):
    cache = FMUCache()
    prepare(scenario)
    units, bus = build_units(scenario, cache)
    return units, bus, cache


def run_both(source, *, t_end=None, base_dir=None, edit=None, recorder=None, expect_c=True):
    """The scenario run by the Python master and by the C step: (python, c) RunResults, and the C
    run's chain (None when it ran the Python loop). ``edit(units, bus)`` changes the units first."""
    results, chains = [], []
    for mode in ("python", "c"):
        with pytest.MonkeyPatch.context() as mp:
            mp.setenv(chain.STEP_ENV, mode)
            scenario = load_scenario(source, t_end=t_end, base_dir=base_dir)
            units, bus, cache = _units(scenario)
            try:
                if edit is not None:
                    units = edit(units, bus)
                master = Master(units, bus, scenario.h)
                rec = None if recorder is None else recorder(scenario.n_steps + 1, bus.data.shape)
                results.append(master.run(scenario.n_steps, recorder=rec))
                if rec is not None:
                    results[-1].signals = rec.data[: rec.rows]
                chains.append(master.chain)
            finally:
                cache.close()
    py, c = results
    assert chains[0] is None
    assert (chains[1] is not None) == expect_c
    return py, c, chains[1]


def assert_same(py, c):
    assert py.signals.shape == c.signals.shape
    assert np.array_equal(py.signals, c.signals, equal_nan=True)
    assert py.signals.tobytes() == c.signals.tobytes()  # -0.0 and NaN payloads too
    assert np.array_equal(py.times, c.times)
    assert (py.rows, py.ended) == (c.rows, c.ended)
    assert type(py.error) is type(c.error)
    assert str(py.error) == str(c.error)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_scenario_gives_the_python_masters_rows(path):
    text = tomllib.loads(path.read_text())
    operators = {r.get("operator", {}).get("type") for r in text.get("robots", [])}
    # a live operator is refused before the run, the same way by both
    py, c, ch = run_both(path, t_end=min(text.get("t_end", 12.0), 12.0), expect_c="live" not in operators)
    assert_same(py, c)
    if "live" not in operators:
        assert py.completed and len(py.signals) == py.n_steps + 1
        assert ch.in_c[1:] == [True, True, True]  # the filter, the haptic block and the delay in C


def _paper(**top) -> dict:
    d = copy.deepcopy(PAPER)
    d.update(top)
    return d


def _filter(d: dict, **keys) -> dict:
    d["filter"].update(keys)
    return d


def _robots(d: dict, **keys) -> dict:
    for r in d["robots"]:
        r.update(copy.deepcopy(keys))
    return d


VARIANTS = {
    # the ring of a 50 ms transport delay, the paper filter
    "delay_paper": lambda: _filter(_paper(delay=0.05), variant="paper"),
    # the device layer: saturation and the passivity controller (haptics/layer.py) in C
    "tdpa_falcon": lambda: _paper(haptic={"passivity": "tdpa", "device": "falcon"}),
    # links: the blocks run in views (called back), the station's layer with them
    "links_robot": lambda: _robots(_paper(haptic={"passivity": "tdpa", "device": "falcon"}),
                                   delays={"command": {"delay": 0.05, "jitter": 0.02},
                                           "feedback": {"delay": 0.03}}),
    "links_operator": lambda: _robots(_filter(_paper(), site="operator"), delays={"command": {"delay": 0.04}}),
    # a device that renders locally: its station is called back, the layer of the others in C
    "local_device": lambda: _paper(haptic={"passivity": "tdpa", "device": {"f_max": 3.0, "rate": 500.0}}),
    "orca": lambda: _filter(_paper(), method="orca"),
    "none": lambda: _filter(_paper(), method="none"),
}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_variants_give_the_python_masters_rows(name, tmp_path):
    py, c, ch = run_both(VARIANTS[name](), t_end=12.0, base_dir=tmp_path)
    assert_same(py, c)
    assert py.completed
    if name in ("delay_paper", "tdpa_falcon", "none"):
        assert ch.in_c[1:] == [True, True, True]
    if name in ("delay_paper", "none"):
        assert ch.in_c[0]  # the C human-operator fleet (the falcon's handle is stepped in Python)
    if name == "orca":
        assert ch.in_c == [True, False, True, True]


def test_a_recorder_without_buffer_gets_every_row_through_row(tmp_path):
    class RowsOnly:
        def __init__(self, n_rows, shape):
            self.data, self.rows = np.empty((n_rows, *shape)), 0

        def row(self, data):
            self.data[self.rows] = data
            self.rows += 1

    class Small(MemoryRecorder):  # blocks of 7 rows: a run crosses many of them
        def buffer(self):
            return self.data[self.rows : self.rows + 7]

    d = _filter(_paper(delay=0.03), variant="paper")
    py, c, _ = run_both(d, t_end=6.0, base_dir=tmp_path, recorder=RowsOnly)
    assert_same(py, c)
    py2, c2, _ = run_both(d, t_end=6.0, base_dir=tmp_path, recorder=Small)
    assert_same(py2, c2)
    assert np.array_equal(c.signals, c2.signals)


@pytest.fixture(scope="module")
def skid(tmp_path_factory) -> Path:
    return skidbot(tmp_path_factory.mktemp("skidbot") / "SkidBot.fmu")


def test_a_foreign_fmi3_plant_with_its_own_names_and_units(skid, tmp_path):
    """SkidBot (FMI 3.0, km/h and deg, no yaw-rate output: the scaled ports and the omega
    estimate of FMUPlant) beside a Unicycle."""
    lines = ['name = "skid"', "h = 0.01", "t_end = 6.0", "start_delay = 0.0", "[filter]", 'variant = "paper"']
    for name, x, heading, fmu, ports in (("s1", -2.0, 0.0, skid, SKID_PORTS), ("u2", 2.0, 180.0, None, None)):
        lines += ["[[robots]]", f'name = "{name}"', f"goal = [{-x}, 0.0]"]
        if fmu is None:
            lines += ['fmu = "{fmus}/2.0/Unicycle.fmu"', "[robots.parameters]", f"x0 = {x}",
                      f"theta0 = {float(np.radians(heading))!r}"]
        else:
            lines += [f'fmu = "{fmu}"', "[robots.parameters]", f"init_x = {x}", f"init_heading = {heading}",
                      "[robots.ports]", ports]
        lines += ["[robots.operator]", 'type = "scripted"', "v_ref = 0.4",
                  'omega_ref = { type = "sine", amplitude = 0.3, frequency = 0.5 }']
    path = tmp_path / "skid.toml"
    path.write_text("\n".join(lines) + "\n")
    py, c, ch = run_both(path)
    assert_same(py, c)
    assert py.completed
    assert not all(ch.fleet.plants[i]._direct for i in range(2))  # the scaled path was taken


@pytest.mark.parametrize("fault", ["error_at", "nan_at"])
def test_a_plant_that_fails_mid_run_gives_the_same_error_and_rows(fault_fmu, tmp_path, fault):
    path = write_fault_scenario(tmp_path / "fault.toml", fault_fmu, {fault: 0.5}, robots=3, t_end=1.0)
    py, c, _ = run_both(path)
    assert_same(py, c)
    assert py.error is not None and not py.completed and 0 < py.rows < py.n_steps + 1


class Boom(Unit):
    """A user's zero-time unit: raises ``exc`` at step ``at``."""

    name = "boom"

    def __init__(self, at, exc):
        self.at, self.exc = at, exc

    def step(self, k, t):
        if k == self.at:
            raise self.exc


@pytest.mark.parametrize("exc", [ValueError("bad value"), EndRun("the operators are done")],
                         ids=["error", "end"])
def test_a_user_unit_is_called_back_at_its_place(exc, tmp_path):
    d = _filter(_paper(), variant="paper")
    py, c, ch = run_both(d, t_end=5.0, base_dir=tmp_path, edit=lambda units, bus: units[:2] + [Boom(123, exc)]
                         + units[2:])
    assert_same(py, c)
    assert ch.in_c == [True, True, False, True, True]
    assert py.rows == 123


def test_inputs_the_kernel_refuses_are_worded_by_the_block(tmp_path):
    def zero_radius(units, bus):
        for u in units:
            if isinstance(u, LVCABlock):
                u.radius = np.zeros(len(bus))
        return units

    d = _filter(_paper(), variant="paper")
    py, c, _ = run_both(d, t_end=1.0, base_dir=tmp_path, edit=zero_radius)
    assert_same(py, c)
    assert "radius" in str(py.error) and py.rows == 0


def test_lvca_step_python_selects_the_python_master(monkeypatch):
    monkeypatch.setenv(chain.STEP_ENV, "python")
    assert not chain.selected()
    monkeypatch.setenv(chain.STEP_ENV, "fast")
    with pytest.raises(ValueError, match="LVCA_STEP"):
        chain.selected()


def test_a_subclass_that_overrides_row_only_gets_its_rows_through_row(tmp_path):
    """(the sweep's SharedRows counts its rows in row(): the C step must call it)"""
    class Counting(MemoryRecorder):
        calls = 0

        def row(self, data):
            super().row(data)
            type(self).calls += 1

    py, c, _ = run_both(_filter(_paper(), variant="paper"), t_end=1.0, base_dir=tmp_path, recorder=Counting)
    assert_same(py, c)
    assert Counting.calls == 2 * len(py.signals)
    assert chain._buffered(MemoryRecorder(1, (1, 1))) and not chain._buffered(Counting(1, (1, 1)))


def test_isolated_plants_run_the_python_loop(tmp_path):
    py, c, _ = run_both(_filter(_paper(isolation="process"), variant="paper"), t_end=1.0, base_dir=tmp_path,
                        expect_c=False)
    assert_same(py, c)
    assert py.completed


def test_non_finite_commands_of_the_c_operator_fleet(tmp_path):
    import math

    from orchestrator.units import SourcesBlock

    def nan_goal(units, bus):
        sources = next(u for u in units if isinstance(u, SourcesBlock))
        op = sources.sources[2]
        params = copy.copy(op.params)
        object.__setattr__(params, "goal", (math.nan, math.nan))  # past the parameters' own check
        op.params = params
        return units

    py, c, ch = run_both(_filter(_paper(), variant="paper"), t_end=5.0, base_dir=tmp_path, edit=nan_goal)
    assert_same(py, c)
    assert ch.in_c[0] and "robot3" in str(py.error) and "omega_ref=nan" in str(py.error)


def test_the_master_says_which_step_it_computes(tmp_path):
    seen = []

    class Spy(Unit):
        name = "spy"

        def __init__(self, master_of):
            self.master_of = master_of

        def step(self, k, t):
            seen.append((k, self.master_of[0].current_step))

    holder = []

    def edit(units, bus):
        return units + [Spy(holder)]

    real = Master.__init__

    def init(self, *a, **kw):
        real(self, *a, **kw)
        holder[:] = [self]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Master, "__init__", init)
        run_both(_filter(_paper(), variant="paper"), t_end=0.2, base_dir=tmp_path, edit=edit)
    assert seen == [(k, k) for k in range(21)] * 2


from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(h=st.sampled_from([0.005, 0.01, 0.02]), delay_steps=st.integers(0, 4),
       variant=st.sampled_from(["paper", "safe"]), passivity=st.sampled_from([None, "none", "tdpa"]),
       k_v=st.floats(0.0, 60.0), start_delay=st.sampled_from([0.0, 0.5, 3.0]),
       shift=st.floats(-0.5, 0.5))
def test_random_settings_give_the_python_masters_rows(tmp_path, h, delay_steps, variant, passivity, k_v,
                                                       start_delay, shift):
    d = _filter(_paper(h=h, delay=delay_steps * h, start_delay=start_delay), variant=variant, k_v=k_v)
    if passivity is not None:
        d["haptic"] = {"passivity": passivity, "device": "falcon"}
    d["robots"][0]["parameters"]["x0"] += shift
    py, c, ch = run_both(d, t_end=6.0, base_dir=tmp_path)
    assert_same(py, c)
    assert ch.in_c[1:] == [True, True, True]


def test_a_patched_block_step_is_called_back(tmp_path, monkeypatch):
    calls = []
    real = LVCABlock.step

    def spy(self, k, t):
        calls.append(k)
        real(self, k, t)

    monkeypatch.setattr(LVCABlock, "step", spy)
    py, c, ch = run_both(_filter(_paper(), variant="paper"), t_end=0.5, base_dir=tmp_path)
    assert_same(py, c)
    assert ch.in_c == [True, False, True, True] and calls == list(range(51)) * 2


@pytest.mark.parametrize("bad", [None, "scripted", "human"])
def test_scripted_sources_beside_the_c_fleet(tmp_path, bad):
    """Robot 2 scripted (steps, ramps, sines; its omega_ref overflowing to inf with ``bad``),
    the others human-operator models (robot 3's goal NaN with ``bad = "human"``): all in C."""
    import math

    from orchestrator.operators.scripted import Constant, Ramp, ScriptedSource, Sine, Step
    from orchestrator.units import SourcesBlock

    def mixed(units, bus):
        sources = next(u for u in units if isinstance(u, SourcesBlock))
        omega = [Sine(0.3, 0.5, 0.2, 3.5), Step(4.0, -0.1)] + ([Constant(1e308)] * 2 if bad == "scripted" else [])
        sources.sources[1] = ScriptedSource([Constant(0.1), Ramp(3.0, 4.5, 0.3), Sine(0.05, 1.5)], omega,
                                            v_max=0.5)
        if bad == "human":
            op = sources.sources[2]
            params = copy.copy(op.params)
            object.__setattr__(params, "goal", (math.nan, math.nan))
            op.params = params
        return units

    py, c, ch = run_both(_filter(_paper(), variant="paper"), t_end=6.0, base_dir=tmp_path, edit=mixed)
    assert_same(py, c)
    assert ch.in_c == [True, True, True, True]
    if bad is None:
        assert py.completed
    else:
        assert f"robot{2 if bad == 'scripted' else 3}" in str(py.error) and py.rows == 300  # from start_delay = 3 s


@pytest.mark.parametrize("interpolation", ["zoh", "linear"])
def test_recorded_sources_in_c(tmp_path, interpolation):
    """Robots 1 and 4 replay tables (off the step grid, starting after t = 0), beside scripted and
    human-operator sources."""
    from orchestrator.operators.recorded import RecordedSource
    from orchestrator.operators.scripted import ScriptedSource, Sine
    from orchestrator.units import SourcesBlock

    rng = np.random.default_rng(7)
    times = np.cumsum(rng.uniform(0.003, 0.04, 200)) + 3.1
    v, w = rng.uniform(-0.3, 0.5, 200), rng.uniform(-0.5, 0.5, 200)

    def replay(units, bus):
        sources = next(u for u in units if isinstance(u, SourcesBlock))
        sources.sources[0] = RecordedSource(times, v, w, interpolation)
        sources.sources[3] = RecordedSource(times[::3], w[::3], v[::3], interpolation)
        sources.sources[1] = ScriptedSource([Sine(0.2, 0.3)], [Sine(0.4, 0.7, 1.0)], v_max=0.5)
        return units

    py, c, ch = run_both(_filter(_paper(), variant="paper"), t_end=6.0, base_dir=tmp_path, edit=replay)
    assert_same(py, c)
    assert py.completed and ch.in_c == [True, True, True, True]
    if interpolation == "zoh":  # an independent look-up: the last row at or before each t, from 3 s on
        t = np.arange(601) * 0.01
        i = np.searchsorted(times, t + 1e-9 * np.maximum(1.0, t), side="right") - 1
        expected = np.where(t >= 3.0 - 1e-12, v[np.maximum(i, 0)], 0.0)
        assert np.array_equal(c.signals[:, 0, 5], expected)


def test_a_run_and_its_replay_in_c(tmp_path):
    from orchestrator.run import run_to_folder, read_signals

    d = _filter(_paper(), variant="paper")
    sc = load_scenario(d, t_end=5.0, base_dir=tmp_path)
    with open(tmp_path / "log.txt", "w") as log:
        run_to_folder(sc, tmp_path / "run", log=log)
    py, c, ch = run_both(tmp_path / "run" / "replay.toml")
    assert_same(py, c)
    assert ch.in_c[0]
    original = read_signals(tmp_path / "run")
    assert np.array_equal(original["robot1.x"], c.signals[:, 0, 0])  # the replay is the run, bit for bit
