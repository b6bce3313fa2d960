"""The [haptic] table: device saturation and the time-domain passivity layer (docs/haptics.md).

The wall case of issue 20: one Unicycle, the modelled operator pushing straight at a wall
segment (no veer, no unblocking), k_v = 25 N*s/m, h = 10 ms, the filter at site "robot", the
same constant delay on the command and the feedback channel.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from orchestrator.cli import main
from orchestrator.errors import ScenarioError
from orchestrator.haptics import FALCON, device_for, haptic_for
from orchestrator.haptics.layer import HandleLayer, extra_columns
from orchestrator.run import read_signals, run_to_folder
from orchestrator import load_scenario

from _haptic_wall import H, LATE, folder, run, wall  # noqa: F401 (folder: a fixture)
from orchestrator.units import Bus






# --------------------------------------------------------------------------
# The keys
# --------------------------------------------------------------------------

def test_without_a_table_a_robot_has_no_settings_and_the_ideal_device():
    sc = load_scenario(wall(0.1), check_fmus=False)
    assert sc.robots[0].haptic is None and sc.haptic is None
    dev = device_for(sc, "r")
    assert dev.f_max == math.inf and dev.rate is None and dev.workspace is None
    assert extra_columns(sc) == ()


def test_the_robot_table_merges_over_defaults_and_the_scenario_key_by_key():
    d = wall(0.1, {"passivity": "tdpa", "device": "falcon"})
    d["robots"].append({**d["robots"][0], "name": "s", "haptic": {"device": {"f_max": 3.0, "rate": 500.0}}})
    d["robots"].append({**d["robots"][0], "name": "u"})
    d["defaults"] = {"haptic": {"passivity": "none"}}
    sc = load_scenario(d, check_fmus=False)
    # r and u: [defaults.haptic] passivity over the scenario's, the scenario's device
    assert haptic_for(sc, "r").passivity == "none" and device_for(sc, "r") == FALCON
    s = haptic_for(sc, "s")
    assert s.passivity == "none" and s.device.f_max == 3.0 and s.device.rate == 500.0
    assert s.device.workspace is None and s.device.stiffness is None  # a table is whole, never merged
    assert device_for(sc, "u").f_max == 8.0
    with pytest.raises(KeyError, match="'nobody'"):
        device_for(sc, "nobody")


def test_the_falcon_figures():
    assert (FALCON.f_max, FALCON.stiffness, FALCON.damping, FALCON.workspace, FALCON.rate) == \
        (8.0, 3000.0, 20.0, 0.04, 1000.0)


@pytest.mark.parametrize("haptic, key, text", [
    ({"passivity": "wave"}, "haptic.passivity", "not built yet"),
    ({"passivity": "tdpaa"}, "haptic.passivity", "must be one of"),
    ({"pasivity": "tdpa"}, "haptic.pasivity", "did you mean 'passivity'"),
    ({"device": "falcn"}, "haptic.device", "did you mean 'falcon'"),
    ({"device": 8.0}, "haptic.device", "or a table"),
    ({"device": {"f_max": -1.0}}, "haptic.device.f_max", "must be > 0"),
    ({"device": {"f_max": 8.0, "rat": 1000}}, "haptic.device.rat", "did you mean 'rate'"),
    ({"device": {"rate": 1000}}, "haptic.device.f_max", "missing"),
    ({"device": {"f_max": 8.0, "workspace": "big"}}, "haptic.device.workspace", "must be a number in m"),
    ("tdpa", "haptic", "must be a table"),
])
def test_a_malformed_value_names_its_key_and_value(haptic, key, text):
    with pytest.raises(ScenarioError) as info:
        load_scenario(wall(0.1, haptic), check_fmus=False)
    [problem] = info.value.problems
    assert problem.key == key and text in problem.message, str(problem)


def test_a_robot_key_is_named_with_its_robot(folder):
    with pytest.raises(ScenarioError) as info:
        load_scenario(wall(0.1, robot_haptic={"device": "nope"}), check_fmus=False)
    [problem] = info.value.problems
    assert problem.key == "robots[0].haptic.device" and "robot 'r'" in problem.message


def test_lvca_validate_exits_2_naming_the_file_key_and_value(folder, capsys):
    path = folder / "wall.toml"
    path.write_text('t_end = 1.0\n[haptic]\npassivity = "wave"\n\n[[robots]]\nname = "r"\n'
                    'fmu = "{fmus}/2.0/Unicycle.fmu"\n[robots.operator]\ntype = "scripted"\n', encoding="utf-8")
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "haptic.passivity = 'wave'" in err and "not built yet" in err


# --------------------------------------------------------------------------
# The layer against an independent step-by-step reference
# --------------------------------------------------------------------------

def reference(requested, v_ref, f_max, tdpa, g, h):
    """One robot, scalar loop: saturation, then Hannaford & Ryu's observer and controller."""
    energy, dissipated, last = 0.0, 0.0, 0.0
    out = []
    for f, v in zip(requested, v_ref):
        speed = (v - last) / (g * h)
        last = v
        f = min(max(f, -f_max), f_max)
        if tdpa:
            w = f * speed * h
            if w > energy:
                dissipated += w - energy
                f = energy / (speed * h) if speed * h != 0.0 else 0.0  # a motion that underflows: no force
                w = energy
            energy -= w
        out.append((f, energy, dissipated))
    return out


