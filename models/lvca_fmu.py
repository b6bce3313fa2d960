"""The LVCA filter FMU (``models/LVCA``): its variables, and its descriptions for N robots.

The number of robots of the LVCA FMU is fixed at build time, and so is its
obstacle capacity (circles and segments, as parameters: FMI 2.0 has no
arrays). ``models/LVCA/`` holds config.h, model.c and buildDescription.xml for
any N, and FMI2.xml and FMI3.xml for N = LVCA_DEFAULT_ROBOTS with the default
capacity. The descriptions are generated from config.h (the value-reference
layout) and the tables below (names, units, start values), so they can never
disagree with the C; for another N or capacity :func:`lvca_model_dir` writes a
complete model folder with config.h's N_ROBOTS, N_CIRCLES, N_SEGMENTS and
INSTANTIATION_TOKEN lines rewritten, under ``<out_dir>/.lvca/<key>/LVCA/``. The
kernel sources (lvca/csrc, :func:`kernel_sources`) go into the FMU's sources/
like the shared ones, so the FMU rebuilds on its own with ``fmpy compile``.

:mod:`models.build` builds it (``python -m models.build --lvca-robots N
--lvca-circles C --lvca-segments S``, docs/fmus.md, docs/export.md); this module
only says what the FMU is, and imports :mod:`models.config` alone.
"""
from __future__ import annotations

import bisect
import itertools
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from models.config import FMI_VERSIONS, MODELS_DIR, ROBOT_FIELD, TOKEN, VR_ENTRY, BuildError, define, obstacle_layout

LVCA = "LVCA"
LVCA_DEFAULT_ROBOTS = 4
LVCA_MAX_ROBOTS = 100_000  #: far more than a co-simulation can step, still a small binary
KERNEL_DIR = MODELS_DIR.parent / "lvca" / "csrc"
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
    n, base, stride = (define(config, key) for key in ("N_ROBOTS", "ROBOT_BASE", "ROBOT_STRIDE"))
    globals_ = {name: int(vr) for name, vr in VR_ENTRY.findall(config)}
    fields = {name: int(k) for name, k in ROBOT_FIELD.findall(config)}
    if set(globals_) != set(LVCA_GLOBALS) or set(fields) != set(LVCA_FIELDS) or None in (n, base, stride):
        raise BuildError("models/LVCA/config.h and the LVCA tables of models/lvca_fmu.py name different "
                         f"variables: vr_{sorted(globals_)} / ro_{sorted(fields)} against "
                         f"{sorted(LVCA_GLOBALS)} / {sorted(LVCA_FIELDS)}")
    rows = [_LvcaRow(name, vr, None, name, LVCA_GLOBALS[name]) for name, vr in globals_.items()]
    rows += [_LvcaRow(f"robot{i}.{field}", base + stride * (i - 1) + k, i, field, LVCA_FIELDS[field])
             for i in range(1, n + 1) for field, k in fields.items()]
    obstacles = obstacle_layout(config)
    named = (set(obstacles["counts"]), obstacles["fields"]["circle"], obstacles["fields"]["segment"])
    if named != (set(LVCA_OBSTACLE_COUNTS), set(LVCA_CIRCLE_FIELDS), set(LVCA_SEGMENT_FIELDS)):
        raise BuildError("models/LVCA/config.h and the LVCA obstacle tables of models/lvca_fmu.py name different "
                         f"variables: {named} against {sorted(LVCA_CIRCLE_FIELDS)} / {sorted(LVCA_SEGMENT_FIELDS)}")
    rows += [_LvcaRow(name, vr, None, name, LVCA_OBSTACLE_COUNTS[name]) for name, vr in obstacles["counts"].items()]
    for kind, table in (("circle", LVCA_CIRCLE_FIELDS), ("segment", LVCA_SEGMENT_FIELDS)):
        rows += [_LvcaRow(f"{kind}{i}.{field}", vr, i, field, table[field])
                 for (i, field), vr in obstacles[kind].items()]
    return sorted(rows, key=lambda r: r.vr)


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


