"""Plant FMUs: checking them before a run, and stepping them fast during it.

This is the one boundary between the orchestrator and fmpy. Before a run,
:func:`check_plant_fmu` inspects an FMU against a robot's port mapping and lists
every problem at once. During the run, :class:`FMUPlant` calls the FMI functions
that fmpy has loaded from the FMU's shared library directly, with ctypes arrays
prepared once, reading and writing the robot's row of the bus in place.
"""
from __future__ import annotations

import ctypes
import math
import shutil
import zipfile
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import fmpy.validation
from fmpy.model_description import ModelDescription

from .errors import FMUError
from .units import COLUMN, PLANT_INPUTS, PLANT_OUTPUTS, Bus, Unit

#: Roles a plant FMU plays, and the variable names of our own plant.
INPUT_ROLES = ("v_ref", "omega_ref")
OUTPUT_ROLES = ("x", "y", "theta", "v", "omega")
OPTIONAL_ROLES = ("omega",)
DEFAULT_PORTS = {role: role for role in INPUT_ROLES + OUTPUT_ROLES}

_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}
_REAL_TYPES = ("Real", "Float64")


#: SI unit and base-unit exponents of each role (rad may be absent for angles).
ROLE_UNITS = {
    "x": ("m", {"m": 1}), "y": ("m", {"m": 1}), "theta": ("rad", {"rad": 1}),
    "v": ("m/s", {"m": 1, "s": -1}), "omega": ("rad/s", {"rad": 1, "s": -1}),
    "v_ref": ("m/s", {"m": 1, "s": -1}), "omega_ref": ("rad/s", {"rad": 1, "s": -1}),
}
_SI_NAMES = {"m": 1.0, "rad": 1.0, "m/s": 1.0, "rad/s": 1.0, "1/s": 1.0}
_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Port:
    """A role mapped onto an FMU variable.

    ``scale`` converts the FMU's unit to SI: value_SI = scale * value_FMU, for
    inputs and outputs alike (for an FMU speed in km/h, scale = 1/3.6). None
    means: take it from the unit the FMU declares for the variable (its
    UnitDefinitions factor), or 1 if it declares none.
    """

    role: str
    variable: str
    scale: float | None = None


def _unit_of(md: ModelDescription, var) -> tuple[str | None, object]:
    """The variable's unit name and its fmpy BaseUnit (None if not defined)."""
    name = var.unit or (var.declaredType.unit if var.declaredType is not None else None)
    if not name:
        return None, None
    for u in md.unitDefinitions:
        if u.name == name:
            return name, u.baseUnit
    return name, None


def resolve_port(md: ModelDescription, port: Port) -> tuple[Port, str | None]:
    """The port with its scale settled, and a problem (or None).

    An explicit scale is kept. Otherwise the scale is the factor of the unit the
    FMU declares, after checking that the unit has the role's dimension.
    """
    var = next((v for v in md.modelVariables if v.name == port.variable), None)
    if var is None:
        return port, None  # reported by check_plant_fmu
    si, dims = ROLE_UNITS[port.role]
    unit, base = _unit_of(md, var)
    if port.scale is not None:
        return port, None
    if unit is None:
        return Port(port.role, port.variable, 1.0), None
    if base is None:
        if unit in _SI_NAMES:
            return Port(port.role, port.variable, 1.0), None
        return Port(port.role, port.variable, 1.0), (
            f"variable {port.variable!r} (role {port.role!r}) has unit {unit!r} without a unit "
            f"definition, so its factor to {si} is unknown; give ports.{port.role} = "
            f"{{ variable = {port.variable!r}, scale = <factor to {si}> }}"
        )
    got = {k: getattr(base, k) for k in _BASE if getattr(base, k)}
    want = dict(dims)
    if "rad" in want and "rad" not in got:
        want.pop("rad")  # many tools declare angles as dimensionless
    if got != want or base.offset != 0.0:
        return Port(port.role, port.variable, 1.0), (
            f"variable {port.variable!r} (role {port.role!r}) has unit {unit!r}, which is not "
            f"convertible to {si} by a factor; map the role to a variable in {si}, "
            "or give an explicit scale"
        )
    return Port(port.role, port.variable, float(base.factor)), None


