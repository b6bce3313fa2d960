"""The interface every force-feedback device of an operator station implements.

A :class:`ForceDevice` gives the person's input as two axes in -1..1 (one for the
linear velocity, one for the turn rate) and renders the haptic force f (N) of the
robot it drives, in newtons against its own limit: f clipped to
min(``max_force_N``, f_max) and rendered as a fraction of ``max_force_N``, the force
(N) the device pushes at full scale. f_max (N) is the welcome's, the robot's haptic
device limit (lvca-live/2, docs/live-protocol.md). A device whose own force is not
known (``max_force_N`` None) renders f / f_max: f_max is then its full scale, as
every device did under lvca-live/1. The station
(:mod:`orchestrator.live.devices.station`) scales the axes by the robot's limits
(v_max, omega_max) from the server's welcome.

Sign conventions, shared by every implementation:

- ``axes()[0] > 0`` asks for forward motion (v_ref > 0);
- ``axes()[1] > 0`` asks for a counter-clockwise turn (omega_ref > 0, to the left);
- ``render(f, f_max)`` with f > 0 pushes the input toward +v, f < 0 toward -v.
  The haptic block's f = -k_v (v_ref - v_new) is negative while the filter cuts a
  forward v_ref, so the person feels the input pushed back toward v_new.
"""
from __future__ import annotations

import abc
import math


class DeviceError(Exception):
    """A device that cannot be used; the message names it and says what to do."""


def force_fraction(force_N: float, full_scale_N: float, limit_N: float = math.inf) -> float:
    """f clipped to +-limit, over the full scale, clipped to -1..1 (dimensionless).

    ``force_N`` (N) is the haptic force, ``full_scale_N`` (N) the force the device pushes
    at full scale, ``limit_N`` (N, inf: none) the largest force to render (the welcome's
    f_max). A zero full scale (or limit) renders nothing: 0.
    """
    force_N, full_scale_N, limit_N = float(force_N), float(full_scale_N), float(limit_N)
    if not math.isfinite(force_N):
        raise ValueError(f"force_N = {force_N!r} is not a finite number of newtons")
    if not math.isfinite(full_scale_N) or full_scale_N < 0.0:
        raise ValueError(f"full-scale force {full_scale_N!r} must be a finite force >= 0 N "
                         "(the device's --max-force, or the f_max of the server's welcome)")
    if math.isnan(limit_N) or limit_N < 0.0:
        raise ValueError(f"force limit {limit_N!r} must be a force >= 0 N (the f_max of the server's welcome)")
    if full_scale_N == 0.0:
        return 0.0
    clipped = max(-limit_N, min(limit_N, force_N))
    return max(-1.0, min(1.0, clipped / full_scale_N))


def check_max_force(max_force_N) -> float | None:
    """``max_force_N`` (N) as a float, None kept; ValueError unless a finite force > 0."""
    if max_force_N is None:
        return None
    if isinstance(max_force_N, bool) or not isinstance(max_force_N, (int, float)) \
            or not (math.isfinite(max_force_N) and max_force_N > 0):
        raise ValueError(f"--max-force {max_force_N!r} must be the force the device pushes at full scale, "
                         "a finite number of N > 0 (leave it out to scale by the robot's f_max)")
    return float(max_force_N)


class ForceDevice(abc.ABC):
    """A force-feedback input device: open, read axes, render forces, close.

    Use it as a context manager (``with device: ...``): ``__enter__`` opens it and
    ``__exit__`` closes it, so that the device stops pushing whatever happens.
    """

    #: what error messages call the device (a path, or "null")
    name: str = "device"
    #: N, the force the device pushes at full scale; None: not known, the welcome's f_max is its full scale
    max_force_N: float | None = None

    def full_scale(self, f_max_N: float) -> float:
        """N, the force of full scale: :attr:`max_force_N`, or the welcome's ``f_max_N`` if None."""
        return f_max_N if self.max_force_N is None else self.max_force_N

    def fraction(self, force_N: float, f_max_N: float) -> float:
        """The share of full scale (-1..1) at which to render ``force_N`` (N): clipped to
        min(:attr:`max_force_N`, ``f_max_N``), over :meth:`full_scale`."""
        return force_fraction(force_N, self.full_scale(f_max_N), f_max_N)

    @abc.abstractmethod
    def open(self) -> None:
        """Acquire the device; raise :class:`DeviceError` if it cannot be used."""

    @abc.abstractmethod
    def axes(self) -> tuple[float, float]:
        """(v_axis, omega_axis), each in -1..1 (dimensionless), as the person holds them now."""

    @abc.abstractmethod
    def render(self, force_N: float, f_max_N: float) -> None:
        """Push the input with force_N (N) clipped to the welcome's f_max_N (N) and to the device's
        own full scale: at :meth:`fraction` of full scale."""

    @abc.abstractmethod
    def close(self) -> None:
        """Stop every force and release the device. Calling it twice does nothing."""

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class NullDevice(ForceDevice):
    """No hardware: constant axes and no force, for trying a station without a device.

    ``axes_value`` is what :meth:`axes` returns ((0, 0) holds the robot still).
    :meth:`render` keeps the last :meth:`fraction` in ``last_fraction`` and counts
    its calls in ``renders``; ``max_force_N`` (N) is the full scale it would have.
    """

    name = "null"

    def __init__(self, axes_value: tuple[float, float] = (0.0, 0.0), max_force_N: float | None = None):
        v, omega = (float(a) for a in axes_value)
        if not (-1.0 <= v <= 1.0 and -1.0 <= omega <= 1.0):
            raise ValueError(f"NullDevice axes {axes_value!r} must each lie in -1..1")
        self.max_force_N = check_max_force(max_force_N)
        self._axes = (v, omega)
        self.last_fraction = 0.0
        self.renders = 0

    def open(self) -> None:
        pass

    def axes(self) -> tuple[float, float]:
        return self._axes

    def render(self, force_N: float, f_max_N: float) -> None:
        self.last_fraction = self.fraction(force_N, f_max_N)
        self.renders += 1

    def close(self) -> None:
        pass
