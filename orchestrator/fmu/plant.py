"""Stepping one robot's plant FMU in place: the FMI calls fmpy has loaded, with ctypes arrays
prepared once, reading and writing the robot's row of the bus."""
from __future__ import annotations

import copy
import ctypes
import math
import threading
from collections import deque
from pathlib import Path

import fmpy
import fmpy.fmi2
import fmpy.fmi3
from fmpy.model_description import ModelDescription

from ..errors import FMUError
from ..units import COLUMN, PLANT_INPUTS, PLANT_OUTPUTS, Bus, Unit
from .ports import INPUT_ROLES, OUTPUT_ROLES, PlantSpec, resolve_port

#: FMI status codes by value, for messages
STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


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
            self._fmu = _bound_slave(fmpy.fmi3.FMU3Slave if self.fmi3 else fmpy.fmi2.FMU2Slave, kwargs)
            if self.fmi3:
                self._fmu.instantiate(logMessage=self._log3)
            else:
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
        _release_slave(f)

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
        raise FMUError(self._message(f"{what} returned {STATUS.get(status, status)}", t))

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


# fmpy binds a library's FMI functions per slave object, about 3 ms each (inspect.signature of
# every function): 30 s for 10^4 robots. dlopen of the same file returns the same handle, so the
# robots of one FMU already share the library and its state; here they also share the binding.
# Each robot gets a copy of one bound slave (its own component, callbacks and name) and one more
# dlopen reference, so that its freeInstance/freeLibrary closes only its own.
_BOUND: dict[tuple, list] = {}  # (class, unzip dir, model identifier) -> [bound slave, robots using it]
_BOUND_LOCK = threading.Lock()


def _bound_slave(cls, kwargs: dict):
    """A fresh fmpy slave of ``cls`` for ``kwargs``, its FMI functions bound once per library."""
    key = (cls, kwargs["unzipDirectory"], kwargs["modelIdentifier"])
    with _BOUND_LOCK:
        entry = _BOUND.get(key)
        if entry is None:
            entry = _BOUND[key] = [cls(**kwargs), 0]
        bound = entry[0]
        slave = copy.copy(bound)
        slave._lvca_key = key
        slave._lvca_reference = ctypes.CDLL(bound.dll._name)  # dlopen again: one reference a robot
        slave.instanceName = kwargs["instanceName"]
        slave.guid = kwargs["guid"]
        slave.component = None
        entry[1] += 1
        return slave


def _release_slave(slave) -> None:
    """Drop a robot's slave; the last robot of a library also closes the bound slave's reference."""
    key = getattr(slave, "_lvca_key", None)
    with _BOUND_LOCK:
        entry = _BOUND.get(key)
        if entry is None:
            return
        entry[1] -= 1
        if entry[1] == 0:
            del _BOUND[key]
            try:
                entry[0].freeLibrary()
            except Exception:
                pass


def _format_log(status: int, message: bytes | None) -> str:
    return f"[{STATUS.get(status, status)}] {message.decode(errors='replace') if message else ''}"


# fmpy's proxy that formats variadic FMI 2 log messages keeps a single Python
# logger for the whole process, so one logger serves every instance and routes
# each message by the instance's componentEnvironment.
_LOG_SINKS: dict[int, deque] = {}


def _dispatch_log2(env, instance_name, status, category, message) -> None:
    sink = _LOG_SINKS.get(env or 0)
    if sink is not None:
        sink.append(_format_log(status, message))


_LOGGER2 = fmpy.fmi2.fmi2CallbackLoggerTYPE(_dispatch_log2)

