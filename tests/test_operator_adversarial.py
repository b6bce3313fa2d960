"""The world view of the operator sources and the adversarial operator (docs/operators.md).

- The interface change leaves every existing source bit-identical: shipped scenarios run with
  each source wrapped in one written to the old protocol (no ``see``) give the same signals
  as they run now, and a source that has ``see`` sees, at step k, the bus of step k.
  (The golden references of tests/test_regression.py check the shipped scenarios too, within
  their tolerances.)
- The adversarial source on hand-made worlds: the target nearest by footprint gap against a
  brute force, the charge, the turn when held, the modes, the limits and the seeds.
- Through the CLI: ``lvca run`` of an adversarial scenario, ``lvca sweep --operator
  adversarial`` (an arena and a scenario), and the bad keys (exit 2 naming them).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lvca
from orchestrator.operators import (MODES, AdversarialParameters, AdversarialSource, WorldSource, WorldView,
                                    build_source)
from orchestrator.run import simulate
from orchestrator import load_scenario
from orchestrator.sweep import episode_scenario, load_config, make_episode, read_results
from orchestrator.units import COLUMN

PROJECT = Path(__file__).resolve().parent.parent
SCENARIOS = PROJECT / "scenarios"
H = 0.01


def lvca_cli(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], cwd=PROJECT,
                          capture_output=True, text=True, timeout=timeout)


# --------------------------------------------------------------------------
# The interface change: old sources unchanged, the view is the bus
# --------------------------------------------------------------------------

class OldProtocol:
    """A source written to the protocol before the world view: reset and step only."""

    def __init__(self, inner):
        self._reset, self._step = inner.reset, inner.step

    def reset(self, h):
        self._reset(h)

    def step(self, k, t, x, y, theta, v, omega, force):
        return self._step(k, t, x, y, theta, v, omega, force)


class Spy(OldProtocol):
    """A source with ``see`` that checks, every step, that the view is the robot's own snapshot
    and keeps a copy of the whole view for the test."""

    def __init__(self, inner, seen: dict):
        super().__init__(inner)
        self.seen = seen

    def see(self, world, row):
        self.world, self.row = world, row

    def step(self, k, t, x, y, theta, v, omega, force):
        assert self.world.state(self.row) == (x, y, theta, v, omega)
        self.seen[(k, self.row)] = self.world.states.copy()
        return super().step(k, t, x, y, theta, v, omega, force)


@pytest.mark.parametrize("name", ["paper_four_robots", "scripted_head_on", "corridor_pillar"])
def test_existing_sources_are_bit_identical_through_the_old_protocol(name):
    scenario = load_scenario(SCENARIOS / f"{name}.toml")
    as_built = simulate(scenario)
    assert as_built.error is None
    for r in scenario.robots:
        assert not isinstance(r.source, WorldSource) and not hasattr(r.source, "see")
    old = load_scenario(SCENARIOS / f"{name}.toml")
    for r in old.robots:
        r.source = OldProtocol(r.source)
    wrapped = simulate(old)
    assert wrapped.error is None
    assert np.array_equal(as_built.signals, wrapped.signals)  # bitwise: no NaN in a run


def test_a_source_with_see_sees_the_bus_of_its_step_and_cannot_write_it():
    scenario = load_scenario(SCENARIOS / "paper_four_robots.toml")
    seen: dict = {}
    spies = []
    for r in scenario.robots:
        r.source = Spy(r.source, seen)
        spies.append(r.source)
    result = simulate(scenario)
    assert result.error is None
    plain = simulate(load_scenario(SCENARIOS / "paper_four_robots.toml"))
    assert np.array_equal(result.signals, plain.signals)
    world = spies[0].world
    assert all(s.world is world for s in spies) and [s.row for s in spies] == [0, 1, 2, 3]
    assert world.names == tuple(scenario.robot_names)
    assert world.footprint_radii.tolist() == [r.footprint_radius for r in scenario.robots]
    assert world.obstacles is scenario.obstacles
    columns = [COLUMN[s] for s in ("x", "y", "theta", "v", "omega")]
    k0 = round(scenario.start_delay / scenario.h)
    for k in (k0, k0 + 1, 1500, scenario.n_steps):
        for row in range(4):
            assert np.array_equal(seen[(k, row)], result.signals[k][:, columns])
    with pytest.raises(ValueError):
        world.x[0] = 1.0
    with pytest.raises(ValueError):
        world.footprint_radii[0] = 1.0


def test_an_adversarial_robot_among_human_models_stepped_in_c_or_in_python():
    """The humans of a run with a world-seeing robot among them are still stepped by the C
    fleet, and give what the Python models give; the adversarial robot sees them move."""
    from orchestrator.fmu import FMUCache
    from orchestrator.master import Master
    from orchestrator.run import build_units
    from orchestrator.units import SourcesBlock

    runs = []
    for compiled in (True, False):
        scenario = load_scenario(SCENARIOS / "paper_four_robots.toml")
        scenario.robots[3].source = AdversarialSource(AdversarialParameters(seed=9), v_max=scenario.robots[3].v_max)
        cache = FMUCache()
        try:
            units, bus = build_units(scenario, cache)
            block = units[0]
            assert isinstance(block, SourcesBlock)
            units[0] = SourcesBlock(block.sources, t_start=block.t_start, compiled=compiled, delayed=block.delayed,
                                    footprint_radii=block.footprint_radii, obstacles=block.obstacles)
            result = Master(units, bus, scenario.h).run(scenario.n_steps)
        finally:
            cache.close()
        assert result.error is None
        if compiled:  # the three humans in C, the adversarial robot in Python
            assert units[0]._fleet is not None and units[0]._fleet_rows == [0, 1, 2]
        else:
            assert units[0]._fleet is None
        runs.append(result.signals)
    assert np.array_equal(runs[0], runs[1])
    # it went for someone: its commands are not those of the human model it replaced
    human = simulate(load_scenario(SCENARIOS / "paper_four_robots.toml")).signals
    assert not np.array_equal(runs[0][:, 3, COLUMN["omega_ref"]], human[:, 3, COLUMN["omega_ref"]])


# --------------------------------------------------------------------------
# The adversarial source on hand-made worlds
# --------------------------------------------------------------------------

def make_world(points, radii, circles=(), segments=()):
    """A view of robots at ``points`` [(x, y, theta, v, omega)] (m, rad, m/s, rad/s) with ``radii``
    (m) among circles [((cx, cy), r)] and segments [((ax, ay), (bx, by))]; returns the view and the
    state array behind it (the test's "bus")."""
    states = np.array([list(p) for p in points], dtype=np.float64).reshape(-1, 5)
    obstacles = lvca.Obstacles.from_shapes(list(circles), list(segments))
    return WorldView([f"r{i}" for i in range(len(points))], radii, obstacles, states), states


def source(world, row=0, v_max=0.5, **params):
    s = AdversarialSource(AdversarialParameters(**params), v_max=v_max)
    s.see(world, row)
    s.reset(H)
    return s


def call(s, states, k, force=0.0, row=0):
    x, y, theta, v, omega = states[row].tolist()
    return s.step(k, k * H, x, y, theta, v, omega, force)


def test_it_charges_at_the_robot_nearest_by_footprint_gap():
    # r1 is nearer by centre (2 m) but r2 nearer by footprint: 2.3 - 0.3 - 1.0 = 1.0 < 2 - 0.3 - 0.3
    world, states = make_world([(0, 0, 0, 0.5, 0), (2, 0, 0, 0, 0), (0, 2.3, 0, 0, 0)], [0.3, 0.3, 1.0])
    s = source(world, switch_time=math.inf)
    assert s.target(0.0, 0.0) == (0.0, 2.3)
    v_ref, omega_ref = call(s, states, 0)
    assert v_ref == 0.5 and omega_ref == 1.0  # the target is 90° left: full turn left
    states[2, :2] = (0.0, -2.3)  # the view follows the "bus"
    assert call(s, states, 1) == (0.5, -1.0)
    states[2, :2] = (2.0, 0.1)  # both ahead, r2 a little left: proportional to the bearing error
    v_ref, omega_ref = call(s, states, 2)
    e = math.atan2(0.1, 2.0)
    assert v_ref == 0.5 and omega_ref == pytest.approx(5.0 * e, rel=1e-12)


def test_it_charges_at_an_obstacle_when_that_is_nearer():
    world, states = make_world([(0, 0, 0, 0.5, 0), (5, 0, 0, 0, 0)], [0.3, 0.3],
                               circles=[((0, 3), 0.5)], segments=[((-1, -1.5), (1, -1.5))])
    s = source(world, switch_time=math.inf)
    assert s.target(0.0, 0.0) == (0.0, -1.5)  # the segment's nearest point: gap 1.2 m
    assert call(s, states, 0) == (0.5, -1.0)
    states[0, :2] = (0.0, 1.6)  # now the circle: gap 3 - 1.6 - 0.5 - 0.3 = 0.6
    assert s.target(0.0, 1.6) == (0.0, 3.0)


def _brute_nearest(world, row, point):
    """Every candidate target as (footprint gap, aim point), the gaps measured by lvca.Obstacles'
    own distance, one shape at a time; sorted by gap."""
    r = world.footprint_radii[row]
    out = [(math.hypot(world.x[j] - point[0], world.y[j] - point[1]) - r - world.footprint_radii[j],
            (world.x[j], world.y[j])) for j in range(len(world)) if j != row]
    for cx, cy, cr in world.obstacles.circles:
        one = lvca.Obstacles(circles=[(cx, cy, cr)])
        out.append((float(one.distance([point])[0]) - r, (cx, cy)))
    for ax, ay, bx, by in world.obstacles.segments:
        one = lvca.Obstacles(segments=[(ax, ay, bx, by)])
        ts = np.linspace(0.0, 1.0, 100001)  # the aim point by sampling the segment
        px, py = ax + ts * (bx - ax), ay + ts * (by - ay)
        i = int(np.argmin(np.hypot(px - point[0], py - point[1])))
        out.append((float(one.distance([point])[0]) - r, (px[i], py[i])))
    return sorted(out, key=lambda c: c[0])


coordinate = st.floats(-5, 5, allow_nan=False)
shapes = st.tuples(st.lists(st.tuples(st.tuples(coordinate, coordinate), st.floats(0.05, 1.0)), max_size=3),
                   st.lists(st.tuples(st.tuples(coordinate, coordinate), st.tuples(coordinate, coordinate))
                            .filter(lambda s: math.dist(*s) > 0.01), max_size=3))


@settings(max_examples=80, deadline=None)
@given(robots=st.lists(st.tuples(coordinate, coordinate, st.floats(0.0, 1.0)), min_size=1, max_size=6),
       shapes=shapes)
def test_the_target_is_the_nearest_by_footprint_gap(robots, shapes):
    world, _ = make_world([(x, y, 0, 0, 0) for x, y, _ in robots], [r for _, _, r in robots], *shapes)
    s = source(world)
    x, y = robots[0][:2]
    target = s.target(x, y)
    candidates = _brute_nearest(world, 0, (x, y))
    if not candidates:
        assert target is None
        return
    (best, aim), rest = candidates[0], candidates[1:]
    if rest and rest[0][0] - best < 1e-6:
        return  # a tie (within what the sampled aim point resolves): either is right
    spacing = max(math.dist(a, b) for a, b in shapes[1]) * 1e-5 if shapes[1] else 0.0
    assert math.dist(target, aim) <= spacing + 1e-9


def test_held_it_turns_toward_the_target_at_omega_max_and_lets_go_when_free():
    # the target 0.05 rad to the left: charging, ω_ref = 5·0.05 = 0.25 rad/s
    world, states = make_world([(0, 0, 0, 0.5, 0), (3, 3 * math.tan(0.05), 0, 0, 0)], [0.3, 0.3])
    s = source(world, switch_time=math.inf, held_time=0.1, omega_max=0.8)
    n_held = 10
    assert call(s, states, 0)[1] == pytest.approx(0.25)
    states[0, 3] = 0.01  # measured |v| < 0.1·v_max: held
    omegas = [call(s, states, k)[1] for k in range(1, 1 + n_held + 3)]
    assert omegas[:n_held] == [pytest.approx(0.25)] * n_held and omegas[n_held:] == [0.8] * 3
    states[1, 1] = -states[1, 1]  # the target to the right: it turns right, at the full rate
    assert call(s, states, 20)[1] == -0.8
    states[0, 3] = 0.5  # free again: proportional at once
    assert call(s, states, 21)[1] == pytest.approx(-0.25)
    # cut, by the force alone (moving at full speed): held too
    omegas = [call(s, states, k, force=-12.5)[1] for k in range(22, 22 + n_held + 1)]
    assert omegas[-1] == -0.8 and omegas[0] == pytest.approx(-0.25)
    # with held_force = inf the force says nothing
    s = source(world, switch_time=math.inf, held_time=0.0, held_force=math.inf)
    assert call(s, states, 0, force=-12.5)[1] == pytest.approx(-0.25)


def test_the_modes_spin_and_reverse_as_documented():
    world, states = make_world([(0, 0, 0, 0.5, 0), (0, 2, 0, 0, 0)], [0.3, 0.3])
    s = source(world, seed=3, switch_time=0.2, v_max=0.4, omega_max=0.7)
    seen = {}
    for k in range(3000):
        v_ref, omega_ref = call(s, states, k)
        seen.setdefault(MODES[s.mode], set()).add((v_ref, round(omega_ref, 12)))
    assert set(seen) == set(MODES)
    assert seen["spin"] == {(0.0, 0.7), (0.0, -0.7)}  # both directions drawn
    assert seen["charge"] == {(0.4, 0.7)}  # the target is 90° left of its front
    assert seen["reverse"] == {(-0.4, -0.7)}  # ... and 90° right of its back


def run_commands(s, world_states, steps, rng_world=None, forces=None):
    out = []
    for k in range(steps):
        if rng_world is not None:
            world_states[:] = rng_world[k]
        out.append(call(s, world_states, k, force=0.0 if forces is None else forces[k]))
    return out


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 5), shapes=shapes,
       v_max=st.floats(0.0, 2.0), omega_max=st.floats(0.01, 3.0), switch_time=st.floats(0.01, 5.0),
       world_seed=st.integers(0, 1000))
