"""Build the plant FMUs from the C sources in ``models/`` into the FMU folder.

Usage::

    python -m models.build               # build what is missing or stale
    python -m models.build --force       # rebuild everything
    python -m models.build --check       # exit 1 if an FMU is missing or stale
    python -m models.build --where       # print the FMU folder, build nothing
    python -m models.build --out DIR     # build into DIR instead
    python -m models.build --reference   # also rewrite models/<M>/<M>_out.csv
    python -m models.build --lvca-robots 8   # also build <v>.0/LVCA_8.fmu
    python -m models.build --lvca-robots 8 --lvca-circles 2 --lvca-segments 20  # <v>.0/LVCA_8_c2_s20.fmu

The FMU folder (:func:`output_dir`, ``{fmus}`` in a scenario) is
``$LVCA_FMU_DIR`` when set; else ``fmus/`` at the repository root in a source
checkout (a clone, an editable install); else, for ``pip install .``, a
per-user cache: ``$XDG_CACHE_HOME/lvca-cosim/fmus`` (``~/.cache/lvca-cosim/fmus``)
on Linux, ``~/Library/Caches/lvca-cosim/fmus`` on macOS,
``%LOCALAPPDATA%\\lvca-cosim\\fmus`` on Windows.

Every model folder (``models/<Name>/`` with ``config.h``, ``model.c``,
``FMI2.xml`` and ``FMI3.xml``) gives two FMUs, ``2.0/<Name>.fmu`` and
``3.0/<Name>.fmu`` in that folder. The LVCA filter FMU (``models/LVCA``, with the
kernel sources of ``lvca/csrc``) has its number of robots fixed at build
time: ``LVCA.fmu`` has 4, and ``python -m models.build --lvca-robots N``
also builds ``<v>.0/LVCA_<N>.fmu`` for N robots, from descriptions
generated for N. Its static obstacles are parameters with a capacity fixed
likewise: 4 circles and 8 segments, or ``--lvca-circles C --lvca-segments S``
for ``<v>.0/LVCA_<N>_c<C>_s<S>.fmu`` (docs/export.md). Each holds the binary for this platform and its C
sources (listed in the FMI 2.0 model description, and in
``sources/buildDescription.xml`` for FMI 3.0), so ``fmpy compile`` or any FMI
tool can rebuild it.

Built FMUs are not committed. A build is pinned by the SHA-256 of everything
that goes into it (sources, descriptions, compiler command, this script),
stored with the FMU's own hash in ``<fmu>.sha256`` beside it; a target is
rebuilt when either no longer matches (so an upgraded install rebuilds its
cached FMUs on first use). Set ``CC`` to choose the C compiler.
"""
from __future__ import annotations

import argparse
import contextlib
import functools
import hashlib
import json
import os
import platform
import re
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterator

MODELS_DIR = Path(__file__).resolve().parent
#: the repository root in a source checkout, else the site-packages folder (lvca/ lies beside models/)
REPO_DIR = MODELS_DIR.parent
SHARED_SOURCES = MODELS_DIR / "src"
FMI_HEADERS = MODELS_DIR / "include"
FMI_VERSIONS = (2, 3)

# Bump when the layout of a built FMU changes, so that old builds go stale.
BUILD_FORMAT = "1"

CFLAGS = [
    "-std=c99", "-O2", "-fPIC", "-shared",
    # only the fmi2*/fmi3* entry points are exported (FMI*_Export in the headers)
    "-fvisibility=hidden",
    # no fused multiply-add: the same source then gives the same bits everywhere
    "-ffp-contract=off",
    "-Wall", "-Wextra",
]

_FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}
_SHARED = ("instance.c", "instance.h", "model.h", "rk4.h", "setters.h")


class BuildError(RuntimeError):
    """A model's sources are inconsistent, or compiling them failed."""


# ---- platform ---------------------------------------------------------------

@dataclass(frozen=True)
class Platform:
    """Where an FMU keeps this machine's binary, and how to name it."""

    fmi2_dir: str        #: binaries/<fmi2_dir>, e.g. ``linux64``
    fmi3_dir: str        #: binaries/<fmi3_dir>, e.g. ``x86_64-linux``
    extension: str       #: ``.so``, ``.dylib`` or ``.dll``
    system: str          #: ``linux``, ``darwin`` or ``windows``

    def binary_dir(self, fmi_version: int) -> str:
        return self.fmi2_dir if fmi_version == 2 else self.fmi3_dir


def host_platform() -> Platform:
    """The FMI platform names of the running interpreter (FMI 2.0 §2.3, FMI 3.0 §2.5.1.1)."""
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "windows"}.get(platform.system())
    if system is None:
        raise BuildError(f"unsupported operating system {platform.system()!r}")
    bits = struct.calcsize("P") * 8  # the interpreter's width, not the kernel's
    machine = platform.machine().lower()
    if machine in ("x86_64", "amd64", "i386", "i686", "x86"):
        arch = "x86_64" if bits == 64 else "x86"
    elif machine in ("arm64", "aarch64"):
        arch = "aarch64" if bits == 64 else "aarch32"
    else:
        arch = machine
    fmi2_system = {"linux": "linux", "darwin": "darwin", "windows": "win"}[system]
    extension = {"linux": ".so", "darwin": ".dylib", "windows": ".dll"}[system]
    return Platform(f"{fmi2_system}{bits}", f"{arch}-{system}", extension, system)


# ---- models and targets -------------------------------------------------------

def model_names() -> list[str]:
    """Names of the model folders under models/ (those with a config.h and model.c)."""
    return sorted(p.name for p in MODELS_DIR.iterdir()
                  if (p / "config.h").is_file() and (p / "model.c").is_file())


#: the application's folder name in the per-user cache
CACHE_NAME = "lvca-cosim"


def is_source_checkout() -> bool:
    """True when models/ lies in the repository (a clone, an editable install), not in site-packages."""
    return _is_checkout(REPO_DIR)


@functools.lru_cache(maxsize=None)
def _is_checkout(folder: Path) -> bool:
    pyproject = folder / "pyproject.toml"
    # our own pyproject.toml: not a user's project that `pip install --target .` filled
    return pyproject.is_file() and 'name = "lvca-cosim"' in pyproject.read_text(encoding="utf-8")