@dataclass
class PlantSpec:
    """What the master needs to load one robot's plant FMU."""

    robot: str
    fmu: Path
    ports: dict[str, Port] = field(default_factory=dict)
    parameters: dict[str, float] = field(default_factory=dict)


def read_description(path: Path) -> tuple[ModelDescription | None, list[str]]:
    """Read an FMU's model description; return it and the problems found."""
    path = Path(path)
    if not path.exists():
        return None, [f"the FMU file {str(path)!r} does not exist; build it (python -m models.build) or fix the path"]
    if not zipfile.is_zipfile(path):
        return None, [f"{str(path)!r} is not a zip archive, so it is not an FMU; export it again from your tool"]
    try:
        md = fmpy.read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises bare exceptions for malformed XML
        return None, [f"{str(path)!r} has no readable modelDescription.xml ({exc}); export it again"]
    return md, []


def check_plant_fmu(spec: PlantSpec, md: ModelDescription | None = None) -> list[str]:
    """Every reason why ``spec.fmu`` cannot serve as the plant of ``spec.robot``.

    Each message names the robot, the FMU file, the variable and the fix.
    """
    where = f"robot {spec.robot!r}, FMU {str(spec.fmu)!r}"
    if md is None:
        md, problems = read_description(spec.fmu)
        if md is None:
            return [f"{where}: {p}" for p in problems]
    problems: list[str] = []
    if md.coSimulation is None:
        problems.append(
            f"{where}: the FMU supports only Model Exchange; export it as a Co-Simulation FMU "
            "(the master steps FMUs with fixed communication intervals)"
        )
        return problems
    platforms = fmpy.supported_platforms(str(spec.fmu))
    if fmpy.platform not in platforms and "c-code" not in platforms:
        problems.append(
            f"{where}: no binary for this platform ({fmpy.platform}) and no C sources to build one; "
            f"it has {platforms or 'nothing'}: export it for {fmpy.platform} or with sources"
        )
    variables = {v.name: v for v in md.modelVariables}
    for role in INPUT_ROLES + OUTPUT_ROLES:
        port = spec.ports.get(role)
        if port is None:
            if role not in OPTIONAL_ROLES:
                problems.append(f"{where}: role {role!r} is not mapped; add ports.{role} = \"<variable>\"")
            continue
        want = "input" if role in INPUT_ROLES else "output"
        var = variables.get(port.variable)
        if var is None:
            names = sorted(v.name for v in md.modelVariables if v.causality == want)
            alt = f", or {role} = false to estimate it from theta" if role in OPTIONAL_ROLES else ""
            problems.append(
                f"{where}: role {role!r} maps to {port.variable!r}, which the FMU does not have; "
                f"its {want}s are {names}: set ports.{role} to one of them{alt}"
            )
            continue
        wrong_causality = var.causality != want
        if wrong_causality:
            problems.append(
                f"{where}: variable {port.variable!r} (role {role!r}) has causality "
                f"{var.causality!r}, expected {want!r}; map the role to an {want} of the FMU"
            )
        if var.type not in _REAL_TYPES:
            problems.append(
                f"{where}: variable {port.variable!r} (role {role!r}) is of type {var.type}, "
                "expected Real (FMI 2) or Float64 (FMI 3)"
            )
        if port.scale is not None and not (math.isfinite(port.scale) and port.scale != 0.0):
            problems.append(f"{where}: ports.{role} scale = {port.scale!r} must be finite and non-zero")
        _, unit_problem = resolve_port(md, port)
        if unit_problem and not wrong_causality:  # a wrong variable's unit is no extra news
            problems.append(f"{where}: {unit_problem}")
    for name, value in spec.parameters.items():
        var = variables.get(name)
        if var is None:
            params = sorted(v.name for v in md.modelVariables if v.causality == "parameter")
            problems.append(
                f"{where}: parameter {name!r} = {value!r} does not exist in the FMU; "
                f"its parameters are {params}"
            )
        elif var.causality not in ("parameter", "input") or var.variability == "constant":
            problems.append(
                f"{where}: {name!r} has causality {var.causality!r} and variability "
                f"{var.variability!r}, so it cannot be set; only parameters can be set"
            )
        elif var.type not in _REAL_TYPES:
            problems.append(f"{where}: parameter {name!r} is of type {var.type}; only Real/Float64 parameters can be set")
    return problems


