"""`lvca export` of a scenario with ``filter.variant = "safe"``: the LVCA FMU gets variant = 1,
h, and each robot's footprint and braking model (its delay one step longer, for the package's
parallel master), and the package run in ecospy equals `lvca run` with ``delay = h`` and braking
models whose delays are h longer, bit for bit (tests/test_ssp.py has the paper variant)."""
from __future__ import annotations

import json
import re
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest

from models import build
from orchestrator.cli import main
from orchestrator.run import read_signals
from orchestrator.ssp import PARAMETER_SET
from test_ssp import HEAD_ON, SSD, SSV, assert_plants_equal, ecospy_run, one_compile_per_fmu  # noqa: F401 (a fixture)

H, T_END = 0.01, 20.0
#: braking models that make the last-resort bound act before the paper's cut: long stops
MODELS = {"left": {"lag_s": 0.5, "decel_m_s2": 0.5, "delay_s": 0.0, "creep_m_s": 0.005},
          "right": {"lag_s": 0.4, "decel_m_s2": None, "delay_s": 0.0, "creep_m_s": 0.0}}


def write_analysis(path: Path, extra_delay: float) -> Path:
    robots = {name: {"braking": {"model": model | {"delay_s": model["delay_s"] + extra_delay}}}
              for name, model in MODELS.items()}
    path.write_text(json.dumps({"robots": robots}))
    return path


def safe_head_on(tmp: Path, plant_version: int, variant: str = "safe") -> Path:
    """The scripted head-on pair driving straight at each other, footprints (almost) as large as
    the safety discs, with the safe variant; a short horizon (0.5 s), so that the paper's cut comes
    too late for these long stops and the last resort acts."""
    build.ensure_built(quiet=True)
    write_analysis(tmp / "analysis.json", 0.0)
    text = re.sub(r'fmu = "[^"]*"', f'fmu = "{build.fmu_path("Unicycle", plant_version).as_posix()}"',
                  HEAD_ON.read_text())
    text = re.sub(r"^variant = .*\n", "", text, flags=re.MULTILINE)  # the filter's, set below
    assert text.count("\ntau = 5.0\n") == 1
    text = text.replace("\ntau = 5.0\n", f'\ntau = 0.5\nvariant = "{variant}"\nbraking = "analysis.json"\n')
    text = text.replace('name = "left"\n', 'name = "left"\nfootprint_radius = 0.5\n')
    text = text.replace('name = "right"\n', 'name = "right"\nfootprint_radius = 0.45\n')
    assert "tau = 0.5" in text
    text, turns = re.subn(r"omega_ref = \[\{ type = \"sine\"[^\n]*\]", "omega_ref = 0.0", text)
    assert turns == 1  # straight at each other: the discs meet
    path = tmp / f"safe_head_on_{variant}.toml"
    path.write_text(text)
    return path


def delayed_run(tmp: Path, run: Path, variant: str) -> dict:
    """`lvca run` of the run's replay with delay = h and the braking delays h longer."""
    replay = (run / "replay.toml").read_text()
    assert "\ndelay = 0.0\n" in replay and '\nvariant = "safe"\n' in replay
    delayed_analysis = write_analysis(tmp / "analysis_delayed.json", H)
    replay = replay.replace("\ndelay = 0.0\n", f"\ndelay = {H!r}\n")
    replay = re.sub(r'braking = "[^"]*"', f'braking = "{delayed_analysis.as_posix()}"', replay)
    replay = replay.replace('\nvariant = "safe"\n', f'\nvariant = "{variant}"\n')
    path = run / f"replay_delay_{variant}.toml"  # beside commands/, which it names relatively
    path.write_text(replay)
    assert main(["run", str(path), "--out", str(tmp / f"delayed_{variant}"), "--quiet"]) == 0
    return read_signals(tmp / f"delayed_{variant}")


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_safe_package_equals_lvca_run_with_a_one_step_delay(tmp_path, fmi_version):
    scenario = safe_head_on(tmp_path, fmi_version)
    run = tmp_path / "run"
    assert main(["run", str(scenario), "--out", str(run), "--t-end", repr(T_END), "--quiet"]) == 0
    ssp = tmp_path / "safe.ssp"
    assert main(["export", str(scenario), "--ssp", str(ssp), "--commands", str(run),
                 "--fmi-version", str(fmi_version), "--t-end", repr(T_END)]) == 0
    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    lvca = next(e for e in root.iter(f"{SSD}Component") if e.get("name") == "lvca")
    sets = list(lvca.iter(f"{SSV}ParameterSet"))
    bound = {p.get("name"): float(p[0].get("value")) for p in sets[0].iter(f"{SSV}Parameter")}
    assert sets[0].get("name") == PARAMETER_SET
    assert bound["variant"] == 1.0 and bound["h"] == H
    assert bound["robot1.footprint_radius"] == 0.5 and bound["robot2.footprint_radius"] == 0.45
    assert bound["robot1.brake_lag"] == 0.5 and bound["robot1.brake_decel"] == 0.5
    assert bound["robot2.brake_decel"] == sys.float_info.max  # no limit, as the FMU reads it
    assert bound["robot1.brake_delay"] == H and bound["robot2.brake_creep"] == 0.0

    delayed = delayed_run(tmp_path, run, "safe")
    c = {"ssp": ssp, "h": H, "n": round(T_END / H), "robots": ("left", "right")}
    tool = ecospy_run(c)
    assert_plants_equal(tool, delayed, slice(None))
    for i, robot in ((1, "left"), (2, "right")):
        assert np.array_equal(tool[f"lvca.robot{i}.v_new"], delayed[f"{robot}.v_filter"])
        assert np.array_equal(tool[f"lvca.robot{i}.force"], delayed[f"{robot}.force"])
    # the safe variant acted: the paper's filter on the same commands gives other commands
    paper = delayed_run(tmp_path, run, "paper")
    assert not np.array_equal(paper["left.v_filter"], delayed["left.v_filter"])