class _Robot:
    def __init__(self, haptic):
        self.haptic, self.v_max, self.delays = haptic, 0.5, None
        self.source = None


class _Scenario:
    def __init__(self, configs):
        self.robots = [_Robot(c) for c in configs]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-15, 15), st.floats(-0.5, 0.5)), min_size=1, max_size=60),
       st.sampled_from([8.0, 2.0, math.inf]))
@example(steps=[(-5.0, -5e-324)], f_max=8.0)  # the handle's motion underflows to 0: once a NaN force
def test_the_layer_is_the_reference_and_never_gives_out_energy_it_did_not_take(steps, f_max):
    from orchestrator.scenario.haptic import Device, HapticConfig

    cfgs = [HapticConfig("tdpa", Device("custom", f_max=f_max)), HapticConfig("none", Device("custom", f_max=f_max)),
            HapticConfig()]
    bus = Bus(["a", "b", "c"], extra=extra_columns(_Scenario(cfgs)))
    layer = HandleLayer(_Scenario(cfgs), bus)
    layer.start(H)
    requested = [f for f, _ in steps]
    v_ref = [v for _, v in steps]
    want = [reference(requested, v_ref, f_max, tdpa, 10.0, H) for tdpa in (True, False)]
    for k, (f, v) in enumerate(steps):
        force = np.array([f, f, f])
        layer.render(force, np.array([v, v, v]))
        for i in (0, 1):
            assert force[i] == pytest.approx(want[i][k][0], rel=1e-12, abs=1e-12)
            assert bus["haptic_energy"][i] == pytest.approx(want[i][k][1], rel=1e-12, abs=1e-15)
        assert force[2] == f  # no settings: untouched
        assert bus["haptic_energy"][0] >= 0.0 and abs(force[0]) <= min(abs(f), f_max) + 1e-12
        assert bus["force_requested"][0] == f and bus["force_felt"][0] == force[0]
        assert bus["haptic_dissipated"][0] >= 0.0


# --------------------------------------------------------------------------
# The default path stays the paper's, bit for bit
# --------------------------------------------------------------------------

@pytest.mark.parametrize("delay", [None, 0.1])
def test_a_plain_table_is_bit_identical_to_none(folder, delay):
    (folder / "a").mkdir()
    (folder / "b").mkdir()
    run(wall(delay, t_end=10.0), folder / "a")
    run(wall(delay, {"passivity": "none", "device": "none"}, t_end=10.0), folder / "b")
    a = (folder / "a" / "run" / "signals.csv").read_bytes()
    assert a == (folder / "b" / "run" / "signals.csv").read_bytes()
    assert b"force_requested" not in a.split(b"\n", 1)[0]


def test_the_layer_acts_on_the_force_only(folder):
    """A scripted operator ignores the force: every other signal is bit-identical with a device and
    the passivity layer; the force is what the device renders."""
    op = {"type": "scripted", "v_ref": 0.5, "omega_ref": 0.0}
    (folder / "a").mkdir()
    (folder / "b").mkdir()
    a, _ = run(wall(0.1, operator=op, t_end=15.0), folder / "a")
    b, summary = run(wall(0.1, {"passivity": "tdpa", "device": {"f_max": 5.0}}, operator=op, t_end=15.0),
                     folder / "b")
    for name in ("x", "y", "theta", "v", "omega", "v_ref", "omega_ref", "v_filter", "omega_filter", "v_new",
                 "omega_new", "force"):  # force: computed at the robot, before the link and the device
        np.testing.assert_array_equal(a[f"r.{name}"], b[f"r.{name}"], err_msg=name)
    assert np.abs(b["r.force_felt"]).max() <= 5.0 and np.abs(b["r.force_requested"]).max() > 5.0
    assert summary["robots"]["r"]["obstacle_clearance"]["min"] > 0


# --------------------------------------------------------------------------
# Devices
# --------------------------------------------------------------------------

#: The Falcon's force limit without its rate: the force rendered at the communication step, as it
#: arrives (a device with a rate renders it locally: tests/test_haptic_local.py).
AT_H_FALCON = {"f_max": 8.0}


def test_a_falcon_saturates_at_8_n_and_the_summary_says_how_often(folder):
    s, summary = run(wall(0.2, {"device": AT_H_FALCON}), folder)
    req, felt = s["r.force_requested"], s["r.force_felt"]
    np.testing.assert_array_equal(felt, np.clip(req, -8.0, 8.0))
    active = s["time"] >= 3.0
    fig = summary["robots"]["r"]["haptic"]
    assert fig["device"] == "custom" and fig["f_max"] == 8.0
    assert fig["peak_requested_force"] == pytest.approx(np.abs(req[active]).max())
    assert fig["peak_requested_force"] > 9.0 and fig["peak_felt_force"] == 8.0
    share = np.count_nonzero(np.abs(req[active]) > 8.0) / active.sum()
    assert fig["saturated_share"] == pytest.approx(share) and share > 0.1
    # the requested force is the robot's, sent a step after it was computed (docs/delays.md) and
    # 0.2 s (20 steps) on the feedback channel
    np.testing.assert_array_equal(req[21:], s["r.force"][:-21])