class FMUPlant(Unit):
    """One robot's plant FMU (FMI 2.0 or 3.0 Co-Simulation) stepped in place.

    ``read`` copies the FMU outputs (x, y, theta, v, omega; m, rad, m/s, rad/s)
    into the robot's row of the bus; ``step`` sets the FMU inputs from the bus
    columns v_new and omega_new (m/s, rad/s) and advances the FMU by h.
    """

    advances_time = True

    def __init__(self, spec: PlantSpec, row: int, unzip_dir: Path, md: ModelDescription):
        self.name = spec.robot
        self.spec = spec
        self.row = row
        self.unzip_dir = Path(unzip_dir)
        self.md = md
        self.fmi3 = md.fmiVersion.startswith("3")
        self.ports = {role: resolve_port(md, p)[0] for role, p in spec.ports.items()}
        self.log: deque[str] = deque(maxlen=20)
        self._fmu = None
        self._instantiated = False

    # -- life cycle ---------------------------------------------------------
    def start(self, bus: Bus, h: float, t0: float) -> None:
        md = self.md
        vr = {v.name: v.valueReference for v in md.modelVariables}
        ports = self.ports
        kwargs = dict(
            guid=md.guid,
            unzipDirectory=str(self.unzip_dir),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=self.name,
        )
        try:
            if self.fmi3:
                self._fmu = fmpy.fmi3.FMU3Slave(**kwargs)
                self._fmu.instantiate(logMessage=self._log3)
            else:
                self._fmu = fmpy.fmi2.FMU2Slave(**kwargs)
                self._fmu.instantiate(callbacks=self._callbacks2())
            self._instantiated = True
            # parameters are start values: set them before initialisation
            for name, value in self.spec.parameters.items():
                self._set_real([vr[name]], [float(value)])
            if self.fmi3:
                self._fmu.enterInitializationMode(startTime=t0)
            else:
                self._fmu.setupExperiment(startTime=t0)
                self._fmu.enterInitializationMode()
            self._fmu.exitInitializationMode()
        except Exception as exc:
            raise FMUError(self._message(f"could not be initialised ({exc})", t0)) from exc

        dll = self._fmu.dll
        c_double_p = ctypes.POINTER(ctypes.c_double)
        self._c = self._fmu.component
        self._h = h
        out_roles = [r for r in OUTPUT_ROLES if r in ports]
        n_out = len(out_roles)
        self._vr_out = (ctypes.c_uint * n_out)(*[vr[ports[r].variable] for r in out_roles])
        self._vr_in = (ctypes.c_uint * 2)(*[vr[ports[r].variable] for r in INPUT_ROLES])
        self._n_out = n_out
        self._bus = bus
        self._direct = out_roles == list(PLANT_OUTPUTS) and all(ports[r].scale == 1.0 for r in ports)
        if self._direct:
            # the FMU reads and writes the bus row itself: no copies on the hot path
            self._out = ctypes.cast(bus.address(self.row, PLANT_OUTPUTS[0]), c_double_p)
            self._in = ctypes.cast(bus.address(self.row, PLANT_INPUTS[0]), c_double_p)
        else:
            self._out_buf = (ctypes.c_double * n_out)()
            self._in_buf = (ctypes.c_double * 2)()
            self._out, self._in = self._out_buf, self._in_buf
            self._out_cols = [COLUMN[r] for r in out_roles]
            self._out_scale = [ports[r].scale for r in out_roles]
            self._in_scale = [ports[r].scale for r in INPUT_ROLES]
            self._theta_prev = None
        if self.fmi3:
            self._get, self._set, self._do = dll.fmi3GetFloat64, dll.fmi3SetFloat64, dll.fmi3DoStep
            self._event = ctypes.pointer(ctypes.c_bool())
            self._terminate = ctypes.pointer(ctypes.c_bool())
            self._early = ctypes.pointer(ctypes.c_bool())
            self._last_t = ctypes.pointer(ctypes.c_double())
        else:
            self._get, self._set, self._do = dll.fmi2GetReal, dll.fmi2SetReal, dll.fmi2DoStep

    def stop(self) -> None:
        f, self._fmu = self._fmu, None
        if f is None:
            return
        _LOG_SINKS.pop(id(self), None)
        try:
            if self._instantiated:
                f.terminate()
        except Exception:
            pass  # the instance may already be in an error state; free it anyway
        try:
            if self._instantiated:
                f.freeInstance()
            else:
                f.freeLibrary()
        except Exception:
            pass

    # -- hot path -----------------------------------------------------------
    def read(self, k: int) -> None:
        if self.fmi3:
            s = self._get(self._c, self._vr_out, self._n_out, self._out, self._n_out)
        else:
            s = self._get(self._c, self._vr_out, self._n_out, self._out)
        if s > 1:
            self._fail("get outputs", s, k)
        if not self._direct:
            self._scatter_outputs()

    def step(self, k: int, t: float) -> None:
        if not self._direct:
            self._gather_inputs()
        if self.fmi3:
            s = self._set(self._c, self._vr_in, 2, self._in, 2)
            if s > 1:
                self._fail("set inputs", s, k)
            s = self._do(self._c, t, self._h, True, self._event, self._terminate, self._early, self._last_t)
            if s <= 1 and self._terminate[0]:
                raise FMUError(self._message("asked to terminate the simulation", t))
        else:
            s = self._set(self._c, self._vr_in, 2, self._in)
            if s > 1:
                self._fail("set inputs", s, k)
            s = self._do(self._c, t, self._h, 1)
        if s > 1:
            self._fail("doStep", s, k)

    # -- helpers ------------------------------------------------------------
    def _gather_inputs(self) -> None:
        d = self._bus.data[self.row]
        self._in_buf[0] = d[COLUMN["v_new"]] / self._in_scale[0]
        self._in_buf[1] = d[COLUMN["omega_new"]] / self._in_scale[1]

    def _scatter_outputs(self) -> None:
        d = self._bus.data[self.row]
        for value, col, scale in zip(self._out_buf, self._out_cols, self._out_scale):
            d[col] = scale * value
        if "omega" not in self.ports:
            # no omega output: estimate it from theta, wrapped, over one step
            theta = d[COLUMN["theta"]]
            prev, self._theta_prev = self._theta_prev, theta
            d[COLUMN["omega"]] = 0.0 if prev is None else math.remainder(theta - prev, math.tau) / self._h

    def _set_real(self, vrs: list[int], values: list[float]) -> None:
        n = len(vrs)
        vr_arr = (ctypes.c_uint * n)(*vrs)
        val_arr = (ctypes.c_double * n)(*values)
        f = self._fmu
        if self.fmi3:
            f.fmi3SetFloat64(f.component, vr_arr, n, val_arr, n)
        else:
            f.fmi2SetReal(f.component, vr_arr, n, val_arr)

    def _fail(self, what: str, status: int, k: int):
        t = k * self._h  # for the message only; the master owns the exact grid
        raise FMUError(self._message(f"{what} returned {_STATUS.get(status, status)}", t))

    def _message(self, what: str, t: float) -> str:
        log = "; ".join(self.log) if self.log else "no log message"
        return f"robot {self.name!r} (FMU {str(self.spec.fmu)!r}) {what} at t = {t:.6g} s. FMU log: {log}"

    def _log3(self, env, status, category, message) -> None:
        self.log.append(_format_log(status, message))

    def _callbacks2(self):
        cb = fmpy.fmi2.fmi2CallbackFunctions()
        cb.logger = _LOGGER2
        cb.allocateMemory = fmpy.fmi2.fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        cb.freeMemory = fmpy.fmi2.fmi2CallbackFreeMemoryTYPE(fmpy.free)
        # the instance hands this back to the logger, which finds our log by it
        cb.componentEnvironment = id(self)
        _LOG_SINKS[id(self)] = self.log
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(ctypes.byref(cb))  # formats the variadic message in C
        except Exception:
            pass
        self._cb2 = cb  # keep the callbacks alive as long as the instance
        return cb


