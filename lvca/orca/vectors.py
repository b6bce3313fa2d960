"""2-D vector arithmetic of ORCA, over the last axis, written out so that numpy
rounds as the C kernel (``lvca/csrc/orca.c``) does: np.dot goes through BLAS, which
may fuse the products."""
from __future__ import annotations

import numpy as np


def wrap_angle(angle):
    """An angle (rad) into [-pi, pi) (rad), elementwise: the heading error of ``heading_tracking``
    and of NH-ORCA's tracking controller."""
    return np.mod(np.asarray(angle, dtype=float) + np.pi, 2.0 * np.pi) - np.pi


def det(a, b):
    """z-component of the 2-D cross product a_x·b_y - a_y·b_x over the last axis (the product of
    the units of ``a`` and ``b``): det(d, p - v) is the violation (m/s) of the half-plane (p, d)
    by the velocity v, positive on the wrong side."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _dot(a, b):
    """Dot product over the last axis, written out (as the C kernel computes it)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def _violation(points, directions, velocity):
    """Signed violation det(d, p - v), m/s, of lines (m, 2) by one velocity (2,)."""
    return (directions[:, 0] * (points[:, 1] - velocity[1])
            - directions[:, 1] * (points[:, 0] - velocity[0]))
