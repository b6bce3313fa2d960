"""Test-only builders of foreign plant FMUs, the one module the tests take them from: copies
of the project's FMUs with an edited modelDescription.xml or sources (:func:`rewrite_fmu`),
KinematicLag's FMI 3.0 binary under other variable names (:func:`renamed_lag_fmu`; SkidBot,
:func:`skidbot`, is the usual one), and pythonfmu plants (FMI 2.0 Co-Simulation, no units,
no InitialUnknowns), plus a scenario that drives them."""
from __future__ import annotations

import re
import subprocess
import sys
import zipfile
from pathlib import Path

#: the KinematicLag mapping of scenarios/mixed_fleet.toml (km/h, deg, no yaw-rate output)
LAG_PORTS = {"v_ref": "speed_cmd", "omega_ref": "yaw_rate_cmd", "x": "pos_x", "y": "pos_y",
             "theta": "heading", "v": "speed"}


def rewrite_fmu(src: Path, dst: Path, xml=None, drop=(), members=None) -> Path:
    """A copy of the FMU ``src`` at ``dst``: modelDescription.xml passed through ``xml(text)``,
    members whose name starts with one of ``drop`` left out, the other members' bytes passed
    through ``members(name, data)``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if any(item.filename.startswith(d) for d in drop):
                continue
            data = zin.read(item)
            if item.filename == "modelDescription.xml" and xml is not None:
                data = xml(data.decode()).encode()
            if members is not None:
                data = members(item.filename, data)
            zout.writestr(item, data)
    return dst


def renamed_lag_fmu(path: Path, names: dict[str, str], model_name: str | None = None) -> Path:
    """KinematicLag's FMI 3.0 FMU, written at ``path``, with each variable ``old`` of ``names``
    renamed ``names[old]`` (each must be there exactly once) and, if given, another modelName.

    Its binary reads value references only, so it runs as before: a plant FMU the project does
    not ship, with its own names, in KinematicLag's units (km/h, deg/s, deg; no yaw-rate output)."""
    from models import build

    def rename(xml: str) -> str:
        if model_name is not None:
            xml, n = re.subn(r'modelName="KinematicLag"', f'modelName="{model_name}"', xml)
            assert n == 1, "modelName"
        for old, new in names.items():
            xml, n = re.subn(rf'name="{old}"', f'name="{new}"', xml)
            assert n == 1, old
        return xml
    build.ensure_built(quiet=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    return rewrite_fmu(build.fmu_path("KinematicLag", 3), path, rename)


#: SkidBot's names for KinematicLag's variables
SKID_NAMES = {"speed_cmd": "u_speed", "yaw_rate_cmd": "u_turn", "pos_x": "px", "pos_y": "py",
              "heading": "yaw_deg", "speed": "fwd_speed", "start_x": "init_x", "start_y": "init_y",
              "start_heading": "init_heading"}
#: ``[robots.ports]`` lines for SkidBot (it has no yaw-rate output: omega = false)
SKID_PORTS = "\n".join(f'{role} = "{SKID_NAMES[var]}"' for role, var in
                       (("v_ref", "speed_cmd"), ("omega_ref", "yaw_rate_cmd"), ("x", "pos_x"),
                        ("y", "pos_y"), ("theta", "heading"), ("v", "speed"))) + "\nomega = false"


def skidbot(path: Path) -> Path:
    """SkidBot, an FMI 3.0 plant the project does not ship, written at ``path``: KinematicLag under
    the model name SkidBot and the names :data:`SKID_NAMES` (inputs in km/h and deg/s, heading in
    deg, start parameters init_x, init_y, init_heading); :data:`SKID_PORTS` maps the roles onto it."""
    return renamed_lag_fmu(path, SKID_NAMES, "SkidBot")


def replace_co_simulation(xml: str, element: str) -> str:
    """The description with its <CoSimulation> element replaced by ``element``."""
    xml = re.sub(r"<CoSimulation[^>]*?/>", element, xml, count=1, flags=re.S)
    return re.sub(r"<CoSimulation.*?</CoSimulation>", element, xml, count=1, flags=re.S)


def co_simulation_flag(name: str, value: str):
    """An ``xml`` edit that sets an attribute of <CoSimulation>."""
    return lambda xml: re.sub(rf'{name}="[a-z]+"', f'{name}="{value}"', xml, count=1)


def as_array(variable: str, size: int = 2):
    """An ``xml`` edit that makes an FMI 3 Float64 variable an array of ``size`` elements."""
    def edit(xml: str) -> str:
        pattern = rf'(<Float64 name="{variable}"[^>]*?)/>'
        assert re.search(pattern, xml, flags=re.S), variable
        return re.sub(pattern, rf'\1>\n      <Dimension start="{size}"/>\n    </Float64>', xml, count=1, flags=re.S)
    return edit


#: what Reference-FMUs sources do (include/namespace.h): prefix every FMI function with
#: MODEL_IDENTIFIER_ unless the build defines DISABLE_PREFIX
REFERENCE_PREFIX = b"""/* Reference-FMUs convention: a source FMU's functions are prefixed. */
#if !defined(DISABLE_PREFIX) && !defined(FMI3_FUNCTION_PREFIX)
#define pasteA(a,b)          a ## b
#define pasteB(a,b)          pasteA(a,b)
#define FMI3_FUNCTION_PREFIX pasteB(MODEL_IDENTIFIER, _)
#endif
"""


def prefixed_sources_fmu(src: Path, dst: Path) -> Path:
    """A source-only copy of an FMI 3 FMU of ours whose fmi3Functions.c follows the
    Reference-FMUs prefix convention (MODEL_IDENTIFIER comes from config.h, included first)."""
    def prefix(name: str, data: bytes) -> bytes:
        if name != "sources/fmi3Functions.c":
            return data
        return b'#include "config.h"\n' + REFERENCE_PREFIX + data
    return rewrite_fmu(src, dst, drop=("binaries/",), members=prefix)


_SLAVE = '''
import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

_INSTANCES = []


class {name}(Fmi2Slave):
    """A kinematic unicycle without units; outputs are set in exit_initialization_mode."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if {refuse_second} and _INSTANCES:
            raise RuntimeError("{name}: only one instance per process")
        _INSTANCES.append(self)
        self.{v_ref} = self.omega_ref = 0.0
        self.x0 = self.y0 = 0.0
        self.x = self.y = self.theta = self.v = self.omega = 0.0
        for n in ("{v_ref}", "omega_ref"):
            self.register_variable(Real(n, causality=Fmi2Causality.input))
        for n in ("x0", "y0"):
            self.register_variable(Real(n, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed))
        for n in ("x", "y", "theta", "v", "omega"):
            self.register_variable(Real(n, causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.x, self.y = self.x0 + {start_offset}, self.y0

    def do_step(self, t, dt):
        self.v, self.omega = self.{v_ref}, self.omega_ref
        self.x += dt * self.v * math.cos(self.theta)
        self.y += dt * self.v * math.sin(self.theta)
        self.theta += dt * self.omega
        return True
'''


def pythonfmu_plant(folder: Path, name: str = "PyPlant", *, once: bool = False, refuse_second: bool = False,
                    v_ref: str = "v_ref", start_offset: str = "0.0") -> Path:
    """Build ``folder/<name>.fmu`` with pythonfmu: inputs ``v_ref`` (or another name) and omega_ref,
    parameters x0, y0, outputs x, y, theta, v, omega, no units, no InitialUnknowns.

    ``once`` declares canBeInstantiatedOnlyOncePerProcess; ``refuse_second`` makes a second
    instance in one process fail, as such an FMU may; ``start_offset`` is Python added to x0
    (e.g. "math.nan")."""
    folder.mkdir(parents=True, exist_ok=True)
    script = folder / f"{name}.py"
    script.write_text(_SLAVE.format(name=name, refuse_second=refuse_second, v_ref=v_ref,
                                    start_offset=start_offset), encoding="utf-8")
    command = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(folder)]
    subprocess.run(command + (["--only-one-per-process"] if once else []), check=True, capture_output=True)
    return folder / f"{name}.fmu"