def _format_log(status: int, message: bytes | None) -> str:
    return f"[{_STATUS.get(status, status)}] {message.decode(errors='replace') if message else ''}"


# fmpy's proxy that formats variadic FMI 2 log messages keeps a single Python
# logger for the whole process, so one logger serves every instance and routes
# each message by the instance's componentEnvironment.
_LOG_SINKS: dict[int, deque] = {}


def _dispatch_log2(env, instance_name, status, category, message) -> None:
    sink = _LOG_SINKS.get(env or 0)
    if sink is not None:
        sink.append(_format_log(status, message))


_LOGGER2 = fmpy.fmi2.fmi2CallbackLoggerTYPE(_dispatch_log2)


class FMUCache:
    """Extracts each distinct FMU file once per run and removes it afterwards."""

    def __init__(self):
        self._dirs: dict[Path, tuple[Path, ModelDescription]] = {}

    def get(self, path: Path) -> tuple[Path, ModelDescription]:
        path = Path(path).resolve()
        if path not in self._dirs:
            md = fmpy.read_model_description(str(path), validate=False)
            unzip = Path(fmpy.extract(str(path)))
            platforms = fmpy.supported_platforms(str(path))
            if fmpy.platform not in platforms:
                _compile_from_sources(path, unzip, md)
            self._dirs[path] = (unzip, md)
        return self._dirs[path]

    def close(self) -> None:
        for unzip, _ in self._dirs.values():
            shutil.rmtree(unzip, ignore_errors=True)
        self._dirs.clear()