def _dependency_texts(rows: list[_LvcaRow], outputs: list[_LvcaRow], initial: bool, label) -> list[str]:
    """Each output's ``dependencies`` attribute, ``label(row)`` of every row of
    :func:`_lvca_dependencies` joined by spaces, the same text in O(n) per output at C speed
    rather than a Python test of every row (7 s at 400 robots): the rows every output of a kind
    needs are listed once, and an output's own v_ref is inserted at its place in them."""
    def shared(force: bool) -> list[int]:  # positions in rows, in their order
        return [i for i, r in enumerate(rows)
                if (r.meta.causality == "input" and r.field != "v_ref")
                or (initial and r.meta.causality == "parameter" and (r.field != "k_v" or force))]
    base = {force: shared(force) for force in (False, True)}
    joined, starts = {}, {}
    for force, positions in base.items():
        names = [label(rows[i]) for i in positions]
        joined[force] = " ".join(names)
        starts[force] = list(itertools.accumulate((len(n) + 1 for n in names), initial=0))  # of each name
    own = {r.robot: i for i, r in enumerate(rows) if r.meta.causality == "input" and r.field == "v_ref"}
    out = []
    for o in outputs:
        force = o.field == "force"
        text = joined[force]
        if o.robot in own:
            at = bisect.bisect_left(base[force], own[o.robot])
            mine = label(rows[own[o.robot]])
            cut = starts[force][at]
            if not text:
                text = mine
            elif at == len(base[force]):
                text = f"{text} {mine}"
            else:
                text = f"{text[:cut]}{mine} {text[cut:]}"
        out.append(text)
    return out


def _xml(text: str) -> str:
    """Text for a double-quoted XML attribute."""
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def _number(value: float) -> str:
    return repr(float(value)).removesuffix(".0")


def _preamble(units: str, fmi_version: int) -> list[str]:
    """The lines between the interface element and the variables, the same in both versions."""
    return ["", "  <UnitDefinitions>", units, "  </UnitDefinitions>", "", "  <LogCategories>",
            f'    <Category name="logStatusError" description="Errors: the call returned fmi{fmi_version}Error; '
            'the message says why"/>', "  </LogCategories>", "",
            '  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.01"/>', "", "  <ModelVariables>"]


def _attributes(row: _LvcaRow, fmi_version: int) -> str:
    """A variable's name, value reference, causality, variability and initial attributes (FMI 2.0
    gives the independent time no variability, FMI 3.0 continuous)."""
    causality = row.meta.causality
    attributes = f'name="{row.name}" valueReference="{row.vr}" causality="{causality}"'
    if causality == "parameter":
        attributes += ' variability="fixed" initial="exact"'
    elif fmi_version == 3 or causality in ("input", "output"):
        attributes += ' variability="continuous"'
    if causality == "output":
        attributes += ' initial="calculated"'
    return attributes


