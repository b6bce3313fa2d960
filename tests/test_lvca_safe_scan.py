"""The safe variant's scan sorts robots by column, then y, then index: scenes that stress the sort.

The kernel's pass (lvca/csrc/lvca_safe.c) sorts the robots by bins of y (each bin put
in order by y, then index; a crowded bin by qsort), then by column, and finds a
column's first robot within reach in y from a cursor. Equal coordinates (a lattice),
robots piled into one bin (clusters far from an outlier) and coincident robots
must still give the all-pairs reference's bits (lvca.safe_reference), output by output.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from lvca import Braking, _kernel
from test_lvca_safe_kernel import run_both


def _scene(P, seed):
    rng = np.random.default_rng(seed)
    n = len(P)
    th = rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2, 0.7], n)
    v = rng.choice([0.0, 0.2, 0.5, -0.3], n)
    v_ref = rng.choice([-0.5, 0.0, 0.3, 0.5], n)
    braking = Braking(lag=rng.choice([0.0, 0.1, 0.3], n), decel=rng.choice([2.0, 0.5, math.inf], n),
                      delay=0.02, creep=0.01)
    args = (np.asarray(P, dtype=float), th, v, v_ref, 0.5, 0.5, 5.0, 0.05, rng.uniform(0.1, 0.35, n), braking)
    return args, rng.uniform(-1.0, 1.0, n)


@pytest.mark.parametrize("spacing", [0.6, 1.0, 2.5])
def test_lattice_with_equal_coordinates(spacing):
    """Rows and columns of robots share their y and x exactly: the order falls to the index."""
    g = np.arange(12) * spacing
    P = np.array([(x, y) for y in g for x in g])[::-1]  # indices against the order of y
    args, omega = _scene(P, 1)
    run_both(args, None, omega, 2)
    assert _kernel.safe_evaluated() < 0.5 * len(P) * (len(P) - 1)


@pytest.mark.parametrize("seed", [2, 3])
def test_clusters_and_an_outlier_crowd_one_bin(seed):
    """An outlier 1e4 m away makes the bins of y wide: each cluster lands in one bin of
    more than the insertion sort takes, with coincident robots in it."""
    rng = np.random.default_rng(seed)
    clusters = [rng.normal(c, 1.5, (40, 2)) for c in ((0.0, 0.0), (30.0, 5.0), (10.0, 25.0))]
    P = np.concatenate(clusters + [np.array([[5e3, 1e4]])])
    P[5:9] = P[4]  # robots on one point
    args, omega = _scene(P, seed)
    run_both(args, None, omega, 2)
