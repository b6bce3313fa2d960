"""A robot's port mapping onto its plant FMU: the roles, the scales, and the checks before a run.

:func:`check_plant_fmu` lists every reason why an FMU cannot serve a robot as its plant
(each refusal names the robot, the FMU file, the role, the variable with its unit, and the
fix); :func:`mapping_warnings` lists what is allowed but assumed (a variable without a unit
is taken to be in SI). The hints list only variables that could be mapped to the role:
scalar Real/Float64 variables of the role's causality, in a unit of the role's dimension.
"""
from __future__ import annotations

import difflib
import math

import fmpy
from fmpy.model_description import ModelDescription

# the roles, Port and PlantSpec are the scenario's data (re-exported by orchestrator.fmu)
from ..scenario.plant import (DEFAULT_PORTS, INPUT_ROLES, KNOWN_START_PARAMETERS, OPTIONAL_ROLES,  # noqa: F401
                              OUTPUT_ROLES, ROLE_UNITS, PlantSpec, Port)
from .description import (REAL_TYPES, dimension_name, exponents, interfaces, is_scalar, read_description,
                          supported_platforms, unit_of)

#: unit names understood without a UnitDefinition, with their base-unit exponents (factor 1)
_SI_NAMES = {"m": {"m": 1}, "rad": {"rad": 1}, "s": {"s": 1}, "m/s": {"m": 1, "s": -1},
             "rad/s": {"rad": 1, "s": -1}, "1/s": {"s": -1}, "m/s2": {"m": 1, "s": -2}}


def listing(items) -> str:
    """'a', 'b' and 'c'."""
    quoted = [repr(i) for i in items]
    return " and ".join(filter(None, [", ".join(quoted[:-1]), quoted[-1]])) if quoted else ""


def _where(robots, fmu) -> str:
    return f"robot{'s' if len(robots) > 1 else ''} {listing(robots)}, FMU {str(fmu)!r}"


def _expected(role: str) -> str:
    si, dims = ROLE_UNITS[role]
    name = dimension_name(dims).split(" (")[0]
    also = " (or dimensionless)" if "rad" in dims and len(dims) == 1 else " (or 1/s)" if "rad" in dims else ""
    return f"{name} in {si}{also}"


def _fit(md: ModelDescription, var, role: str) -> tuple[str, float, str | None, dict | None]:
    """How the variable's unit serves the role: (verdict, factor to SI, unit name, its exponents).

    The verdict is "ok", "none" (no unit declared), "unknown" (a unit name without a
    definition, so its factor is unknown), "dimension" (a unit of another dimension)
    or "offset" (a unit with an offset, such as degC: no factor converts it).
    """
    unit, base = unit_of(md, var)
    if unit is None:
        return "none", 1.0, None, None
    if base is None:
        if unit not in _SI_NAMES:
            return "unknown", 1.0, unit, None
        got, factor, offset = dict(_SI_NAMES[unit]), 1.0, 0.0
    else:
        got, factor, offset = exponents(base), float(base.factor), base.offset
    want = dict(ROLE_UNITS[role][1])
    if "rad" in want and "rad" not in got:
        want.pop("rad")  # many tools declare angles as dimensionless
    if got != want:
        return "dimension", 1.0, unit, got
    if offset != 0.0:
        return "offset", 1.0, unit, got
    return "ok", factor, unit, got


def _unit_text(md: ModelDescription, var) -> str:
    unit, _ = unit_of(md, var)
    return f"unit {unit!r}" if unit else "no unit"


def candidates(md: ModelDescription, role: str) -> list[str]:
    """The variables ``role`` could be mapped to: scalar Real/Float64, of the role's causality,
    in a unit of the role's dimension or without a unit."""
    want = "input" if role in INPUT_ROLES else "output"
    return [v.name for v in md.modelVariables
            if v.causality == want and v.type in REAL_TYPES and is_scalar(v)
            and _fit(md, v, role)[0] in ("ok", "none")]


def _hint(md: ModelDescription, role: str, typed: str | None = None) -> str:
    want = "input" if role in INPUT_ROLES else "output"
    names = candidates(md, role)
    if not names:
        return f"the FMU has no scalar Real/Float64 {want} that is {_expected(role)}"
    close = difflib.get_close_matches(typed, names, n=1) if typed else []
    guess = f"did you mean {close[0]!r}? " if close else ""
    return f"{guess}the {want}s that could be mapped to {role} ({_expected(role)}) are {names}"


