"""The filter's own change of the command apart from the delays' (docs/delays.md, "Transparency"),
and "not reached by t_end", through the CLI, on a plant the project does not ship: an FMI 3.0
copy of KinematicLag with other variable and parameter names (inputs km/h and deg/s, outputs
deg and km/h), two robots head-on, each link with delay, jitter and loss.

The command each filter received is rebuilt here by brute force (the newest packet arrived by
each step, from the channel's own stream), not by the channel class the summary replays."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _foreign_fmus import renamed_lag_fmu
from orchestrator.delays import COMMAND, channel_stream
from orchestrator.output import read_signals

PROJECT = Path(__file__).resolve().parent.parent
H = 0.01  # s
T_END = 8.0  # s: the robots meet at about 4 s
#: the foreign plant's names for KinematicLag's variables
RENAMED = {"speed_cmd": "u_fwd", "yaw_rate_cmd": "u_yaw", "pos_x": "east", "pos_y": "north", "heading": "yaw",
           "speed": "fwd", "start_x": "init_e", "start_y": "init_n", "start_heading": "init_yaw"}
LINK = {"delay": 0.1, "jitter": 0.05, "loss": 0.1}  # s, s, -
SEED = 3


@pytest.fixture(scope="module")
def plant(tmp_path_factory) -> Path:
    return renamed_lag_fmu(tmp_path_factory.mktemp("foreign") / "Rover3.fmu", RENAMED)


def scenario(path: Path, fmu: Path, method: str, site: str, link: dict) -> Path:
    """Two rovers head-on on the x axis, scripted: 0.4 m/s and a sine of 0.3 rad/s on ω_ref
    (so that a command delayed by other steps than the channel's differs from it); r1 has a goal
    10 m ahead, out of reach by t_end."""
    channel = "{ " + ", ".join(f"{k} = {v}" for k, v in link.items()) + " }"
    lines = [f'name = "{path.stem}"', f"h = {H}", f"t_end = {T_END}", "start_delay = 0.0",
             "[filter]", f'method = "{method}"', f'site = "{site}"']
    lines += ['variant = "paper"'] if method == "lvca" else []  # no braking measured before the run
    lines += ["[defaults.delays]", f"command = {channel}", "feedback = { delay = 0.1 }", f"seed = {SEED}"]
    for name, x, heading, goal in (("r1", -2.0, 0.0, "[8.0, 0.0]"), ("r2", 2.0, 180.0, None)):
        lines += ["[[robots]]", f'name = "{name}"', f'fmu = "{fmu}"']
        lines += [f"goal = {goal}"] if goal else []
        lines += ["[robots.ports]", 'v_ref = "u_fwd"', 'omega_ref = "u_yaw"', 'x = "east"', 'y = "north"',
                  'theta = "yaw"', 'v = "fwd"', "omega = false"]
        lines += ["[robots.parameters]", f"init_e = {x}", f"init_yaw = {heading}"]
        lines += ["[robots.operator]", 'type = "scripted"', "v_ref = 0.4",
                  "omega_ref = { type = \"sine\", amplitude = 0.3, frequency = 0.5 }"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def lvca(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], cwd=PROJECT,
                          capture_output=True, text=True, timeout=300)


def received(sent: np.ndarray, robot: str, link: dict) -> np.ndarray:
    """What the command channel of ``robot`` delivers at each step for ``sent`` (steps, 2): by
    brute force, the newest packet arrived by then, zero before the first."""
    n = len(sent)
    draws = channel_stream(SEED, COMMAND, robot).random((n, 2))
    arrival = np.arange(n) + np.floor((link["delay"] + link["jitter"] * draws[:, 1]) / H + 0.5).astype(int)
    kept = ~(draws[:, 0] < link["loss"])
    out = np.zeros_like(sent)
    for k in range(n):
        arrived = np.flatnonzero(kept[: k + 1] & (arrival[: k + 1] <= k))
        if len(arrived):
            out[k] = sent[arrived.max()]
    return out


def figures(folder: Path, site: str, link: dict) -> tuple[float, float, float]:
    """max |ω_filter − ω_in|, mean |v_in − v_filter| and max |ω_new − ω_ref| from the signals."""
    sig = read_signals(folder)
    w_own, v_own, w_end = 0.0, [], 0.0
    for r in ("r1", "r2"):
        sent = np.column_stack([sig[f"{r}.v_ref"], sig[f"{r}.omega_ref"]])
        v_in, w_in = (received(sent, r, link) if site == "robot" else sent).T
        w_own = max(w_own, float(np.abs(sig[f"{r}.omega_filter"] - w_in).max()))
        v_own.append(np.abs(v_in - sig[f"{r}.v_filter"]))
        w_end = max(w_end, float(np.abs(sig[f"{r}.omega_new"] - sig[f"{r}.omega_ref"]).max()))
    return w_own, float(np.mean(np.concatenate(v_own))), w_end


@pytest.mark.parametrize("method, site, link", [
    ("lvca", "robot", LINK), ("lvca", "operator", LINK), ("orca", "robot", LINK),
    ("orca", "robot", {"delay": 0.2, "jitter": 0.0, "loss": 0.0})])
def test_the_filter_s_own_change_apart_from_the_delay_s(plant, tmp_path, method, site, link):
    out = tmp_path / "run"
    run = lvca("run", scenario(tmp_path / f"{method}.toml", plant, method, site, link), "--out", out, "--quiet")
    assert run.returncode == 0, run.stderr
    s = json.loads((out / "summary.json").read_text())
    own, end = s["max_abs_omega_filter_minus_omega_in"], s["max_abs_omega_new_minus_omega_ref"]
    w_own, v_own, w_end = figures(out, site, link)
    assert own == w_own and end == w_end  # bit for bit: the channels replayed as they ran
    assert s["filter_transparency"]["omega_max"] == w_own  # start_delay = 0: every row is active
    assert s["filter_transparency"]["v_mean"] == pytest.approx(v_own, rel=1e-12, abs=1e-15)
    assert s["transparency"]["omega_max"] == w_end  # the old keys stay, end to end
    if method == "lvca":
        assert own == 0.0 and s["filter_transparency"]["omega_rms"] == 0.0  # LVCA never touches ω
        assert end > 0.05  # the delay's part: 0.3 rad/s · 2π · 0.5 Hz · 0.1 s ≈ 0.09 rad/s
    else:
        assert own > 0.1  # ORCA turns to avoid
    if site == "robot" and method == "lvca":
        assert s["filter_transparency"]["v_mean"] > 0  # it cut v: the test sees the filter act
    assert s["filter_transparency"]["end_to_end_delay"] == "the links' delay"
    fig = "0" if own == 0 else format(own, ".3g")
    assert (f"filter (against the command it received): max |ω_filter − ω_in| = {fig} rad/s, "
            f"mean |v_in − v_filter| = {s['filter_transparency']['v_mean']:.4f} m/s") in run.stdout.splitlines()
    assert (f"end to end (with the links' delay): max |ω_new − ω_ref| = {end:.3g} rad/s, "
            f"mean |v_ref − v_new| = {s['mean_abs_v_ref_minus_v_new']:.4f} m/s") in run.stdout.splitlines()
    assert "omega_new - omega_ref" not in run.stdout
    # item 2: r1's goal is out of reach
    left = s["robots"]["r1"]["final_distance_to_goal"]
    assert s["robots"]["r1"]["completion_time"] is None and left > 1
    assert f"  r1: not reached by t_end ({left:.2g} m to go)" in run.stdout.splitlines()
    assert "reached at never" not in run.stdout
    # lvca summarize rebuilds the same figures from the rows on disk (the channels replayed again)
    again = lvca("summarize", out)
    assert again.returncode == 0, again.stderr
    rebuilt = json.loads((out / "summary.json").read_text())
    assert rebuilt["max_abs_omega_filter_minus_omega_in"] == own
    for key, value in s["filter_transparency"].items():  # sums taken in other blocks: to rounding
        assert rebuilt["filter_transparency"][key] == (value if key.endswith("max") or not isinstance(value, float)
                                                       else pytest.approx(value, rel=1e-12)), key


def test_without_links_both_figures_are_the_filter_s(plant, tmp_path):
    """No delay anywhere: end to end is the filter's change, and the report says no delay."""
    out = tmp_path / "run"
    path = scenario(tmp_path / "ideal.toml", plant, "orca", "robot", {"delay": 0.0})
    run = lvca("run", path, "--out", out, "--quiet")
    assert run.returncode == 0, run.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["max_abs_omega_filter_minus_omega_in"] == s["max_abs_omega_new_minus_omega_ref"] > 0.1
    assert s["filter_transparency"]["end_to_end_delay"] is None
    assert any(line.startswith("end to end: max |ω_new − ω_ref| = ") for line in run.stdout.splitlines())


def test_rows_that_skip_steps_replay_the_links_from_the_commands(plant, tmp_path):
    """A run recorded every 5th step: the run's own summary has the figure (it sees every step);
    a summary rebuilt from those rows replays the channels on commands/<robot>.csv (every step),
    and without them it cannot, and says so."""
    out = tmp_path / "run"
    path = scenario(tmp_path / "thin.toml", plant, "lvca", "robot", LINK)
    run = lvca("run", path, "--out", out, "--quiet", "--output-interval", 5 * H)
    assert run.returncode == 0, run.stderr
    assert json.loads((out / "summary.json").read_text())["max_abs_omega_filter_minus_omega_in"] == 0.0
    again = lvca("summarize", out)
    assert again.returncode == 0, again.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["max_abs_omega_filter_minus_omega_in"] == 0.0  # at the recorded rows, against the replayed input
    assert s["max_abs_omega_new_minus_omega_ref"] > 0.05
    for f in (out / "commands").iterdir():
        f.unlink()
    again = lvca("summarize", out)
    assert again.returncode == 0, again.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["max_abs_omega_filter_minus_omega_in"] is None and s["filter_transparency"]["omega_max"] is None
    assert "cannot be replayed" in s["filter_transparency"]["note"]
    assert "filter (against the command it received): max |ω_filter − ω_in| = – rad/s" in again.stdout
    assert math.isfinite(s["max_abs_omega_new_minus_omega_ref"])  # the end-to-end figure is kept


def test_a_killed_run_is_not_reached_by_its_last_row(plant, tmp_path):
    """A run killed at 4 s (its rows cut there, summary.json left "running"): `lvca summarize`
    says where the rows stop, not t_end."""
    out = tmp_path / "run"
    run = lvca("run", scenario(tmp_path / "killed.toml", plant, "lvca", "robot", LINK), "--out", out, "--quiet")
    assert run.returncode == 0, run.stderr
    signals = out / "signals.csv"
    signals.write_text("".join(signals.read_text().splitlines(keepends=True)[:402]))  # header, steps 0 ... 400
    summary = json.loads((out / "summary.json").read_text())
    (out / "summary.json").write_text(json.dumps({**summary, "status": "running", "pid": None}))
    again = lvca("summarize", out)
    assert again.returncode == 0, again.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "killed" and s["rows_computed"] == 401
    left = s["robots"]["r1"]["final_distance_to_goal"]
    assert f"  r1: not reached by the last row at 4.00 s ({left:.2g} m to go)" in again.stdout.splitlines()
    assert s["max_abs_omega_filter_minus_omega_in"] == 0.0  # every step up to there: the channels replayed