def user_cache_dir() -> Path:
    """The per-user cache of lvca-cosim: ``$XDG_CACHE_HOME/lvca-cosim`` (``~/.cache/lvca-cosim``)
    on Linux and other Unix, ``~/Library/Caches/lvca-cosim`` on macOS,
    ``%LOCALAPPDATA%\\lvca-cosim`` on Windows."""
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = str(Path.home() / "Library" / "Caches")
    else:
        xdg = os.environ.get("XDG_CACHE_HOME", "")
        # the XDG spec says to ignore a relative path
        base = xdg if os.path.isabs(xdg) else str(Path.home() / ".cache")
    return Path(base) / CACHE_NAME


def output_dir() -> Path:
    """The folder of the project's FMUs, the one place that decides (``{fmus}`` in a scenario):
    ``$LVCA_FMU_DIR`` when set, else ``<repo>/fmus`` in a source checkout, else
    ``user_cache_dir()/fmus`` (an installed package, whose folder may not be writable)."""
    env = os.environ.get("LVCA_FMU_DIR")
    if env:
        return Path(env).expanduser().resolve()
    if is_source_checkout():
        return REPO_DIR / "fmus"
    return user_cache_dir() / "fmus"


def fmu_path(model: str = "Unicycle", fmi_version: int = 2, *, out_dir: Path | None = None) -> Path:
    """Path of the built FMU, e.g. ``<output_dir()>/2.0/Unicycle.fmu`` (built or not; see ensure_built)."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version = {fmi_version!r}: must be one of {FMI_VERSIONS}")
    if model not in model_names():
        raise ValueError(f"model = {model!r}: no folder models/{model}/ with config.h and model.c; "
                         f"known models: {', '.join(model_names())}")
    return (out_dir or output_dir()) / f"{fmi_version}.0" / f"{model}.fmu"


@dataclass(frozen=True)
class Target:
    """One FMU to build: a model in one FMI version."""

    model: str
    fmi_version: int
    fmu: Path
    description: Path                 #: FMI2.xml or FMI3.xml, becomes modelDescription.xml
    sources: tuple[tuple[str, Path], ...]  #: (name in sources/, file)
    #: the model's folder, when it is not models/<model>/ (e.g. a test model)
    model_dir: Path | None = None
    #: the FMI versions the folder describes (all of them are checked before a build)
    versions: tuple[int, ...] = FMI_VERSIONS

    @property
    def stamp(self) -> Path:
        return self.fmu.with_name(self.fmu.name + ".sha256")

    @property
    def folder(self) -> Path:
        return self.model_dir or MODELS_DIR / self.model


def model_targets(folder: Path, out_dir: Path, versions: tuple[int, ...] = FMI_VERSIONS) -> list[Target]:
    """The targets of one model folder anywhere (``config.h``, ``model.c``, ``FMI<v>.xml``),
    built with the shared sources of models/src into ``out_dir/<v>.0/<folder name>.fmu``."""
    folder = Path(folder).resolve()
    model = folder.name
    result = []
    for version in versions:
        files = [(f"fmi{version}Functions.c", SHARED_SOURCES / f"fmi{version}Functions.c")]
        files += [(name, SHARED_SOURCES / name) for name in _SHARED]
        files += [(name, folder / name) for name in ("config.h", "model.c")]
        files += [(name, FMI_HEADERS / name) for name in _FMI_HEADERS[version]]
        if version == 3:
            files.append(("buildDescription.xml", folder / "buildDescription.xml"))
        result.append(Target(model, version, Path(out_dir) / f"{version}.0" / f"{model}.fmu",
                             folder / f"FMI{version}.xml", tuple(files),
                             None if folder == (MODELS_DIR / model).resolve() else folder, tuple(versions)))
    return result


def targets(out_dir: Path | None = None) -> list[Target]:
    """Every model's FMI 2.0 and 3.0 targets, the LVCA FMU for LVCA_DEFAULT_ROBOTS robots included."""
    out = out_dir or output_dir()
    return [t for model in model_names()
            for t in (lvca_targets(LVCA_DEFAULT_ROBOTS, out) if model == LVCA
                      else model_targets(MODELS_DIR / model, out))]


# ---- the LVCA filter FMU: N robots fixed at build time ----------------------------
#
# models/LVCA/ holds config.h, model.c and buildDescription.xml for any N, and
# FMI2.xml and FMI3.xml for N = LVCA_DEFAULT_ROBOTS. The descriptions are
# generated from config.h (the value-reference layout) and the table below
# (names, units, start values), so they can never disagree with the C; for
# another N the build writes a complete model folder with config.h's N_ROBOTS
# and INSTANTIATION_TOKEN lines rewritten, under <out_dir>/.lvca/<N>/LVCA/.
# The kernel sources (lvca/csrc) are copied into the FMU's sources/ like the
# shared ones, so the FMU rebuilds on its own with `fmpy compile`.

LVCA = "LVCA"
LVCA_DEFAULT_ROBOTS = 4
LVCA_MAX_ROBOTS = 100_000  #: far more than a co-simulation can step, still a small binary
KERNEL_DIR = REPO_DIR / "lvca" / "csrc"
#: the paper kernel, and the safe variant's pass (lvca_safe.h names lvca_obstacles.h's type only)
_KERNEL = ("lvca_kernel.c", "lvca_kernel.h", "lvca_safe.c", "lvca_safe.h", "lvca_obstacles.c",
           "lvca_obstacles.h")
#: the obstacle capacity of LVCA.fmu and of LVCA_<N>.fmu: circles, segments (a rectangular arena's
#: 4 walls and a square's 4 edges)
LVCA_DEFAULT_CIRCLES, LVCA_DEFAULT_SEGMENTS = 4, 8
LVCA_MAX_OBSTACLES = 10_000  #: per kind; below 0x8f4b, so that the tokens below never meet
_LVCA_TOKEN = "{{6d0e3c2a-8f4b-4e51-a7c9-{n:012x}}}"  # the last group is N, in hex
#: another obstacle capacity: the second and third groups are the circles and segments, in hex
_LVCA_TOKEN_CAPACITY = "{{6d0e3c2a-{c:04x}-{s:04x}-a7c9-{n:012x}}}"


@dataclass(frozen=True)
class LvcaVariable:
    """One row of the LVCA model description (a global, or a per-robot field)."""

    causality: str          #: independent, input, parameter or output
    unit: str
    description: str        #: ``{i}`` is replaced by the robot's number
    start: float | None = None