def test_the_commands_never_exceed_the_limits(seed, n, shapes, v_max, omega_max, switch_time, world_seed):
    g = np.random.default_rng(world_seed)
    steps = 200
    path = g.uniform(-5, 5, (steps, n, 5))
    path[:, :, 2] = g.uniform(-10, 10, (steps, n))  # headings beyond ±π too
    world, states = make_world(path[0].tolist(), g.uniform(0, 0.6, n).tolist(), *shapes)
    s = source(world, v_max=v_max, seed=seed, omega_max=omega_max, switch_time=switch_time, held_time=0.05)
    for v_ref, omega_ref in run_commands(s, states, steps, path, g.normal(0, 10, steps)):
        assert math.isfinite(v_ref) and math.isfinite(omega_ref)
        assert abs(v_ref) <= v_max and abs(omega_ref) <= omega_max


def test_the_same_seed_gives_the_same_commands_another_seed_others():
    g = np.random.default_rng(7)
    path = g.uniform(-3, 3, (2000, 3, 5))
    world, states = make_world(path[0].tolist(), [0.3, 0.3, 0.3], circles=[((0, 0), 0.4)])

    def commands(seed):
        s = source(world, seed=seed, switch_time=0.5)
        first = run_commands(s, states, 2000, path)
        s.reset(H)  # a reset starts it over
        assert run_commands(s, states, 2000, path) == first
        return first

    a = commands(11)
    assert commands(11) == a
    assert commands(12) != a