def scenario(path: Path, fmu: Path, robots: int = 1, ports: dict | None = None, t_end: float = 1.0,
             start_x: str = "x0") -> Path:
    """A scenario of ``robots`` robots on one FMU, 2 m apart along x (parameter ``start_x``),
    driven by constant scripted commands, LVCA's paper variant; ``ports`` maps roles to variables, or to TOML
    text such as '{ variable = "x", scale = 1.0 }' (omega = false unless it is given)."""
    lines = [f'name = "{path.stem}"', f"t_end = {t_end}"]
    # tests of ports and foreign FMUs, not of the filter: the paper variant measures no braking
    # at start-up (a run of its own on the plant before the run)
    lines += ["[filter]", 'variant = "paper"']
    for i in range(robots):
        lines += ["[[robots]]", f'name = "r{i + 1}"', f'fmu = "{fmu}"']
        if ports is not None:
            lines += ["[robots.ports]"] + [f"{r} = {v if v.startswith('{') else repr(v)}" for r, v in ports.items()]
            lines += [] if "omega" in ports else ["omega = false"]
        lines += ["[robots.parameters]", f"{start_x} = {2.0 * i}"]
        lines += ["[robots.operator]", 'type = "scripted"', f"v_ref = {0.1 * (i + 1)}", f"omega_ref = {0.1 * i}"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