#: The globals (by their config.h name after ``vr_``) and the per-robot fields
#: (after ``ro_``). Parameter start values are model.c's DEFAULT_* (a test
#: reads them back through both FMUs); inputs start at 0.
LVCA_GLOBALS = {
    "time": LvcaVariable("independent", "s", "Simulation time"),
    "tau": LvcaVariable("parameter", "s", "Time horizon of the velocity obstacles, > 0 (paper: 5 s). "
                        "+inf (no horizon, VO^inf) is set as IEEE infinity, or as 1.7976931348623157e308 "
                        "(DBL_MAX) where a file or tool cannot hold inf", 5.0),
    "k_v": LvcaVariable("parameter", "N.s/m", "Haptic gain of paper eq. 14 (paper: 25 N.s/m)", 25.0),
    "variant": LvcaVariable("parameter", "1", "The filter: 0, the paper's (the default); 1, the safe variant "
                            "(docs/method.md, 'The safe variant'), which needs every robot's footprint_radius "
                            "and braking model brake_* and keeps a hold state that each doStep advances", 0.0),
    "h": LvcaVariable("parameter", "s", "Communication step the safe variant's bound assumes: a command holds "
                      "for h; doStep refuses a longer step, > 0", 0.01),
}
LVCA_FIELDS = {
    "x": LvcaVariable("input", "m", "x coordinate of robot {i} (its plant's output)", 0.0),
    "y": LvcaVariable("input", "m", "y coordinate of robot {i} (its plant's output)", 0.0),
    "theta": LvcaVariable("input", "rad", "Heading of robot {i}, counter-clockwise from the x axis", 0.0),
    "v": LvcaVariable("input", "m/s", "Measured signed forward speed of robot {i}, negative when "
                      "reversing", 0.0),
    "v_ref": LvcaVariable("input", "m/s", "Linear velocity reference of robot {i}'s operator", 0.0),
    "radius": LvcaVariable("parameter", "m", "Safety radius of robot {i}: the disc the filter keeps "
                           "apart from the others, > 0", 0.5),
    "v_max": LvcaVariable("parameter", "m/s", "Largest admissible |v| of robot {i}, >= 0", 0.5),
    "v_new": LvcaVariable("output", "m/s", "New linear velocity reference of robot {i} (paper eq. 13): "
                          "|v_new| <= |v_ref|, with the sign of v_ref or 0; omega_ref passes by the "
                          "filter untouched"),
    "force": LvcaVariable("output", "N", "Haptic force for robot {i}'s operator, -k_v (v_ref - v_new) "
                          "(paper eq. 14)"),
    "footprint_radius": LvcaVariable("parameter", "m", "Real radius of robot {i}, which the safe variant "
                                     "keeps apart from the others' and from obstacles, > 0", 0.3),
    "brake_lag": LvcaVariable("parameter", "s", "Braking model of robot {i} (lvca analyze): the stopping "
                              "path from speed v is lag |v| + v^2 / (2 decel); lag >= 0", 0.0),
    "brake_decel": LvcaVariable("parameter", "m/s2", "Braking model of robot {i}: its deceleration, > 0; "
                                "no limit is IEEE infinity or 1.7976931348623157e308 (DBL_MAX), which the "
                                "getter answers as infinity", sys.float_info.max),
    "brake_delay": LvcaVariable("parameter", "s", "Loop delay of robot {i} (command and feedback), whose "
                                "travel at v_max the safe variant reserves, >= 0", 0.0),
    "brake_creep": LvcaVariable("parameter", "m/s", "Creep of robot {i}: the largest speed its plant creeps "
                                "at while commanded 0 and turning, >= 0", 0.0),
}
#: the obstacles (config.h's OBSTACLE_BASE block): the counts, then each circle's and segment's fields
LVCA_OBSTACLE_COUNTS = {
    "n_circles": LvcaVariable("parameter", "1", "How many of the circles circle<c> are obstacles, a whole "
                              "number from 0 to this build's capacity; the others are ignored", 0.0),
    "n_segments": LvcaVariable("parameter", "1", "How many of the segments segment<s> are obstacles (walls, "
                               "polygon edges), a whole number from 0 to this build's capacity; the others are "
                               "ignored", 0.0),
}
LVCA_CIRCLE_FIELDS = {
    "cx": LvcaVariable("parameter", "m", "x of the centre of circle {i} (a static obstacle)", 0.0),
    "cy": LvcaVariable("parameter", "m", "y of the centre of circle {i}", 0.0),
    "r": LvcaVariable("parameter", "m", "Radius of circle {i}, > 0", 1.0),
}
LVCA_SEGMENT_FIELDS = {
    "ax": LvcaVariable("parameter", "m", "x of end a of segment {i} (a static obstacle: a wall, a polygon's "
                       "edge)", 0.0),
    "ay": LvcaVariable("parameter", "m", "y of end a of segment {i}", 0.0),
    "bx": LvcaVariable("parameter", "m", "x of end b of segment {i}; |b - a| >= 1e-9 m", 1.0),
    "by": LvcaVariable("parameter", "m", "y of end b of segment {i}", 0.0),
}
_LVCA_UNITS = {"1": {}, "m": {"m": 1}, "rad": {"rad": 1}, "s": {"s": 1}, "m/s": {"m": 1, "s": -1},
               "m/s2": {"m": 1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2}, "N.s/m": {"kg": 1, "s": -1}}


def lvca_config(n_robots: int, circles: int = LVCA_DEFAULT_CIRCLES, segments: int = LVCA_DEFAULT_SEGMENTS) -> str:
    """models/LVCA/config.h for ``n_robots`` robots and room for ``circles`` circles and ``segments``
    segments: N_ROBOTS, N_CIRCLES, N_SEGMENTS and the token rewritten."""
    if not 1 <= n_robots <= LVCA_MAX_ROBOTS:
        raise BuildError(f"--lvca-robots {n_robots}: the LVCA FMU needs 1 to {LVCA_MAX_ROBOTS} robots")
    for option, value in (("--lvca-circles", circles), ("--lvca-segments", segments)):
        if not 0 <= value <= LVCA_MAX_OBSTACLES:
            raise BuildError(f"{option} {value}: the LVCA FMU takes 0 to {LVCA_MAX_OBSTACLES} of each kind")
    text = (MODELS_DIR / LVCA / "config.h").read_text()
    default = (circles, segments) == (LVCA_DEFAULT_CIRCLES, LVCA_DEFAULT_SEGMENTS)
    token = (_LVCA_TOKEN.format(n=n_robots) if default
             else _LVCA_TOKEN_CAPACITY.format(c=circles, s=segments, n=n_robots))
    found = []
    for name, value in (("N_ROBOTS", n_robots), ("N_CIRCLES", circles), ("N_SEGMENTS", segments)):
        text, k = re.subn(rf"(#define\s+{name}\s+)\d+", rf"\g<1>{value}", text)
        found.append(k)
    text, k = re.subn(r'(#define\s+INSTANTIATION_TOKEN\s+)"[^"]*"', lambda m: f'{m.group(1)}"{token}"', text)
    if found + [k] != [1, 1, 1, 1]:
        raise BuildError("models/LVCA/config.h must define N_ROBOTS, N_CIRCLES, N_SEGMENTS and "
                         "INSTANTIATION_TOKEN once each")
    return text