def test_without_a_link_the_force_column_is_the_force_felt(folder):
    s, summary = run(wall(None, {"device": {"f_max": 4.0}}, t_end=20.0), folder)
    np.testing.assert_array_equal(s["r.force"], s["r.force_felt"])
    assert np.abs(s["r.force"]).max() == 4.0 and np.abs(s["r.force_requested"]).max() > 4.0
    assert summary["robots"]["r"]["haptic"]["saturated_share"] > 0


# --------------------------------------------------------------------------
# Passivity: the wall case under delay
# --------------------------------------------------------------------------

def late_std(s, column="r.force_felt"):
    return float(s[column][s["time"] >= LATE].std())


def test_without_the_layer_the_delayed_wall_oscillates(folder):
    """The issue's table at 100 ms each way (4.86 N): the wall case does fail without passivity."""
    s, _ = run(wall(0.1), folder)
    assert late_std(s, "r.force") > 2.7


@pytest.mark.parametrize("delay, bound", [(0.05, 0.8), (0.1, 0.9), (0.2, 0.9)])
def test_tdpa_calms_the_force_and_keeps_the_port_passive(folder, delay, bound):
    s, summary = run(wall(delay, {"passivity": "tdpa"}), folder)
    energy = s["r.haptic_energy"]
    assert (energy >= 0).all()
    felt = late_std(s)
    assert felt < bound, f"force felt std {felt:.3f} N at {delay} s each way"
    # and the force is still felt: on average what the filter asks (a layer that withholds the
    # force is calm too, and useless)
    late = s["time"] >= LATE
    assert abs(s["r.force_felt"][late].mean() - s["r.force_requested"][late].mean()) < 0.3
    assert s["r.force_felt"][late].mean() < -4.0
    fig = summary["robots"]["r"]["haptic"]
    assert fig["observed_energy_min"] >= 0 and fig["energy_dissipated"] > 0
    assert fig["force_minus_lvca_rms"] > 0
    assert summary["robots"]["r"]["obstacle_clearance"]["min"] > 0  # the filter still holds the robot off


def test_tdpa_at_500_ms_halves_the_swing_but_does_not_settle_it(folder):
    """The known limit of this observer at h = 10 ms (docs/haptics.md, "Passivity"): the swing
    halves, it does not settle below 0.5 N."""
    (folder / "a").mkdir()
    (folder / "b").mkdir()
    plain, _ = run(wall(0.5), folder / "a")
    tdpa, _ = run(wall(0.5, {"passivity": "tdpa"}), folder / "b")
    assert (tdpa["r.haptic_energy"] >= 0).all()
    assert late_std(tdpa) < 0.6 * late_std(plain, "r.force")


def test_the_replay_keeps_each_robots_device_and_layer(folder):
    """replay.toml replays the commands on the same device and layer: the same rows."""
    # no rate: a device with one renders locally, from the handle the replay does not have
    # (tests/test_haptic_local.py)
    d = wall(0.1, {"passivity": "tdpa"}, robot_haptic={"device": {"f_max": 6.0, "damping": 20.0}}, t_end=12.0)
    a, _ = run(d, folder)
    replay = load_scenario(folder / "run" / "replay.toml")
    assert replay.robots[0].haptic == load_scenario(d, check_fmus=False).robots[0].haptic
    with open(folder / "log2.txt", "w") as log:
        _, summary = run_to_folder(replay, folder / "replayed", log=log)
    assert summary["status"] == "completed"
    b = read_signals(folder / "replayed")
    for name in ("v_ref", "v_new", "force", "force_requested", "force_felt", "haptic_energy"):
        np.testing.assert_array_equal(a[f"r.{name}"], b[f"r.{name}"], err_msg=name)


def test_at_site_operator_the_force_column_is_the_force_felt(folder):
    d = wall(0.1, {"passivity": "tdpa", "device": AT_H_FALCON}, t_end=12.0)
    d["filter"]["site"] = "operator"
    s, summary = run(d, folder)
    # at site "operator" the loop is local: force is what the device rendered
    np.testing.assert_array_equal(s["r.force"], s["r.force_felt"])
    assert (s["r.haptic_energy"] >= 0).all() and np.abs(s["r.force_felt"]).max() <= 8.0
    assert summary["robots"]["r"]["haptic"]["passivity"] == "tdpa"


def test_a_summary_rebuilt_from_the_rows_has_the_haptic_figures(folder):
    from orchestrator.output.summarize import rebuild_summary

    _, summary = run(wall(0.1, {"passivity": "tdpa", "device": "falcon"}, t_end=12.0), folder)
    rebuilt, _ = rebuild_summary(folder / "run")
    assert rebuilt["robots"]["r"]["haptic"] == summary["robots"]["r"]["haptic"]
