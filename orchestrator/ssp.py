"""SSP 1.0 export of a scenario (``lvca export SCENARIO --ssp OUT.ssp``).

The package is what another FMI tool needs to run the scenario without this
project: ``SystemStructure.ssd`` and, under ``resources/``, the robots' plant
FMUs (with their parameters bound in the SSD), the LVCA filter FMU
(models/LVCA, built for the scenario's number of robots and obstacles) and an operator
command table FMU. Connections, for robot i (1-based, in scenario order)::

    plant_i.x, y, theta, v ──▶ lvca.robot<i>.x, y, theta, v
    operators.robot<i>.v_ref ──▶ lvca.robot<i>.v_ref
    lvca.robot<i>.v_new ──▶ plant_i.<v_ref port>
    operators.robot<i>.omega_ref ──▶ plant_i.<omega_ref port>

Open loop. The operators of this project are Python models, not FMUs, so the
package carries the commands they sent in a run (``--commands RUN_DIR``, the
run folder's ``commands/<robot>.csv``, or the files of "recorded" operators)
as a table, sampled on the scenario's grid t_k = k h. The LVCA FMU still
computes the haptic force (``lvca.robot<i>.force``), but nothing feels it: a
recorded operator cannot react, so the commands do not change when the force
does. A closed haptic loop needs an operator FMU (or a device) in their place.

Timing. ecospy and libcosimpy step every unit in parallel: each reads its
inputs as they were at the previous communication point, and the master
reads the outputs after the step, before it passes new inputs. The LVCA FMU
is a zero-time unit with direct feedthrough, so its v_new reaches the plant
one step late: over [t_k, t_k+1) the plant gets v_new computed from the
snapshot of t_k-1. The command table delays omega_ref by the same step, so
that both commands reach the plant together, as a transport delay of one
step would deliver them. The package then reproduces ``lvca run`` of the
same commands with ``delay = h`` (tests/test_ssp.py): in ecospy bit for bit;
in libcosimpy bit for bit when h is exact both in binary and in its
integer-nanosecond clock (h = 2^-7 s), and to about 1e-12 at h = 0.01 s,
where that clock hands the plants times and steps that differ in the last
bits. This needs v_ref = 0 at t = 0 (a start delay gives it), since what the
filter shows at the first communication point depends on how the tool
initialises. What a tool shows as ``lvca.robot<i>.v_new`` and ``force`` at
t_k is that run's ``v_filter`` and ``force`` at t_k in ecospy (``get_real``
after a step sees the inputs just passed on), and at t_k-1 in libcosimpy's
observer (which reads before they are passed on).

Parameters. Every component's parameters are bound in the SSD, in one
parameter set per component named :data:`PARAMETER_SET` ("initialValues").
ecospy applies a parameter set only when asked, and without it the robots
silently start at (0, 0): call ``EcosSimulation.init(parameter_set=
"initialValues")``. libcosimpy applies the bindings when it loads the
package. tau = inf is written as 1.7976931348623157e308 (DBL_MAX), which
the LVCA FMU reads as +inf: libcosim cannot parse the xs:double "INF".

Variant. With ``filter.variant = "safe"`` the LVCA FMU runs the safe variant
(its parameter variant = 1) with the scenario's h and each robot's
footprint_radius and braking model (``filter.braking``, resolved as ``lvca
run`` does), the model's delay lengthened by the one step of the parallel
master; the package then equals ``lvca run`` with ``delay = h`` whose
braking models' delays are h longer.

Obstacles. The scenario's static obstacles, arena walls included, are the
LVCA FMU's obstacle parameters (models/LVCA/config.h): its circles as
``circle<c>.cx, cy, r``, its segments (walls, polygon edges) as
``segment<s>.ax, ay, bx, by``, in the order of ``lvca.Obstacles`` that ``lvca
run`` filters with, and their counts ``n_circles`` and ``n_segments``. The
FMU is built with room for them (at least LVCA.fmu's capacity), so the
package's filter cuts for them as ``lvca run``'s does, bit for bit, in both
variants. ``without_obstacles`` (``lvca export --without-obstacles``) leaves
them out, with a warning: the package then equals ``lvca run`` of the
scenario without its obstacles.

What it refuses (:class:`ExportError`, exit 2 from the command line): a filter
the LVCA FMU does not implement (:data:`LVCA_FMU_METHODS`,
:data:`LVCA_FMU_VARIANTS`), a transport delay or network delays, and
operators without recorded commands.

What it warns of (:attr:`SspExport.warnings`): an FMI 3.0 plant. libcosim
(libcosimpy, OSP's cosim) loads FMI 2.0 FMUs only and the export has no
target-tool option, so every FMI 3.0 plant in a package is named, with its
robots: such a package runs in ecospy, not in libcosim.

ecospy and libcosimpy are optional (the ``cosim`` extra); exporting needs
neither, and nothing in the core imports this module. docs/export.md is the
user's page.
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from .errors import LVCAError

#: The name of every component's parameter set in the SSD.
PARAMETER_SET = "initialValues"
#: The filter methods the package's LVCA FMU (models/LVCA) implements.
LVCA_FMU_METHODS = ("lvca",)
#: The LVCA variants it implements, with the value of its parameter ``variant``
#: (models/LVCA/model.c; 0, the paper's filter, is its default and is not bound).
LVCA_FMU_VARIANTS = {"paper": 0.0, "safe": 1.0}
#: Component names of the filter and the command table (robots keep their own names).
LVCA_COMPONENT = "lvca"
COMMANDS_COMPONENT = "operators"
COMMANDS_MODEL = "OperatorCommands"

_PLANT_OUTPUTS = ("x", "y", "theta", "v")
_SSD_NAMESPACES = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'
)


class ExportError(LVCAError, ValueError):
    """A scenario cannot be exported as asked (the message says why and what to do)."""


@dataclass(frozen=True)
class SspExport:
    """What :func:`export_ssp` wrote."""

    path: Path                      #: the .ssp file
    robots: tuple[str, ...]         #: the plant components, in LVCA's robot order 1..n
    resources: tuple[str, ...]      #: the files under resources/
    h: float                        #: s, the scenario's communication step
    t_end: float                    #: s
    fmi_version: int                #: of the LVCA and command table FMUs
    #: what the package's user must know (an FMI 3.0 plant, obstacles left out), one sentence each
    warnings: tuple[str, ...] = ()


# ---- the operator command table FMU ----------------------------------------------------

_TABLE_MODEL_C = r"""/* Operator commands recorded in a run, replayed as outputs (generated by
 * orchestrator/ssp.py for an SSP export; see its module docstring).
 *
 * Row k holds the commands of t_k = k h. At the FMU's k-th communication point
 * (k doSteps of a constant step h after a start at t = 0) the outputs are row
 * k, the last row once the table ends. omega_ref is stored one row late (zero
 * in row 0): it goes straight to the plant, and so arrives together with the
 * LVCA FMU's v_new, which a parallel master delivers one step late.
 */