@dataclass(frozen=True)
class _LvcaRow:
    name: str
    vr: int
    robot: int | None       #: 1-based, None for a global
    field: str
    meta: LvcaVariable


def _lvca_rows(config: str) -> list[_LvcaRow]:
    """The variables of the LVCA model in value-reference order, from config.h's text."""
    n, base, stride = (_define(config, key) for key in ("N_ROBOTS", "ROBOT_BASE", "ROBOT_STRIDE"))
    globals_ = {name: int(vr) for name, vr in _ENUM_ENTRY.findall(config)}
    fields = {name: int(k) for name, k in _ROBOT_FIELD.findall(config)}
    if set(globals_) != set(LVCA_GLOBALS) or set(fields) != set(LVCA_FIELDS) or None in (n, base, stride):
        raise BuildError("models/LVCA/config.h and the LVCA tables of models/build.py name different "
                         f"variables: vr_{sorted(globals_)} / ro_{sorted(fields)} against "
                         f"{sorted(LVCA_GLOBALS)} / {sorted(LVCA_FIELDS)}")
    rows = [_LvcaRow(name, vr, None, name, LVCA_GLOBALS[name]) for name, vr in globals_.items()]
    rows += [_LvcaRow(f"robot{i}.{field}", base + stride * (i - 1) + k, i, field, LVCA_FIELDS[field])
             for i in range(1, n + 1) for field, k in fields.items()]
    obstacles = _lvca_obstacle_layout(config)
    named = (set(obstacles["counts"]), obstacles["fields"]["circle"], obstacles["fields"]["segment"])
    if named != (set(LVCA_OBSTACLE_COUNTS), set(LVCA_CIRCLE_FIELDS), set(LVCA_SEGMENT_FIELDS)):
        raise BuildError("models/LVCA/config.h and the LVCA obstacle tables of models/build.py name different "
                         f"variables: {named} against {sorted(LVCA_CIRCLE_FIELDS)} / {sorted(LVCA_SEGMENT_FIELDS)}")
    rows += [_LvcaRow(name, vr, None, name, LVCA_OBSTACLE_COUNTS[name]) for name, vr in obstacles["counts"].items()]
    for kind, table in (("circle", LVCA_CIRCLE_FIELDS), ("segment", LVCA_SEGMENT_FIELDS)):
        rows += [_LvcaRow(f"{kind}{i}.{field}", vr, i, field, table[field])
                 for (i, field), vr in obstacles[kind].items()]
    return sorted(rows, key=lambda r: r.vr)


def _lvca_obstacle_layout(config: str) -> dict:
    """The obstacle block of the LVCA config.h (its comment): ``{"counts": {name: vr}, "circle":
    {(c, field): vr}, "segment": {(s, field): vr}, "fields": {"circle": {co_ names}, "segment":
    {so_ names}}}``, c and s 1-based; empty without N_CIRCLES."""
    keys = ("N_ROBOTS", "ROBOT_BASE", "ROBOT_STRIDE", "N_CIRCLES", "N_SEGMENTS", "CIRCLE_STRIDE", "SEGMENT_STRIDE")
    n, base, stride, nc, ns, cs, ss = (_define(config, key) for key in keys)
    if None in (n, base, stride, nc, ns, cs, ss):
        return {"counts": {}, "circle": {}, "segment": {}, "fields": {"circle": set(), "segment": set()}}
    at = base + stride * n
    circle_base = at + 2
    segment_base = circle_base + cs * nc
    circle = {name: int(k) for name, k in re.findall(r"^\s*co_(\w+)\s*=\s*(\d+)", config, re.MULTILINE)}
    segment = {name: int(k) for name, k in re.findall(r"^\s*so_(\w+)\s*=\s*(\d+)", config, re.MULTILINE)}
    return {"counts": {"n_circles": at, "n_segments": at + 1},
            "circle": {(c, f): circle_base + cs * (c - 1) + k for c in range(1, nc + 1) for f, k in circle.items()},
            "segment": {(s, f): segment_base + ss * (s - 1) + k for s in range(1, ns + 1)
                        for f, k in segment.items()},
            "fields": {"circle": set(circle), "segment": set(segment)}}


def _lvca_dependencies(rows: list[_LvcaRow], row: _LvcaRow, initial: bool) -> list[_LvcaRow]:
    """What an output depends on: every robot's x, y, theta, v (the pairs), its own v_ref; at
    initialisation also every parameter, k_v for the force only (the paper's filter reads every
    radius, its own v_max and tau; the safe variant also every v_max, footprint and braking model
    through the reserves and stopping distances, h and variant)."""
    def needed(other: _LvcaRow) -> bool:
        if other.meta.causality == "input":
            return other.field != "v_ref" or other.robot == row.robot
        if not initial or other.meta.causality != "parameter":
            return False
        return other.field != "k_v" or row.field == "force"
    return [other for other in rows if needed(other)]


def _xml(text: str) -> str:
    """Text for a double-quoted XML attribute."""
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def _number(value: float) -> str:
    return repr(float(value)).removesuffix(".0")