def lvca_description(n_robots: int, fmi_version: int, circles: int = LVCA_DEFAULT_CIRCLES,
                     segments: int = LVCA_DEFAULT_SEGMENTS) -> str:
    """The FMI 2.0 or 3.0 model description of the LVCA FMU for ``n_robots`` robots and room for
    ``circles`` circles and ``segments`` segments."""
    config = lvca_config(n_robots, circles, segments)
    rows = _lvca_rows(config)
    token = TOKEN.search(config).group(1)
    about = (f"LVCA collision avoidance on the linear velocity only, for {n_robots} robots "
             "(docs/method.md; paper eqs. 7-14): a zero-time block with direct feedthrough; "
             "variant = 1 runs the safe variant, whose hold state each doStep advances")
    units = "\n".join(f'    <Unit name="{name}">\n      <BaseUnit '
                      + " ".join(f'{k}="{v}"' for k, v in base.items()) + "/>\n    </Unit>"
                      for name, base in _LVCA_UNITS.items())
    outputs = [r for r in rows if r.meta.causality == "output"]
    # "models/build.py" below: what the user runs to generate it, and the built FMUs stay byte-identical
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
        lines += ["    </SourceFiles>", "  </CoSimulation>", *_preamble(units, fmi_version)]
        for r in rows:
            attributes = _attributes(r, fmi_version)
            start = "" if r.meta.start is None else f' start="{_number(r.meta.start)}"'
            description = _xml(r.meta.description.format(i=r.robot))
            lines += [f"    <!-- index {index[r.vr]} -->",
                      f'    <ScalarVariable {attributes} description="{description}">',
                      f'      <Real unit="{r.meta.unit}"{start}/>', "    </ScalarVariable>"]
        lines += ["  </ModelVariables>", "", "  <ModelStructure>", "    <Outputs>"]
        label = lambda d: str(index[d.vr])  # noqa: E731
        lines += [f'      <Unknown index="{index[o.vr]}" dependencies="{deps}"/>'
                  for o, deps in zip(outputs, _dependency_texts(rows, outputs, False, label))]
        lines += ["    </Outputs>", "    <InitialUnknowns>"]
        lines += [f'      <Unknown index="{index[o.vr]}" dependencies="{deps}"/>'
                  for o, deps in zip(outputs, _dependency_texts(rows, outputs, True, label))]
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
                  '    canReturnEarlyAfterIntermediateUpdate="false"/>', *_preamble(units, fmi_version)]
        for r in rows:
            attributes = _attributes(r, fmi_version)
            if r.meta.start is not None:
                attributes += f' start="{_number(r.meta.start)}"'
            lines += [f'    <Float64 {attributes} unit="{r.meta.unit}"',
                      f'      description="{_xml(r.meta.description.format(i=r.robot))}"/>']
        lines += ["  </ModelVariables>", "", "  <ModelStructure>"]
        for kind, initial in (("Output", False), ("InitialUnknown", True)):
            lines += [f'    <{kind} valueReference="{o.vr}" dependencies="{deps}"/>'
                      for o, deps in zip(outputs, _dependency_texts(rows, outputs, initial, lambda d: str(d.vr)))]
        lines += ["  </ModelStructure>", "", "</fmiModelDescription>"]
    return "\n".join(lines) + "\n"


def _write_if_changed(path: Path, text: str) -> None:
    if not path.is_file() or path.read_text() != text:
        path.write_text(text)


def lvca_name(n_robots: int, circles: int, segments: int) -> str:
    """LVCA for the defaults, LVCA_<n> for another robot count, LVCA_<n>_c<C>_s<S> for another capacity."""
    if (circles, segments) != (LVCA_DEFAULT_CIRCLES, LVCA_DEFAULT_SEGMENTS):
        return f"{LVCA}_{n_robots}_c{circles}_s{segments}"
    return LVCA if n_robots == LVCA_DEFAULT_ROBOTS else f"{LVCA}_{n_robots}"


def lvca_model_dir(n_robots: int, out_dir: Path, circles: int = LVCA_DEFAULT_CIRCLES,
                   segments: int = LVCA_DEFAULT_SEGMENTS) -> Path:
    """The model folder of the LVCA FMU for ``n_robots`` and room for ``circles`` and ``segments``
    obstacles: models/LVCA/ for the defaults, else a generated copy under
    ``<out_dir>/.lvca/<name>/LVCA/`` (rewritten only when it changed)."""
    name = lvca_name(n_robots, circles, segments)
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


def lvca_problems(folder: Path, where: str) -> list[str]:
    """Where the LVCA model folder ``folder`` (shown as ``where``) has descriptions that differ
    from those generated from its config.h."""
    config = (folder / "config.h").read_text()
    n, circles, segments = (define(config, key) for key in ("N_ROBOTS", "N_CIRCLES", "N_SEGMENTS"))
    if None in (n, circles, segments):
        return [f"{where}/config.h: N_ROBOTS, N_CIRCLES or N_SEGMENTS is not defined"]
    return [f"{where}/FMI{v}.xml differs from the description generated from config.h; "
            "regenerate it with `python -m models.build --lvca-descriptions`"
            for v in FMI_VERSIONS
            if not (folder / f"FMI{v}.xml").is_file()
            or (folder / f"FMI{v}.xml").read_text() != lvca_description(n, v, circles, segments)]


def kernel_sources() -> tuple[tuple[str, Path], ...]:
    """The kernel's C files that go into the LVCA FMU's sources/ beside models/LVCA's:
    ``(name in sources/, file)``. Raises BuildError when one is missing."""
    kernel = tuple((name, KERNEL_DIR / name) for name in _KERNEL)
    missing = [str(path) for _, path in kernel if not path.is_file()]
    if missing:
        raise BuildError(f"the LVCA FMU needs the kernel sources {', '.join(missing)}")
    return kernel
