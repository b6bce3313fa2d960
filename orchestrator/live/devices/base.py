"""The interface every force-feedback device of an operator station implements.

A :class:`ForceDevice` gives the person's input as two axes in -1..1 (one for the
linear velocity, one for the turn rate) and renders the haptic force f (N) of the
robot it drives, as a fraction f / f_max of its own full scale. The station
(:mod:`orchestrator.live.devices.station`) scales the axes by the robot's limits
(v_max, omega_max) and the force by f_max, all three from the server's welcome.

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


def force_fraction(force_N: float, f_max_N: float) -> float:
    """f / f_max clipped to -1..1 (dimensionless).

    ``force_N`` (N) is the haptic force, ``f_max_N`` (N) the force of full scale,
    k_v * v_max. A zero f_max (a scenario without haptic gain) renders nothing: 0.
    """
    force_N = float(force_N)
    f_max_N = float(f_max_N)
    if not math.isfinite(force_N):
        raise ValueError(f"force_N = {force_N!r} is not a finite number of newtons")
    if not math.isfinite(f_max_N) or f_max_N < 0.0:
        raise ValueError(f"f_max_N = {f_max_N!r} must be a finite force >= 0 N "
                         "(k_v * v_max, the limits of the server's welcome)")
    if f_max_N == 0.0:
        return 0.0
    return max(-1.0, min(1.0, force_N / f_max_N))


class ForceDevice(abc.ABC):
    """A force-feedback input device: open, read axes, render forces, close.

    Use it as a context manager (``with device: ...``): ``__enter__`` opens it and
    ``__exit__`` closes it, so that the device stops pushing whatever happens.
    """

    #: what error messages call the device (a path, or "null")
    name: str = "device"

    @abc.abstractmethod
    def open(self) -> None:
        """Acquire the device; raise :class:`DeviceError` if it cannot be used."""

    @abc.abstractmethod
    def axes(self) -> tuple[float, float]:
        """(v_axis, omega_axis), each in -1..1 (dimensionless), as the person holds them now."""

    @abc.abstractmethod
    def render(self, force_N: float, f_max_N: float) -> None:
        """Push the input with a force proportional to force_N / f_max_N (both in N), clipped to full scale."""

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
    :meth:`render` keeps the last fraction f / f_max in ``last_fraction`` and counts
    its calls in ``renders``.
    """

    name = "null"

    def __init__(self, axes_value: tuple[float, float] = (0.0, 0.0)):
        v, omega = (float(a) for a in axes_value)
        if not (-1.0 <= v <= 1.0 and -1.0 <= omega <= 1.0):
            raise ValueError(f"NullDevice axes {axes_value!r} must each lie in -1..1")
        self._axes = (v, omega)
        self.last_fraction = 0.0
        self.renders = 0

    def open(self) -> None:
        pass

    def axes(self) -> tuple[float, float]:
        return self._axes

    def render(self, force_N: float, f_max_N: float) -> None:
        self.last_fraction = force_fraction(force_N, f_max_N)
        self.renders += 1

    def close(self) -> None:
        pass