def test_without_a_world_it_refuses_to_run():
    s = AdversarialSource(v_max=0.5)
    with pytest.raises(Exception, match="needs the world"):
        s.reset(H)


# --------------------------------------------------------------------------
# Through the CLI
# --------------------------------------------------------------------------

ADVERSARIAL = """\
name = "adversarial_four"
h = 0.01
t_end = 8.0
[filter]
tau = 5.0
k_v = 25.0
[defaults]
fmu = "{fmus}/2.0/Unicycle.fmu"
safety_radius = 0.5
footprint_radius = 0.3
v_max = 0.5
[[obstacles]]
name = "pillar"
center = [0.0, 0.0]
radius = 0.3
"""


def adversarial_scenario(path: Path, operator: str = "") -> Path:
    text = ADVERSARIAL
    for i, (x, y, theta) in enumerate([(-2, -2, 0.0), (2, -2, 3.0), (2, 2, -2.0), (-2, 2, 1.0)]):
        text += (f"[[robots]]\nname = \"r{i + 1}\"\nparameters = {{ x0 = {x}.0, y0 = {y}.0, theta0 = {theta} }}\n"
                 f"operator = {{ type = \"adversarial\", seed = {i + 1}{operator} }}\n")
    path.write_text(text, encoding="utf-8")
    return path


