"""The white-box checks' runs of the plant FMU: named signals, the wheel torques among them.

:func:`simulate` and :func:`simulate_closed_loop` run the FMU (FMI 2.0 or 3.0
Co-Simulation) from rest on the grid t_k = k·h with the references held over each
step, through :class:`analysis.drive.Driver`, the analysis' one FMI driver (the
orchestrator's own stepping of a plant): this module only maps :class:`Ports` (our
plant's names by default) onto a port mapping, checks that the variables exist, and
records the torques, which are no bus role, after each step's references are set
(they feed them straight through). Every failure is an
:class:`~analysis.errors.AnalysisError` naming the FMU.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from orchestrator.fmu import INPUT_ROLES, OUTPUT_ROLES, PlantSpec, Port

from .drive import Driver, Policy, Record
from .errors import AnalysisError

__all__ = ["OUTPUTS", "Ports", "Trace", "simulate", "simulate_closed_loop"]

#: FMU outputs recorded at every communication point.
OUTPUTS = ("x", "y", "theta", "v", "omega", "tau_left", "tau_right")


@dataclass(frozen=True)
class Ports:
    """FMU variable names (and SI scales) of the signals the checks use.

    ``scales[name]`` converts the FMU's unit to SI: value_SI = scale·value_FMU,
    as in a scenario's ``[robots.ports]``. The defaults are our plant's names.
    """

    names: dict[str, str] = field(default_factory=dict)
    scales: dict[str, float] = field(default_factory=dict)

    def variable(self, role: str) -> str:
        return self.names.get(role, role)

    def scale(self, role: str) -> float:
        return self.scales.get(role, 1.0)


@dataclass(frozen=True)
class Trace:
    """Recorded FMU run on t_k = k·h, k = 0..N (every array has N + 1 entries).

    The torques at t_k are read once the references of step k are set, so (direct
    feedthrough) they belong to the references of the coming step; the other outputs
    do not depend on the references (docs/plant.md). The last row repeats the last
    references.

    Attributes
    ----------
    time : ndarray
        s.
    v_ref, omega_ref : ndarray
        m/s, rad/s.
    outputs : dict of str to ndarray
        ``x``, ``y`` (m), ``theta`` (rad), ``v`` (m/s), ``omega`` (rad/s),
        ``tau_left``, ``tau_right`` (N·m).
    """

    time: np.ndarray
    v_ref: np.ndarray
    omega_ref: np.ndarray
    outputs: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.outputs[name]


def simulate(fmu, parameters: dict[str, float], h: float, v_ref, omega_ref,
             ports: Ports | None = None, outputs: tuple[str, ...] = OUTPUTS) -> Trace:
    """Run the plant FMU with references held constant over each step.

    Parameters
    ----------
    fmu : str or Path
        Plant FMU (FMI 2.0 or 3.0 Co-Simulation).
    parameters : dict of str to float
        Set before initialisation (the scenario's overrides; FMU units).
    h : float
        Communication step, s. The grid is t_k = k·h exactly (no accumulated sum).
    v_ref, omega_ref : array_like
        One value per step (m/s, rad/s, SI); both of length N.
    ports : Ports, optional
        FMU variable names and scales; defaults to our plant's names.
    outputs : tuple of str
        Roles to record.

    Returns
    -------
    Trace
    """
    v_ref = np.asarray(v_ref, dtype=float)
    omega_ref = np.asarray(omega_ref, dtype=float)
    if v_ref.shape != omega_ref.shape or v_ref.ndim != 1 or v_ref.size == 0:
        raise AnalysisError(f"v_ref and omega_ref must be equally long 1-D arrays, got {v_ref.shape} and {omega_ref.shape}")
    return _run(fmu, parameters, h, ports, outputs, lambda driver, extras: driver.run(v_ref, omega_ref, extras))


def simulate_closed_loop(fmu, parameters: dict[str, float], h: float, n_steps: int, policy: Policy,
                         ports: Ports | None = None, outputs: tuple[str, ...] = OUTPUTS) -> Trace:
    """Run the plant FMU with references chosen at each communication point.

    At t_k the outputs are read, ``policy(k, outputs)`` returns the references
    (v_ref m/s, omega_ref rad/s) held over step k, they are set, and the torques
    are read, so that they (direct feedthrough) belong to those references. The
    last point t_N repeats the references of step N - 1.

    Parameters
    ----------
    fmu, parameters, h, ports, outputs
        As for :func:`simulate`.
    n_steps : int
        Number of communication steps N.
    policy : callable
        ``policy(k, outputs) -> (v_ref, omega_ref)``, SI; ``outputs`` maps x, y (m),
        theta (rad), v (m/s) and omega (rad/s) to their values at t_k
        (:data:`analysis.drive.Policy`).

    Returns
    -------
    Trace
    """
    return _run(fmu, parameters, h, ports, outputs,
                lambda driver, extras: driver.run_closed_loop(n_steps, policy, extras))


def _run(fmu, parameters: dict[str, float], h: float, ports: Ports | None, outputs: tuple[str, ...],
         drive: Callable[[Driver, list[str]], Record]) -> Trace:
    """``drive(driver, extras)`` on a :class:`Driver` of the FMU with the ports of ``ports``, once
    its variables are checked; the record as a :class:`Trace` of ``outputs``."""
    path = Path(fmu)
    ports = ports or Ports()
    if not h > 0:
        raise AnalysisError(f"the communication step h = {h!r} s must be > 0")
    roles = [r for r in INPUT_ROLES + OUTPUT_ROLES if r in INPUT_ROLES or r in outputs]
    spec = PlantSpec(robot=path.stem, fmu=path, parameters=dict(parameters),
                     ports={r: Port(r, ports.variable(r), ports.scale(r)) for r in roles})
    extras = [role for role in outputs if role not in OUTPUT_ROLES]  # the torques: no bus role
    with Driver(spec, h) as driver:
        names = driver.variables
        wanted = {role: ports.variable(role) for role in INPUT_ROLES + tuple(outputs)}
        missing = {role: var for role, var in wanted.items() if var not in names}
        roles = {role: var for role, var in missing.items() if role in INPUT_ROLES + OUTPUT_ROLES}
        if roles:
            raise AnalysisError(f"{str(path)!r} has no variable(s) {roles} (role: name); map them in the "
                                "scenario's [robots.ports] (or --ports) or analyse the Unicycle FMU")
        if missing:
            raise AnalysisError(f"{str(path)!r} has no output(s) {sorted(missing.values())}: the white-box checks "
                                "read the wheel torques tau_left and tau_right (N·m) of docs/plant.md's plant; "
                                "analyse this FMU without --white-box-report")
        unknown = sorted(set(parameters) - names)
        if unknown:
            raise AnalysisError(f"{str(path)!r} has no parameter(s) {unknown}")
        record = drive(driver, [ports.variable(role) for role in extras])
    data = {role: (record.extras[ports.variable(role)] * ports.scale(role) if role in extras
                   else getattr(record, role)) for role in outputs}
    return Trace(time=record.time, v_ref=record.v_ref, omega_ref=record.omega_ref, outputs=data)
