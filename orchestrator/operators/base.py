"""What every operator source shares: the :class:`OperatorSource` protocol, time and
angle helpers, and the checks of scenario values (each returns None or what is wrong)."""
from __future__ import annotations

import dataclasses
import difflib
import math
from dataclasses import field
from typing import Any, Callable, Iterable, Protocol, runtime_checkable

from orchestrator.errors import Problem


def time_tolerance(t: float) -> float:
    """Tolerance (s) for comparing a communication time with a tabulated time.

    ``t = t0 + k*h`` is computed in floating point, so an event written at
    ``3.0`` may be reached at ``2.9999999999999996``. Times within
    ``1e-9*max(1, |t|)`` count as reached.
    """
    return 1e-9 * max(1.0, abs(t))


def wrap_angle(angle: float) -> float:
    """Wrap an angle (rad) to [-pi, pi]."""
    return math.remainder(angle, math.tau)


@runtime_checkable
class OperatorSource(Protocol):
    """What the master calls for every robot's operator.

    A source sees its own robot through the arguments of :meth:`step`. One that needs the
    other robots and the obstacles (:class:`~orchestrator.operators.AdversarialSource`) also
    has the optional method of :class:`WorldSource`, ``see(world, row)``: the master calls it
    once per run, before :meth:`reset`, with a read-only
    :class:`~orchestrator.operators.world.WorldView`. A source without it is called exactly
    as before (docs/operators.md, "What a source sees").
    """

    def reset(self, h: float) -> None:
        """Reset all internal state before a run.

        Parameters
        ----------
        h : float
            Communication step (s).
        """

    def step(self, k: int, t: float, x: float, y: float, theta: float,
             v: float, omega: float, force: float) -> tuple[float, float]:
        """Return ``(v_ref, omega_ref)`` (m/s, rad/s) at ``t = t0 + k*h``.

        ``x``, ``y`` (m), ``theta`` (rad), ``v`` (m/s) and ``omega`` (rad/s)
        are the robot's measured outputs; ``force`` (N) is the haptic force of
        the previous communication point (0 at the first one).
        """


@runtime_checkable
class WorldSource(OperatorSource, Protocol):
    """An :class:`OperatorSource` that also sees the world (the bus snapshot of every robot)."""

    def see(self, world, row: int) -> None:
        """Keep ``world`` (a read-only :class:`~orchestrator.operators.world.WorldView`) for the run.

        Called once per run before :meth:`reset`, with ``row``, the bus row (index into
        ``world.names``) of the robot this source drives; a source driving two robots is
        told each of them. At step k the view's arrays hold every robot's measured
        x, y (m), theta (rad), v (m/s), omega (rad/s) of step k.
        """


def _check_step(h: float) -> float:
    h = float(h)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"communication step h must be a positive finite number of seconds, got {h!r}")
    return h


def _param(default: Any, unit: str, doc: str, check: Callable[[Any], str | None]) -> Any:
    metadata = {"unit": unit, "doc": doc, "check": check}
    if default is dataclasses.MISSING:
        return field(metadata=metadata)
    return field(default=default, metadata=metadata)


def _is_real(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _real(value: object) -> str | None:
    return None if _is_real(value) else "must be a finite number"


def _positive(value: object) -> str | None:
    return None if _is_real(value) and value > 0 else "must be a positive finite number"


def _nonnegative(value: object) -> str | None:
    return None if _is_real(value) and value >= 0 else "must be a finite number >= 0"


def _unknown_keys(spec: dict, allowed: Iterable[str], file: str, key: str, shared: Iterable[str] = ()) -> list[Problem]:
    """Problems for the keys of ``spec`` neither ``allowed`` nor ``shared`` (keys of every type:
    suggested by the "did you mean", not listed among the known keys)."""
    allowed, shared = sorted(allowed), sorted(shared)
    problems = []
    for name in spec:
        if name in allowed or name in shared:
            continue
        close = difflib.get_close_matches(str(name), allowed + shared, n=1, cutoff=0.6)
        hint = f"did you mean {close[0]!r}?" if close else "known keys: " + ", ".join(allowed)
        problems.append(Problem(file, f"{key}.{name}", spec[name], f"unknown key; {hint}"))
    return problems