def test_lvca_run_of_an_adversarial_scenario(tmp_path):
    scenario = adversarial_scenario(tmp_path / "adv.toml")
    proc = lvca_cli("run", scenario, "--out", tmp_path / "run", "--quiet")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "completed" and summary["method"] == "lvca"
    assert summary["max_abs_omega_new_minus_omega_ref"] == 0.0  # LVCA never touches ω
    # the run is the source's: the same commands as in this process, within the limits
    result = simulate(load_scenario(scenario))
    for i in range(4):
        rows = np.loadtxt(tmp_path / "run" / "commands" / f"r{i + 1}.csv", delimiter=",", skiprows=1)
        assert np.array_equal(rows[:, 1], result.signals[:, i, COLUMN["v_ref"]])
        assert np.array_equal(rows[:, 2], result.signals[:, i, COLUMN["omega_ref"]])
        assert np.abs(rows[:, 1]).max() <= 0.5 and np.abs(rows[:, 2]).max() <= 1.0
    assert summary["min_distance"] < 3.0  # they went for each other or the pillar


def test_bad_adversarial_keys_exit_2_naming_them(tmp_path):
    scenario = adversarial_scenario(tmp_path / "bad.toml", ", omega_max = 0, switch_tme = 1.0, held_speed = 2")
    text = scenario.read_text(encoding="utf-8").replace("seed = 2,", "seed = -2,", 1)
    scenario.write_text(text, encoding="utf-8")
    proc = lvca_cli("run", scenario, "--out", tmp_path / "run", "--quiet")
    assert proc.returncode == 2
    err = proc.stderr
    first, second = "robot 'r1' (the 1st robot): ", "robot 'r2' (the 2nd robot): "
    for needle in (f"robots[0].operator.omega_max = 0: {first}must be a positive finite number (rad/s)",
                   f"robots[0].operator.switch_tme = 1.0: {first}unknown key; did you mean 'switch_time'?",
                   f"robots[0].operator.held_speed = 2: {first}must be a number in [0, 1]",
                   f"robots[1].operator.seed = -2: {second}must be an integer >= 0"):
        assert needle in err, (needle, err)
    assert "Traceback" not in err and not (tmp_path / "run").exists()


