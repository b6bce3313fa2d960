"""The master's communication step in one C call (the extension ``orchestrator._step``).

:class:`orchestrator.master.Master` is the readable reference of a step; this module runs the
same step in C when it can take the whole schedule: at start each unit is asked for its C
description (:func:`build`), and each communication step is then one C loop over

1. the plants' outputs (unless the advance before read them) and their finiteness test;
2. the zero-time blocks in schedule order: the operator sources when each robot's is a C
   human-operator model, a scripted or a recorded source (:class:`~orchestrator.units.SourcesBlock`),
   the LVCA block
   (paper and safe variant, static obstacles, the HoldState), the haptic block with its
   device layer (:class:`~orchestrator.haptics.layer.HandleLayer`), the transport delay
   (:class:`~orchestrator.units.DelayBlock`); any other zero-time unit (the sources of a
   live or adversarial operator, ORCA, NH-ORCA, a link, a user's own Unit) is called back in
   Python, ``unit.step(k, t)``, at its place in the schedule;
3. the row: a copy into the recorder's buffer, or ``recorder.row(data)`` for a recorder
   without the buffer protocol (or one whose class overrides ``row`` below its ``buffer``);
4. the plants' advance: the FMI functions of :class:`~orchestrator.fastcall.FMUFleet`, the
   same calls in the same order.

The rows are bit-identical to the Python master's (tests/test_chain.py compares them on
every shipped scenario). A run whose time-advancing units are not one FMUFleet (isolated
plants, plants stepped one by one), or with a zero-time unit that publishes outputs in
``read``, runs the Python master unchanged. Errors are raised as the Python master raises
them, with the same messages.

The recorder protocol: ``recorder.buffer()`` gives the block to fill next, a float64
C-contiguous array (B, n_robots, n_signals), the same one until ``recorder.commit(rows)``
says its first ``rows`` rows are complete; the C step commits a block when it is full, at the
end and on an error. A recorder with an int64 array ``filled`` gets the count of complete
rows of its block after each row (for a flush from another thread). FMU calls are made
without the GIL, as ctypes makes them, so the watchdog's thread runs during a hung call; the
plant in a call is ``FMUFleet.current`` (-1 between calls), and :attr:`Chain.calls` counts the
calls returned (:meth:`orchestrator.master.Master.fmu_state`).

``LVCA_STEP=python`` in the environment selects the Python master for every run (the
reference); the default, ``LVCA_STEP=c``, takes the C step wherever it can.
"""
from __future__ import annotations

import ctypes
import os
import sys
import time

import numpy as np

from .avoidance.lvca import LVCABlock
from .errors import FMUError
from .operators.recorded import RecordedSource
from .operators.scripted import ScriptedSource
from .units import COLUMN, SIGNALS, DelayBlock, HapticBlock, SourcesBlock, Unit

try:
    from . import _step
except ImportError:  # built at install (setup.py); without it the Python master runs
    _step = None

#: environment variable that picks the master's step: "c" (default) or "python"
STEP_ENV = "LVCA_STEP"
#: run()'s codes (csrc/step.c)
E_OK, E_READ, E_ADVANCE, E_NON_FINITE, E_SOURCES, E_REDO = range(6)
#: the C step's bus columns (csrc/step.c), which must be SIGNALS'
_C_COLUMNS = ("x", "y", "theta", "v", "omega", "v_ref", "omega_ref", "v_filter", "omega_filter", "force",
              "v_new", "omega_new")
assert tuple(name for name, _ in SIGNALS) == _C_COLUMNS


#: the steps C repeats, as their classes define them (a class patched later is called back)
_STEPS = {cls: cls.step for cls in (SourcesBlock, DelayBlock, HapticBlock, LVCABlock)}
_SCRIPTED_STEP, _RECORDED_STEP = ScriptedSource.step, RecordedSource.step


def _components(compiled: tuple) -> list[tuple]:
    """A scripted signal's compiled components (operators/scripted.py ``_compile``) as the C
    step's (kind, start, value, e0, e1)."""
    out = []
    for kind, start, value, extra in compiled:
        e0, e1 = extra if kind == 2 else (extra, 0.0)
        out.append((int(kind), float(start), float(value), float(e0), float(e1)))
    return out


def selected() -> bool:
    """Whether runs take the C step where they can (``LVCA_STEP``, the extension built)."""
    choice = os.environ.get(STEP_ENV, "c").strip().lower()
    if choice not in ("c", "python"):
        raise ValueError(f"{STEP_ENV} = {choice!r}: say 'c' (the C step, the default) or 'python' "
                         "(the Python master, the reference)")
    return choice == "c" and _step is not None