#include <math.h>
#include <stdio.h>

#include "model.h"

%(data)s

void model_set_defaults(ModelData *m) { model_initialize(m); }

void model_initialize(ModelData *m) {
    m->steps = 0;
    m->step_size = 0.0;
}

ModelStatus model_do_step(ModelData *m, double h, char *message, size_t message_size) {
    /* the row is a step count, not an accumulated time, so h must not change */
    if (m->steps > 0 && fabs(h - m->step_size) > 1e-9 * m->step_size) {
        snprintf(message, message_size, "the command table needs a constant communication step: "
                 "h = %%g s after %%ld steps of %%g s", h, m->steps, m->step_size);
        return MODEL_ERROR;
    }
    m->step_size = h;
    m->steps += 1;
    return MODEL_OK;
}

const char *model_variable_name(ValueReference vr) {
    static const char *const fields[ROBOT_STRIDE] = { "v_ref", "omega_ref" };
    if (vr == vr_time) return "time";
    if ((unsigned)vr < N_VARIABLES) return fields[((unsigned)vr - ROBOT_BASE) %% ROBOT_STRIDE];
    return "?";
}

ModelStatus model_get_float64(const ModelData *m, ValueReference vr, double *value,
                              char *message, size_t message_size) {
    long row = m->steps < N_ROWS ? m->steps : N_ROWS - 1;
    unsigned robot, field;
    if ((unsigned)vr < ROBOT_BASE || (unsigned)vr >= N_VARIABLES) {
        snprintf(message, message_size, "unknown value reference %%u", (unsigned)vr);
        return MODEL_ERROR;
    }
    robot = ((unsigned)vr - ROBOT_BASE) / ROBOT_STRIDE;
    field = ((unsigned)vr - ROBOT_BASE) %% ROBOT_STRIDE;
    *value = field == ro_v_ref ? v_ref_table[robot][row] : omega_ref_table[robot][row];
    return MODEL_OK;
}

