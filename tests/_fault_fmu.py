"""The fault-injection plant FMU of the tests (tests/fault_fmu/FaultPlant/).

``fault_fmu()`` builds ``FaultPlant.fmu`` (FMI 2.0 Co-Simulation) with the build
functions and shared FMI adapters of ``models/build.py`` into a cache folder,
rebuilding it only when a source changes; ``write_fault_scenario`` writes a short
scenario whose first robot runs on it. From a test, use the session fixture
``fault_fmu`` of ``tests/conftest.py``, which returns the path.

The plant has our plant's default port names (inputs ``v_ref``, ``omega_ref``;
outputs ``x``, ``y``, ``theta``, ``v``, ``omega``; parameters ``x0``, ``y0``,
``theta0``) and first-order lags on v and omega (``T_v``, ``T_w`` = 0.1 s). Its
faults are parameters, each a time in s (negative, the default -1: never):
``nan_at``, ``error_at``, ``segfault_at``, ``abort_at``, ``hang_at``; and refusals
``refuse = 1`` or ``m <= 0``. ``arm_x0_above`` (m) arms the time faults only when
``x0 > arm_x0_above``. See the comment at the top of model.c.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

from models import build
from orchestrator.scenario import toml_value

FAULT_MODEL_DIR = Path(__file__).resolve().parent / "fault_fmu" / "FaultPlant"

#: The time faults, in the order doStep checks them.
TIME_FAULTS = ("hang_at", "segfault_at", "abort_at", "error_at", "nan_at")


def fault_cache_dir() -> Path:
    """Where the fault FMU is cached: ``$LVCA_FMU_DIR`` or ``<repo>/fmus``, under ``tests/``."""
    return build.output_dir() / "tests"


def fault_fmu(out_dir: Path | None = None) -> Path:
    """Build ``FaultPlant.fmu`` if it is missing or stale and return its path.

    Safe to call from several processes at once (the build lock of models/build.py).
    """
    (target,) = build.model_targets(FAULT_MODEL_DIR, out_dir or fault_cache_dir(), versions=(2,))
    if build.staleness(target) is not None:
        with build._build_lock(target.fmu.parent.parent):
            if build.staleness(target) is not None:  # another process may have built it
                build.build_target(target)
    return target.fmu


def write_fault_scenario(path: Path, fmu: Path, faults: dict[str, float] | None = None, *,
                         robots: int = 2, t_end: float = 1.0, h: float = 0.01,
                         name: str = "fault_test", isolation: str | None = None,
                         extra: dict | None = None) -> Path:
    """Write a scenario TOML at ``path``: ``robots`` robots (1-4) on the fault FMU, only the
    first (``robot1``) with the fault parameters ``faults``, e.g. ``{"error_at": 0.5}``.

    The robots start 3 m apart on a square and drive straight with scripted
    commands (0.3 m/s from t = 0), so no avoidance is needed (LVCA's paper variant). ``t_end`` and ``h`` in
    s; ``isolation`` and ``extra`` (top-level keys) are written when given.
    """
    if not 1 <= robots <= 4:
        raise ValueError(f"robots = {robots}: 1 to 4")
    corners = [(-1.5, -1.5, 0.0), (1.5, 1.5, 3.141592653589793), (1.5, -1.5, 1.5707963267948966),
               (-1.5, 1.5, -1.5707963267948966)]
    top = {"name": name, "h": h, "t_end": t_end, **({"isolation": isolation} if isolation else {}),
           **(extra or {})}
    lines = [f"{k} = {toml_value(v)}" for k, v in top.items()]
    # LVCA's paper variant: these are tests of FMU faults and run folders, not of the filter, and
    # the safe variant would first measure the faulty plant's braking, before the run
    lines += ["", "[filter]", 'method = "lvca"', 'variant = "paper"']
    for i, (x0, y0, theta0) in enumerate(corners[:robots]):
        parameters = {"x0": x0, "y0": y0, "theta0": theta0, **((faults or {}) if i == 0 else {})}
        lines += ["", "[[robots]]", f'name = "robot{i + 1}"', f"fmu = {toml_value(os.fspath(fmu))}",
                  f"goal = [{-x0}, {-y0}]", "[robots.parameters]"]
        lines += [f"{k} = {toml_value(float(v))}" for k, v in parameters.items()]
        lines += ["[robots.operator]", 'type = "scripted"', "v_ref = 0.3", "omega_ref = 0.0"]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def drive(fmu: Path, parameters: dict[str, float], t_end: float, h: float = 0.01,
          v_ref: float = 0.3) -> tuple[list[float], list[list[float]], int, list[str]]:
    """Run the fault FMU alone with fmpy, from t = 0 in steps of h (s), until t_end or the
    first failed call; print ``step <k> ok`` on stdout after each step (for a parent process).

    Returns the times read (s), the outputs read at each (x, y, theta, v, omega), the status
    of the last doStep (0 OK, 3 Error) and the FMU's log messages. Raises on a refused
    parameter, with the FMU's log in the message.
    """
    import ctypes

    import fmpy
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    md = fmpy.read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    log: list[str] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: log.append(msg.decode()))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    unzip = fmpy.extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="FaultPlant")
    slave.instantiate(callbacks=callbacks)
    f = slave._functions  # raw ctypes functions: the status comes back as an int

    def set_reals(values: dict[str, float]) -> int:
        n = len(values)
        return f["fmi2SetReal"](slave.component, (ctypes.c_uint * n)(*[vr[k] for k in values]), n,
                                (ctypes.c_double * n)(*values.values()))

    outputs = ("x", "y", "theta", "v", "omega")
    out_vr = (ctypes.c_uint * 5)(*[vr[k] for k in outputs])
    if parameters and set_reals(parameters) != 0:
        raise RuntimeError(f"fmi2SetReal refused {parameters}: {'; '.join(log)}")
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    times, rows, status = [], [], 0
    n = round(t_end / h)
    for k in range(n + 1):
        values = (ctypes.c_double * 5)()
        f["fmi2GetReal"](slave.component, out_vr, 5, values)
        times.append(k * h)
        rows.append(list(values))
        if k == n:
            break
        set_reals({"v_ref": v_ref, "omega_ref": 0.0})
        status = f["fmi2DoStep"](slave.component, k * h, h, 1)
        if status != 0:
            break
        print(f"step {k} ok", flush=True)
    if status == 0:
        slave.terminate()
    slave.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)
    return times, rows, status, log
