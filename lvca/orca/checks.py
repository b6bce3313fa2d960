"""Input checks of ORCA and heading tracking: shapes, finiteness and signs, with an
``InputError`` that names the field and the robot."""
from __future__ import annotations

import math

import numpy as np

from ..errors import InputError


def _check_finite_rows(name, array):
    bad = ~np.isfinite(array)
    if bad.ndim > 1:
        bad = bad.any(axis=tuple(range(1, bad.ndim)))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{name}[{i}] (robot {i}) is not finite: {array[i].tolist()}")


def xy_array(name, value, reference_name=None, reference_shape=None):
    """``value`` (positions in m or velocities in m/s, one row a robot) as a finite float
    array of shape (n, 2), or of ``reference_shape``, the shape of ``reference_name``.

    Raises an InputError naming ``name``: a wrong shape (with both shapes), or the first
    robot whose row is not finite.
    """
    array = np.asarray(value, dtype=float)
    if reference_shape is None:
        if array.ndim != 2 or array.shape[1] != 2:
            raise InputError(f"{name} must have shape (n, 2), got {array.shape}")
    elif array.shape != reference_shape:
        raise InputError(f"{name} has shape {array.shape} but {reference_name} has shape "
                         f"{reference_shape}; they must match")
    _check_finite_rows(name, array)
    return array


def _per_robot(name, value, n, reference_name, reference_shape, unit, rule=None):
    """A scalar or (n,) parameter as a finite (n,) array.

    ``rule`` is None (any finite value), ">0" or ">=0".
    """
    array = np.asarray(value, dtype=float)
    scalar = array.ndim == 0
    if scalar:
        if not math.isfinite(float(array)):
            raise InputError(f"{name} (all robots) is not finite: {float(array)}")
        array = np.full(n, float(array))
    elif array.shape == (n,):
        _check_finite_rows(name, array)
    else:
        raise InputError(f"{name} has shape {array.shape} but {reference_name} has shape "
                         f"{reference_shape}; expected a scalar or shape ({n},)")
    if rule is not None:
        bad = array <= 0.0 if rule == ">0" else array < 0.0
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            label = f"{name} (all robots)" if scalar else f"{name}[{i}] (robot {i})"
            raise InputError(f"{label} must be {rule[0]} {rule[1:]} {unit}, got {array[i]}")
    return array


def _checked(positions, velocities, preferred, radius, v_max, tau, time_step):
    """The inputs of ``orca_velocities`` as checked float64 arrays and floats.

    Raises the InputError that ``orca_velocities`` documents.
    """
    pos = xy_array("positions", positions)
    shape = pos.shape
    vel = xy_array("velocities", velocities, "positions", shape)
    pref = xy_array("preferred", preferred, "positions", shape)
    n = shape[0]
    r = _per_robot("radius", radius, n, "positions", shape, "m", ">0")
    vmax = _per_robot("v_max", v_max, n, "positions", shape, "m/s", ">=0")
    tau = float(tau)
    if not tau > 0.0:  # also rejects nan
        raise InputError(f"tau must be > 0 s (inf allowed), got {tau}")
    time_step = float(time_step)
    if not (math.isfinite(time_step) and time_step > 0.0):
        raise InputError(f"time_step must be finite and > 0 s, got {time_step}")
    return pos, vel, pref, r, vmax, tau, time_step
