"""The signal bus and the unit interface shared by FMUs and zero-time blocks.

Every unit of a co-simulation, whether it advances time (a plant FMU) or acts in
zero time (the operator sources, the LVCA filter, the haptic law, a transport
delay), implements :class:`Unit`. The master calls, at every communication point
``t_k = t0 + k*h``:

1. ``read(k)`` on every unit: time-advancing units publish their outputs into the
   bus, which then is the frozen snapshot of step k (zero-time units do nothing);
2. ``step(k, t)`` on every unit, in the documented schedule order: zero-time
   units compute their outputs from the bus; time-advancing units take their
   inputs from the bus and advance from t_k to t_{k+1}.

The bus holds one row per robot and one column per signal, so that a plant FMU
reads and writes its robot's row in place through a pointer, with no copies.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections import Counter

import math

import numpy as np

import lvca

from .errors import SourceError
from .operators import HumanOperator, WorldView, human_fleet, load_compiled

_compiled = load_compiled()  # the extension orchestrator._operators, or None

#: Columns of the bus, in storage order, with their units. The plant outputs
#: come first and contiguously (x ... omega) so an FMU writes them with one
#: getReal; the plant inputs (v_new, omega_new) are contiguous for one setReal.
SIGNALS: tuple[tuple[str, str], ...] = (
    ("x", "m"),
    ("y", "m"),
    ("theta", "rad"),
    ("v", "m/s"),
    ("omega", "rad/s"),
    ("v_ref", "m/s"),
    ("omega_ref", "rad/s"),
    ("v_filter", "m/s"),
    ("omega_filter", "rad/s"),
    ("force", "N"),
    ("v_new", "m/s"),
    ("omega_new", "rad/s"),
)
COLUMN = {name: i for i, (name, _) in enumerate(SIGNALS)}
PLANT_OUTPUTS = ("x", "y", "theta", "v", "omega")
_V_REF, _OMEGA_REF, _V_FILTER, _OMEGA_FILTER, _V_NEW = (COLUMN[s] for s in (
    "v_ref", "omega_ref", "v_filter", "omega_filter", "v_new"))
PLANT_INPUTS = ("v_new", "omega_new")


class Bus:
    """Signals of all robots at one communication point.

    ``data`` has shape (n_robots, len(SIGNALS) + len(extra)), float64, C order, and is never
    reallocated: units may keep pointers into it. Column views such as
    ``bus["v_ref"]`` are writable views. ``extra`` names columns after those of SIGNALS that
    only some runs have (the haptic layer's, orchestrator.haptics.layer.COLUMNS).
    """

    def __init__(self, robot_names: list[str], extra: tuple[str, ...] = ()):
        self.robot_names = list(robot_names)
        self.extra = tuple(extra)
        self.columns = {**COLUMN, **{name: len(SIGNALS) + i for i, name in enumerate(self.extra)}}
        self.data = np.zeros((len(robot_names), len(SIGNALS) + len(self.extra)), dtype=np.float64)

    def __len__(self) -> int:
        return len(self.robot_names)

    def __getitem__(self, signal: str) -> np.ndarray:
        return self.data[:, self.columns[signal]]

    def address(self, robot: int, signal: str) -> int:
        """Memory address of ``data[robot, signal]``, for ctypes pointers."""
        return self.data.ctypes.data + (robot * self.data.shape[1] + COLUMN[signal]) * 8


if _compiled is not None:  # one C loop each (orchestrator._operators): numpy costs ~1 us per call
    copy_columns = _compiled.copy
    columns_finite = _compiled.finite
else:
    def copy_columns(data: np.ndarray, source: int, target: int, width: int) -> None:
        """``data[:, target:target + width] = data[:, source:source + width]``."""
        data[:, target : target + width] = data[:, source : source + width]

    def columns_finite(data: np.ndarray, first: int, width: int) -> bool:
        """Whether ``data[:, first:first + width]`` is all finite."""
        return bool(np.isfinite(data[:, first : first + width]).all())


class Unit(ABC):
    """One unit of the co-simulation; see the module docstring for the call order."""

    #: Name used in messages ("robot1", "lvca").
    name: str = "unit"
    #: True for units that advance time (FMUs); they are stepped after the blocks.
    advances_time: bool = False

    def start(self, bus: Bus, h: float, t0: float) -> None:
        """Prepare for a run with communication step ``h`` (s) from ``t0`` (s)."""

    def read(self, k: int) -> None:
        """Publish outputs valid at t_k into the bus (time-advancing units only)."""

    @abstractmethod
    def step(self, k: int, t: float) -> None:
        """Compute at t = t0 + k*h (s): zero-time blocks set outputs, FMUs advance."""

    def stop(self) -> None:
        """Release resources. Called once, also after a failure."""


class SourcesBlock(Unit):
    """Operator sources of every robot: writes v_ref and omega_ref.

    Each robot's source is called with its robot's snapshot and the haptic force
    of the previous communication point. A source with a ``see(world, row)`` method
    (:class:`~orchestrator.operators.WorldSource`) is first given, at ``start`` and
    before its ``reset``, a read-only :class:`~orchestrator.operators.WorldView` of the
    bus the block runs on (every robot's x, y, theta, v, omega at the current step), the
    robots' ``footprint_radii`` (m; 0 when not given) and the ``obstacles``
    (``lvca.Obstacles``; none when not given); the other sources never see it, and are
    called as they always were. Before ``t_start`` (s) the commands of the
    ``delayed`` sources (all by default) are zero and those sources are not called (the
    paper starts after 3 s); the others (a person driving live) act from the first step.

    The human-operator models are stepped together by one C call
    (:func:`orchestrator.operators.human_fleet`, bit-identical to
    :class:`~orchestrator.operators.HumanOperator`), and write their state back
    into their objects at ``stop``; the other sources, and every source with
    ``compiled=False`` or without the extension, are called one by one.
    """

    name = "operators"

    def __init__(self, sources: list, t_start: float = 0.0, compiled: bool = True,
                 delayed: list[bool] | None = None, footprint_radii: list[float] | None = None,
                 obstacles: lvca.Obstacles | None = None):
        self.sources = list(sources)
        self.footprint_radii = [0.0] * len(self.sources) if footprint_radii is None else list(footprint_radii)
        if len(self.footprint_radii) != len(self.sources):
            raise ValueError(f"{len(self.footprint_radii)} footprint radii for {len(self.sources)} sources")
        self.obstacles = lvca.Obstacles() if obstacles is None else obstacles
        self.t_start = float(t_start)
        self.compiled = bool(compiled)
        self.delayed = [True] * len(self.sources) if delayed is None else [bool(d) for d in delayed]
        if len(self.delayed) != len(self.sources):
            raise ValueError(f"{len(self.delayed)} delayed flags for {len(self.sources)} sources")
        self._fleet = None

    def start(self, bus: Bus, h: float, t0: float) -> None:
        self.bus = bus
        # the first k whose time reaches t_start, so the gate is an integer test
        self.k_start = max(0, int(np.ceil((self.t_start - t0) / h - 1e-9)))
        self.world = None
        for i, source in enumerate(self.sources):
            see = getattr(source, "see", None)
            if see is None:
                continue
            if self.world is None:  # one view for all, on the bus these sources run on
                self.world = WorldView(bus.robot_names, self.footprint_radii, self.obstacles,
                                       bus.data[:, COLUMN["x"] : COLUMN["omega"] + 1])
            see(self.world, i)
        for source in self.sources:
            source.reset(h)
        c = COLUMN
        self._commands = bus.data[:, c["v_ref"] : c["omega_ref"] + 1]
        # a model that drives two robots is called twice per step: only Python does that
        uses = Counter(map(id, self.sources))
        # an undelayed source is called before t_start, alone: the fleet steps all its models at once
        humans = [i for i, s in enumerate(self.sources)
                  if type(s) is HumanOperator and uses[id(s)] == 1 and self.delayed[i] and s.steps_in_c]
        self._fleet = None
        if self.compiled and humans:
            self._fleet = human_fleet([self.sources[i] for i in humans], humans, bus.data,
                                      (c["x"], c["y"], c["theta"], c["force"], c["v_ref"], c["omega_ref"]))
        self._fleet_rows = humans if self._fleet is not None else []
        fleet_rows = set(self._fleet_rows)
        self._others = [(i, s.step) for i, s in enumerate(self.sources) if i not in fleet_rows]
        self._early = [(i, step) for i, step in self._others if not self.delayed[i]]

    def step(self, k: int, t: float) -> None:
        if k < self.k_start:
            self._commands.fill(0.0)
            if self._early:
                self._call(self._early, k, t, len(self.sources))
            return
        last = len(self.sources)  # the first robot whose commands are not finite, if any
        if self._fleet is not None:
            bad = self._fleet.step(k)
            if bad >= 0:
                last = self._fleet_rows[bad]
            elif not self._others:
                return
        if self._others:
            self._call(self._others, k, t, last)
        if last < len(self.sources):
            d = self.bus.data
            self._fail(last, float(d[last, COLUMN["v_ref"]]), float(d[last, COLUMN["omega_ref"]]), k, t)

    def _call(self, calls: list, k: int, t: float, last: int) -> None:
        """Call the sources ``calls`` ((row, step) pairs) up to row ``last`` and write their commands."""
        d = self.bus.data
        cv, cw, cf = COLUMN["v_ref"], COLUMN["omega_ref"], COLUMN["force"]
        rows = d.tolist()  # one conversion for all robots beats per-element reads
        for i, step in calls:
            if i > last:
                break
            row = rows[i]
            v_ref, omega_ref = step(k, t, row[0], row[1], row[2], row[3], row[4], row[cf])
            if not (math.isfinite(v_ref) and math.isfinite(omega_ref)):
                self._fail(i, v_ref, omega_ref, k, t)
            d[i, cv] = v_ref
            d[i, cw] = omega_ref

    def _fail(self, i: int, v_ref: float, omega_ref: float, k: int, t: float) -> None:
        raise SourceError(
            f"operator source of robot {self.bus.robot_names[i]!r} returned "
            f"v_ref={v_ref!r}, omega_ref={omega_ref!r} at t={t:.6g} s (step {k}); "
            "a source must return finite commands: check its parameters or input file"
        )

    def stop(self) -> None:
        if self._fleet is not None:
            self._fleet.sync()  # the HumanOperator objects hold the state the run left


class HapticBlock(Unit):
    """Haptic force of paper eq. 14, f = -k_v (v_ref - v_filter), in N; k_v in N*s/m.

    The operations of :func:`lvca.haptic_force`, so the same numbers (-0.0 for a
    command the filter did not cut), written into the bus by one C call
    (``orchestrator._operators.haptic``) where the extension is built. With a ``layer``
    (:class:`orchestrator.haptics.layer.HandleLayer`, where the force loop is local to the
    operator station) the force is then what the devices render of it (docs/haptics.md).
    """

    name = "haptic"

    def __init__(self, k_v: float, layer=None):
        self.k_v = float(k_v)
        self.layer = layer

    def start(self, bus: Bus, h: float, t0: float) -> None:
        if not math.isfinite(self.k_v):
            raise lvca.InputError(f"k_v = {self.k_v!r} N*s/m: the haptic gain must be finite")
        self._data = bus.data
        self._columns = (COLUMN["v_ref"], COLUMN["v_filter"], COLUMN["force"])
        self._v_ref, self._v_filter, self._force = bus["v_ref"], bus["v_filter"], bus["force"]
        self._haptic = None if _compiled is None else _compiled.haptic
        if self.layer is not None:
            self.layer.start(h)

    def step(self, k: int, t: float) -> None:
        if self._haptic is not None:
            self._haptic(self._data, *self._columns, self.k_v)
        else:
            self._force[:] = lvca.haptic_force(self._v_ref, self._v_filter, self.k_v)
        if self.layer is not None:
            self.layer.render(self._force, self._v_ref)


class DelayBlock(Unit):
    """Transport delay on each operator-to-robot channel.

    Delays (v_filter, omega_filter) by ``delay`` seconds, which must be a whole
    number of communication steps, and writes what the plant receives:
    (v_new, omega_new). With no delay it is a pass-through; before the first
    delayed sample arrives the plant receives 0.
    """

    name = "delay"

    def __init__(self, delay: float = 0.0):
        self.delay = float(delay)

    def start(self, bus: Bus, h: float, t0: float) -> None:
        m = round(self.delay / h)
        if self.delay < 0 or abs(m * h - self.delay) > 1e-9 * max(1.0, self.delay):
            raise ValueError(
                f"transport delay {self.delay!r} s is not a whole number of steps of h = {h!r} s; "
                "choose a delay that is a multiple of h"
            )
        self.m = m
        self.bus = bus
        self._ring = np.zeros((m + 1, len(bus), 2))
        self._src = [COLUMN["v_filter"], COLUMN["omega_filter"]]
        self._dst = slice(COLUMN["v_new"], COLUMN["omega_new"] + 1)
        self._data = bus.data

    def step(self, k: int, t: float) -> None:
        d = self.bus.data
        if self.m == 0:  # (v_filter, omega_filter) and (v_new, omega_new) are adjacent
            copy_columns(self._data, _V_FILTER, _V_NEW, 2)
            return
        self._ring[k % (self.m + 1)] = d[:, self._src]
        if k >= self.m:
            d[:, self._dst] = self._ring[(k - self.m) % (self.m + 1)]
        else:
            d[:, self._dst] = 0.0


class ViewBlock(Unit):
    """Runs a zero-time ``unit`` on another bus, ``view``: what one site of a link sees.

    Before each step the ``inputs`` columns are copied from the master's bus into the view,
    after it the ``outputs`` columns back (column names of :data:`SIGNALS`). The unit itself
    is unchanged: it keeps pointers into the view as it would into the bus (docs/delays.md).
    """

    def __init__(self, unit: Unit, view: Bus, inputs: tuple[str, ...] = (), outputs: tuple[str, ...] = ()):
        self.unit, self.view = unit, view
        self.name = unit.name
        self._inputs = [COLUMN[c] for c in inputs]
        self._outputs = [COLUMN[c] for c in outputs]

    def start(self, bus: Bus, h: float, t0: float) -> None:
        self._data, self._view = bus.data, self.view.data
        self.unit.start(self.view, h, t0)

    def step(self, k: int, t: float) -> None:
        if self._inputs:
            self._view[:, self._inputs] = self._data[:, self._inputs]
        self.unit.step(k, t)
        self._data[:, self._outputs] = self._view[:, self._outputs]

    def stop(self) -> None:
        self.unit.stop()