def lvca_description(n_robots: int, fmi_version: int, circles: int = LVCA_DEFAULT_CIRCLES,
                     segments: int = LVCA_DEFAULT_SEGMENTS) -> str:
    """The FMI 2.0 or 3.0 model description of the LVCA FMU for ``n_robots`` robots and room for
    ``circles`` circles and ``segments`` segments."""
    config = lvca_config(n_robots, circles, segments)
    rows = _lvca_rows(config)
    token = _TOKEN.search(config).group(1)
    about = (f"LVCA collision avoidance on the linear velocity only, for {n_robots} robots "
             "(docs/method.md; paper eqs. 7-14): a zero-time block with direct feedthrough; "
             "variant = 1 runs the safe variant, whose hold state each doStep advances")
    units = "\n".join(f'    <Unit name="{name}">\n      <BaseUnit '
                      + " ".join(f'{k}="{v}"' for k, v in base.items()) + "/>\n    </Unit>"
                      for name, base in _LVCA_UNITS.items())
    outputs = [r for r in rows if r.meta.causality == "output"]
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f"<!-- FMI {fmi_version}.0 model description of the LVCA filter for {n_robots} robots, generated",
             "     by models/build.py from models/LVCA/config.h: do not edit. Robots are numbered",
             "     from 1; robot i's variables are robot<i>.<field>. -->"]
    if fmi_version == 2:
        index = {r.vr: r.vr + 1 for r in rows}  # listed in value-reference order
        lines += ["<fmiModelDescription", '  fmiVersion="2.0"', f'  modelName="{LVCA}"', f'  guid="{token}"',
                  f'  description="{about}"', '  generationTool="lvca-cosim models/build.py"',
                  '  variableNamingConvention="structured"', '  numberOfEventIndicators="0">', "",
                  "  <CoSimulation", f'    modelIdentifier="{LVCA}"',
                  '    canHandleVariableCommunicationStepSize="true"', '    canInterpolateInputs="false"',
                  '    maxOutputDerivativeOrder="0"', '    canRunAsynchronuously="false"',
                  '    canBeInstantiatedOnlyOncePerProcess="false"',
                  '    canNotUseMemoryManagementFunctions="true"', '    canGetAndSetFMUstate="true"',
                  '    canSerializeFMUstate="true"', '    providesDirectionalDerivative="false">',
                  "    <SourceFiles>"]
        lines += [f'      <File name="{name}"/>' for name in ("fmi2Functions.c", "instance.c", "model.c",
                                                              "lvca_kernel.c", "lvca_safe.c",
                                                              "lvca_obstacles.c")]
        lines += ["    </SourceFiles>", "  </CoSimulation>", "", "  <UnitDefinitions>", units,
                  "  </UnitDefinitions>", "", "  <LogCategories>",
                  '    <Category name="logStatusError" description="Errors: the call returned fmi2Error; '
                  'the message says why"/>', "  </LogCategories>", "",
                  '  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01"/>', "",
                  "  <ModelVariables>"]
        for r in rows:
            attributes = f'name="{r.name}" valueReference="{r.vr}" causality="{r.meta.causality}"'
            if r.meta.causality == "parameter":
                attributes += ' variability="fixed" initial="exact"'
            elif r.meta.causality in ("input", "output"):
                attributes += ' variability="continuous"'
            if r.meta.causality == "output":
                attributes += ' initial="calculated"'
            start = "" if r.meta.start is None else f' start="{_number(r.meta.start)}"'
            description = _xml(r.meta.description.format(i=r.robot))
            lines += [f"    <!-- index {index[r.vr]} -->",
                      f'    <ScalarVariable {attributes} description="{description}">',
                      f'      <Real unit="{r.meta.unit}"{start}/>', "    </ScalarVariable>"]
        lines += ["  </ModelVariables>", "", "  <ModelStructure>", "    <Outputs>"]
        lines += [f'      <Unknown index="{index[o.vr]}" dependencies="'
                  + " ".join(str(index[d.vr]) for d in _lvca_dependencies(rows, o, False)) + '"/>'
                  for o in outputs]
        lines += ["    </Outputs>", "    <InitialUnknowns>"]
        lines += [f'      <Unknown index="{index[o.vr]}" dependencies="'
                  + " ".join(str(index[d.vr]) for d in _lvca_dependencies(rows, o, True)) + '"/>'
                  for o in outputs]
        lines += ["    </InitialUnknowns>", "  </ModelStructure>", "", "</fmiModelDescription>"]
    else:
        lines += ["<fmiModelDescription", '  fmiVersion="3.0"', f'  modelName="{LVCA}"',
                  f'  instantiationToken="{token}"', f'  description="{about}"',
                  '  generationTool="lvca-cosim models/build.py"', '  variableNamingConvention="structured">',
                  "", "  <CoSimulation", f'    modelIdentifier="{LVCA}"',
                  '    canHandleVariableCommunicationStepSize="true"',
                  '    canBeInstantiatedOnlyOncePerProcess="false"', '    canGetAndSetFMUState="true"',
                  '    canSerializeFMUState="true"', '    providesDirectionalDerivatives="false"',
                  '    providesAdjointDerivatives="false"', '    maxOutputDerivativeOrder="0"',
                  '    hasEventMode="false"', '    providesIntermediateUpdate="false"',
                  '    canReturnEarlyAfterIntermediateUpdate="false"/>', "", "  <UnitDefinitions>", units,
                  "  </UnitDefinitions>", "", "  <LogCategories>",
                  '    <Category name="logStatusError" description="Errors: the call returned fmi3Error; '
                  'the message says why"/>', "  </LogCategories>", "",
                  '  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01"/>', "",
                  "  <ModelVariables>"]
        for r in rows:
            attributes = f'name="{r.name}" valueReference="{r.vr}" causality="{r.meta.causality}"'
            if r.meta.causality == "parameter":
                attributes += ' variability="fixed" initial="exact"'
            else:
                attributes += ' variability="continuous"'
            if r.meta.causality == "output":
                attributes += ' initial="calculated"'
            if r.meta.start is not None:
                attributes += f' start="{_number(r.meta.start)}"'
            lines += [f'    <Float64 {attributes} unit="{r.meta.unit}"',
                      f'      description="{_xml(r.meta.description.format(i=r.robot))}"/>']
        lines += ["  </ModelVariables>", "", "  <ModelStructure>"]
        for kind, initial in (("Output", False), ("InitialUnknown", True)):
            lines += [f'    <{kind} valueReference="{o.vr}" dependencies="'
                      + " ".join(str(d.vr) for d in _lvca_dependencies(rows, o, initial)) + '"/>'
                      for o in outputs]
        lines += ["  </ModelStructure>", "", "</fmiModelDescription>"]
    return "\n".join(lines) + "\n"


def _write_if_changed(path: Path, text: str) -> None:
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)


def _lvca_name(n_robots: int, circles: int, segments: int) -> str:
    """LVCA for the defaults, LVCA_<n> for another robot count, LVCA_<n>_c<C>_s<S> for another capacity."""
    if (circles, segments) != (LVCA_DEFAULT_CIRCLES, LVCA_DEFAULT_SEGMENTS):
        return f"{LVCA}_{n_robots}_c{circles}_s{segments}"
    return LVCA if n_robots == LVCA_DEFAULT_ROBOTS else f"{LVCA}_{n_robots}"