ModelStatus model_set_float64(ModelData *m, ValueReference vr, double value,
                              bool parameters_locked, char *message, size_t message_size) {
    (void)m;
    (void)parameters_locked;
    snprintf(message, message_size, "%%s (value reference %%u) is an output of the recorded command "
             "table and cannot be set (value %%g refused)", model_variable_name(vr), (unsigned)vr, value);
    return MODEL_ERROR;
}
"""

_TABLE_CONFIG_H = """/* Operator command table of an SSP export: identifiers, value references
 * and the model data (generated by orchestrator/ssp.py). Robot i (1-based)
 * has robot<i>.v_ref at ROBOT_BASE + ROBOT_STRIDE*(i - 1) + ro_v_ref. */
#ifndef COMMANDS_CONFIG_H
#define COMMANDS_CONFIG_H

#define MODEL_IDENTIFIER    %(model)s
#define MODEL_NAME          "%(model)s"
#define INSTANTIATION_TOKEN "%(token)s"
#define N_ROBOTS            %(n)d
#define N_ROWS              %(rows)d

#define ROBOT_BASE   1
#define ROBOT_STRIDE 2

typedef enum {
    ro_v_ref     = 0,   /* m/s, the operator's linear reference at t */
    ro_omega_ref = 1    /* rad/s, the operator's angular reference one step before t */
} RobotField;

typedef enum {
    vr_time     = 0,   /* s */
    N_VARIABLES = ROBOT_BASE + ROBOT_STRIDE * N_ROBOTS
} ValueReference;

typedef struct {
    long steps;         /* doSteps taken since the start: the current row */
    double step_size;   /* s, the constant communication step */
} ModelData;

#endif /* COMMANDS_CONFIG_H */
"""

_TABLE_BUILD_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="%(model)s" description="Recorded operator commands, FMI 3.0 Co-Simulation">
    <SourceFileSet language="C99">
      <SourceFile name="fmi3Functions.c"/>
      <SourceFile name="instance.c"/>
      <SourceFile name="model.c"/>
    </SourceFileSet>
    <Library name="m" external="true" description="C maths library (fabs)"/>
  </BuildConfiguration>
</fmiBuildDescription>
"""


def _c_array(name: str, rows: list[list[float]]) -> str:
    """A static C table, each value a C99 hexadecimal float (exact)."""
    body = ",\n".join("    { " + ", ".join(float(x).hex() for x in row) + " }" for row in rows)
    return f"static const double {name}[N_ROBOTS][N_ROWS] = {{\n{body}\n}};"


def _table_description(n: int, token: str, fmi_version: int, about: str) -> str:
    names = [(f"robot{i}.{field}", 1 + 2 * (i - 1) + k, unit, text)
             for i in range(1, n + 1)
             for k, (field, unit, text) in enumerate((
                 ("v_ref", "m/s", f"Linear reference robot {i}'s operator sent at t"),
                 ("omega_ref", "rad/s", f"Angular reference robot {i}'s operator sent one step "
                                        "before t (0 at the start), to arrive with the filter's v_new")))]
    units = ('    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>\n'
             '    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>\n'
             '    <Unit name="s"><BaseUnit s="1"/></Unit>')
    if fmi_version == 2:
        head = (f'<fmiModelDescription fmiVersion="2.0" modelName="{COMMANDS_MODEL}" guid="{token}"\n'
                f'  description={quoteattr(about)} generationTool="lvca-cosim orchestrator/ssp.py"\n'
                '  variableNamingConvention="structured" numberOfEventIndicators="0">\n'
                f'  <CoSimulation modelIdentifier="{COMMANDS_MODEL}" canHandleVariableCommunicationStepSize="false"\n'
                '    canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false"\n'
                '    canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true"\n'
                '    canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false">\n'
                '    <SourceFiles><File name="fmi2Functions.c"/><File name="instance.c"/>'
                '<File name="model.c"/></SourceFiles>\n  </CoSimulation>\n')
        variables = ['    <ScalarVariable name="time" valueReference="0" causality="independent">'
                     '<Real unit="s"/></ScalarVariable>']
        variables += [f'    <ScalarVariable name="{name}" valueReference="{vr}" causality="output" '
                      f'variability="discrete" initial="calculated" description={quoteattr(text)}>'
                      f'<Real unit="{unit}"/></ScalarVariable>' for name, vr, unit, text in names]
        unknowns = "\n".join(f'      <Unknown index="{vr + 1}" dependencies=""/>' for _, vr, _, _ in names)
        structure = (f"    <Outputs>\n{unknowns}\n    </Outputs>\n"
                     f"    <InitialUnknowns>\n{unknowns}\n    </InitialUnknowns>\n")
    else:
        head = (f'<fmiModelDescription fmiVersion="3.0" modelName="{COMMANDS_MODEL}" instantiationToken="{token}"\n'
                f'  description={quoteattr(about)} generationTool="lvca-cosim orchestrator/ssp.py"\n'
                '  variableNamingConvention="structured">\n'
                f'  <CoSimulation modelIdentifier="{COMMANDS_MODEL}" canHandleVariableCommunicationStepSize="false"\n'
                '    canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true"\n'
                '    canSerializeFMUState="true" providesDirectionalDerivatives="false"\n'
                '    providesAdjointDerivatives="false" maxOutputDerivativeOrder="0" hasEventMode="false"\n'
                '    providesIntermediateUpdate="false" canReturnEarlyAfterIntermediateUpdate="false"/>\n')
        variables = ['    <Float64 name="time" valueReference="0" causality="independent" '
                     'variability="continuous" unit="s"/>']
        variables += [f'    <Float64 name="{name}" valueReference="{vr}" causality="output" '
                      f'variability="discrete" initial="calculated" unit="{unit}" description={quoteattr(text)}/>'
                      for name, vr, unit, text in names]
        structure = "".join(f'    <Output valueReference="{vr}" dependencies=""/>\n' for _, vr, _, _ in names)
        structure += "".join(f'    <InitialUnknown valueReference="{vr}" dependencies=""/>\n'
                             for _, vr, _, _ in names)
    return ('<?xml version="1.0" encoding="UTF-8"?>\n' + head
            + f"  <UnitDefinitions>\n{units}\n  </UnitDefinitions>\n"
            + "  <ModelVariables>\n" + "\n".join(variables) + "\n  </ModelVariables>\n"
            + f"  <ModelStructure>\n{structure}  </ModelStructure>\n</fmiModelDescription>\n")


