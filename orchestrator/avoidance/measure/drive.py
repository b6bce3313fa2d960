"""Driving any plant FMU through a robot's port mapping: the black-box experiments' one FMI boundary.

:class:`Driver` steps the FMU with :class:`orchestrator.fmu.FMUPlant`, the same
unit the co-simulation master steps, on a one-robot bus: the references go in
through the bus columns ``v_new``, ``omega_new`` (m/s, rad/s) and come out as the
bus row ``x y theta v omega`` (m, rad, m/s, rad/s), so the unit scales of the
ports, the estimate of omega from theta (``omega = false``) and the order of the
FMI calls are exactly those of ``lvca run``. Each :meth:`Driver.run` starts a
fresh instance at rest; the FMU is extracted once per driver. An FMU that may be
instantiated only once per process is run in a forked child for each run
(:mod:`.child`), so this process never instantiates it.

:meth:`Driver.run_closed_loop` chooses each step's references from the outputs at
t_k (the white-box checks' LVCA approach), and both runs can record ``extras``: FMU
variables that are no bus role (the Unicycle's wheel torques), read after the step's
references are set, so that an output fed straight through belongs to them. This is
also the analysis' one FMI driver (``analysis.drive`` is these names): ``lvca analyze``'s
black box and its white-box checks step through it.

:class:`Session` is one live instance advanced piece by piece, whose state can be
saved and restored (FMI ``get/setFMUState`` where the FMU offers it, else a replay
of the references from rest in a fresh instance): the braking experiments
(:mod:`.experiments`) branch many cuts off one approach this way.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ...errors import FMUError
from ...fmu import INPUT_ROLES, OUTPUT_ROLES, FMUCache, FMUPlant, PlantSpec, interfaces, once_per_process
from ...units import COLUMN, Bus

from .child import in_child
from .errors import AnalysisError

__all__ = ["Driver", "FMUFailure", "Policy", "Record", "ReplaySession", "Session"]

#: ``policy(k, outputs) -> (v_ref, omega_ref)`` (m/s, rad/s) held over step k, from the bus
#: outputs at t_k: ``outputs`` maps x, y (m), theta (rad), v (m/s), omega (rad/s) to their SI values
Policy = Callable[[int, dict[str, float]], tuple[float, float]]


class FMUFailure(AnalysisError):
    """The FMU failed while it was being driven (a refused step, non-finite outputs): exit status 1.

    An FMU that does not even start (instantiate, parameters, initialisation) raises a plain
    AnalysisError instead: that is bad input, exit status 2.
    """


@dataclass(frozen=True)
class Record:
    """One run on t_k = k·h, k = 0..N (every array has N + 1 entries).

    ``v_ref[k]``, ``omega_ref[k]`` (m/s, rad/s) are held over step k (the last
    entry repeats the last reference); ``x``, ``y`` (m), ``theta`` (rad), ``v``
    (m/s), ``omega`` (rad/s) are the bus row read at t_k, in SI. ``extras`` maps each
    FMU variable asked for (:meth:`Driver.run`) to its values at t_k, in the FMU's own
    unit, read once the references of step k are set.
    """

    time: np.ndarray
    v_ref: np.ndarray
    omega_ref: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    extras: dict[str, np.ndarray] = field(default_factory=dict)

    def output(self, loop: str) -> np.ndarray:
        """The controlled velocity of ``loop`` ("v" or "omega")."""
        return self.v if loop == "v" else self.omega

    def reference(self, loop: str) -> np.ndarray:
        return self.v_ref if loop == "v" else self.omega_ref


class Driver:
    """Runs the plant of ``spec`` from rest with given references, at step ``h`` (s).

    ``spec`` must have passed ``orchestrator.fmu.check_plant_fmu`` (the scenario loader
    checks it). Use as a context manager (the extracted FMU is removed on exit).
    """

    def __init__(self, spec: PlantSpec, h: float):
        if not (isinstance(h, float | int) and math.isfinite(h) and h > 0):
            raise AnalysisError(f"the communication step h = {h!r} s must be a finite number > 0")
        self.spec = spec
        self.h = float(h)
        self.runs = 0
        self._cache = FMUCache()
        try:
            self._unzip, self._md = self._cache.get(Path(spec.fmu))
        except Exception as exc:  # FMUError from a failed build, fmpy's own for a bad archive
            self._cache.close()
            raise AnalysisError(f"cannot load the FMU {str(spec.fmu)!r}: {exc}; export it again") from exc
        if self._md.coSimulation is None:
            self._cache.close()
            offered = " and ".join(interfaces(self._md)) or "no FMI interface"
            raise AnalysisError(f"{str(spec.fmu)!r} implements {offered}, not Co-Simulation, which the analysis "
                                "steps; export it as a Co-Simulation FMU")
        self.once = once_per_process(self._md)
        #: whether the FMU declares canGetAndSetFMUstate (a Session then saves and restores it)
        self.can_save = bool(getattr(self._md.coSimulation, "canGetAndSetFMUstate", False))

    def __enter__(self) -> "Driver":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._cache.close()

    @property
    def variables(self) -> set[str]:
        """The names of the FMU's variables."""
        return {v.name for v in self._md.modelVariables}

    def run(self, v_ref, omega_ref, extras: Sequence[str] = ()) -> Record:
        """Drive the FMU from rest with ``v_ref[k]``, ``omega_ref[k]`` (m/s, rad/s) held over step k.

        ``extras`` names FMU variables to record beside the bus row (:attr:`Record.extras`).

        Raises
        ------
        AnalysisError
            If the FMU does not start (instantiate, parameters, initialisation).
        FMUFailure
            If an FMI call fails or an output is not finite while it is driven, naming the
            robot, the FMU, the variable, the value and the time.
        """
        v_ref = np.asarray(v_ref, dtype=float)
        omega_ref = np.asarray(omega_ref, dtype=float)
        if omega_ref.shape != v_ref.shape or v_ref.size == 0:
            raise AnalysisError(f"v_ref and omega_ref must be equally long, got {v_ref.shape} and {omega_ref.shape}")
        return self._drive(v_ref.size, None, v_ref, omega_ref, tuple(extras))

    def run_closed_loop(self, n_steps: int, policy: Policy, extras: Sequence[str] = ()) -> Record:
        """Drive the FMU from rest for ``n_steps`` steps, the references of step k chosen by
        ``policy(k, outputs)`` from the outputs at t_k (:data:`Policy`); as :meth:`run` otherwise.

        For an FMU allowed once per process the policy runs in the forked child: state it keeps
        is not seen here, so read what it did from the record.
        """
        if not (isinstance(n_steps, int | np.integer) and n_steps >= 1):
            raise AnalysisError(f"n_steps = {n_steps!r} must be a whole number >= 1")
        return self._drive(int(n_steps), policy, None, None, tuple(extras))

    def session(self) -> "Session":
        """A live instance at rest at t_0 = 0 (:class:`Session`); close it (or use ``with``).

        For an FMU allowed once per process the session replays every piece from rest in a
        forked child (:meth:`run`), so this process never instantiates it.
        """
        if self.once:
            return ReplaySession(self)
        self.runs += 1
        return Session(self)

    def _drive(self, n: int, policy: Policy | None, v_ref, omega_ref, extras: tuple[str, ...]) -> Record:
        self.runs += 1
        if self.once:
            return in_child(self.spec.fmu, self._run, n, policy, v_ref, omega_ref, extras)
        return self._run(n, policy, v_ref, omega_ref, extras)

    def _start(self, bus: Bus) -> FMUPlant:
        """A fresh instance on row 0 of ``bus``, initialised at rest at t_0 = 0 (the caller stops it).

        Raises an AnalysisError when it does not start: the parameters or the FMU are at fault.
        """
        plant = FMUPlant(self.spec, 0, self._unzip, self._md)
        cwd = os.getcwd()
        try:
            plant.start(bus, self.h, 0.0)
        except FMUError as exc:
            plant.stop()
            raise AnalysisError(f"{exc}. What to do: the FMU does not start with these parameters "
                                f"{self.spec.parameters or '(its start values)'}; correct them (--param, or "
                                "the robot's [robots.parameters]) or check the FMU with lvca fmu validate") from exc
        finally:
            os.chdir(cwd)  # fmpy may leave the binary's folder as the cwd when loading fails
        return plant

    def _run(self, n: int, policy: Policy | None, v_ref, omega_ref, extras: tuple[str, ...]) -> Record:
        """One run from rest: ``policy`` chooses the references, else ``v_ref``, ``omega_ref`` give them."""
        bus = Bus([self.spec.robot])
        plant = self._start(bus)
        row = bus.data[0]
        cols = [COLUMN[r] for r in OUTPUT_ROLES]
        iv, iw = COLUMN["v_new"], COLUMN["omega_new"]
        out = np.empty((n + 1, len(cols)))
        refs = np.zeros((n + 1, 2)) if policy is not None else None  # rows not reached stay 0
        extra = np.empty((n + 1, len(extras))) if extras else None
        try:
            feed = _Feedthrough(plant, extras) if extras else None
            for k in range(n + 1):
                plant.read(k)
                out[k] = row[cols]
                if not np.isfinite(out[k]).all():
                    self._non_finite(plant, out[k], k)
                if k < n:
                    if policy is None:
                        row[iv] = v_ref[k]
                        row[iw] = omega_ref[k]
                    else:
                        v, w = policy(k, dict(zip(OUTPUT_ROLES, out[k].tolist())))
                        row[iv], row[iw] = refs[k] = float(v), float(w)
                if feed is not None:  # the bus holds the references of step k (of the last step at t_N)
                    extra[k] = feed.read(row[iv], row[iw], k * self.h)
                if k < n:
                    plant.step(k, k * self.h)  # t_k = k·h: an integer count, never a sum
        except FMUError as exc:
            v_run, w_run = (v_ref, omega_ref) if policy is None else (refs[:, 0], refs[:, 1])
            raise FMUFailure(f"{exc}. What to do: the FMU failed while `lvca analyze` drove it from rest "
                             f"with steps up to v_ref = {np.max(np.abs(v_run)):.4g} m/s and omega_ref = "
                             f"{np.max(np.abs(w_run)):.4g} rad/s; check the robot's parameters, or "
                             "lower --v-max / --omega-max if the plant cannot go that fast") from exc
        finally:
            plant.stop()
        if policy is None:
            v_all, w_all = np.concatenate((v_ref, v_ref[-1:])), np.concatenate((omega_ref, omega_ref[-1:]))
        else:
            refs[n] = refs[n - 1]
            v_all, w_all = refs[:, 0], refs[:, 1]
        named = {name: extra[:, i] for i, name in enumerate(extras)}
        return Record(np.arange(n + 1) * self.h, v_all, w_all, *(out[:, i] for i in range(len(cols))), extras=named)

    def _non_finite(self, plant: FMUPlant, values: np.ndarray, k: int) -> None:
        bad = [(role, plant.ports[role].variable if role in plant.ports else "(from theta)", float(value))
               for role, value in zip(OUTPUT_ROLES, values) if not math.isfinite(value)]
        names = ", ".join(f"{var} (role {role}) = {value!r}" for role, var, value in bad)
        raise FMUFailure(f"robot {self.spec.robot!r} (FMU {str(self.spec.fmu)!r}): output {names} at "
                         f"t = {k * self.h:.6g} s while driven from rest. What to do: check the FMU's "
                         "parameters and the port mapping; a run would stop at the same point")