def _compile_from_sources(path: Path, unzip: Path, md: ModelDescription) -> None:
    """Build the platform binary of an FMU that ships only C sources, in its extracted copy."""
    from fmpy.build import build_platform_binary

    try:
        build_platform_binary(str(unzip))
    except Exception as exc:
        raise FMUError(
            f"FMU {str(path)!r} has no binary for {fmpy.platform} and building one from its "
            f"sources failed: {exc}. Try `fmpy compile {path}` and read the compiler output"
        ) from exc


def describe_fmu(path: Path, spec: PlantSpec | None = None) -> str:
    """A human-readable account of an FMU: capabilities, variables, mapping check."""
    path = Path(path)
    md, problems = read_description(path)
    if md is None:
        return "\n".join(problems)
    cs = md.coSimulation
    lines = [
        f"{path}",
        f"  FMI {md.fmiVersion}, model {md.modelName!r}, generated by {md.generationTool or 'unknown tool'}",
        f"  interfaces: {'Co-Simulation' if cs else ''}{' ' if cs and md.modelExchange else ''}"
        f"{'Model Exchange' if md.modelExchange else ''}",
        f"  platforms: {', '.join(fmpy.supported_platforms(str(path))) or 'none'}",
    ]
    if cs is not None:
        caps = {
            "variable communication step": cs.canHandleVariableCommunicationStepSize,
            "get/set FMU state": cs.canGetAndSetFMUstate,
            "serialize FMU state": cs.canSerializeFMUstate,
            "only one instance per process": cs.canBeInstantiatedOnlyOncePerProcess,
        }
        lines.append("  capabilities: " + ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in caps.items()))
    lines.append("  variables:")
    lines.append(f"    {'name':18s} {'causality':11s} {'variability':11s} {'type':8s} {'unit':8s} {'start':>10s}  description")
    for v in md.modelVariables:
        unit, _ = _unit_of(md, v)
        lines.append(f"    {v.name:18s} {str(v.causality):11s} {str(v.variability):11s} {v.type:8s} "
                     f"{unit or '':8s} {str(v.start) if v.start is not None else '':>10s}  {v.description or ''}")
    if spec is not None:
        lines.append(f"  mapping for robot {spec.robot!r}:")
        for role in INPUT_ROLES + OUTPUT_ROLES:
            port = spec.ports.get(role)
            if port is None:
                lines.append(f"    {role:10s} -> (none: estimated from theta)")
                continue
            resolved, _ = resolve_port(md, port)
            how = "given" if port.scale is not None else "from the FMU's unit"
            lines.append(f"    {role:10s} -> {port.variable:14s} scale {resolved.scale!r} ({how}); "
                         f"SI unit {ROLE_UNITS[role][0]}")
        found = check_plant_fmu(spec, md)
        lines.append("  check: " + ("OK" if not found else f"{len(found)} problem(s)"))
        lines += [f"    - {p}" for p in found]
    return "\n".join(lines)


