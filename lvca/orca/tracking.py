"""``heading_tracking``: a holonomic (e.g. ORCA) velocity to unicycle commands."""
from __future__ import annotations

import numpy as np

from .checks import _per_robot, xy_array
from .vectors import wrap_angle

#: Speeds (m/s) below this are "no velocity" for heading_tracking and NH-ORCA's tracking
#: controller: atan2 of rounding noise would be an arbitrary heading.
ZERO_SPEED = 1e-9


def heading_tracking(velocity_xy, theta, v_current, v_max, omega_max, k_theta):
    """Unicycle commands (v, omega) that track a holonomic velocity.

    With the heading error e = wrap(atan2(v_y, v_x) - theta) in [-pi, pi]:

        omega = clip(k_theta * e, -omega_max, omega_max)
        v     = clip(|v_xy| * max(0, cos e), -v_max, v_max)

    The robot turns toward the chosen velocity (counter-clockwise, omega > 0, when
    it lies to the left) and drives forward at the projection of the chosen
    velocity on its heading, so it slows down as the velocity moves off the
    heading and stops when it is 90 degrees or more off. It never reverses. A
    velocity shorter than 1e-9 m/s gives v = 0 and omega = 0 (atan2 of rounding
    noise would be an arbitrary heading).

    Parameters
    ----------
    velocity_xy : array_like, shape (n, 2) or (2,)
        Chosen (e.g. ORCA) velocity in the world frame, m/s.
    theta : float or array_like, shape (n,)
        Current headings, rad, counter-clockwise from the x axis.
    v_current : float or array_like, shape (n,)
        Current signed forward speeds, m/s. Checked but not used by this law;
        it is part of the call so that every filter block takes the same inputs.
    v_max : float or array_like, shape (n,)
        Largest |v|, m/s, >= 0.
    omega_max : float or array_like, shape (n,)
        Largest |omega|, rad/s, >= 0.
    k_theta : float or array_like, shape (n,)
        Heading gain, 1/s, >= 0.

    Returns
    -------
    v : ndarray, shape (n,), or float
        Forward speed command, m/s, in [0, v_max].
    omega : ndarray, shape (n,), or float
        Turn-rate command, rad/s, in [-omega_max, omega_max].
        Floats when ``velocity_xy`` has shape (2,).

    Raises
    ------
    InputError
        (a ValueError)
        A non-finite input (naming the field and robot index), mismatched shapes
        (giving both), or a negative limit or gain.
    """
    raw = np.asarray(velocity_xy, dtype=float)
    single = raw.ndim == 1
    vxy = xy_array("velocity_xy", raw[None, :] if single and raw.shape == (2,) else raw)
    n = vxy.shape[0]
    shape = raw.shape

    def robots(name, value, unit, rule=None):
        array = np.asarray(value, dtype=float)
        if single and array.shape == (1,):
            array = array.reshape(())
        return _per_robot(name, array, n, "velocity_xy", shape, unit, rule)

    heading = robots("theta", theta, "rad")
    robots("v_current", v_current, "m/s")
    v_limit = robots("v_max", v_max, "m/s", ">=0")
    omega_limit = robots("omega_max", omega_max, "rad/s", ">=0")
    gain = robots("k_theta", k_theta, "1/s", ">=0")

    speed = np.hypot(vxy[:, 0], vxy[:, 1])
    moving = speed >= ZERO_SPEED
    error = wrap_angle(np.arctan2(vxy[:, 1], vxy[:, 0]) - heading)
    omega = np.where(moving, np.clip(gain * error, -omega_limit, omega_limit), 0.0)
    # |e| >= pi/2 stops exactly: cos(pi/2) is 6.1e-17 in floating point, not 0
    forward = np.where(np.abs(error) < 0.5 * np.pi, speed * np.cos(error), 0.0)
    v = np.where(moving, np.clip(forward, -v_limit, v_limit), 0.0)
    if single:
        return float(v[0]), float(omega[0])
    return v, omega
