"""Reference results beside each model (``models/<Model>/<Model>_out.csv``).

The reference run drives an FMU with a fixed piecewise-constant input schedule
on a fixed time grid and records every output. ``python -m models.build
--reference`` rewrites the file; the tests compare fresh runs of both FMUs
against it within :data:`ATOL` and :data:`RTOL`, with the project's one
comparison of signal traces, ``orchestrator.regress.departures`` (the check of
``lvca regress``). This module only runs an FMU and reads and writes the file:
it imports :mod:`models.config` and fmpy, not the build, which imports it.

CSV layout: a header line, then one row per communication point
``t_k = k*step`` (s). The input columns hold the inputs applied over
``[t_k, t_k + step)``; the output columns the outputs at ``t_k``. The columns
are the model's own inputs and outputs, in the order of its model description
and in its units (e.g. km/h and deg for the KinematicLag).
"""
from __future__ import annotations

import csv
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from models.config import MODELS_DIR


@dataclass(frozen=True)
class Schedule:
    """Piecewise-constant inputs on a regular grid.

    ``segments`` are ``(t_start, {input name: value})`` in increasing time; each
    holds until the next one starts. ``step`` and ``stop_time`` are in s.
    """

    step: float
    stop_time: float
    segments: tuple[tuple[float, dict[str, float]], ...]

    @property
    def n_steps(self) -> int:
        return int(round(self.stop_time / self.step))

    def times(self) -> np.ndarray:
        """The grid t_k = k*step, k = 0..n_steps (never accumulated by addition)."""
        return np.arange(self.n_steps + 1) * self.step

    def inputs_at(self, t: float) -> dict[str, float]:
        current = self.segments[0][1]
        for start, values in self.segments:
            if t >= start - 1e-9 * self.step:
                current = values
        return current


#: The Unicycle's signals (the order of its CSV columns). Other models' signals
#: come from their model description, see :func:`model_signals`.
OUTPUTS = ("x", "y", "theta", "v", "omega", "tau_left", "tau_right")
INPUTS = ("v_ref", "omega_ref")

#: The Unicycle reference: gentle (unsaturated), then hard (both wheels at
#: tau_max), a turn the other way, reversing, and stopping.
UNICYCLE_SCHEDULE = Schedule(
    step=0.01,
    stop_time=10.0,
    segments=(
        (0.0, {"v_ref": 0.1, "omega_ref": 0.02}),   # m/s, rad/s
        (1.0, {"v_ref": 1.0, "omega_ref": 0.5}),
        (4.0, {"v_ref": 0.5, "omega_ref": -1.0}),
        (6.0, {"v_ref": -0.3, "omega_ref": 0.0}),
        (8.0, {"v_ref": 0.0, "omega_ref": 0.0}),
    ),
)

#: The KinematicLag reference, in its own units: a gentle start below the
#: acceleration limit, then a command above v_limit (saturated, and the
#: acceleration limit active while it speeds up), a braking turn the other
#: way (limit active again), reversing, and stopping.
KINEMATIC_LAG_SCHEDULE = Schedule(
    step=0.01,
    stop_time=10.0,
    segments=(
        (0.0, {"speed_cmd": 0.36, "yaw_rate_cmd": 2.0}),   # km/h, deg/s
        (1.0, {"speed_cmd": 5.4, "yaw_rate_cmd": 30.0}),
        (4.0, {"speed_cmd": 1.8, "yaw_rate_cmd": -60.0}),
        (6.0, {"speed_cmd": -1.08, "yaw_rate_cmd": 0.0}),
        (8.0, {"speed_cmd": 0.0, "yaw_rate_cmd": 0.0}),
    ),
)

SCHEDULES = {"Unicycle": UNICYCLE_SCHEDULE, "KinematicLag": KINEMATIC_LAG_SCHEDULE}

#: Tolerance of a fresh run against the reference (a row departs when
#: ``|run - reference| > ATOL + RTOL |reference|``): loose enough for another
#: compiler or libm (last-bit differences in sin/cos), tight enough to catch any
#: change of the model.
RTOL = 1e-9
ATOL = 1e-9