def test_build_source_reports_each_bad_value():
    spec = {"type": "adversarial", "switch_time": 0, "held_force": -1, "held_time": math.inf, "k_theta": "x"}
    src, problems = build_source(spec, scenario_file=Path("s.toml"), key="robots[0].operator", v_max=0.5)
    assert src is None
    assert sorted(p.key for p in problems) == ["robots[0].operator." + k for k in
                                               ("held_force", "held_time", "k_theta", "switch_time")]
    src, problems = build_source({"type": "adversarial", "seed": 4, "switch_time": math.inf},
                                 scenario_file=Path("s.toml"), key="k", v_max=0.5)
    assert problems == [] and isinstance(src, AdversarialSource) and src.params.seed == 4


def test_sweep_operator_adversarial_arena_and_scenario(tmp_path):
    # an arena: every robot adversarial, its seed drawn per episode and robot
    results = tmp_path / "arena" / "results.jsonl"
    proc = lvca_cli("sweep", "--operator", "adversarial", "--episodes", 3, "--robots", 3, "--t-end", 4,
                    "--methods", "lvca", "--workers", 1, "--results", results, "--quiet")
    assert proc.returncode == 0, proc.stderr
    head, records = read_results(results)
    config = load_config(None, operator_type="adversarial", episodes=3, robots=3, t_end=4.0, methods="lvca")
    assert head["config"] == config.to_dict() and head["config"]["randomize"] == {"operator_type": "adversarial"}
    seeds = []
    for r in records:
        episode = make_episode(config, r["episode"])
        assert r["params"]["operators"] == [dict(o) for o in episode.operators]
        assert all(o["type"] == "adversarial" for o in episode.operators)
        seeds += [o["seed"] for o in episode.operators]
        # reproducible from the episode seed: the episode's scenario run here gives the record's figure
        anchor, text = episode_scenario(config, episode, "lvca")
        run = simulate(load_scenario(anchor, text=text))
        x, y = run.signals[:, :, 0], run.signals[:, :, 1]
        closest = min(np.hypot(x[:, i] - x[:, j], y[:, i] - y[:, j]).min() for i in range(3) for j in range(i))
        assert closest == pytest.approx(r["min_distance"], abs=1e-12)
    assert len(set(seeds)) == len(seeds) == 9
    # the arena's robots keep their starts: only the operators change
    human = make_episode(load_config(None, episodes=3, robots=3), 1)
    assert human.starts == make_episode(config, 1).starts and human.operators[0]["seed"] == seeds[3]
    # a scenario: every robot of the mixed fleet (Unicycles and KinematicLags) adversarial
    mixed = SCENARIOS / "mixed_fleet.toml"
    results = tmp_path / "mixed" / "results.jsonl"
    proc = lvca_cli("sweep", "--scenario", mixed, "--operator", "adversarial", "--episodes", 2, "--t-end", 4,
                    "--methods", "lvca", "--workers", 1, "--results", results, "--quiet")
    assert proc.returncode == 0, proc.stderr
    _, records = read_results(results)
    assert len(records) == 2 and all(r["error"] is None for r in records)
    config = load_config(None, scenario=mixed, operator_type="adversarial", episodes=2, t_end=4.0)
    anchor, text = episode_scenario(config, make_episode(config, 1), "lvca")
    sc = load_scenario(anchor, text=text)
    assert all(isinstance(r.source, AdversarialSource) for r in sc.robots)
    assert [r.source.params.seed for r in sc.robots] == [o["seed"] for o in make_episode(config, 1).operators]
    assert make_episode(config, 0).operators != make_episode(config, 1).operators