class _Feedthrough:
    """Reads FMU variables that are no bus role, once the step's references are set.

    The references go in as :class:`~orchestrator.fmu.FMUPlant` will set them (the bus value
    divided by the port's scale), so setting them early changes nothing the step sees.
    """

    def __init__(self, plant: FMUPlant, names: tuple[str, ...]):
        vr = {v.name: v.valueReference for v in plant.md.modelVariables}
        self.fmu = plant._fmu
        self.fmi3 = plant.fmi3
        self.plant = plant
        self.names = names
        self.inputs = [vr[plant.ports[r].variable] for r in INPUT_ROLES]
        self.scales = [plant.ports[r].scale for r in INPUT_ROLES]
        self.outputs = [vr[name] for name in names]

    def read(self, v_new: float, omega_new: float, t: float) -> list[float]:
        """Set the references (m/s, rad/s) and return the variables, FMU units."""
        values = [float(v_new) / self.scales[0], float(omega_new) / self.scales[1]]
        try:
            if self.fmi3:
                self.fmu.setFloat64(self.inputs, values)
                return self.fmu.getFloat64(self.outputs)
            self.fmu.setReal(self.inputs, values)
            return self.fmu.getReal(self.outputs)
        except Exception as exc:  # fmpy raises FMICallException or a bare Exception
            log = "; ".join(self.plant.log) or "no log message"
            raise FMUFailure(f"robot {self.plant.name!r} (FMU {str(self.plant.spec.fmu)!r}): setting the references "
                             f"{values} (FMU units) and reading {list(self.names)} failed at t = {t:.6g} s ({exc}). "
                             f"FMU log: {log}. What to do: check the FMU with lvca fmu validate") from exc