def reference_path(model: str = "Unicycle") -> Path:
    return MODELS_DIR / model / f"{model}_out.csv"


def model_signals(description) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(inputs, outputs)``: the names of a model description's inputs and outputs,
    in the order they are listed (for the Unicycle: INPUTS, OUTPUTS)."""
    variables = description.modelVariables
    return (tuple(v.name for v in variables if v.causality == "input"),
            tuple(v.name for v in variables if v.causality == "output"))


def simulate(fmu: Path, schedule: Schedule, parameters: dict[str, float] | None = None) -> dict[str, np.ndarray]:
    """Run an FMI 2.0 or 3.0 Co-Simulation FMU through fmpy along ``schedule``.

    Returns ``{"time": ..., <input>: ..., <output>: ...}`` arrays of length
    n_steps + 1, with the FMU's inputs and outputs in the order of its model
    description. Every segment of ``schedule`` must give every input.
    """
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    description = read_model_description(str(fmu))
    vrs = {v.name: v.valueReference for v in description.modelVariables}
    inputs, outputs = model_signals(description)
    for start, values in schedule.segments:
        if set(values) != set(inputs):
            raise ValueError(f"the schedule segment at t = {start:g} s sets {sorted(values)}, "
                             f"but {fmu.name} has the inputs {list(inputs)}: give each exactly once")
    unzipdir = extract(str(fmu))
    is_fmi2 = description.fmiVersion == "2.0"
    cls = FMU2Slave if is_fmi2 else FMU3Slave
    slave = cls(guid=description.guid, unzipDirectory=unzipdir,
                modelIdentifier=description.coSimulation.modelIdentifier, instanceName="reference")
    get = slave.getReal if is_fmi2 else slave.getFloat64
    set_ = slave.setReal if is_fmi2 else slave.setFloat64
    times = schedule.times()
    result = {name: np.empty(len(times)) for name in ("time", *inputs, *outputs)}
    result["time"][:] = times
    out_vrs = [vrs[n] for n in outputs]
    try:
        slave.instantiate()
        if is_fmi2:
            slave.setupExperiment(startTime=0.0)
        else:
            slave.enterInitializationMode(startTime=0.0)
        if parameters:
            set_([vrs[n] for n in parameters], list(parameters.values()))
        if is_fmi2:
            slave.enterInitializationMode()
        slave.exitInitializationMode()
        for k, t in enumerate(times):
            values = schedule.inputs_at(t)
            set_([vrs[n] for n in inputs], [values[n] for n in inputs])
            for name in inputs:
                result[name][k] = values[name]
            for name, value in zip(outputs, get(out_vrs)):
                result[name][k] = value
            if k < len(times) - 1:
                slave.doStep(currentCommunicationPoint=t, communicationStepSize=schedule.step)
        slave.terminate()
    finally:
        slave.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)
    return result


def write_csv(path: Path, result: dict[str, np.ndarray], inputs: tuple[str, ...] = INPUTS) -> None:
    """Write ``result`` with its columns in their order; ``time`` and the ``inputs``
    columns exactly, the others to 15 significant digits."""
    columns = list(result)
    exact = ("time", *inputs)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(columns)
        for k in range(len(result["time"])):
            # time and inputs exactly (shortest round trip), outputs to 15 digits
            writer.writerow([repr(float(result[c][k])) if c in exact
                             else f"{result[c][k]:.15g}" for c in columns])


def read_csv(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(header)}


def write_reference(model: str, fmu: Path) -> Path:
    """Regenerate ``models/<model>/<model>_out.csv`` from ``fmu``, the model's built FMI 2.0 FMU
    (``python -m models.build --reference`` builds it first)."""
    from fmpy import read_model_description

    if model not in SCHEDULES:
        raise ValueError(f"model = {model!r} has no reference schedule; add one to "
                         f"models.reference.SCHEDULES (known: {', '.join(SCHEDULES)})")
    path = reference_path(model)
    inputs, _ = model_signals(read_model_description(str(fmu)))
    write_csv(path, simulate(fmu, SCHEDULES[model]), inputs)
    return path
