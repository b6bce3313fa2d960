"""Scripted signals: sums of constants, steps, ramps and sines in time (docs/operators.md
source 2)."""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Sequence

from orchestrator.errors import Problem

from .base import _check_step, _is_real, _unknown_keys


@dataclass(frozen=True)
class Constant:
    """A constant offset ``value`` (m/s or rad/s) for all t."""

    value: float


@dataclass(frozen=True)
class Step:
    """0 before time ``t`` (s), ``value`` (m/s or rad/s) from ``t`` on."""

    t: float
    value: float


@dataclass(frozen=True)
class Ramp:
    """0 until ``t_start`` (s), linear to ``value`` at ``t_end`` (s), then held."""

    t_start: float
    t_end: float
    value: float

    def __post_init__(self):
        if not self.t_end > self.t_start:
            raise ValueError(f"ramp t_end ({self.t_end!r}) must be after t_start ({self.t_start!r})")


@dataclass(frozen=True)
class Sine:
    """``amplitude*sin(2*pi*frequency*(t - t_start) + phase)`` from ``t_start`` on, 0 before.

    ``amplitude`` in m/s or rad/s, ``frequency`` in Hz, ``phase`` in rad,
    ``t_start`` in s.
    """

    amplitude: float
    frequency: float
    phase: float = 0.0
    t_start: float = 0.0


Component = Constant | Step | Ramp | Sine


def _compile(components: Sequence[Component]) -> tuple[float, tuple[tuple, ...]]:
    """Fold constants into one offset and turn the rest into plain tuples."""
    offset = 0.0
    compiled = []
    for c in components:
        if isinstance(c, Constant):
            offset += float(c.value)
        elif isinstance(c, Step):
            compiled.append((0, float(c.t), float(c.value), 0.0))
        elif isinstance(c, Ramp):
            compiled.append((1, float(c.t_start), float(c.value), 1.0 / (float(c.t_end) - float(c.t_start))))
        elif isinstance(c, Sine):
            compiled.append((2, float(c.t_start), float(c.amplitude), (math.tau * float(c.frequency), float(c.phase))))
        else:
            raise TypeError(f"not a scripted component: {c!r}")
    return offset, tuple(compiled)


def _evaluate(offset: float, compiled: tuple[tuple, ...], t: float, tol: float) -> float:
    total = offset
    for kind, start, value, extra in compiled:
        if t < start - tol:
            continue
        if kind == 0:
            total += value
        elif kind == 1:
            total += value * min(1.0, max(0.0, (t - start) * extra))
        else:
            total += value * math.sin(extra[0] * (t - start) + extra[1])
    return total


class ScriptedSource:
    """Commands as sums of constants, steps, ramps and sines in time (source 2).

    Parameters
    ----------
    v_ref : sequence of Component
        Components of the linear velocity command (m/s); the sum is clamped
        to ``±v_max``.
    omega_ref : sequence of Component
        Components of the angular velocity command (rad/s), not clamped.
    v_max : float
        Largest admissible |v_ref| (m/s) of the robot.
    """

    __slots__ = ("v_components", "omega_components", "v_max", "_v", "_w")

    def __init__(self, v_ref: Sequence[Component] = (), omega_ref: Sequence[Component] = (),
                 *, v_max: float = math.inf):
        if not v_max >= 0.0:
            raise ValueError(f"v_max must be >= 0 (m/s), got {v_max!r}")
        self.v_components = tuple(v_ref)
        self.omega_components = tuple(omega_ref)
        self.v_max = float(v_max)
        self._v = _compile(self.v_components)
        self._w = _compile(self.omega_components)

    def reset(self, h: float) -> None:
        """Nothing to reset: the output is a function of ``t`` only."""
        _check_step(h)

    def step(self, k: int, t: float, x: float, y: float, theta: float,
             v: float, omega: float, force: float) -> tuple[float, float]:
        """Return ``(v_ref, omega_ref)`` (m/s, rad/s) at time ``t`` (s)."""
        tol = 1e-9 * max(1.0, abs(t))
        v_ref = _evaluate(self._v[0], self._v[1], t, tol)
        v_max = self.v_max
        if v_ref > v_max:
            v_ref = v_max
        elif v_ref < -v_max:
            v_ref = -v_max
        return v_ref, _evaluate(self._w[0], self._w[1], t, tol)