def lvca_model_dir(n_robots: int, out_dir: Path, circles: int = LVCA_DEFAULT_CIRCLES,
                   segments: int = LVCA_DEFAULT_SEGMENTS) -> Path:
    """The model folder of the LVCA FMU for ``n_robots`` and room for ``circles`` and ``segments``
    obstacles: models/LVCA/ for the defaults, else a generated copy under
    ``<out_dir>/.lvca/<name>/LVCA/`` (rewritten only when it changed)."""
    name = _lvca_name(n_robots, circles, segments)
    if name == LVCA:
        return MODELS_DIR / LVCA
    key = str(n_robots) if name == f"{LVCA}_{n_robots}" else name.removeprefix(f"{LVCA}_")
    folder = Path(out_dir) / ".lvca" / key / LVCA
    folder.mkdir(parents=True, exist_ok=True)
    _write_if_changed(folder / "config.h", lvca_config(n_robots, circles, segments))
    for name in ("model.c", "buildDescription.xml"):
        _write_if_changed(folder / name, (MODELS_DIR / LVCA / name).read_text())
    for version in FMI_VERSIONS:
        _write_if_changed(folder / f"FMI{version}.xml", lvca_description(n_robots, version, circles, segments))
    return folder


def lvca_fmu_path(fmi_version: int = 2, n_robots: int = LVCA_DEFAULT_ROBOTS, *,
                  out_dir: Path | None = None, circles: int = LVCA_DEFAULT_CIRCLES,
                  segments: int = LVCA_DEFAULT_SEGMENTS) -> Path:
    """``<out_dir>/<v>.0/LVCA.fmu`` for the default number of robots and obstacle capacity,
    ``LVCA_<n>.fmu`` for another number of robots, ``LVCA_<n>_c<C>_s<S>.fmu`` for another capacity."""
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version = {fmi_version!r}: must be one of {FMI_VERSIONS}")
    return (out_dir or output_dir()) / f"{fmi_version}.0" / f"{_lvca_name(n_robots, circles, segments)}.fmu"


def lvca_targets(n_robots: int = LVCA_DEFAULT_ROBOTS, out_dir: Path | None = None, *,
                 circles: int = LVCA_DEFAULT_CIRCLES, segments: int = LVCA_DEFAULT_SEGMENTS) -> list[Target]:
    """The FMI 2.0 and 3.0 targets of the LVCA FMU for ``n_robots`` and room for ``circles`` and
    ``segments`` obstacles, with the kernel's sources."""
    out = Path(out_dir or output_dir())
    kernel = tuple((name, KERNEL_DIR / name) for name in _KERNEL)
    missing = [str(path) for _, path in kernel if not path.is_file()]
    if missing:
        raise BuildError(f"the LVCA FMU needs the kernel sources {', '.join(missing)}")
    return [replace(t, fmu=lvca_fmu_path(t.fmi_version, n_robots, out_dir=out, circles=circles, segments=segments),
                    sources=t.sources + kernel)
            for t in model_targets(lvca_model_dir(n_robots, out, circles, segments), out)]


def _lvca_problems(folder: Path) -> list[str]:
    """Where the LVCA folder's descriptions differ from those generated from its config.h."""
    config = (folder / "config.h").read_text()
    n, circles, segments = (_define(config, key) for key in ("N_ROBOTS", "N_CIRCLES", "N_SEGMENTS"))
    if None in (n, circles, segments):
        return [f"{_relative(folder)}/config.h: N_ROBOTS, N_CIRCLES or N_SEGMENTS is not defined"]
    return [f"{_relative(folder)}/FMI{v}.xml differs from the description generated from config.h; "
            "regenerate it with `python -m models.build --lvca-descriptions`"
            for v in FMI_VERSIONS
            if not (folder / f"FMI{v}.xml").is_file()
            or (folder / f"FMI{v}.xml").read_text() != lvca_description(n, v, circles, segments)]


# ---- consistency of config.h and the descriptions ---------------------------

_ENUM_ENTRY = re.compile(r"^\s*vr_(\w+)\s*=\s*(\d+)\s*,", re.MULTILINE)
_TOKEN = re.compile(r'#define\s+INSTANTIATION_TOKEN\s+"([^"]+)"')
_IDENTIFIER = re.compile(r"#define\s+MODEL_IDENTIFIER\s+(\w+)")


_ROBOT_FIELD = re.compile(r"^\s*ro_(\w+)\s*=\s*(\d+)\s*,?", re.MULTILINE)


def _define(text: str, name: str) -> int | None:
    found = re.search(rf"#define\s+{name}\s+(\d+)", text)
    return int(found.group(1)) if found else None


def config_value_references(model: str, folder: Path | None = None) -> dict[str, int]:
    """``{name: value reference}`` from the ``vr_<name> = <n>,`` entries of config.h.

    A config.h with per-robot blocks (``N_ROBOTS``, ``ROBOT_BASE``,
    ``ROBOT_STRIDE`` and ``ro_<field> = <k>,`` entries, as models/LVCA has)
    also gives ``robot<i>.<field>`` = ROBOT_BASE + ROBOT_STRIDE (i - 1) + k
    for i = 1..N_ROBOTS.
    """
    text = ((folder or MODELS_DIR / model) / "config.h").read_text()
    result = {name: int(vr) for name, vr in _ENUM_ENTRY.findall(text)}
    n, base, stride = (_define(text, key) for key in ("N_ROBOTS", "ROBOT_BASE", "ROBOT_STRIDE"))
    if None not in (n, base, stride):
        for i in range(1, n + 1):
            for field, k in _ROBOT_FIELD.findall(text):
                result[f"robot{i}.{field}"] = base + stride * (i - 1) + int(k)
    obstacles = _lvca_obstacle_layout(text)
    result |= obstacles["counts"]
    for kind in ("circle", "segment"):
        result |= {f"{kind}{i}.{field}": vr for (i, field), vr in obstacles[kind].items()}
    return result


def description_value_references(description: Path) -> list[tuple[str, int]]:
    """``[(name, value reference)]`` in the order of ModelVariables."""
    root = ET.parse(description).getroot()
    variables = root.find("ModelVariables")
    if variables is None:
        return []
    return [(v.get("name"), int(v.get("valueReference"))) for v in variables]