def write_command_table_model(folder: Path, v_ref: list[list[float]], omega_ref: list[list[float]],
                              about: str) -> Path:
    """A model folder (config.h, model.c, FMI2.xml, FMI3.xml, buildDescription.xml) for the
    command table: ``v_ref[i][k]`` and ``omega_ref[i][k]`` (m/s, rad/s) of robot i at t_k.

    The folder is ``folder/OperatorCommands`` (models.build names an FMU after its folder).
    """
    n, rows = len(v_ref), len(v_ref[0])
    lagged = [[0.0, *w[:-1]] for w in omega_ref]  # one step late, see the module docstring
    digest = hashlib.sha256(repr((v_ref, omega_ref)).encode()).hexdigest()
    token = f"{{{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}}}"
    model = Path(folder) / COMMANDS_MODEL
    model.mkdir(parents=True, exist_ok=True)
    (model / "config.h").write_text(_TABLE_CONFIG_H % {"model": COMMANDS_MODEL, "token": token,
                                                       "n": n, "rows": rows})
    data = _c_array("v_ref_table", v_ref) + "\n\n" + _c_array("omega_ref_table", lagged)
    (model / "model.c").write_text(_TABLE_MODEL_C % {"data": data})
    (model / "buildDescription.xml").write_text(_TABLE_BUILD_DESCRIPTION % {"model": COMMANDS_MODEL})
    for version in (2, 3):
        (model / f"FMI{version}.xml").write_text(_table_description(n, token, version, about))
    return model


# ---- the export ---------------------------------------------------------------------------