def validate_plant_fmu(path: Path, spec: PlantSpec | None = None, *, load: bool = True,
                       h: float = 0.01) -> list[str]:
    """fmpy's validation of the FMU, our checks of it as a robot plant, and a load check.

    The load check (see :func:`load_check_isolated`) instantiates the FMU as a run
    would, sets the robot's parameters, initialises it at t = 0 with step ``h`` (s),
    reads its outputs once, then terminates and frees it, in a child process so
    that a crash of the FMU is reported rather than taking validate down. It runs
    when the mapping checks found nothing (``load=False`` skips it).
    """
    path = Path(path)
    md, problems = read_description(path)
    if md is None:
        return problems
    problems = [f"fmpy validation: {p}" for p in fmpy.validation.validate_fmu(str(path))]
    if spec is None:
        spec = PlantSpec(robot="(default mapping)", fmu=path,
                         ports={r: Port(r, v) for r, v in DEFAULT_PORTS.items()})
    mapping = check_plant_fmu(spec, md)
    if not load:
        return problems + mapping
    if mapping:
        return problems + mapping + [f"FMU {str(path)!r}: not loaded; fix the problems above first"]
    return problems + load_check_isolated(spec, h=h)


# ---- loading an FMU to validate it ---------------------------------------------

#: s, how long validate's child process may take to load, instantiate and initialise an FMU.
LOAD_CHECK_TIMEOUT = 60.0


def load_check(spec: PlantSpec, h: float = 0.01, t0: float = 0.0) -> list[str]:
    """Load ``spec.fmu`` as a run does and report why it cannot be used, in this process.

    Goes through :class:`FMUPlant` on a one-robot bus: extract, load the binary,
    instantiate, set ``spec.parameters``, initialise at ``t0`` (s) with step ``h`` (s),
    read the outputs once (they must be finite), then terminate and free. Each
    problem names the FMU file, the FMI call, the FMU's own log line and what to do.
    A crash of the FMU's code takes this process down: see :func:`load_check_isolated`.
    """
    import os

    cwd = os.getcwd()
    cache = FMUCache()
    plant = None
    try:
        try:
            unzip, md = cache.get(spec.fmu)
        except FMUError as exc:
            return [str(exc)]
        except Exception as exc:  # fmpy raises bare exceptions for unreadable archives
            return [f"FMU {str(spec.fmu)!r}: could not be extracted ({exc}); export it again"]
        plant = FMUPlant(spec, 0, unzip, md)
        bus = Bus([spec.robot])
        try:
            plant.start(bus, h, t0)
            plant.read(0)
        except FMUError as exc:
            return [_load_problem(spec, md, plant, exc)]
        bad = [r for r in OUTPUT_ROLES if r in plant.ports
               and not math.isfinite(bus.data[0, COLUMN[r]])]
        if bad:
            names = ", ".join(f"{r} ({plant.ports[r].variable})" for r in bad)
            return [f"FMU {str(spec.fmu)!r} (robot {spec.robot!r}): {_get_call(md)} after "
                    f"initialisation at t = {t0:g} s returned non-finite outputs: {names} = "
                    f"{[float(bus.data[0, COLUMN[r]]) for r in bad]}. FMU log: {_log_text(plant)}. "
                    "What to do: check the robot's parameters (robots.parameters) and the FMU's "
                    "initial equations; a run would stop at its first step"]
        return []
    finally:
        if plant is not None:
            plant.stop()
        os.chdir(cwd)  # fmpy leaves the binary's folder as the cwd when loading it fails
        cache.close()


def _get_call(md: ModelDescription) -> str:
    return "fmi3GetFloat64" if md.fmiVersion.startswith("3") else "fmi2GetReal"


def _log_text(plant: FMUPlant) -> str:
    return "; ".join(plant.log) if plant.log else "no log message"