def resolve_port(md: ModelDescription, port: Port) -> tuple[Port, str | None]:
    """The port with its scale settled, and a problem (or None).

    An explicit scale is kept (a unit of another dimension is then only a warning, see
    :func:`mapping_warnings`). Otherwise the scale is the factor of the unit the FMU
    declares, once the unit is known to have the role's dimension; a variable without a
    unit gets scale 1 (SI assumed).
    """
    var = next((v for v in md.modelVariables if v.name == port.variable), None)
    if var is None or port.scale is not None:
        return port, None  # a missing variable is reported by check_plant_fmu
    role, name = port.role, port.variable
    si = ROLE_UNITS[role][0]
    verdict, factor, unit, got = _fit(md, var, role)
    resolved = Port(role, name, factor)
    override = f"ports.{role} = {{ variable = {name!r}, scale = <factor to {si}> }}"
    if verdict in ("ok", "none"):
        return resolved, None
    if verdict == "unknown":
        return resolved, (f"variable {name!r} (role {role!r}) has unit {unit!r} without a unit definition, "
                          f"so its factor to {si} is unknown; give {override}")
    if verdict == "offset":
        return resolved, (f"variable {name!r} (role {role!r}) has unit {unit!r}, whose definition has an "
                          f"offset, so it is not convertible to {si} by a factor; map the role to a "
                          f"variable in {si}, or give {override}")
    return resolved, (f"variable {name!r} (role {role!r}) has unit {unit!r}, which is {dimension_name(got)}, "
                      f"but {role} must be {_expected(role)}: it is not convertible to {si} by a factor. "
                      f"Map ports.{role} to another variable ({_hint(md, role)}); if the FMU declares "
                      f"{name!r} in the wrong unit, give {override}")


def _no_co_simulation(md: ModelDescription) -> str:
    has = interfaces(md)
    what = f"supports only {' and '.join(has)}" if has else "declares no FMI interface"
    return (f"the FMU {what}; lvca needs Co-Simulation (the master steps every plant with a fixed "
            "communication step): export it as a Co-Simulation FMU")


def check_plant_fmu(spec: PlantSpec, md: ModelDescription | None = None) -> list[str]:
    """Every reason why ``spec.fmu`` cannot serve as the plant of ``spec.robot``.

    Each message names the robot, the FMU file, the role, the variable (with its unit)
    and the fix.
    """
    where = _where([spec.robot], spec.fmu)
    if md is None:
        md, problems = read_description(spec.fmu)
        if md is None:
            return [f"{where}: {p}" for p in problems]
    if md.coSimulation is None:
        return [f"{where}: {_no_co_simulation(md)}"]
    problems: list[str] = []
    platforms = supported_platforms(spec.fmu)
    if fmpy.platform not in platforms and "c-code" not in platforms:
        problems.append(
            f"{where}: no binary for this platform ({fmpy.platform}) and no C sources to build one; "
            f"it has {platforms or 'nothing'}: export it for {fmpy.platform} or with sources"
        )
    variables = {v.name: v for v in md.modelVariables}
    users: dict[tuple[str, str], list[str]] = {}
    for role in INPUT_ROLES + OUTPUT_ROLES:
        port = spec.ports.get(role)
        if port is None:
            if role not in OPTIONAL_ROLES:
                problems.append(f"{where}: role {role!r} is not mapped; add ports.{role} = \"<variable>\" "
                                f"({_hint(md, role)})")
            continue
        want = "input" if role in INPUT_ROLES else "output"
        name = port.variable
        var = variables.get(name)
        if var is None:
            fixes = ([f"set ports.{role} to one of them"] if candidates(md, role) else []) + (
                [f"{role} = false to estimate it from theta"] if role in OPTIONAL_ROLES else [])
            problems.append(f"{where}: role {role!r} maps to {name!r}, which the FMU does not have; "
                            f"{_hint(md, role, name)}{': ' + ', or '.join(fixes) if fixes else ''}")
            continue
        if var.causality != want:
            problems.append(f"{where}: variable {name!r} (role {role!r}) has causality {var.causality!r}, "
                            f"expected {want!r}; map the role to an {want} of the FMU: {_hint(md, role, name)}")
            continue  # its type or unit are no extra news
        users.setdefault((want, name), []).append(role)
        if var.type not in REAL_TYPES:
            problems.append(f"{where}: variable {name!r} (role {role!r}) is of type {var.type}, expected Real "
                            f"(FMI 2) or Float64 (FMI 3): {_hint(md, role, name)}")
        elif not is_scalar(var):
            problems.append(f"{where}: variable {name!r} (role {role!r}) is an array of shape "
                            f"{tuple(var.shape or ())} (FMI 3 <Dimension>), but a role carries one number: "
                            f"only scalar Float64 variables can be mapped; {_hint(md, role, name)}")
        elif port.scale is not None and not (math.isfinite(port.scale) and port.scale != 0.0):
            problems.append(f"{where}: ports.{role} scale = {port.scale!r} for {name!r} must be finite and non-zero")
        else:
            _, unit_problem = resolve_port(md, port)
            if unit_problem:
                problems.append(f"{where}: {unit_problem}")
    for (want, name), roles in users.items():
        if len(roles) > 1:
            listed = listing(roles)
            hints = "; ".join(_hint(md, r) for r in roles)
            problems.append(f"{where}: roles {listed} {'both' if len(roles) == 2 else 'all'} map to the {want} {name!r} "
                            f"({_unit_text(md, variables[name])}), but each role needs a variable of its own: "
                            f"set {' and '.join(f'ports.{r}' for r in roles)} to different {want}s ({hints})")
    problems += [f"{where}: {message}" for _, message in parameter_problems(spec, md)]
    if spec.start is not None:
        from .start import resolve_start  # start.py builds on this module
        problems += [f"{where}: {key} = {value!r}: {message}" if value is not None else f"{where}: {key}: {message}"
                     for key, value, message in resolve_start(md, spec.start)[1]]
    return problems