_SCRIPTED_PARAMETERS = {
    "v_ref": (0.0, "m/s", "a number, a component table, or a list of component tables (type = \"constant\", \"step\", "
                          "\"ramp\" or \"sine\"), summed; the sum is clamped to ±v_max"),
    "omega_ref": (0.0, "rad/s", "a number, a component table, or a list of components, summed (not clamped)"),
}


#: Keys of the scripted components, per component ``type``; same layout as
#: :data:`PARAMETERS`. The unit of a value is that of its signal (m/s or rad/s).
COMPONENT_PARAMETERS: dict[str, dict[str, tuple[object, str, str]]] = {
    "constant": {"value": (None, "m/s or rad/s", "offset for all t; required")},
    "step": {"t": (None, "s", "time of the step; required"),
             "value": (None, "m/s or rad/s", "height of the step; required")},
    "ramp": {"t_start": (None, "s", "start of the ramp (0 before); required"),
             "t_end": (None, "s", "end of the ramp (> t_start; value held after); required"),
             "value": (None, "m/s or rad/s", "value reached at t_end; required")},
    "sine": {"amplitude": (None, "m/s or rad/s", "amplitude; required"),
             "frequency": (None, "Hz", "frequency; required, >= 0"),
             "phase": (0.0, "rad", "phase at t_start"),
             "t_start": (0.0, "s", "start time (0 before)")},
}


def _parse_components(value: object, file: str, key: str, signal_unit: str
                      ) -> tuple[list[Component], list[Problem]]:
    """Parse a scripted signal: a number or a list of component tables."""
    if _is_real(value):
        return [Constant(float(value))], []
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, list):
        return [], [Problem(file, key, value, f"must be a number ({signal_unit}) or a list of components "
                                              '{type = "constant" | "step" | "ramp" | "sine", ...}')]
    components: list[Component] = []
    problems: list[Problem] = []
    for i, spec in enumerate(value):
        ckey = f"{key}[{i}]"
        if not isinstance(spec, dict):
            problems.append(Problem(file, ckey, spec, 'must be a table {type = "step", ...}'))
            continue
        kind = spec.get("type")
        if not isinstance(kind, str) or kind not in COMPONENT_PARAMETERS:  # a table does not hash
            close = difflib.get_close_matches(str(kind), list(COMPONENT_PARAMETERS), n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            problems.append(Problem(file, f"{ckey}.type", kind,
                                    'must be "constant", "step", "ramp" or "sine"' + hint))
            continue
        table = COMPONENT_PARAMETERS[kind]
        found = _unknown_keys({k: v for k, v in spec.items() if k != "type"}, table, file, ckey)
        args = {}
        for name, (default, unit, _doc) in table.items():
            if name not in spec:
                if default is None:
                    found.append(Problem(file, f"{ckey}.{name}", None, f"missing; a {kind} needs {name} ({unit})"))
                else:
                    args[name] = default
                continue
            if not _is_real(spec[name]):
                found.append(Problem(file, f"{ckey}.{name}", spec[name], f"must be a finite number ({unit})"))
                continue
            args[name] = float(spec[name])
        if not found:
            if kind == "ramp" and not args["t_end"] > args["t_start"]:
                found.append(Problem(file, f"{ckey}.t_end", spec["t_end"],
                                     f"must be after t_start = {spec['t_start']!r}; use a step for a jump"))
            if kind == "sine" and args["frequency"] < 0:
                found.append(Problem(file, f"{ckey}.frequency", spec["frequency"], "must be >= 0 (Hz)"))
        if found:
            problems.extend(found)
            continue
        cls = {"constant": Constant, "step": Step, "ramp": Ramp, "sine": Sine}[kind]
        components.append(cls(**args))
    return components, problems