def check_model(model: str, folder: Path | None = None,
                versions: tuple[int, ...] = FMI_VERSIONS) -> list[str]:
    """Every disagreement between config.h, FMI2.xml, FMI3.xml and buildDescription.xml
    (of ``folder``, default models/<model>/; only the descriptions of ``versions``)."""
    folder = folder or MODELS_DIR / model
    where = _relative(folder)
    config = (folder / "config.h").read_text()
    problems: list[str] = []
    enum = config_value_references(model, folder)
    token = _TOKEN.search(config)
    identifier = _IDENTIFIER.search(config)
    if identifier is None or identifier.group(1) != model:
        problems.append(f"{where}/config.h: MODEL_IDENTIFIER must be {model}")
    for version in versions:
        path = folder / f"FMI{version}.xml"
        if not path.is_file():
            problems.append(f"{where}/{path.name} is missing")
            continue
        name = f"{where}/{path.name}"
        root = ET.parse(path).getroot()
        listed = description_value_references(path)
        if dict(listed) != enum:
            missing = sorted(set(enum) - set(dict(listed)))
            extra = sorted(set(dict(listed)) - set(enum))
            wrong = sorted(n for n, vr in listed if n in enum and enum[n] != vr)
            problems.append(f"{name}: value references differ from config.h "
                            f"(missing {missing}, not in config.h {extra}, different number {wrong})")
        if [vr for _, vr in listed] != sorted(vr for _, vr in listed):
            problems.append(f"{name}: variables must be listed in value-reference order")
        key = "guid" if version == 2 else "instantiationToken"
        if token is None or root.get(key) != token.group(1):
            problems.append(f"{name}: {key} {root.get(key)!r} differs from INSTANTIATION_TOKEN in config.h")
        interfaces = [e for e in root if e.tag in ("CoSimulation", "ModelExchange", "ScheduledExecution")]
        for element in interfaces:
            if element.get("modelIdentifier") != model:
                problems.append(f"{name}: modelIdentifier must be {model!r}")
    build_description = folder / "buildDescription.xml"
    if 3 not in versions:
        pass  # only FMI 3.0 needs a build description
    elif build_description.is_file():
        for config_element in ET.parse(build_description).getroot():
            if config_element.get("modelIdentifier") != model:
                problems.append(f"{where}/buildDescription.xml: modelIdentifier must be {model!r}")
    else:
        problems.append(f"{where}/buildDescription.xml is missing (needed for FMI 3.0)")
    if model == LVCA:
        problems += _lvca_problems(folder)
    return problems


# ---- hashing and staleness ------------------------------------------------------

def _compiler() -> list[str]:
    return shlex.split(os.environ.get("CC", "cc"))  # CC may be "ccache gcc"


def _compile_command(target: Target, sources_dir: Path, output: Path, plat: Platform) -> list[str]:
    c_files = [str(sources_dir / name) for name, _ in target.sources if name.endswith(".c")]
    link = ["-dynamiclib"] if plat.system == "darwin" else []
    return [*_compiler(), *CFLAGS, *link, f"-I{sources_dir}", *c_files, "-o", str(output), "-lm"]