@dataclass(frozen=True)
class _Saved:
    """A point of a :class:`Session` to come back to: step count, FMU state, bus row, omega estimate."""

    k: int
    state: object
    row: np.ndarray
    theta_prev: object


class Session:
    """One instance of the driver's FMU started at rest at t_0 = 0, advanced by :meth:`advance`.

    :meth:`save` marks the current point and :meth:`restore` returns to it, so several
    continuations can branch off one approach: with the FMU's own state (FMI
    ``getFMUState``/``setFMUState``) when ``canGetAndSetFMUstate`` is declared, else by
    starting a fresh instance and replaying the references from rest (exact, as every
    run is deterministic, but slower). Time stays the integer count k: t_k = k·h.
    """

    def __init__(self, driver: Driver):
        self.driver = driver
        self.h = driver.h
        self.can_save = driver.can_save
        self.replays = False  # advances in place; only a restore without FMU state replays
        self.k = 0
        self._v: list[float] = []
        self._w: list[float] = []
        self._states: list = []
        self._plant = None
        self._start()

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _start(self) -> None:
        self._bus = Bus([self.driver.spec.robot])
        self._plant = self.driver._start(self._bus)
        self._row = self._bus.data[0]
        self._cols = [COLUMN[r] for r in OUTPUT_ROLES]
        self.k = 0
        self._read()

    def _read(self) -> np.ndarray:
        try:
            self._plant.read(self.k)
        except FMUError as exc:
            raise FMUFailure(str(exc)) from exc
        values = self._row[self._cols].copy()
        if not np.isfinite(values).all():
            self.driver._non_finite(self._plant, values, self.k)
        return values

    @property
    def v(self) -> float:
        """The measured speed at the current point, m/s."""
        return float(self._row[COLUMN["v"]])

    @property
    def pose(self) -> tuple[float, float, float]:
        """The measured x, y (m) and theta (rad) at the current point."""
        row = self._row
        return float(row[COLUMN["x"]]), float(row[COLUMN["y"]]), float(row[COLUMN["theta"]])

    def advance(self, v_ref, omega_ref, record: bool = True) -> Record | None:
        """Hold ``v_ref[i]``, ``omega_ref[i]`` (m/s, rad/s) over steps k..k+n-1; the record of
        t_k..t_{k+n} (n + 1 rows, the first being the current point), or None unless ``record``."""
        v_list = np.asarray(v_ref, dtype=float).tolist()
        w_list = np.asarray(omega_ref, dtype=float).tolist()
        n = len(v_list)
        k0 = self.k
        row, plant, h = self._row, self._plant, self.h
        iv, iw = COLUMN["v_new"], COLUMN["omega_new"]
        first, last = self._cols[0], self._cols[-1] + 1
        contiguous = self._cols == list(range(first, last))
        out = np.empty((n + 1, len(self._cols))) if record else None
        if record:
            out[0] = row[self._cols]
        try:
            for i in range(n):
                row[iv] = v_list[i]
                row[iw] = w_list[i]
                plant.step(self.k, self.k * h)  # t_k = k·h: an integer count, never a sum
                self.k += 1
                plant.read(self.k)
                if record:
                    out[i + 1] = row[first:last] if contiguous else row[self._cols]
        except FMUError as exc:
            raise FMUFailure(f"{exc}. What to do: the FMU failed while `lvca analyze` braked it with "
                             f"v_ref up to {max(map(abs, v_list)):.4g} m/s and omega_ref up to "
                             f"{max(map(abs, w_list)):.4g} rad/s; check the robot's parameters") from exc
        # non-finite outputs, found after the loop (cheaper than a check per step), named at their step
        values = out if record else row[self._cols][None, :]
        bad = np.nonzero(~np.isfinite(values).all(axis=1))[0]
        if bad.size:
            self.driver._non_finite(self._plant, values[bad[0]], k0 + int(bad[0]) if record else self.k)
        self._v.extend(v_list)
        self._w.extend(w_list)
        if not record:
            return None
        refs = np.array(v_list + v_list[-1:]), np.array(w_list + w_list[-1:])
        return Record((k0 + np.arange(n + 1)) * self.h, refs[0], refs[1], *(out[:, i] for i in range(out.shape[1])))

    def save(self) -> _Saved:
        """The current point, for :meth:`restore` (free it with :meth:`close`)."""
        state = None
        if self.can_save:
            state = self._plant._fmu.getFMUState()
            self._states.append(state)
        return _Saved(self.k, state, self._row.copy(), getattr(self._plant, "_theta_prev", None))

    def restore(self, saved: _Saved) -> None:
        """Return to the point ``saved`` (a point of this session)."""
        if self.can_save:
            self._plant._fmu.setFMUState(saved.state)
        else:  # replay from rest: a deterministic FMU arrives at the same state
            v, w = self._v[:saved.k], self._w[:saved.k]
            self._plant.stop()
            self._start()
            self._v, self._w = [], []
            if v:
                self.advance(v, w, record=False)
        self.k = saved.k
        self._row[:] = saved.row
        if saved.theta_prev is not None or hasattr(self._plant, "_theta_prev"):
            self._plant._theta_prev = saved.theta_prev
        del self._v[saved.k:], self._w[saved.k:]

    def close(self) -> None:
        plant, self._plant = self._plant, None
        if plant is None:
            return
        if plant._fmu is not None:
            for state in self._states:
                try:
                    plant._fmu.freeFMUState(state)
                except Exception:
                    pass  # freed with the instance anyway
        self._states = []
        plant.stop()


