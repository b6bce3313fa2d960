"""Test-only: SkidBot, an FMI 3.0 plant the project does not ship (KinematicLag's binary under
another model name, with other variable and start-parameter names; km/h, deg/s, deg), and the
port table that maps the orchestrator's roles onto it."""
from __future__ import annotations

import re
from pathlib import Path

from models import build
from tests._foreign_fmus import rewrite_fmu

#: the foreign plant's names for KinematicLag's variables
SKID_NAMES = {"speed_cmd": "u_speed", "yaw_rate_cmd": "u_turn", "pos_x": "px", "pos_y": "py",
              "heading": "yaw_deg", "speed": "fwd_speed", "start_x": "init_x", "start_y": "init_y",
              "start_heading": "init_heading"}
#: ``[robots.ports]`` lines for SkidBot (it has no yaw-rate output: omega = false)
SKID_PORTS = "\n".join(f'{role} = "{SKID_NAMES[var]}"' for role, var in
                       (("v_ref", "speed_cmd"), ("omega_ref", "yaw_rate_cmd"), ("x", "pos_x"),
                        ("y", "pos_y"), ("theta", "heading"), ("v", "speed"))) + "\nomega = false"


def skidbot(path: Path) -> Path:
    """Write SkidBot's FMU at ``path`` and return it."""
    def rename(xml: str) -> str:
        xml = xml.replace('modelName="KinematicLag"', 'modelName="SkidBot"')
        for old, new in SKID_NAMES.items():
            xml, n = re.subn(rf'name="{old}"', f'name="{new}"', xml)
            assert n == 1, old
        return xml
    build.ensure_built(quiet=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    return rewrite_fmu(build.fmu_path("KinematicLag", 3), path, rename)