def source_hash(target: Target) -> str:
    """SHA-256 of everything the FMU is made from."""
    plat = host_platform()
    digest = hashlib.sha256()
    recipe = [BUILD_FORMAT, plat.binary_dir(target.fmi_version), *_compiler(), *CFLAGS]
    digest.update("\0".join(recipe).encode())
    for name, path in [("modelDescription.xml", target.description), *target.sources,
                       ("models/build.py", Path(__file__))]:
        digest.update(b"\0" + name.encode() + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def staleness(target: Target) -> str | None:
    """Why the target must be built (``"first use"``, ``"sources changed"``, ...), or None."""
    if not target.fmu.is_file():
        return "first use"
    try:
        stamp = json.loads(target.stamp.read_text())
    except (OSError, ValueError):
        return "no build stamp"
    if stamp.get("sources") != source_hash(target):
        return "sources changed"
    if stamp.get("fmu") != _file_hash(target.fmu):
        return "FMU modified since it was built"
    return None


# ---- building -----------------------------------------------------------------------

def _relative(path: Path) -> str:
    try:
        return str(path.relative_to(REPO_DIR))
    except ValueError:
        return str(path)


@contextlib.contextmanager
def _build_lock(out_dir: Path) -> Iterator[None]:
    """Serialises builds of several processes (tests, the orchestrator) on one folder."""
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # Windows: no concurrent builds expected there
        yield
        return
    with open(out_dir / ".build.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _write_zip(folder: Path, fmu: Path) -> None:
    """A reproducible zip: sorted entries, fixed dates, forward slashes."""
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(p for p in folder.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(folder).as_posix(), date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, path.read_bytes())


def build_target(target: Target) -> Path:
    """Compile one FMU and replace the old one atomically. Returns its path."""
    problems = check_model(target.model, target.folder, target.versions)
    if problems:
        raise BuildError(f"{_relative(target.folder)} is inconsistent:\n  " + "\n  ".join(problems))
    plat = host_platform()
    if plat.system == "windows":
        raise BuildError("building with models/build.py needs a Unix C compiler; on Windows build "
                         "the FMU from its sources with `fmpy compile` (CMake + Visual Studio)")
    compiler = shutil.which(_compiler()[0])
    if compiler is None:
        raise BuildError(f"no C compiler {_compiler()[0]!r} found: install gcc or clang "
                         "(Debian: apt-get install gcc) or set CC")
    target.fmu.parent.mkdir(parents=True, exist_ok=True)
    digest = source_hash(target)
    with tempfile.TemporaryDirectory(dir=target.fmu.parent, prefix=".build-") as tmp:
        stage = Path(tmp) / "fmu"
        sources = stage / "sources"
        sources.mkdir(parents=True)
        shutil.copyfile(target.description, stage / "modelDescription.xml")
        for name, path in target.sources:
            shutil.copyfile(path, sources / name)
        binary_dir = stage / "binaries" / plat.binary_dir(target.fmi_version)
        binary_dir.mkdir(parents=True)
        binary = binary_dir / f"{target.model}{plat.extension}"
        command = _compile_command(target, sources, binary, plat)
        run = subprocess.run(command, capture_output=True, text=True)
        if run.returncode != 0 or not binary.is_file():
            raise BuildError(f"compiling {_relative(target.fmu)} failed:\n  {' '.join(command)}\n"
                             f"{run.stdout}{run.stderr}")
        if run.stderr.strip():
            print(run.stderr, file=sys.stderr)  # warnings: show them, the FMU is still usable
        partial = Path(tmp) / "partial.fmu"
        _write_zip(stage, partial)
        os.replace(partial, target.fmu)
    stamp = {"sources": digest, "fmu": _file_hash(target.fmu),
             "files": [name for name, _ in target.sources]}
    target.stamp.write_text(json.dumps(stamp, indent=1) + "\n")
    return target.fmu


def build_all(force: bool = False, quiet: bool = False, *, out_dir: Path | None = None,
              lvca_robots: int = LVCA_DEFAULT_ROBOTS, lvca_circles: int = LVCA_DEFAULT_CIRCLES,
              lvca_segments: int = LVCA_DEFAULT_SEGMENTS) -> list[Path]:
    """Build every model's FMI 2.0 and FMI 3.0 FMU that is missing or stale.

    Parameters
    ----------
    force
        Rebuild every FMU, stale or not.
    quiet
        Print nothing (errors are still raised).
    out_dir
        Folder for the FMUs; default :func:`output_dir`.
    lvca_robots
        Also build the LVCA FMU for this many robots (``<v>.0/LVCA_<n>.fmu``)
        besides the default ``LVCA.fmu`` for LVCA_DEFAULT_ROBOTS.
    lvca_circles, lvca_segments
        That FMU's obstacle capacity (``LVCA_<n>_c<C>_s<S>.fmu`` unless both are
        the defaults, LVCA_DEFAULT_CIRCLES and LVCA_DEFAULT_SEGMENTS).

    Returns
    -------
    list of pathlib.Path
        The FMUs built by this call (empty when everything was up to date).

    Raises
    ------
    BuildError
        When a model is inconsistent or the compiler fails.
    """
    built: list[Path] = []
    all_targets = targets(out_dir)
    if _lvca_name(lvca_robots, lvca_circles, lvca_segments) != LVCA:
        all_targets += lvca_targets(lvca_robots, out_dir, circles=lvca_circles, segments=lvca_segments)
    with _build_lock(all_targets[0].fmu.parent.parent if all_targets else output_dir()):
        for target in all_targets:
            reason = "forced" if force else staleness(target)
            if reason is None:
                if not quiet:
                    print(f"{_relative(target.fmu)} is up to date")
                continue
            start = time.perf_counter()
            build_target(target)
            built.append(target.fmu)
            if not quiet:
                print(f"built {_relative(target.fmu)} from {_relative(target.folder)} ({reason}, "
                      f"{time.perf_counter() - start:.1f} s)")
    return built


def ensure_built(quiet: bool = False, *, out_dir: Path | None = None) -> None:
    """Build the FMUs that are missing or stale, saying so on stderr; silent when all are current.

    The orchestrator calls this before it loads an FMU, so that a new user never
    meets a missing or outdated FMU.
    """
    stale = [(t, r) for t in targets(out_dir) if (r := staleness(t)) is not None]
    if not stale:
        return
    lock_dir = stale[0][0].fmu.parent.parent
    with _build_lock(lock_dir):
        for target, _ in stale:
            reason = staleness(target)  # another process may have built it meanwhile
            if reason is None:
                continue
            if not quiet:
                print(f"building {_relative(target.fmu)} from {_relative(target.folder)} ({reason}) ...",
                      file=sys.stderr, flush=True)
            build_target(target)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m models.build", description=__doc__.split("\n\n")[0])
    parser.add_argument("--force", action="store_true", help="rebuild every FMU")
    parser.add_argument("--quiet", action="store_true", help="print nothing")
    parser.add_argument("--check", action="store_true",
                        help="build nothing; exit 1 if an FMU is missing or stale")
    parser.add_argument("--where", action="store_true",
                        help="print the FMU folder ({fmus} in a scenario) and build nothing")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="build into DIR (default: $LVCA_FMU_DIR, else fmus/ in a source "
                             "checkout, else the per-user cache; see --where)")
    parser.add_argument("--reference", action="store_true",
                        help="after building, rewrite models/<Model>/<Model>_out.csv from the FMI 2.0 FMU")
    parser.add_argument("--lvca-robots", type=int, default=LVCA_DEFAULT_ROBOTS, metavar="N",
                        help=f"also build the LVCA FMU for N robots, as <v>.0/LVCA_<N>.fmu "
                             f"(LVCA.fmu always has {LVCA_DEFAULT_ROBOTS})")
    parser.add_argument("--lvca-circles", type=int, default=LVCA_DEFAULT_CIRCLES, metavar="C",
                        help=f"room for C circle obstacles in that LVCA FMU, as <v>.0/LVCA_<N>_c<C>_s<S>.fmu "
                             f"(LVCA.fmu has {LVCA_DEFAULT_CIRCLES})")
    parser.add_argument("--lvca-segments", type=int, default=LVCA_DEFAULT_SEGMENTS, metavar="S",
                        help=f"room for S segment obstacles (walls, polygon edges) in that LVCA FMU "
                             f"(LVCA.fmu has {LVCA_DEFAULT_SEGMENTS})")
    parser.add_argument("--lvca-descriptions", action="store_true",
                        help=f"rewrite models/LVCA/FMI2.xml and FMI3.xml from models/LVCA/config.h "
                             f"(after changing the variables), then build")
    args = parser.parse_args(argv)
    out = args.out.expanduser().resolve() if args.out else output_dir()
    if out.exists() and not out.is_dir():
        parser.error(f"the FMU folder {out} is a file; give a folder with --out DIR or LVCA_FMU_DIR")
    if args.out and args.reference:
        parser.error("--reference simulates the FMUs of the default folder; set LVCA_FMU_DIR "
                     "instead of --out")
    if args.where:
        print(out)
        return 0
    try:
        if args.lvca_descriptions:
            for version in FMI_VERSIONS:
                path = MODELS_DIR / LVCA / f"FMI{version}.xml"
                path.write_text(lvca_description(LVCA_DEFAULT_ROBOTS, version))
                if not args.quiet:
                    print(f"wrote {_relative(path)}")
        if args.check:
            stale = [(t, r) for t in targets(out) if (r := staleness(t)) is not None]
            for target, reason in stale:
                print(f"{_relative(target.fmu)}: {reason}")
            return 1 if stale else 0
        build_all(force=args.force, quiet=args.quiet, out_dir=out, lvca_robots=args.lvca_robots,
                  lvca_circles=args.lvca_circles, lvca_segments=args.lvca_segments)
        if args.reference:
            from models import reference
            for model in reference.SCHEDULES:  # the LVCA FMU has no reference run
                path = reference.write_reference(model)
                if not args.quiet:
                    print(f"wrote {_relative(path)}")
    except BuildError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"error: cannot build into {out}: {error}; give another folder with --out DIR "
              "or LVCA_FMU_DIR", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