def _commands(scenario, commands_dir: Path | None) -> tuple[list[list[float]], list[list[float]]]:
    """Every robot's (v_ref, omega_ref) at t_k = k h, k = 0..n_steps, as ``lvca run`` would
    send them: zero before the start delay, then the recorded source at t_k."""
    from .operators import RecordedSource, operator_delayed

    sources = []
    missing = []
    for robot in scenario.robots:
        if robot.operator.get("type") == "recorded":
            sources.append(robot.source)
        elif commands_dir is not None and (Path(commands_dir) / "commands" / f"{robot.name}.csv").is_file():
            sources.append(RecordedSource.from_csv(Path(commands_dir) / "commands" / f"{robot.name}.csv"))
        else:
            missing.append(robot.name)
    if missing:
        where = (f"{commands_dir}/commands/ has no {', '.join(f'{m}.csv' for m in missing)}"
                 if commands_dir is not None else "no --commands RUN_DIR was given")
        raise ExportError(f"the operators of {', '.join(missing)} are not FMUs, so the package must "
                          f"carry their recorded commands, but {where}; run the scenario first "
                          "(lvca run SCENARIO --out RUN_DIR) and pass --commands RUN_DIR")
    k_delay = max(0, int(math.ceil(scenario.start_delay / scenario.h - 1e-9)))
    v_ref = [[0.0] * (scenario.n_steps + 1) for _ in sources]
    omega_ref = [[0.0] * (scenario.n_steps + 1) for _ in sources]
    for i, source in enumerate(sources):
        source.reset(scenario.h)
        # the replay of a live robot is not held by the start delay (delayed = false)
        k_start = k_delay if operator_delayed(scenario.robots[i].operator) else 0
        for k in range(k_start, scenario.n_steps + 1):
            # recorded sources ignore the robot's state and the force
            v_ref[i][k], omega_ref[i][k] = source.step(k, k * scenario.h, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return v_ref, omega_ref


def _safe_parameters(scenario) -> dict[str, float]:
    """The LVCA FMU's parameters of the safe variant: variant = 1, the step h, and each robot's
    footprint and braking model, its delay lengthened by the step the package's parallel master
    adds (see Timing), which the bound must cover."""
    lag, decel, delay, creep = scenario.filter.braking_model.arrays(len(scenario.robots))
    out = {"variant": 1.0, "h": scenario.h}
    for i, robot in enumerate(scenario.robots, start=1):
        out |= {f"robot{i}.footprint_radius": robot.footprint_radius, f"robot{i}.brake_lag": float(lag[i - 1]),
                f"robot{i}.brake_decel": float(decel[i - 1]),
                f"robot{i}.brake_delay": float(delay[i - 1]) + scenario.h,
                f"robot{i}.brake_creep": float(creep[i - 1])}
    return out


def _number(value: float) -> str:
    if value == math.inf:
        return repr(sys.float_info.max)  # libcosim cannot parse "INF"; the LVCA FMU reads DBL_MAX as inf
    return repr(float(value))


def _parameter_binding(parameters: dict[str, float], indent: str) -> str:
    lines = [f"{indent}<ssd:ParameterBindings>", f"{indent}  <ssd:ParameterBinding>",
             f"{indent}    <ssd:ParameterValues>",
             f'{indent}      <ssv:ParameterSet version="1.0" name="{PARAMETER_SET}">',
             f"{indent}        <ssv:Parameters>"]
    lines += [f'{indent}          <ssv:Parameter name={quoteattr(name)}><ssv:Real value="{_number(value)}"/>'
              "</ssv:Parameter>" for name, value in parameters.items()]
    lines += [f"{indent}        </ssv:Parameters>", f"{indent}      </ssv:ParameterSet>",
              f"{indent}    </ssd:ParameterValues>", f"{indent}  </ssd:ParameterBinding>",
              f"{indent}</ssd:ParameterBindings>"]
    return "\n".join(lines)


def _component(name: str, source: str, connectors: list[tuple[str, str]],
               parameters: dict[str, float]) -> str:
    lines = [f'      <ssd:Component name={quoteattr(name)} type="application/x-fmu-sharedlibrary" '
             f'source={quoteattr(source)}>', "        <ssd:Connectors>"]
    lines += [f"          <ssd:Connector name={quoteattr(c)} kind=\"{kind}\"><ssc:Real/></ssd:Connector>"
              for c, kind in connectors]
    lines.append("        </ssd:Connectors>")
    if parameters:
        lines.append(_parameter_binding(parameters, "        "))
    lines.append("      </ssd:Component>")
    return "\n".join(lines)


def _connection(start: tuple[str, str], end: tuple[str, str], factor: float = 1.0) -> str:
    text = (f"      <ssd:Connection startElement={quoteattr(start[0])} startConnector={quoteattr(start[1])} "
            f"endElement={quoteattr(end[0])} endConnector={quoteattr(end[1])}")
    if factor == 1.0:
        return text + "/>"
    # value_end = factor * value_start: unit conversion between the plant's units and SI
    return text + f'>\n        <ssc:LinearTransformation factor="{_number(factor)}" offset="0"/>\n      </ssd:Connection>'


def _refuse_filter(scenario, path) -> None:
    """ExportError unless the LVCA FMU implements the scenario's filter method and variant."""
    f = scenario.filter
    implemented = 'method = "lvca" with variant = ' + " or ".join(f'"{v}"' for v in LVCA_FMU_VARIANTS)
    if f.method not in LVCA_FMU_METHODS:
        raise ExportError(f"{path}: filter.method = {f.method!r}: the package carries the LVCA FMU "
                          f"(models/LVCA), which implements {implemented}, so only method = \"lvca\" can be "
                          "exported; set filter.method = \"lvca\", or run this method with `lvca run`")
    if f.variant not in LVCA_FMU_VARIANTS:
        raise ExportError(f"{path}: filter.variant = {f.variant!r}: the package's LVCA FMU (models/LVCA) "
                          f"implements {implemented} only, and would run another filter than `lvca run`; "
                          "export the scenario with one of those variants, or run it with `lvca run`")


def _obstacles(scenario, path, without_obstacles: bool):
    """The obstacles the package carries (``lvca.Obstacles``, arena walls included, as ``lvca run``
    filters with), and the warnings: with ``without_obstacles`` none are carried, and the warning
    says that the package leaves them out (no warning without any)."""
    import lvca

    names = scenario.world.names
    if not names or not without_obstacles:
        return scenario.obstacles, []
    listed = ", ".join(map(repr, names[:6])) + (f" and {len(names) - 6} more" if len(names) > 6 else "")
    return lvca.Obstacles(), [
        f"{path}: {len(names)} obstacle(s) or wall(s) ({listed}): --without-obstacles leaves them out of the "
        "package's LVCA FMU, so in another tool the robots do not avoid them, and the package equals `lvca run` "
        "of the scenario without its [[obstacles]] and arena walls, not of this one; export without "
        "--without-obstacles to carry them"]


def obstacle_parameters(obstacles) -> dict[str, float]:
    """The LVCA FMU's obstacle parameters for ``obstacles`` (an ``lvca.Obstacles``, m): the counts
    ``n_circles`` and ``n_segments``, then ``circle<c>.cx, cy, r`` and ``segment<s>.ax, ay, bx, by``
    (1-based, in the order the kernel takes them); empty without obstacles, the FMU's default."""
    if not len(obstacles):
        return {}
    out = {"n_circles": float(len(obstacles.circles)), "n_segments": float(len(obstacles.segments))}
    for c, row in enumerate(obstacles.circles.tolist(), start=1):
        out |= {f"circle{c}.{k}": value for k, value in zip(("cx", "cy", "r"), row)}
    for s, row in enumerate(obstacles.segments.tolist(), start=1):
        out |= {f"segment{s}.{k}": value for k, value in zip(("ax", "ay", "bx", "by"), row)}
    return out


def _fmi3_plants(scenario, descriptions: dict) -> list[str]:
    """One warning per FMI 3.0 plant FMU, naming its robots: libcosim loads FMI 2.0 only."""
    robots: dict[Path, list[str]] = {}
    for robot in scenario.robots:
        md, _ = descriptions[robot.plant.fmu]
        if str(md.fmiVersion).startswith("3"):
            robots.setdefault(robot.plant.fmu, []).append(robot.name)
    return [f"robot(s) {', '.join(map(repr, names))}: the plant {str(fmu)!r} is an FMI 3.0 FMU, and libcosim "
            "(libcosimpy, OSP's cosim) loads FMI 2.0 only: this package runs in ecospy, not in libcosim; "
            "for libcosim, give these robots an FMI 2.0 build of the plant (the same variables) and export again"
            for fmu, names in robots.items()]


def export_ssp(scenario_path: str | Path, out: str | Path, *, commands: str | Path | None = None,
               fmi_version: int = 2, h: float | None = None, t_end: float | None = None,
               without_obstacles: bool = False) -> SspExport:
    """Write the scenario as an SSP 1.0 package (see the module docstring).

    Parameters
    ----------
    scenario_path
        The scenario TOML. Its filter must be LVCA and it must have no transport
        delay (the package's own one-step lag takes its place).
    out
        The .ssp file to write (a zip: SystemStructure.ssd, resources/*.fmu).
    commands
        A run folder whose ``commands/<robot>.csv`` hold the commands of the
        operators that are not "recorded" (normally a run of this scenario).
    fmi_version
        2 or 3: the FMI version of the LVCA and command table FMUs (the plants
        keep theirs). libcosimpy loads FMI 2.0 only.
    h, t_end
        Override the scenario's communication step and end time (s), as
        ``lvca run --step --t-end`` do.
    without_obstacles
        Leave the scenario's obstacles and arena walls out of the package, with
        a warning; by default the LVCA FMU carries them as parameters (see
        Obstacles in the module docstring).

    Returns
    -------
    SspExport

    Raises
    ------
    ExportError
        When the scenario cannot be exported (the message says why): a filter the
        LVCA FMU does not implement, a delay, missing commands.
    orchestrator.errors.ScenarioError
        When the scenario itself is invalid.
    models.build.BuildError
        When the LVCA or command table FMU cannot be built (more than
        ``models.build.LVCA_MAX_OBSTACLES`` circles or segments, too).
    """
    from models import build

    from .fmu import DEFAULT_PORTS, INPUT_ROLES, Port, read_description, resolve_port
    from .load import load_scenario

    if fmi_version not in build.FMI_VERSIONS:
        raise ExportError(f"--fmi-version {fmi_version}: must be one of {build.FMI_VERSIONS}")
    scenario = load_scenario(scenario_path, h=h, t_end=t_end)
    _refuse_filter(scenario, scenario_path)
    if scenario.delay != 0:
        raise ExportError(f"delay = {scenario.delay!r} s: the package has no transport delay block (its "
                          "parallel master adds one step by itself); export the scenario with delay = 0")
    linked = [r.name for r in scenario.robots
              if r.delays is not None and not (r.delays.command.ideal and r.delays.feedback.ideal)]
    if linked:
        raise ExportError(f"robot(s) {linked} have network delays (their [robots.delays] table): the package "
                          "has no network channels; export the scenario without delays")
    obstacles, warnings = _obstacles(scenario, scenario_path, without_obstacles)
    if scenario.filter.variant == "safe":  # the braking models, and safety_radius = "auto"
        from .avoidance.braking import prepare

        prepare(scenario)  # after the refusals: "auto" measures the plants
    v_ref, omega_ref = _commands(scenario, Path(commands) if commands is not None else None)
    n = len(scenario.robots)
    out = Path(out)
    robot_names = tuple(r.name for r in scenario.robots)
    if LVCA_COMPONENT in robot_names or COMMANDS_COMPONENT in robot_names:
        raise ExportError(f"a robot is named {LVCA_COMPONENT!r} or {COMMANDS_COMPONENT!r}, the names of the "
                          "filter and command components; rename it")

    with tempfile.TemporaryDirectory(prefix="lvca-ssp-") as tmp:
        tmp = Path(tmp)
        resources: dict[str, Path] = {}   # name under resources/ -> file
        by_hash: dict[str, str] = {}
        digests: dict[Path, str] = {}  # robots sharing an FMU file read it once
        plant_sources = []
        for robot in scenario.robots:
            if robot.plant.fmu not in digests:
                digests[robot.plant.fmu] = hashlib.sha256(robot.plant.fmu.read_bytes()).hexdigest()
            digest = digests[robot.plant.fmu]
            if digest not in by_hash:
                name, k = robot.plant.fmu.name, 2
                while name in resources:
                    name, k = f"{robot.plant.fmu.stem}_{k}.fmu", k + 1
                by_hash[digest] = name
                resources[name] = robot.plant.fmu
            plant_sources.append(by_hash[digest])
        # room for the obstacles; LVCA.fmu's capacity at least, so that most scenarios share one build
        capacity = {"circles": max(build.LVCA_DEFAULT_CIRCLES, len(obstacles.circles)),
                    "segments": max(build.LVCA_DEFAULT_SEGMENTS, len(obstacles.segments))}
        lvca_target = next(t for t in build.lvca_targets(n, tmp / "lvca", **capacity)
                           if t.fmi_version == fmi_version)
        resources[f"{build.LVCA}.fmu"] = build.build_target(lvca_target)
        about = (f"Commands the operators of scenario {scenario.name!r} sent, every {scenario.h!r} s "
                 f"from 0 to {scenario.t_end!r} s (omega_ref one step late)")
        folder = write_command_table_model(tmp / "commands", v_ref, omega_ref, about)
        table_target = build.model_targets(folder, tmp / "commands_fmu", versions=(fmi_version,))[0]
        resources[f"{COMMANDS_MODEL}.fmu"] = build.build_target(table_target)

        components, connections = [], []
        lvca_connectors = []
        descriptions: dict[Path, tuple] = {}
        for i, robot in enumerate(scenario.robots, start=1):
            if robot.plant.fmu not in descriptions:
                descriptions[robot.plant.fmu] = read_description(robot.plant.fmu)
            md, problems = descriptions[robot.plant.fmu]
            if md is None:
                raise ExportError(f"robot {robot.name!r}: {'; '.join(problems)}")
            ports = {}
            for role in (*INPUT_ROLES, *_PLANT_OUTPUTS):
                given = robot.plant.ports.get(role) or Port(role, DEFAULT_PORTS[role], None)
                ports[role], problem = resolve_port(md, given)
                if problem:
                    raise ExportError(f"robot {robot.name!r}: {problem}")
            connectors = [(ports[r].variable, "input") for r in INPUT_ROLES]
            connectors += [(ports[r].variable, "output") for r in _PLANT_OUTPUTS]
            components.append(_component(robot.name, f"resources/{plant_sources[i - 1]}", connectors,
                                         robot.plant.parameters))
            for role in _PLANT_OUTPUTS:
                connections.append(_connection((robot.name, ports[role].variable),
                                               (LVCA_COMPONENT, f"robot{i}.{role}"), ports[role].scale))
            connections.append(_connection((COMMANDS_COMPONENT, f"robot{i}.v_ref"), (LVCA_COMPONENT, f"robot{i}.v_ref")))
            connections.append(_connection((LVCA_COMPONENT, f"robot{i}.v_new"),
                                           (robot.name, ports["v_ref"].variable), 1.0 / ports["v_ref"].scale))
            connections.append(_connection((COMMANDS_COMPONENT, f"robot{i}.omega_ref"),
                                           (robot.name, ports["omega_ref"].variable), 1.0 / ports["omega_ref"].scale))
            lvca_connectors += [(f"robot{i}.{f}", "input") for f in (*_PLANT_OUTPUTS, "v_ref")]
            lvca_connectors += [(f"robot{i}.{f}", "output") for f in ("v_new", "force")]
        lvca_parameters = {"tau": scenario.filter.tau, "k_v": scenario.filter.k_v}
        for i, robot in enumerate(scenario.robots, start=1):
            lvca_parameters[f"robot{i}.radius"] = robot.safety_radius
            lvca_parameters[f"robot{i}.v_max"] = robot.v_max
        if LVCA_FMU_VARIANTS[scenario.filter.variant] == LVCA_FMU_VARIANTS["safe"]:
            lvca_parameters |= _safe_parameters(scenario)
        lvca_parameters |= obstacle_parameters(obstacles)
        warnings += _fmi3_plants(scenario, descriptions)
        components.append(_component(LVCA_COMPONENT, f"resources/{build.LVCA}.fmu", lvca_connectors,
                                     lvca_parameters))
        components.append(_component(COMMANDS_COMPONENT, f"resources/{COMMANDS_MODEL}.fmu",
                                     [(f"robot{i}.{f}", "output") for i in range(1, n + 1)
                                      for f in ("v_ref", "omega_ref")], {}))
        ssd = "\n".join([
            '<?xml version="1.0" encoding="UTF-8"?>',
            f"<!-- {scenario.name}: exported by `lvca export` (orchestrator/ssp.py). Open loop: the operators'",
            "     commands are recorded, so the haptic force is computed but reaches no one. A parallel",
            "     master delivers v_new one step late; omega_ref is recorded one step late to match. -->",
            f'<ssd:SystemStructureDescription {_SSD_NAMESPACES} version="1.0" name={quoteattr(scenario.name)}>',
            f"  <ssd:System name={quoteattr(scenario.name)} description={quoteattr(scenario.description)}>",
            "    <ssd:Elements>", *components, "    </ssd:Elements>",
            "    <ssd:Connections>", *connections, "    </ssd:Connections>",
            "  </ssd:System>",
            f'  <ssd:DefaultExperiment startTime="0" stopTime="{_number(scenario.t_end)}">',
            "    <ssd:Annotations>",
            '      <ssc:Annotation type="com.opensimulationplatform">',
            f'        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{_number(scenario.h)}"/></osp:Algorithm>',
            "      </ssc:Annotation>",
            "    </ssd:Annotations>",
            "  </ssd:DefaultExperiment>",
            "</ssd:SystemStructureDescription>", ""])
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(out.name + ".partial")
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", ssd)
            for name, path in sorted(resources.items()):
                zf.write(path, f"resources/{name}")
        shutil.move(partial, out)
    return SspExport(out, robot_names, tuple(sorted(resources)), scenario.h, scenario.t_end, fmi_version,
                     tuple(warnings))


# ---- the tools that run a package -------------------------------------------------------------

def load_ecospy():
    """Import ecospy, preloading the libtbb.so.12 its libecosc.so needs.

    The ``tbb`` wheel installs the library into ``<prefix>/lib``, which the
    dynamic loader does not search; loaded once with RTLD_GLOBAL, it
    satisfies libecosc.so's dependency.

    Raises
    ------
    ImportError
        When ecospy is not installed, or its library still cannot be loaded
        (the message says which).
    """
    if "ecospy" not in sys.modules:
        for folder in (Path(sys.prefix) / "lib", Path(sys.base_prefix) / "lib"):
            candidate = folder / "libtbb.so.12"
            if candidate.is_file():
                ctypes.CDLL(str(candidate), mode=ctypes.RTLD_GLOBAL)
                break
    try:
        import ecospy
    except OSError as error:  # a shared library is missing
        raise ImportError(f"ecospy is installed but its library cannot be loaded ({error}); "
                          "install the `tbb` wheel (pip install -e '.[cosim]')") from error
    return ecospy
