"""A run folder's replay.toml names its files relative to itself, or by ``{fmus}`` for the
project's own FMUs (orchestrator.run.replay_toml, docs/export.md): a run folder moved
elsewhere, with the foreign FMU and the braking analysis beside it, replays bit for bit, and
one of the project's FMUs is found wherever they are built."""
from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np

from models import build
from orchestrator.cli import main
from orchestrator.run import read_signals
from tests._foreign_fmus import SKID_PORTS, skidbot


def site(folder: Path) -> Path:
    """A scenario in ``folder`` with the foreign plant beside it (fmu = "SkidBot.fmu"), a robot
    on one of the project's FMUs with a recorded operator (cmds.csv), and LVCA's safe
    variant on a braking analysis in analysis/analysis.json: head-on, so the filter cuts."""
    skidbot(folder / "SkidBot.fmu")
    (folder / "cmds.csv").write_text("time,v_ref,omega_ref\n0.0,0.4,0.0\n1.0,0.45,0.05\n")
    model = {"lag_s": 0.3, "decel_m_s2": 0.5, "delay_s": 0.0, "creep_m_s": 0.0}
    (folder / "analysis").mkdir()
    (folder / "analysis" / "analysis.json").write_text(json.dumps(
        {"robots": {name: {"braking": {"model": model}} for name in ("skid", "uni")}}))
    path = folder / "portable.toml"
    path.write_text(f"""name = "portable"
h = 0.01
t_end = 4.0
start_delay = 0.2
[filter]
variant = "safe"
braking = "analysis/analysis.json"
[[robots]]
name = "skid"
fmu = "SkidBot.fmu"
[robots.parameters]
init_x = -1.5
init_y = 0.05
init_heading = 0.0
[robots.ports]
{SKID_PORTS}
[robots.operator]
type = "scripted"
v_ref = 0.4
omega_ref = 0.0
[[robots]]
name = "uni"
fmu = "{{fmus}}/2.0/Unicycle.fmu"
[robots.parameters]
x0 = 1.5
theta0 = 3.141592653589793
[robots.operator]
type = "recorded"
file = "cmds.csv"
""")
    return path


def test_a_moved_run_folder_replays_bit_for_bit(tmp_path):
    here = tmp_path / "here"
    here.mkdir()
    scenario = site(here)
    assert main(["run", str(scenario), "--out", str(here / "run"), "--quiet"]) == 0
    text = (here / "run" / "replay.toml").read_text()
    assert str(tmp_path) not in text  # no absolute path left (the comment's neither)
    replay = tomllib.loads(text)
    assert [r["fmu"] for r in replay["robots"]] == ["../SkidBot.fmu", "{fmus}/2.0/Unicycle.fmu"]
    assert replay["filter"]["braking"] == "../analysis/analysis.json"
    assert [r["operator"]["file"] for r in replay["robots"]] == ["commands/skid.csv", "commands/uni.csv"]

    # elsewhere: the run folder, the FMU and the analysis beside it; the original site gone
    there = tmp_path / "elsewhere" / "deeper"
    there.mkdir(parents=True)
    shutil.move(here / "run", there / "run")
    shutil.copy(here / "SkidBot.fmu", there / "SkidBot.fmu")
    shutil.copytree(here / "analysis", there / "analysis")
    shutil.rmtree(here)
    assert main(["run", str(there / "run" / "replay.toml"), "--out", str(there / "replay"), "--quiet"]) == 0
    assert (there / "replay" / "signals.csv").read_bytes() == (there / "run" / "signals.csv").read_bytes()
    # a test that can fail: both robots moved, the filter cut, the foreign plant's units were converted
    a = read_signals(there / "run")
    assert a["skid.x"][-1] - a["skid.x"][0] > 0.5 and a["uni.x"][0] - a["uni.x"][-1] > 0.2
    assert np.any(a["skid.v_new"] < a["skid.v_ref"] - 0.05)
    # m/s, though the FMU speaks km/h (3.6 times the number): the plant's v follows v_new
    assert 0.5 * a["skid.v_new"].max() < a["skid.v"].max() <= a["skid.v_new"].max() + 1e-9


def test_a_replay_finds_the_projects_fmus_where_they_are_built(tmp_path, monkeypatch):
    """``{fmus}`` follows the project's FMUs (``$LVCA_FMU_DIR``): the run's FMU folder is gone
    when the replay runs on a copy elsewhere, so an absolute path would not load."""
    first, second = tmp_path / "fmus_a", tmp_path / "fmus_b"
    shutil.copytree(build.fmu_path("Unicycle", 2).parent.parent, first)
    monkeypatch.setenv("LVCA_FMU_DIR", str(first))
    here = tmp_path / "here"
    here.mkdir()
    scenario = site(here)
    assert main(["run", str(scenario), "--out", str(here / "run"), "--quiet"]) == 0
    assert 'fmu = "{fmus}/2.0/Unicycle.fmu"' in (here / "run" / "replay.toml").read_text()
    shutil.move(first, second)
    monkeypatch.setenv("LVCA_FMU_DIR", str(second))
    out = tmp_path / "replay"
    assert main(["run", str(here / "run" / "replay.toml"), "--out", str(out), "--quiet"]) == 0
    assert (out / "signals.csv").read_bytes() == (here / "run" / "signals.csv").read_bytes()
