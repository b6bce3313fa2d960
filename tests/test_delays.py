"""Network links (docs/delays.md): the channels against a brute-force receiver, and runs of the
paper scenario checked against the old transport delay, against lvca_filter on the columns each
site sees, for reproducibility per seed, and for refused keys through the CLI."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import lvca
from orchestrator.cli import main
from orchestrator.delays import COMMAND, FEEDBACK, Channel, channel_stream
from orchestrator.run import replay_toml, simulate
from orchestrator import load_scenario
from orchestrator.units import COLUMN

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper_four_robots.toml"
RAW = tomllib.loads(PAPER.read_text())
H = RAW["h"]
T_END = 14.0  # s: the robots meet near the centre from about 10 s on, so the filter cuts


# -- the channel against a brute-force receiver --------------------------------------------------

def brute_force(values, delay, jitter, loss, h, stream, initial):
    """What the receiver holds at each step: the newest packet (highest send step) arrived by then."""
    n = len(values)
    draws = stream.random((n, 2))
    arrival = [k + math.floor((delay + jitter * u) / h + 0.5) for k, u in enumerate(draws[:, 1])]
    sent = [k for k in range(n) if not draws[k, 0] < loss]
    out = []
    for k in range(n):
        arrived = [j for j in sent if arrival[j] <= k]
        out.append(values[max(arrived)] if arrived else initial)
    return np.array(out)


@pytest.mark.parametrize("delay, jitter, loss", [(0.0, 0.0, 0.0), (0.05, 0.0, 0.0), (0.1, 0.05, 0.0),
                                                 (0.2, 0.1, 0.3), (0.0, 0.03, 0.5), (0.02, 0.0, 1.0)])
def test_channel_holds_the_newest_packet_arrived(delay, jitter, loss):
    n, h = 3000, 0.01  # more than one chunk of draws
    values = np.random.default_rng(7).normal(size=(n, 2))
    ch = Channel(delay, jitter, loss, channel_stream(5, COMMAND, "r"), 2)
    ch.start(h, [-1.0, -2.0])
    got = np.array([ch.transmit(k, values[k]).copy() for k in range(n)])
    expected = brute_force(values, delay, jitter, loss, h, channel_stream(5, COMMAND, "r"), np.array([-1.0, -2.0]))
    assert np.array_equal(got, expected)
    if loss == 1.0:
        assert (got == [-1.0, -2.0]).all()
    if jitter == 0 and loss == 0:  # a pure shift by the rounded delay
        m = round(delay / h)
        assert np.array_equal(got[m:], values[: n - m])


def test_streams_differ_by_seed_channel_and_robot_only():
    draw = lambda *a: channel_stream(*a).random(4)
    assert np.array_equal(draw(3, COMMAND, "a"), draw(3, COMMAND, "a"))
    others = [draw(4, COMMAND, "a"), draw(3, FEEDBACK, "a"), draw(3, COMMAND, "b")]
    assert all(not np.array_equal(draw(3, COMMAND, "a"), o) for o in others)


# -- runs of the paper scenario -----------------------------------------------------------------

def run(site="robot", delays=None, per_robot=None, variant=None, **top):
    """The paper scenario for T_END s at filter site ``site``; ``variant`` overrides its LVCA variant."""
    raw = {**RAW, "t_end": T_END, **top, "filter": {**RAW["filter"], "site": site}}
    if variant is not None:
        raw["filter"]["variant"] = variant
    raw["robots"] = [dict(r) for r in RAW["robots"]]
    if delays is not None:
        raw["defaults"] = {**raw.get("defaults", {}), "delays": delays}
    for i, d in (per_robot or {}).items():
        raw["robots"][i]["delays"] = d
    scenario = load_scenario(raw, base_dir=PAPER.parent)
    result = simulate(scenario)
    assert result.error is None, result.error
    return result, scenario


@pytest.fixture(scope="module")
def plain():
    return run()[0]


NOISY = {"command": {"delay": 0.2, "jitter": 0.05, "loss": 0.1}, "feedback": {"delay": 0.2, "jitter": 0.05, "loss": 0.1}}


@pytest.mark.parametrize("site", ["robot", "operator"])
def test_zero_delays_reproduce_the_run_without_links(plain, site):
    zero = {"command": {"delay": 0.0}, "feedback": {"jitter": 0.0, "loss": 0.0}, "seed": 9}
    assert np.array_equal(run(site, zero)[0].signals, plain.signals)


def test_a_constant_command_delay_at_the_operator_is_the_old_transport_delay():
    old = run(delay=0.2)[0]
    new = run("operator", {"command": {"delay": 0.2}})[0]
    assert np.array_equal(new.signals, old.signals)
    m = round(0.2 / H)  # and both are v_filter shifted by m steps, 0 before
    for name in ("v", "omega"):
        assert np.array_equal(new.signal(f"{name}_new")[m:], new.signal(f"{name}_filter")[:-m])
        assert not new.signal(f"{name}_new")[:m].any()
    both = run("operator", {"command": {"delay": 0.1}}, delay=0.1)[0]  # the top-level delay adds
    assert np.array_equal(both.signals, old.signals)


@pytest.mark.parametrize("site", ["robot", "operator"])
def test_same_seed_same_run_other_seed_other_run(site):
    a, b = run(site, {**NOISY, "seed": 3})[0], run(site, {**NOISY, "seed": 3})[0]
    assert np.array_equal(a.signals, b.signals)
    c = run(site, {**NOISY, "seed": 4})[0]
    assert not np.array_equal(a.signals, c.signals)
    # a robot's draws depend on its own seed only: robot 4 keeps seed 3 and nothing else moves it
    d = run(site, {**NOISY, "seed": 3}, per_robot={3: {"seed": 3}})[0]
    assert np.array_equal(a.signals, d.signals)


def test_command_loss_one_holds_the_initial_zero_command():
    result = run("robot", {"command": {"loss": 1.0}})[0]
    assert not result.signal("v_new").any() and not result.signal("omega_new").any()
    assert result.signal("v_ref")[-1].any()  # the operators did command


def filtered(result, scenario, rows_state, rows_ref):
    """lvca_filter on the recorded state of ``rows_state`` and the v_ref of ``rows_ref``."""
    s = result.signals
    radius = [r.safety_radius for r in scenario.robots]
    v_max = [r.v_max for r in scenario.robots]
    col = COLUMN
    return np.array([lvca.lvca_filter(s[i, :, col["x"]:col["y"] + 1], s[i, :, col["theta"]], s[i, :, col["v"]],
                                      s[j, :, col["v_ref"]], radius, v_max, scenario.filter.tau)
                     for i, j in zip(rows_state, rows_ref)])


def test_each_site_filters_the_state_it_sees():
    """At "operator" with a feedback delay of m steps the filter of step k computes on the poses
    of step k - m and today's v_ref; at "robot" with a command delay of m steps, on the poses of
    step k and the v_ref of step k - m (the plant then receives v_filter at once)."""
    m = round(0.3 / H)
    # the delays' plumbing, checked against lvca_filter: the paper variant, which has no memory
    # (the safe variant's hold keeps an anchor from step to step)
    res, sc = run("operator", {"feedback": {"delay": 0.3}}, variant="paper")
    k = np.arange(m, len(res.times))
    assert np.array_equal(res.signal("v_filter")[k], filtered(res, sc, k - m, k))
    early = np.arange(m)  # before the first packet the operator sees the start state
    assert np.array_equal(res.signal("v_filter")[early], filtered(res, sc, 0 * early, early))
    cut = res.signal("v_filter") != res.signal("v_ref")
    assert cut.any()  # the filter acted, so the check above is not vacuous
    assert np.array_equal(res.signal("v_new"), res.signal("v_filter"))  # no command delay

    res, sc = run("robot", {"command": {"delay": 0.3}}, variant="paper")
    assert np.array_equal(res.signal("v_filter")[k], filtered(res, sc, k, k - m))
    assert np.array_equal(res.signal("v_new"), res.signal("v_filter"))
    assert (res.signal("v_filter") != 0).any()


class Perceiving:
    """Wraps a source and keeps what it was given at each step (pose and force)."""

    def __init__(self, source):
        self.source, self.seen = source, []

    def reset(self, h):
        self.source.reset(h)

    def step(self, k, t, x, y, theta, v, omega, force):
        self.seen.append((x, y, theta, force))
        return self.source.step(k, t, x, y, theta, v, omega, force)


def perceived(site, feedback):
    """What robot 1's operator source was given from start_delay on, and the run's rows of robot 1."""
    raw = {**RAW, "t_end": T_END, "filter": {**RAW["filter"], "site": site},
           "defaults": {"delays": {"feedback": feedback}}}
    scenario = load_scenario(raw, base_dir=PAPER.parent)
    watched = scenario.robots[0].source = Perceiving(scenario.robots[0].source)
    result = simulate(scenario)
    assert result.error is None
    k0 = round(RAW["start_delay"] / H)  # the sources are called from start_delay on
    return np.arange(k0, k0 + len(watched.seen)), np.array(watched.seen), result.signals[:, 0]


@pytest.mark.parametrize("site", ["robot", "operator"])
def test_the_operator_perceives_pose_and_force_through_the_feedback_channel(site):
    m = round(0.2 / H)
    k, seen, s = perceived(site, {"delay": 0.2})
    pose = s[:, [COLUMN["x"], COLUMN["y"], COLUMN["theta"]]]
    assert np.array_equal(seen[:, :3], pose[k - m])
    # the force of step k - 1: computed at the robot and m steps on the way, or at the station
    late = m if site == "robot" else 0
    force = np.concatenate([np.zeros(late + 1), s[:, COLUMN["force"]]])
    assert np.array_equal(seen[:, 3], force[k])
    assert (seen[:, 3] != 0).any()


def test_feedback_loss_one_holds_the_start_state():
    k, seen, s = perceived("robot", {"loss": 1.0})
    assert (seen[:, :3] == s[0, [COLUMN["x"], COLUMN["y"], COLUMN["theta"]]]).all() and not seen[:, 3].any()
    assert s[-1, COLUMN["x"]] != s[0, COLUMN["x"]]  # while the robot itself moved


def test_replay_has_the_links(tmp_path):
    _, scenario = run("operator", {**NOISY, "seed": 2}, t_end=0.1)  # the links are the scenario's, not the run's
    text = replay_toml(scenario)
    assert 'site = "operator"' in text
    replayed = tomllib.loads(text)
    assert replayed["robots"][0]["delays"] == {**NOISY, "seed": 2}


def test_bad_keys_exit_2_naming_them(tmp_path, capsys):
    text = PAPER.read_text().replace("[filter]", '[filter]\nsite = "robots"', 1)
    text = text.replace("[[robots]]", "[[robots]]\ndelays = { command = { delay = -0.1, jiter = 0.1 }, "
                                      "feedback = { loss = 1.5 }, seed = -1 }", 1)
    # a misspelt table in [defaults]: reported once, not once per robot (a table value does not hash)
    text = text.replace("[[robots]]", "[defaults.delays]\ncomand = { delay = 0.1 }\n\n[[robots]]", 1)
    (tmp_path / "bad.toml").write_text(text)
    assert main(["run", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    for key in ("filter.site", "robots[0].delays.command.delay", "robots[0].delays.command.jiter",
                "robots[0].delays.feedback.loss", "robots[0].delays.seed"):
        assert key in err, key
    assert "did you mean 'jitter'" in err
    assert err.count("defaults.delays.comand = {'delay': 0.1}: unknown key; did you mean 'command'?") == 1


def test_a_sweep_gives_every_robot_its_delays_and_site(tmp_path, capsys):
    from orchestrator.sweep.config import load_config
    from orchestrator.sweep.episodes import make_episode
    from orchestrator.sweep.tasks import episode_scenario

    link = {"command": {"delay": 0.1, "jitter": 0.02}, "feedback": {"delay": 0.1}, "seed": 3}
    (tmp_path / "sweep.toml").write_text('site = "operator"\ndelays = { command = { delay = 0.1, jitter = 0.02 }, '
                                         "feedback = { delay = 0.1 }, seed = 3 }\n")
    (tmp_path / "fleet.toml").write_text('scenario = "' + str(PAPER) + '"\n' + (tmp_path / "sweep.toml").read_text())
    for file in ("sweep.toml", "fleet.toml"):
        config = load_config(tmp_path / file, episodes=1)
        assert config.to_dict()["delays"] == link and config.to_dict()["site"] == "operator"
        anchor, text = episode_scenario(config, make_episode(config, 0), "lvca")
        scenario = load_scenario(anchor, text=text, check_fmus=False)
        assert scenario.filter.site == "operator"
        assert all(r.delays == scenario.robots[0].delays for r in scenario.robots)
        assert scenario.robots[0].delays.command.jitter == 0.02 and scenario.robots[0].delays.seed == 3
    assert "site" not in load_config(episodes=1).to_dict()  # unset: old headers still match
    (tmp_path / "bad.toml").write_text('site = "station"\ndelays = { command = { jiter = 0.1 } }\n')
    assert main(["sweep", "--config", str(tmp_path / "bad.toml"), "--results", str(tmp_path / "r.jsonl")]) == 2
    err = capsys.readouterr().err
    assert "site" in err and "delays.command.jiter" in err


# -- the playout buffer (delays.<channel>.buffer) -----------------------------------------------

def held_sends(delay, jitter, loss, buffer, n=3000, h=0.01, seed=5):
    """The send step of the packet the receiver holds at each step (-1: the initial value)."""
    ch = Channel(delay, jitter, loss, channel_stream(seed, FEEDBACK, "r"), 1, buffer=buffer)
    ch.start(h, [-1.0])
    return np.array([ch.transmit(k, [float(k)])[0] for k in range(n)]), ch


@pytest.mark.parametrize("delay, jitter", [(0.0, 0.05), (0.1, 0.05), (0.2, 0.1), (0.033, 0.0123)])
def test_a_buffer_holds_every_packet_at_the_rounded_delay_plus_jitter(delay, jitter):
    h = 0.01
    m = math.floor((delay + jitter) / h + 0.5)
    held, _ = held_sends(delay, jitter, 0.0, True)
    k = np.arange(len(held))
    assert np.array_equal(held[m:], k[m:] - m)  # every packet exactly m steps late
    assert (held[:m] == -1).all()
    free, _ = held_sends(delay, jitter, 0.0, False)  # the same stream without the buffer: ages vary
    ages = np.unique(k[m:] - free[m:])
    assert len(ages) > 1 and ages.min() >= round(delay / h) and ages.max() <= m


@pytest.mark.parametrize("delay, jitter, loss", [(0.1, 0.05, 0.3), (0.0, 0.03, 0.5), (0.2, 0.1, 1.0)])
def test_a_buffer_is_the_brute_force_receiver_at_the_constant_delay(delay, jitter, loss):
    """Lost packets (the same ones as without the buffer) leave the last value held."""
    n, h = 3000, 0.01
    values = np.random.default_rng(3).normal(size=(n, 2))
    ch = Channel(delay, jitter, loss, channel_stream(5, COMMAND, "r"), 2, buffer=True)
    ch.start(h, [0.0, 0.0])
    got = np.array([ch.transmit(k, values[k]).copy() for k in range(n)])
    # jitter 0 at delay + jitter: the brute force never looks at the jitter draws
    expected = brute_force(values, delay + jitter, 0.0, loss, h, channel_stream(5, COMMAND, "r"), np.zeros(2))
    assert np.array_equal(got, expected)


def test_a_buffer_draws_the_same_stream():
    """Two uniforms a packet with or without the buffer: the streams stay where they were."""
    _, with_buffer = held_sends(0.1, 0.05, 0.2, True)
    _, without = held_sends(0.1, 0.05, 0.2, False)
    assert with_buffer.rng.bit_generator.state == without.rng.bit_generator.state
    assert np.array_equal(with_buffer._draws, without._draws)
    fresh = channel_stream(5, FEEDBACK, "r").random((3000, 2))
    assert np.array_equal(with_buffer._draws[: 3000 - 2048], fresh[2048:])  # the third chunk of the stream
    # the packets lost are those of the stream's first uniforms; each other one is held in turn
    lost = fresh[:, 0] < 0.2
    held, _ = held_sends(0.1, 0.05, 0.2, True)
    m = 15
    assert set(np.unique(held[held >= 0]).astype(int)) == {j for j in range(3000 - m) if not lost[j]}


def test_a_buffered_jittered_link_runs_as_the_constant_delay(plain):
    """A run with jitter behind buffers is bit for bit the run at the constant delay + jitter,
    with the same packets lost; buffer = false, or a buffer without jitter, changes nothing."""
    jittered = {"command": {"delay": 0.1, "jitter": 0.05, "loss": 0.1, "buffer": True},
                "feedback": {"delay": 0.05, "jitter": 0.1, "loss": 0.05, "buffer": True}, "seed": 7}
    constant = {"command": {"delay": 0.15, "loss": 0.1}, "feedback": {"delay": 0.15, "loss": 0.05}, "seed": 7}
    buffered = run("robot", jittered)[0]
    assert np.array_equal(buffered.signals, run("robot", constant)[0].signals)
    unbuffered = run("robot", {**jittered, "command": {**jittered["command"], "buffer": False},
                               "feedback": {**jittered["feedback"], "buffer": False}})[0]
    no_key = {k: ({kk: vv for kk, vv in v.items() if kk != "buffer"} if isinstance(v, dict) else v)
              for k, v in jittered.items()}
    assert np.array_equal(unbuffered.signals, run("robot", no_key)[0].signals)
    assert not np.array_equal(unbuffered.signals, buffered.signals)
    zero = {"command": {"buffer": True}, "feedback": {"buffer": True}}
    assert np.array_equal(run("robot", zero)[0].signals, plain.signals)


def test_replay_keeps_a_buffer(tmp_path):
    link = {"command": {"delay": 0.1, "jitter": 0.02, "loss": 0.0, "buffer": True},
            "feedback": {"delay": 0.0, "jitter": 0.0, "loss": 0.0}, "seed": 1}
    _, scenario = run("robot", link, t_end=0.1)  # the links are the scenario's, not the run's
    assert tomllib.loads(replay_toml(scenario))["robots"][0]["delays"] == link
    assert scenario.robots[0].delays.command.constant_steps(H) == 12
    assert scenario.robots[0].delays.feedback.constant_steps(H) == 0


@pytest.mark.parametrize("value", [1, "true", 0.0, [True], {"on": True}])
def test_a_buffer_that_is_not_a_boolean_exits_2_naming_key_and_value(tmp_path, capsys, value):
    from orchestrator.scenario.toml import toml_value

    text = PAPER.read_text().replace("[[robots]]", "[[robots]]\ndelays = { feedback = { jitter = 0.02, buffer = "
                                     + toml_value(value) + " } }", 1)
    (tmp_path / "bad.toml").write_text(text)
    assert main(["run", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"robots[0].delays.feedback.buffer = {value!r}" in err, err
    assert "must be true or false" in err