def parameter_problems(spec: PlantSpec, md: ModelDescription) -> list[tuple[str, str]]:
    """Why each of ``spec.parameters`` cannot be set on the FMU: (parameter name, message).

    A name the FMU lacks gets the closest parameter it has ("did you mean 'init_y'?") and the
    list of them. The messages name the value but neither robot nor FMU, which the caller
    says (a scenario names the key ``robots[1].parameters.init_yy``, or the robots that
    inherit it from ``[defaults.parameters]``).
    """
    variables = {v.name: v for v in md.modelVariables}
    settable = sorted(v.name for v in md.modelVariables if v.causality == "parameter")
    problems = []
    for name, value in spec.parameters.items():
        var = variables.get(name)
        if var is None:
            problems.append((name, f"parameter {name!r} = {value!r} does not exist in the FMU; "
                                   f"{_guess(name, settable)}its parameters are {settable}"))
        elif var.causality not in ("parameter", "input") or var.variability == "constant":
            problems.append((name, f"{name!r} = {value!r} has causality {var.causality!r} and variability "
                                   f"{var.variability!r}, so it cannot be set; only parameters can be set: "
                                   f"{_guess(name, settable)}its parameters are {settable}"))
        elif var.type not in REAL_TYPES or not is_scalar(var):
            kind = var.type if is_scalar(var) else f"{var.type} array of shape {tuple(var.shape or ())}"
            problems.append((name, f"parameter {name!r} = {value!r} is of type {kind}; only scalar "
                                   "Real/Float64 parameters can be set"))
    return problems


def _guess(name: str, settable: list[str]) -> str:
    """"did you mean 'init_y'? " for the closest of ``settable`` to ``name``, or ""."""
    close = difflib.get_close_matches(name, settable, n=1)
    if not close:  # 'Init_X' for 'init_x'
        lower = {n.lower(): n for n in settable}
        close = [lower[c] for c in difflib.get_close_matches(name.lower(), list(lower), n=1)]
    return f"did you mean {close[0]!r}? " if close else ""


def mapping_warnings(spec: PlantSpec, md: ModelDescription | None = None,
                     robots: list[str] | None = None) -> list[str]:
    """What the mapping assumes without being told: a variable without a unit is taken to
    be in SI, and an explicit scale overrides a unit of another dimension.

    ``robots`` names the robots the messages are for (default: ``spec.robot``), so that a
    fleet sharing one FMU and mapping is warned once.
    """
    if md is None:
        md, _ = read_description(spec.fmu)
        if md is None:
            return []
    where = _where(robots or [spec.robot], spec.fmu)
    variables = {v.name: v for v in md.modelVariables}
    warnings, unitless = [], []
    for role in INPUT_ROLES + OUTPUT_ROLES:
        port = spec.ports.get(role)
        var = variables.get(port.variable) if port is not None else None
        if var is None or var.type not in REAL_TYPES:
            continue  # problems, not assumptions
        verdict, _, unit, got = _fit(md, var, role)
        name = port.variable
        if port.scale is None and verdict == "none":
            unitless.append(f"{role} = {name!r} in {ROLE_UNITS[role][0]}")
        elif port.scale is not None and verdict in ("dimension", "offset"):
            warnings.append(f"{where}: ports.{role} gives scale = {port.scale!r} for {name!r}, whose unit "
                            f"{unit!r} is {dimension_name(got)}, while {role} must be {_expected(role)}; the "
                            f"scale overrides the FMU's unit: check that {name!r} is the variable you mean")
    if unitless:
        warnings.insert(0, f"{where}: {len(unitless)} mapped variable(s) declare no unit, so SI is assumed "
                           f"(value_SI = value_FMU): {'; '.join(unitless)}. If one is in another unit, give "
                           "ports.<role> = { variable = \"...\", scale = <factor to SI> }; an explicit scale "
                           "(1.0 for SI) silences this warning")
    return warnings
