"""The local rendering loop: a device with a rate renders the force itself, at its rate, from the
handle's own state (docs/haptics.md, "The local loop"; docs/operators.md, "A device that renders
locally").

Two kinds of check: the human model with a held packet (what the station holds at the wall: v_new
held by the cut, the cut's side), against an independent integration and against the analysis's
bound of the local loop; and the wall case of issue 20 as whole runs (one Unicycle, the modelled
operator pushing straight at a wall segment, k_v = 25 N*s/m, h = 10 ms, site "robot", the same
delay on both channels).
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import orchestrator as oc
from analysis.cli import main as analyze
from analysis.haptic.loop import HandleLoop
from orchestrator.haptics.local import LocalDevice, local_rows
from orchestrator.operators import HumanOperator, HumanParameters
from orchestrator import load_scenario

from _haptic_wall import H, LATE, folder, run, wall  # noqa: F401 (folder: a fixture)

RATE = 1000.0  # Hz: the Falcon's
STEADY = dict(goal=(100.0, 0.0), noise_v=0.0, noise_omega=0.0, veer_max=0.0, patience=math.inf)





# --------------------------------------------------------------------------
# The model with a held packet
# --------------------------------------------------------------------------

def held(params: HumanParameters, k_v: float, h: float, t_end: float, *, v_rx, side: float = -1.0,
         f_max: float = math.inf, tdpa: bool = False, v_max: float = 0.5, local: bool = True):
    """Step the human model as the station does, with the packet held: v_new received ``v_rx``
    (m/s, or a function of the step's time), the filter's force of sign ``side``. ``local=False``: the force computed from the
    command of the step before and held over the step (the law without a local loop).
    Returns per step (v_ref, requested, felt, energy_min, dissipated)."""
    op = HumanOperator(params, v_max=v_max)
    if local:
        op.render_locally(LocalDevice(k_v, f_max, RATE, tdpa))
    op.reset(h)
    out, f = [], 0.0
    at = v_rx if callable(v_rx) else (lambda t: v_rx)
    for k in range(int(round(t_end / h)) + 1):
        v_rx = at(k * h)
        if local:
            op.receive(v_rx)
            v, _ = op.step(k, k * h, 0.0, 0.0, 0.0, 0.0, 0.0, side)
            out.append((v,) + op.rendered)
        else:
            v, _ = op.step(k, k * h, 0.0, 0.0, 0.0, 0.0, 0.0, f)
            f = min(0.0, -k_v * (v - v_rx))
            out.append((v, f, f, 0.0, 0.0))
    return np.array(out)


def reference(params: HumanParameters, k_v: float, h: float, t_end: float, *, v_rx, f_max: float,
              tdpa: bool, sub: int = 40):
    """An independent solution of the same loop: RK4 in ``sub`` sub-steps per device tick (no
    transition matrix), the tick law written out again; v_ref at each step."""
    m, b, k, g = params.m_d, params.b_h + params.b_d, params.k_h, params.g
    ticks = round(h * RATE)
    dt = h / ticks
    q = qd = 0.0
    q_star = 0.5 / g  # aligned with a far goal: v* = v_max
    energy, q_prev = 0.0, 0.0
    v_out = [0.0]

    def acc(q, qd, f):
        return (k * (q_star - q) - b * qd + f) / m

    for j in range(int(round(t_end / h))):
        v_new = v_rx((j + 1) * h)  # what the station holds over the step that ends at t_{j+1}
        for _ in range(ticks):
            f = min(0.0, -k_v * (min(g * q, 0.5) - v_new))
            f = max(f, -f_max)
            if tdpa:
                w = f * (q - q_prev)
                if w > energy:
                    f, w = energy / (q - q_prev), energy
                energy -= w
            q_prev = q
            s = dt / sub
            for _ in range(sub):
                k1q, k1v = qd, acc(q, qd, f)
                k2q, k2v = qd + 0.5 * s * k1v, acc(q + 0.5 * s * k1q, qd + 0.5 * s * k1v, f)
                k3q, k3v = qd + 0.5 * s * k2v, acc(q + 0.5 * s * k2q, qd + 0.5 * s * k2v, f)
                k4q, k4v = qd + s * k3v, acc(q + s * k3q, qd + s * k3v, f)
                q += s * (k1q + 2 * k2q + 2 * k3q + k4q) / 6
                qd += s * (k1v + 2 * k2v + 2 * k3v + k4v) / 6
        v_out.append(min(g * q, 0.5))
    return np.array(v_out)


@pytest.mark.parametrize("f_max, tdpa", [(math.inf, False), (3.0, False), (math.inf, True)])
def test_the_local_loop_is_the_independent_integration(f_max, tdpa):
    """The handle integrated exactly between device ticks, the force held over each tick, saturated,
    with or without the observer and controller: RK4 in sub-steps agrees to 1e-7 m/s."""
    p = HumanParameters(**STEADY)

    def wall_speed(t):  # m/s: a wall that moves, so that it gives energy out and the controller acts
        return 0.1 + 0.1 * math.sin(2 * math.pi * 3.0 * t)

    got = held(p, 25.0, H, 1.0, v_rx=wall_speed, f_max=f_max, tdpa=tdpa)
    want = reference(p, 25.0, H, 1.0, v_rx=wall_speed, f_max=f_max, tdpa=tdpa)
    # with the controller, once the energy is used up (E = 0) whether a tick's force is kept or
    # cut turns on the sign of a motion of rounding size: the two part after a few steps of it
    upto = 23 if tdpa else len(want)
    np.testing.assert_allclose(got[:upto, 0], want[:upto], atol=1e-7)
    assert got[:, 2].min() < -1.0  # pushing into the wall: the force is felt
    if f_max < math.inf:
        assert np.abs(got[:, 2]).max() <= f_max and np.abs(got[:, 1]).max() > f_max
    if tdpa:
        # the moving wall gave energy out: the controller acted within the steps compared
        assert (got[:, 3] >= 0).all() and got[upto - 3, 4] > 0


def bounce(k_v: float, h: float, local: bool = True) -> float:
    """Hands off (k_h = b_h = 0), the handle at rest 0.01 m inside the rendered wall (v_new -0.1 m/s):
    the kinetic energy it leaves with over the energy the wall stored. Below 1 the contact is
    passive; above 1 it gave out energy it never took. The exit speed is read from how far the
    handle coasts on its own damping: v_exit * m_d / b_d (a workspace too wide to stop it)."""
    p = HumanParameters(**STEADY, k_h=0.0, b_h=0.0, q_max=1.0)
    v_rx = -0.1
    v = held(p, k_v, h, 3.0, v_rx=v_rx, v_max=5.0, local=local)[-1, 0]
    v_exit = (v_rx - v) / p.g * p.b_d / p.m_d
    return (p.m_d * v_exit**2) / (k_v * p.g * (v_rx / p.g) ** 2)


def test_hands_off_is_passive_at_10_20_and_50_ms():
    """The issue's hands-off target: at k_v = 25 with communication periods of 10, 20 and 50 ms
    the local loop is the same passive contact (the force renders at 1 kHz whatever h); the force
    held over each step, as without a local loop, is active at every one of them."""
    ratios = {h: bounce(25.0, h) for h in (0.01, 0.02, 0.05)}
    for h, r in ratios.items():
        assert r < 0.9, (h, r)
        assert r == pytest.approx(ratios[0.01], rel=1e-6)
        assert bounce(25.0, h, local=False) > 1.05, h
    # at h = 1/rate the local loop is the law at h, bit for bit
    assert bounce(25.0, 0.001) == bounce(25.0, 0.001, local=False)


@pytest.mark.parametrize("haptic", [None, {"device": "falcon"}])
def test_a_hands_off_operator_runs_with_and_without_a_local_loop(folder, haptic):
    """k_h = b_h = 0 through a whole run (stepped in Python: the C fleet has no hands-off handle):
    nobody pushes, so the robot only drifts with the command noise, and nothing blows up."""
    s, _ = run(wall(0.05, haptic, human={"k_h": 0.0, "b_h": 0.0}, t_end=8.0), folder)
    assert np.isfinite(s["r.v_ref"]).all() and np.abs(s["r.v_ref"]).max() < 0.1
    assert np.abs(s["r.x"] + 2.0).max() < 0.2


def test_the_local_bound_against_the_model():
    """The analysis's bound of the local loop (the exact loop at the device's tick, N = 0): the
    model with its own arm settles at 0.8x and keeps oscillating at 1.25x, at h = 10 and 50 ms;
    hands off the contact is passive at 0.8x and active at 1.25x."""
    p = HumanParameters(**STEADY)
    tick = 1.0 / RATE
    bound, hz = HandleLoop(p.m_d, p.b_h + p.b_d, p.k_h, p.g, tick).bound(0)
    assert 2000 < bound < 2500 and 40 < hz < 60  # far above the 244 N*s/m of the force held over 10 ms
    for h in (0.01, 0.05):
        below = held(p, 0.8 * bound, h, 3.0, v_rx=0.1)[:, 2]
        above = held(p, 1.25 * bound, h, 3.0, v_rx=0.1)[:, 2]
        late = slice(-int(1.0 / h), None)
        assert below[late].std() < 1e-3 and below[late].mean() < -5.0, h
        assert above[late].std() > 2.0, h
    off, _ = HandleLoop(p.m_d, p.b_d, 0.0, p.g, tick).bound(0)
    assert off == pytest.approx(2 * p.b_d / (p.g * tick), rel=0.01)  # Colgate & Schenkel at 1 ms
    assert bounce(0.8 * off, 0.01) < 1.0 < bounce(1.25 * off, 0.01)


# --------------------------------------------------------------------------
# Which sources render locally, and what the analysis says
# --------------------------------------------------------------------------

def test_only_a_device_with_a_rate_and_a_source_that_can_render_locally():
    sc = load_scenario(wall(0.1, {"device": "falcon"}), check_fmus=False)
    assert local_rows(sc) == [0]
    assert local_rows(load_scenario(wall(0.1, {"device": {"f_max": 8.0}}), check_fmus=False)) == []
    scripted = wall(0.1, {"device": "falcon"})
    scripted["robots"][0]["operator"] = {"type": "scripted", "v_ref": 0.5, "omega_ref": 0.0}
    assert local_rows(load_scenario(scripted, check_fmus=False)) == []


def test_the_feedback_packet_carries_v_new_only_for_a_local_loop():
    from orchestrator.delays import FEEDBACK_COLUMNS, feedback_columns

    local = load_scenario(wall(0.1, {"device": "falcon"}), check_fmus=False)
    assert feedback_columns(local) == FEEDBACK_COLUMNS["robot"] + ("v_filter",)
    at_h = load_scenario(wall(0.1, {"device": {"f_max": 8.0}}), check_fmus=False)
    assert feedback_columns(at_h) == FEEDBACK_COLUMNS["robot"]  # the paper's packet, so its runs are unchanged
    local.filter.site = "operator"
    assert feedback_columns(local) == FEEDBACK_COLUMNS["operator"]  # the filter's output is at the station


def test_the_c_fleet_leaves_a_local_or_hands_off_model_to_python():
    from orchestrator.operators import human_fleet

    data = np.zeros((1, 12))
    for op in (HumanOperator(HumanParameters(**STEADY), v_max=0.5),
               HumanOperator(HumanParameters(**STEADY, k_h=0.0, b_h=0.0), v_max=0.5)):
        if op.params.k_h > 0:
            op.render_locally(LocalDevice(25.0, 8.0, RATE, False))
        op.reset(H)
        with pytest.raises(ValueError, match="step such a model in Python"):
            human_fleet([op], [0], data, (0, 1, 2, 9, 5, 6))


def test_a_source_that_cannot_render_locally_gets_the_force_as_before(folder):
    """A scripted operator with a rated device: the run is that of the same device without the
    rate (the force rendered at h as it arrives), bit for bit."""
    op = {"type": "scripted", "v_ref": 0.5, "omega_ref": 0.0}
    d = wall(0.1, {"passivity": "tdpa", "device": {"f_max": 5.0, "rate": RATE}}, t_end=12.0)
    d["robots"][0]["operator"] = op
    e = wall(0.1, {"passivity": "tdpa", "device": {"f_max": 5.0}}, t_end=12.0)
    e["robots"][0]["operator"] = op
    run(d, folder / "a")
    run(e, folder / "b")
    assert (folder / "a/run/signals.csv").read_bytes() == (folder / "b/run/signals.csv").read_bytes()


def test_the_analysis_knows_the_local_loop(tmp_path):
    """A robot whose Falcon renders locally is analysed for the loop it has: the exact loop at the
    device's 1 ms tick, round trip 0 at every delay (the delay acts on v_new, held at the wall);
    haptic.json and the report say so. Without the rate the force travels: 100 ms each way."""
    path = tmp_path / "wall.toml"
    path.write_text(oc.scenario_to_toml(wall(0.1, {"device": "falcon"})), encoding="utf-8")
    out = tmp_path / "out"
    assert analyze([str(path), "--haptic", "--out", str(out)]) == 0
    r = json.loads((out / "haptic.json").read_text())["robots"]["r"]
    p = HumanParameters(goal=(4.0, 0.0))
    bound, hz = HandleLoop(p.m_d, p.b_h + p.b_d, p.k_h, p.g, 1.0 / RATE).bound(0)
    assert r["loop_analysed"] == "local" and r["loop_step_s"] == pytest.approx(0.001)
    assert r["loop"]["h_s"] == pytest.approx(0.001) and "local rendering loop" in r["each_way"]
    for row in r["stability"]:
        assert row["round_trip_steps"] == 0
        assert row["max_stable_k_v"] == pytest.approx(bound, rel=1e-5)
        assert row["oscillation_hz"] == pytest.approx(hz, rel=1e-3)
    assert r["delay_limit_s"] is None and "renders the force locally" in r["delay_limit"]
    assert "device's tick of 0.001 s" in (out / "report.md").read_text()
    path.write_text(oc.scenario_to_toml(wall(0.1, {"device": {"f_max": 8.0}})), encoding="utf-8")
    assert analyze([str(path), "--haptic", "--out", str(out)]) == 0
    r = json.loads((out / "haptic.json").read_text())["robots"]["r"]
    assert r["loop_analysed"] == "robot" and r["stability"][-1]["round_trip_steps"] == 20
    assert r["delay_limit"].startswith("finite")


# --------------------------------------------------------------------------
# The wall case, whole runs
# --------------------------------------------------------------------------

def late_std(s, column="r.force_felt"):
    return float(s[column][s["time"] >= LATE].std())


@pytest.mark.parametrize("delay, operator", [
    (0.05, None), (0.1, None), (0.2, None),
    # at 500 ms each way the operator's heading loop (K_theta = 1.5/s over the 0.2 s reaction and
    # the 1 s round trip) is unstable: excited by the steering noise, the robot swings its heading
    # by +-1 rad at the wall, and the force felt follows the intent (docs/haptics.md). Straight:
    (0.5, {"noise_omega": 0.0}),
])
def test_tdpa_at_the_device_rate_meets_the_issue_target(folder, delay, operator):
    s, summary = run(wall(delay, {"passivity": "tdpa", "device": "falcon"}, human=operator), folder)
    # haptic_energy is the smallest observed energy over each step's device ticks
    assert (s["r.haptic_energy"] >= 0).all()
    felt = late_std(s)
    assert felt < 0.5, f"force felt std {felt:.3f} N at {delay} s each way"
    late = s["time"] >= LATE
    assert s["r.force_felt"][late].mean() < -4.0  # the force is felt: calm, not withheld
    assert abs(s["r.force_felt"][late].mean() - s["r.force_requested"][late].mean()) < 0.05
    fig = summary["robots"]["r"]["haptic"]
    assert fig["observed_energy_min"] >= 0 and fig["energy_dissipated"] > 0
    assert summary["robots"]["r"]["obstacle_clearance"]["min"] > 0  # the filter still holds the robot off


def test_without_the_local_loop_the_straight_wall_at_500_ms_oscillates(folder):
    """The target above can fail: the same operator without the device, 500 ms each way."""
    s, _ = run(wall(0.5, human={"noise_omega": 0.0}), folder)
    assert late_std(s, "r.force") > 2.0


def test_the_force_rms_agrees_between_1_and_10_ms(folder):
    """The issue's target: a local loop keeps the force loop apart from the network period."""
    # pressed on the wall from t = 10 s on (5.36 N over 15-25 s, 4.67 N over 10-15 s, both within
    # 0.05 % between the steps): 15 s of run, a third of them at h = 1 ms, suffice
    t_end = 15.0

    def paper_filter(d: dict) -> dict:
        # the safe variant would first measure the plant's braking at h = 1 ms (10 s of start-up);
        # the paper's filter cuts at the wall alike at both steps
        d["filter"]["variant"] = "paper"
        return d

    a, _ = run(paper_filter(wall(0.1, {"device": "falcon"}, t_end=t_end, h=0.001)), folder / "a")
    b, _ = run(paper_filter(wall(0.1, {"device": "falcon"}, t_end=t_end)), folder / "b")

    def rms(s):
        f = s["r.force_felt"][s["time"] >= 10.0]
        return float(np.sqrt((f**2).mean()))

    print(f"force felt RMS over t >= 10 s: {rms(a):.4f} N at h = 1 ms, {rms(b):.4f} N at h = 10 ms")
    assert rms(a) > 4.0 and abs(rms(a) - rms(b)) < 0.05 * rms(a), (rms(a), rms(b))


def test_without_a_link_and_at_site_operator_the_local_loop_runs_too(folder):
    for name, delay, site in (("none", None, "robot"), ("op", 0.2, "operator")):
        d = wall(delay, {"passivity": "tdpa", "device": "falcon"}, t_end=30.0)
        d["filter"]["site"] = site
        s, summary = run(d, folder / name)
        late = s["time"] >= 20.0
        assert (s["r.haptic_energy"] >= 0).all()
        assert s["r.force_felt"][late].std() < 0.5 and s["r.force_felt"][late].mean() < -4.0, name
        # the bus's force stays the filter's: the device renders its own from it
        assert not np.array_equal(s["r.force"], s["r.force_felt"])