def _load_problem(spec: PlantSpec, md: ModelDescription, plant: FMUPlant, exc: FMUError) -> str:
    """One problem for an FMUError of FMUPlant.start or read: the call, the log, what to do."""
    import os

    from fmpy.fmi1 import FMICallException

    fmi3 = md.fmiVersion.startswith("3")
    cause = exc.__cause__
    # the extracted copy is a temporary folder: name the file inside the FMU instead
    detail = (str(cause) if cause is not None else str(exc)).replace(f"{plant.unzip_dir}{os.sep}", "")
    if isinstance(cause, FMICallException):
        call = f"{cause.function} returned {_STATUS.get(cause.status, cause.status)}"
        detail = ""  # fmpy's text says the same
        if "Initialization" in cause.function or "SetupExperiment" in cause.function:
            advice = ("the FMU refused to initialise with these parameters: check robots.parameters "
                      "against the FMU's documentation")
        elif "SetReal" in cause.function or "SetFloat64" in cause.function:
            advice = ("the FMU refused a parameter value: correct it in robots.parameters of the "
                      "scenario (the FMU's log line says which value and why)")
        else:
            advice = "the FMU failed before the first step; its log line says why"
    elif "shared library" in detail:
        call = "loading the shared library (dlopen)"
        advice = (f"the binary is damaged or not built for this platform ({fmpy.platform}): export "
                  "or build the FMU again (for our models: python -m models.build --force)")
    elif "instantiate" in detail.lower():
        call = "fmi3InstantiateCoSimulation" if fmi3 else "fmi2Instantiate"
        advice = ("the FMU refused to be instantiated; a GUID (instantiation token) mismatch means "
                  "modelDescription.xml and the binary come from different builds: export the FMU "
                  "again instead of editing it")
    elif cause is None:  # FMUPlant.read: the status of the get call
        call = _get_call(md)
        advice = "the FMU cannot deliver its outputs after initialisation; its log line says why"
    else:
        call = "loading and initialising it"
        advice = "see the message and the FMU's log"
    what = f"{call} failed: {detail.rstrip('.')}" if detail else call
    return (f"FMU {str(spec.fmu)!r} (robot {spec.robot!r}): {what}. "
            f"FMU log: {_log_text(plant)}. What to do: {advice}")


def load_check_isolated(spec: PlantSpec, h: float = 0.01,
                        timeout: float = LOAD_CHECK_TIMEOUT) -> list[str]:
    """:func:`load_check` in a child Python process, so that an FMU that crashes (SIGSEGV,
    SIGABRT) or hangs while it is loaded or initialised is reported as a problem, with
    the signal and the last lines the process wrote, instead of ending the caller.

    ``timeout`` in s. The child is this interpreter with this package on its path.
    """
    import json
    import os
    import signal
    import subprocess
    import sys

    request = {"robot": spec.robot, "fmu": os.fspath(Path(spec.fmu).resolve()), "h": h,
               "parameters": {k: float(v) for k, v in spec.parameters.items()},
               "ports": {r: [p.variable, p.scale] for r, p in spec.ports.items()}}
    package_root = str(Path(__file__).resolve().parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (package_root, env.get("PYTHONPATH")) if p)
    where = f"FMU {str(spec.fmu)!r} (robot {spec.robot!r})"
    try:
        child = subprocess.run(
            [sys.executable, "-X", "faulthandler", "-c",
             "import sys; from orchestrator.fmu import _load_check_child; sys.exit(_load_check_child())"],
            input=json.dumps(request), capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return [f"{where}: loading, instantiating and initialising it did not finish within "
                f"{timeout:g} s; the FMU hangs there. What to do: report it to the FMU's exporter"]
    lines = child.stdout.strip().splitlines()
    if child.returncode == 0 and lines:
        return json.loads(lines[-1])
    if child.returncode < 0:
        try:
            name = signal.Signals(-child.returncode).name
        except ValueError:
            name = f"signal {-child.returncode}"
        how = f"crashed the process ({name})"
    else:
        how = f"ended the process with exit status {child.returncode}"
    # stderr holds what the FMU wrote, then faulthandler's stack (most recent call first)
    said, _, stack = child.stderr.partition("Fatal Python error")
    said = " | ".join(line.strip() for line in said.strip().splitlines()[-5:] if line.strip())
    frames = [line.strip() for line in stack.splitlines() if line.strip().startswith("File ")][:3]
    in_call = f" In: {' <- '.join(frames)}." if frames else ""
    return [f"{where}: the FMU {how} while it was loaded, instantiated, given its parameters or "
            f"initialised (a run would die the same way). Its last output: {said or 'none'}.{in_call} "
            "What to do: the FMU's binary is faulty; report it to its exporter, or rebuild it"]


def _load_check_child() -> int:
    """Entry point of :func:`load_check_isolated`'s child: a request as JSON on stdin,
    the problems as one JSON line on stdout."""
    import json
    import sys

    request = json.loads(sys.stdin.read())
    spec = PlantSpec(robot=request["robot"], fmu=Path(request["fmu"]),
                     ports={r: Port(r, v, s) for r, (v, s) in request["ports"].items()},
                     parameters=request["parameters"])
    problems = load_check(spec, h=request["h"])
    print(json.dumps(problems), flush=True)
    return 0