class ReplaySession:
    """A :class:`Session` for an FMU allowed once per process: it keeps only the references,
    and each recorded :meth:`advance` runs them all from rest with :meth:`Driver.run` (a forked
    child per run); an unrecorded one only appends them. Exact, as every run is deterministic;
    slow, so only for such FMUs."""

    can_save = False
    replays = True

    def __init__(self, driver: Driver):
        self.driver = driver
        self.h = driver.h
        self.k = 0
        self._v: list[float] = []
        self._w: list[float] = []

    def __enter__(self) -> "ReplaySession":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def v(self) -> float:
        """The measured speed at the current point, m/s (a run from rest)."""
        if not self._v:
            return 0.0
        return float(self.driver.run(self._v, self._w).v[-1])

    def advance(self, v_ref, omega_ref, record: bool = True) -> Record | None:
        """As :meth:`Session.advance`."""
        k0 = self.k
        self._v.extend(np.asarray(v_ref, dtype=float).tolist())
        self._w.extend(np.asarray(omega_ref, dtype=float).tolist())
        self.k = len(self._v)
        if not record:
            return None
        rec = self.driver.run(self._v, self._w)
        part = slice(k0, self.k + 1)
        return Record(rec.time[part], rec.v_ref[part], rec.omega_ref[part], rec.x[part], rec.y[part],
                      rec.theta[part], rec.v[part], rec.omega[part])

    def save(self) -> _Saved:
        return _Saved(self.k, None, None, None)

    def restore(self, saved: _Saved) -> None:
        self.k = saved.k
        del self._v[saved.k:], self._w[saved.k:]

    def close(self) -> None:
        self._v, self._w = [], []