def test_sweep_config_operator_type_and_its_problems(tmp_path):
    config = tmp_path / "sweep.toml"
    config.write_text('episodes = 1\n[randomize]\noperator_type = "adversarial"\n', encoding="utf-8")
    from_file = load_config(config)
    assert from_file.operator_type == "adversarial" and from_file.operator == {}
    assert make_episode(from_file, 0).operators == make_episode(load_config(None, operator_type="adversarial",
                                                                            episodes=1), 0).operators
    bad = tmp_path / "bad.toml"
    bad.write_text('[randomize]\noperator_type = "adverserial"\n', encoding="utf-8")
    proc = lvca_cli("sweep", "--config", bad, "--results", tmp_path / "r.jsonl", "--quiet")
    assert proc.returncode == 2
    assert ("randomize.operator_type = 'adverserial': not an operator type a sweep gives every robot; "
            "did you mean 'adversarial'?") in proc.stderr
    bad.write_text('[operator]\nveer_max = [0.4, 1.0]\n', encoding="utf-8")
    proc = lvca_cli("sweep", "--config", bad, "--operator", "adversarial", "--results", tmp_path / "r.jsonl")
    assert proc.returncode == 2 and "operator = ['veer_max']: operator_type = \"adversarial\"" in proc.stderr
    bad.write_text('[randomize]\noperator_seed = true\nstart_jitter = 0.1\n', encoding="utf-8")
    proc = lvca_cli("sweep", "--scenario", SCENARIOS / "mixed_fleet.toml", "--config", bad, "--operator",
                    "adversarial", "--results", tmp_path / "r.jsonl")
    assert proc.returncode == 2 and "randomize.operator_seed = True: an operator_type" in proc.stderr
    proc = lvca_cli("sweep", "--operator", "nasty", "--results", tmp_path / "r.jsonl")
    assert proc.returncode == 2 and "--operator: invalid choice: 'nasty'" in proc.stderr
    assert not (tmp_path / "r.jsonl").exists()
