"""One FMU driver for the analysis (issue 23, "the house"): the black box, the braking model and
the white-box checks all step the FMU through ``analysis.drive.Driver``, so through the robot's
port mapping.

The foreign plant is DiffBot: the project's FMI 3.0 Unicycle under another model name, its inputs
and outputs renamed (its binary reads value references only; the wheel torques keep the names
docs/plant.md gives them). The white-box report of DiffBot, analysed through ``--ports``, must be
the Unicycle's under its own names to the last bit.
"""
from __future__ import annotations

import ast
import json
import re
from pathlib import Path

import pytest

from analysis.report import _numbers, run_analysis
from analysis.target import from_fmu
from models import build
from orchestrator.cli import main

from _foreign_fmus import rewrite_fmu

ROOT = Path(__file__).resolve().parent.parent
#: DiffBot's names for the Unicycle's inputs and outputs (m/s, rad/s, m, rad as declared)
DIFF_NAMES = {"v_ref": "cmd_speed", "omega_ref": "cmd_turn", "x": "east", "y": "north", "theta": "yaw",
              "v": "speed", "omega": "yaw_rate"}
H = 0.05  # s: the communication step (5x the default, for a shorter test: both sides use it)
DIFF_TABLE = "{ " + ", ".join(f'{role} = "{name}"' for role, name in DIFF_NAMES.items()) + " }"


@pytest.fixture(scope="module")
def diffbot(tmp_path_factory) -> Path:
    build.ensure_built(quiet=True)

    def rename(xml: str) -> str:
        for old, new in DIFF_NAMES.items():
            xml, n = re.subn(rf'name="{old}"', f'name="{new}"', xml)
            assert n == 1, old
        xml, n = re.subn('modelName="Unicycle"', 'modelName="DiffBot"', xml)
        assert n == 1
        return xml
    return rewrite_fmu(build.fmu_path("Unicycle", 3), tmp_path_factory.mktemp("foreign") / "DiffBot.fmu", rename)


def test_the_white_box_report_drives_a_foreign_plant_through_its_ports(diffbot, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["analyze", "--fmu", str(diffbot), "--ports", DIFF_TABLE, "--step", str(H), "--white-box-report",
                 "--out", str(out)]) == 0, capsys.readouterr().err
    assert "white-box report:" in capsys.readouterr().out
    got = json.loads((out / "white_box" / "plant" / "numbers.json").read_text(encoding="utf-8"))
    # the reference: the Unicycle under its own names, at the settings lvca analyze --fmu uses
    unicycle = from_fmu(build.fmu_path("Unicycle", 3), {}, v_max=0.5, h=H, safety_radius=0.5,
                        footprint_radius=0.3)
    want = json.loads(json.dumps(_numbers(run_analysis(unicycle)), default=float))
    assert (got["plant"].pop("fmu"), got["plant"].pop("label")) == (str(diffbot), "DiffBot.fmu")
    want["plant"].pop("fmu"), want["plant"].pop("label")
    assert got == want


def test_only_drive_py_steps_an_fmu_in_the_analysis():
    """No other module of analysis/ (or of the braking measurement below it) instantiates or steps
    an FMU: none imports fmpy's FMI 2/3 classes or the orchestrator's FMUPlant, and none calls doStep."""
    steppers = []
    driver = str(Path("orchestrator") / "avoidance" / "measure" / "drive.py")  # analysis.drive's names
    for path in sorted([*(ROOT / "analysis").rglob("*.py"), *(ROOT / "orchestrator" / "avoidance" / "measure").rglob("*.py")]):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.Attribute) and node.attr in ("doStep", "FMU2Slave", "FMU3Slave"):
                names = [node.attr]
            for name in names:
                if re.search(r"fmpy\.fmi[23]|FMUPlant|FMU[23]Slave|doStep", name):
                    steppers.append(f"{path.relative_to(ROOT)}:{node.lineno}: {name}")
    assert [s for s in steppers if not s.startswith(driver)] == []
    assert any(s.startswith(driver) for s in steppers), "the check sees drive.py's"