def _address(a: np.ndarray) -> int:
    return a.ctypes.data


def _doubles(value, n: int) -> np.ndarray:
    """``value`` (a float or an array) as (n,) contiguous float64, ValueError when it is not one."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), (n,)))


class Chain:
    """A started master's schedule as one C :class:`orchestrator._step.Chain`; see the module
    docstring. Made by :func:`build`; :meth:`run` steps it."""

    def __init__(self, master, fleet):
        self.master = master
        self.fleet = fleet
        bus = master.bus
        self.data = bus.data
        n, width = bus.data.shape
        self.n = n
        self.c = _step.Chain(bus.data, _address(bus.data), n, width)
        self._keep: list = []  # every array the C chain points into
        #: where the run is (for the master's error handling): the step, the unit, the rows recorded
        self.k = 0
        self.unit: Unit | None = None
        self.rows = 0
        self.in_c: list[bool] = []  # per block: whether C runs it (else it is called back)

    # -- building --------------------------------------------------------------
    def _keep_array(self, a: np.ndarray) -> int:
        self._keep.append(a)
        return _address(a)

    def add(self, unit: Unit) -> None:
        """Append the zero-time ``unit``: in C when it is one of the blocks C has, else called back."""
        try:
            taken = self._add_c(unit)
        except (TypeError, ValueError, AttributeError):
            taken = False  # an input of a kind C does not take: the block words it itself in Python
        if not taken:
            self.c.add_python(unit.step)
        self.in_c.append(taken)

    def _add_c(self, unit: Unit) -> bool:
        data = self.data
        kind = type(unit)
        # only the blocks whose step is the one C repeats (a spy or a patch is called back)
        if kind.step is not _STEPS.get(kind) or "step" in vars(unit):
            return False
        if kind is SourcesBlock:
            return self._add_sources(unit)
        if kind is DelayBlock:
            if unit._data is not data:
                return False
            ring = unit._ring
            if not (ring.dtype == np.float64 and ring.flags.c_contiguous and ring.shape == (unit.m + 1, self.n, 2)):
                return False
            self.c.add_delay(unit.m, self._keep_array(ring))
            return True
        if kind is HapticBlock:
            return self._add_haptic(unit)
        return self._add_lvca(unit)

    def _add_sources(self, unit: SourcesBlock) -> bool:
        """The C human-operator fleet, the scripted and the recorded sources; any other: called back."""
        if unit.bus.data is not self.data or unit._early:
            return False
        others = []
        for row, step in unit._others:
            source, func = getattr(step, "__self__", None), getattr(step, "__func__", None)
            if type(source) is ScriptedSource and func is _SCRIPTED_STEP:
                others.append((0, row, source._v[0], _components(source._v[1]), source._w[0],
                               _components(source._w[1]), float(source.v_max)))
            elif type(source) is RecordedSource and func is _RECORDED_STEP:
                columns = [self._keep_array(np.array(getattr(source, name), dtype=float))
                           for name in ("times", "v_ref", "omega_ref")]
                others.append((1, row, *columns, len(source.times), bool(source._linear)))
            else:
                return False
        fleet = unit._fleet
        self.c.add_sources(unit.k_start, None if fleet is None else fleet.step, list(unit._fleet_rows), others)
        return True

    def _add_haptic(self, unit: HapticBlock) -> bool:
        if unit._data is not self.data:
            return False
        layer = unit.layer
        if layer is None:
            self.c.add_haptic(unit.k_v, False, 0.0, *([0] * 12))
            return True
        from .haptics.layer import HandleLayer

        if type(layer) is not HandleLayer or layer._master.data is not self.data:
            return False
        n = self.n
        for a in (layer.energy, layer.dissipated, layer._last):
            if not (a.dtype == np.float64 and a.flags.c_contiguous and a.shape == (n,)):
                return False
        mine = np.zeros(n, dtype=np.uint8)
        mine[layer._rows] = 1
        arrays = [_doubles(layer.f_max, n), _doubles(layer.gain, n), np.asarray(layer.tdpa, dtype=np.uint8),
                  np.asarray(layer.acts, dtype=np.uint8), mine]
        addresses = [self._keep_array(np.ascontiguousarray(a)) for a in arrays]
        state = [self._keep_array(a) for a in (layer.energy, layer.dissipated, layer._last)]
        self.c.add_haptic(unit.k_v, True, layer._h, *addresses, *state, *layer._cols)
        return True

    def _add_lvca(self, unit) -> bool:
        if unit._data is not self.data:
            return False
        n = self.n
        if not unit.enabled:
            self.c.add_lvca(False, False, 1.0, 1.0, *([0] * 13))
            return True
        if unit.variant == "safe":
            (_, _, _, _, radius, v_max, tau, h, fp, braking, state, ob) = unit._inputs
            safe = [_doubles(fp, n), *(_doubles(getattr(braking, f), n) for f in ("lag", "decel", "delay", "creep"))]
            anchor, anchored = state.anchor, state.anchored
            if not (anchor.dtype == np.float64 and anchor.flags.c_contiguous and anchor.shape == (n, 2)
                    and anchored.dtype == np.bool_ and anchored.flags.c_contiguous and anchored.shape == (n,)):
                return False
            hold = [self._keep_array(anchor), self._keep_array(anchored)]
        else:
            radius, v_max, tau, ob, h = unit.radius, unit.v_max, unit.tau, unit.obstacles, 1.0
            safe, hold = [], [0, 0]
        if not isinstance(tau, (int, float)) or isinstance(tau, bool):
            return False
        if ob is not None and len(ob):
            circles = np.ascontiguousarray(ob.circles, dtype=float)
            segments = np.ascontiguousarray(ob.segments, dtype=float)
            if circles.ndim != 2 or circles.shape[1] != 3 or segments.ndim != 2 or segments.shape[1] != 4:
                return False
            obstacles = [self._keep_array(circles) if len(circles) else 0, len(circles),
                         self._keep_array(segments) if len(segments) else 0, len(segments)]
        else:
            obstacles = [0, 0, 0, 0]
        per_robot = [self._keep_array(_doubles(radius, n)), self._keep_array(_doubles(v_max, n))]
        safe = [self._keep_array(a) for a in safe] if safe else [0] * 5
        self.c.add_lvca(True, unit.variant == "safe", float(tau), float(h), *per_robot, *obstacles, *safe, *hold)
        return True

    def add_plants(self, fleet) -> None:
        """The plants of ``fleet`` (a started :class:`~orchestrator.fastcall.FMUFleet`)."""
        scaled = []
        for i, p in enumerate(fleet.plants):
            if p._direct:
                continue
            if p._theta_prev is not None:
                raise ValueError("a plant stepped before the chain started")
            scaled.append((i, p.row, tuple(p._out_cols), tuple(float(s) for s in p._out_scale),
                           tuple(float(s) for s in p._in_scale), "omega" in p.ports,
                           ctypes.addressof(p._out_buf), ctypes.addressof(p._in_buf)))
        self.c.add_plants(ctypes.addressof(fleet._records), len(fleet.plants), ctypes.addressof(fleet._current),
                          scaled)

    # -- running ---------------------------------------------------------------
    @property
    def calls(self) -> int:
        """FMU calls returned so far (grows while the plants are stepped)."""
        return self.c.calls

    def run(self, n_steps: int, recorder, progress, every: int, period: float) -> None:
        """Steps 0 ... n_steps into ``recorder``; raises as the Python master's loop does, with
        :attr:`k`, :attr:`unit` and :attr:`rows` saying where."""
        master = self.master
        t0, h = master.t0, master.h
        n_rows = n_steps + 1
        buffered = _buffered(recorder)
        row = None if buffered else recorder.row
        buf, filled = None, 0
        # a recorder's count of the rows complete in its block (Recorder.filled), kept after each row
        count = getattr(recorder, "filled", None) if buffered else None
        count = count if (isinstance(count, np.ndarray) and count.dtype == np.int64 and count.size
                          and count.flags.writeable) else None
        next_report = time.perf_counter() + period
        k = 0
        try:
            while k < n_rows:
                if buffered and buf is None:
                    buf, filled = self._buffer(recorder), 0
                # a segment ends at a progress point (k % every == 0), the run's end, or a full block
                last = min(-(-k // every) * every, n_steps)
                end = last + 1
                if buffered:
                    end = min(end, k + len(buf) - filled)
                address = _address(buf) + filled * buf[0].nbytes if buffered else 0
                self.k, self.unit = k, None
                try:
                    code = self.c.run(k, end, n_steps, t0, h, address, row,
                                      0 if count is None else _address(count), filled)
                except BaseException:
                    self._where(k)
                    raise
                finally:
                    filled += self.c.rows
                    self.rows = k + self.c.rows
                if code != E_OK:
                    self._where(k)
                    self._raise(code)
                self.unit = None  # the recorder and the progress line are the master's own work
                k = end
                if buffered and filled == len(buf):
                    buf = None
                    recorder.commit(filled)
                if progress is not None and ((k - 1) % every == 0 or k - 1 == n_steps
                                             or time.perf_counter() >= next_report):
                    progress(k - 1, n_steps)
                    next_report = time.perf_counter() + period
        finally:
            if buffered and buf is not None and filled:
                recorder.commit(filled)

    def _buffer(self, recorder) -> np.ndarray:
        buf = recorder.buffer()
        if not (isinstance(buf, np.ndarray) and buf.dtype == np.float64 and buf.flags.c_contiguous
                and buf.flags.writeable and buf.ndim == 3 and buf.shape[1:] == self.data.shape and len(buf)):
            raise TypeError(f"{type(recorder).__name__}.buffer() must give a writable C-contiguous float64 "
                            f"array (B >= 1, {self.data.shape[0]}, {self.data.shape[1]}); got "
                            f"{getattr(buf, 'dtype', type(buf).__name__)} {getattr(buf, 'shape', '')}")
        return buf

    def _where(self, k0: int) -> None:
        """:attr:`k` and :attr:`unit` after run() stopped at its step k."""
        c = self.c
        self.k = c.k
        op = c.op
        if op >= 0:
            self.unit = self.master.blocks[op]
        elif op == -2:
            self.unit = self.fleet
        else:
            self.unit = None

    def _raise(self, code: int) -> None:
        c, k = self.c, self.c.k
        t = self.master.t0 + k * self.master.h
        if code == E_READ:
            self.unit = self.fleet
            self.fleet.plants[c.index]._fail("get outputs", c.status, k)
        if code == E_ADVANCE:
            self.unit = self.fleet
            p = self.fleet.plants[c.index]
            from .fastcall import TERMINATE_REQUESTED

            if c.status == TERMINATE_REQUESTED:
                raise FMUError(p._message("asked to terminate the simulation", t))
            p._fail(("set inputs", "doStep", "get outputs")[c.phase], c.status, k + (c.phase == 2))
        if code == E_NON_FINITE:
            self.unit = None
            raise FMUError(self.master._non_finite_message(k, t))
        block = self.master.blocks[c.op]
        if code == E_SOURCES:
            block._fail(c.index, c.bad_v, c.bad_w, k, t)
        if code == E_REDO:  # C refused the block's inputs: the block itself words why
            block.step(k, t)
            raise RuntimeError(f"the C step refused the inputs of block {block.name!r} at step {k} that its Python "
                               "step took: please report this as a bug (LVCA_STEP=python runs the Python master)")
        raise RuntimeError(f"orchestrator._step: unknown error code {code}")


def _defines(cls: type, name: str) -> type | None:
    return next((c for c in cls.__mro__ if name in vars(c)), None)


def _buffered(recorder) -> bool:
    """Whether ``recorder`` takes the buffer protocol: it has ``buffer`` and ``commit``, from a
    class no less derived than its ``row`` (a subclass that only overrides ``row`` gets its rows
    through ``row``)."""
    cls = type(recorder)
    row, buffer, commit = _defines(cls, "row"), _defines(cls, "buffer"), _defines(cls, "commit")
    if buffer is None or commit is None or not callable(recorder.buffer):
        return False
    return row is None or (issubclass(buffer, row) and issubclass(commit, row))


def build(master) -> Chain | None:
    """The C step of ``master``'s schedule (its units started), or None when it cannot take it:
    then the master runs its Python loop."""
    if not selected():
        return None
    plants = master.plants
    # fastcall (and fmpy) only where a run has plants: without it no FMUFleet exists
    fastcall = sys.modules.get(f"{__package__}.fastcall")
    if len(plants) > 1 or (plants and (fastcall is None or type(plants[0]) is not fastcall.FMUFleet)):
        return None
    if any(type(u).read is not Unit.read for u in master.blocks):
        return None
    if master.bus.data.dtype != np.float64 or not master.bus.data.flags.c_contiguous:
        return None
    fleet = plants[0] if plants else None
    chain = Chain(master, fleet)
    for unit in master.blocks:
        chain.add(unit)
    if fleet is not None:
        try:
            chain.add_plants(fleet)
        except (TypeError, ValueError, AttributeError):
            return None
    return chain


__all__ = ["Chain", "STEP_ENV", "build", "selected"]
