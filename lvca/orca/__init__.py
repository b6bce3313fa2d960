"""ORCA baseline: optimal reciprocal collision avoidance for holonomic discs.

This is the comparison method of issue 6: van den Berg, Guy, Lin and Manocha,
"Reciprocal n-body collision avoidance" (ISRR 2009), as the RVO2 library does it.
Every agent i gets one half-plane of admissible velocities per neighbour j:

    ORCA_{i|j} = { v : (v - (v_i + u/2)) . n >= 0 },

where u is the smallest change of the relative velocity v_i - v_j that takes it to
the boundary of the truncated velocity obstacle VO^tau_{i|j}, n is the outward normal
there, and 1/2 is the responsibility each agent of the pair takes. The new velocity
is the point of the intersection of the half-planes and the disc of radius v_max
that is closest to the preferred velocity (a 2-D linear program, solved
incrementally). When that intersection is empty, it is the point of the disc that
minimises the largest violation of any half-plane (the 3-D linear program).

Static obstacles (``lvca.Obstacles``: circles and segments) add one half-plane each,
with the obstacle at rest and agent i taking full responsibility (u, not u/2): the
tangent to the truncated velocity obstacle of the grown obstacle at the boundary point
nearest v_i (``segment_half_planes``; a circle is an agent at rest). As in RVO2, the
obstacle half-planes come first and the 3-D fallback never relaxes them
(``docs/baselines.md``).

A half-plane is stored as a line (``point``, unit ``direction``); its admissible side
is the left of ``direction``. The violation of velocity v is
det(direction, point - v), in m/s: positive on the wrong side, negative inside.

``orca_velocities`` runs the C kernel (``lvca/csrc/orca.c``, the extension
``lvca._orca``), which finds neighbours on a uniform grid;
``orca_velocities_reference`` is the same method in numpy, the readable
reference that the tests compare the kernel with, bit for bit. Dot products are
written out and hypot is libm's (np.hypot), so that both round alike.

``heading_tracking`` turns the holonomic velocity into (v, omega) for a unicycle.

Everything is computed from one frozen snapshot; the package holds no state and knows
nothing of FMI or the orchestrator. Its modules: ``neighbours`` (which agents an
agent takes: all that can bind, or RVO2's rule), ``halfplanes`` (agent pairs),
``obstacles`` (static obstacles), ``lp`` (the linear programs), ``reference`` (the
numpy reference), ``tracking`` (heading tracking), ``records``, ``checks`` and
``vectors``; ``orca_velocities`` (the C kernel's wrapper) is here.

NH-ORCA (``lvca.nhorca``) builds on the same pieces, by their public names: the
half-planes (``orca_half_planes``, ``obstacle_arrays``, ``obstacle_lines``,
``HalfPlanes``), the linear programs (``lp2_disc``, ``lp3_min_violation``), the input
check ``xy_array``, ``det``, ``wrap_angle`` and ``ZERO_SPEED``.
"""
from __future__ import annotations

import math

from .. import _orca

# The private names are re-exported for the tests (the kernel's constants, the pruning rules);
# what lvca.nhorca shares with ORCA has public names, in __all__.
# ruff: noqa: F401
from .checks import _check_finite_rows, _checked, _per_robot, xy_array
from .halfplanes import _ignorable_pairs, orca_half_planes
from .neighbours import all_neighbours, neighbour_rule, rvo2_neighbours
from .lp import _FEASIBILITY_SLACK, _PARALLEL, lp1_on_line, lp2_disc, lp3_min_violation, solve_lines
from .obstacles import _ignorable_obstacles, _segment_foot, obstacle_arrays, obstacle_lines, segment_half_planes
from .records import HalfPlanes, OrcaDiagnostics
from .reference import orca_velocities_reference
from .tracking import ZERO_SPEED, heading_tracking
from .vectors import _dot, _violation, det, wrap_angle

__all__ = [
    "ZERO_SPEED",
    "HalfPlanes",
    "OrcaDiagnostics",
    "det",
    "heading_tracking",
    "lp1_on_line",
    "lp2_disc",
    "lp3_min_violation",
    "obstacle_arrays",
    "obstacle_lines",
    "orca_half_planes",
    "orca_velocities",
    "orca_velocities_reference",
    "rvo2_neighbours",
    "segment_half_planes",
    "solve_lines",
    "wrap_angle",
    "xy_array",
]


def orca_velocities(positions, velocities, preferred, radius, v_max, tau, time_step,
                    obstacles=None, neighbor_dist=math.inf, max_neighbors=None):
    """New velocities of n holonomic disc agents by ORCA, from one snapshot.

    Parameters
    ----------
    positions : array_like, shape (n, 2)
        Agent centres, m.
    velocities : array_like, shape (n, 2)
        Current velocities, m/s.
    preferred : array_like, shape (n, 2)
        Preferred (desired) velocities v_pref, m/s.
    radius : float or array_like, shape (n,)
        Disc radii, m, > 0.
    v_max : float or array_like, shape (n,)
        Speed limits, m/s, >= 0.
    tau : float
        Time horizon, s, > 0. ``inf`` is allowed: the velocity obstacle is the
        untruncated cone (the limit tau -> inf, i.e. 1/tau = 0), so every pair
        constrains, however far apart.
    time_step : float
        Step length, s, > 0. Used only for pairs that already overlap: they must
        leave the cut-off circle of radius R/time_step about p/time_step (as in
        RVO2), i.e. separate by the end of the step.
    obstacles : lvca.Obstacles, optional
        Static circles and segments (a polygon is its edges). Each agent gets one
        half-plane per obstacle, ahead of the agents', with the obstacle at rest
        and full responsibility, truncated at the same ``tau``; the 3-D fallback
        never relaxes them. An agent already within reach must be out by the end
        of ``time_step``. None: no obstacles (the same result as before).
    neighbor_dist : float
        RVO2's ``neighborDist``, m, >= 0: agent i's neighbours are the agents j
        with |p_i - p_j| < neighbor_dist (strictly, in squared distances as RVO2
        computes them). inf (the default): no range limit.
    max_neighbors : int or None
        RVO2's ``maxNeighbors``, >= 0: at most that many neighbours, the nearest.
        None (the default): no limit. With both defaults every pair that can
        bind is a neighbour (all neighbours, as before); otherwise RVO2's rule
        holds (``lvca/orca/neighbours.py``, ``docs/baselines.md``).

    Returns
    -------
    new_velocities : ndarray, shape (n, 2)
        m/s, each within its agent's v_max.
    diagnostics : OrcaDiagnostics
        Half-planes per agent, where the 3-D fallback was used, and the remaining
        violation.

    Raises
    ------
    InputError
        (a ValueError)
        A non-finite input (naming the field and robot index), mismatched shapes
        (giving both), or a non-positive radius, tau or time step, or a negative
        v_max; ``obstacles`` not an ``lvca.Obstacles``; a negative or nan
        ``neighbor_dist``, a ``max_neighbors`` that is not an integer >= 0 or None.

    Notes
    -----
    This runs the C kernel (``lvca/csrc/orca.c``, the extension ``lvca._orca``),
    bit-identical to :func:`orca_velocities_reference`, which the tests compare it
    with. With all neighbours, all pairs are considered, except pairs whose
    half-plane provably contains agent i's whole speed disc (see
    ``_ignorable_pairs``), which cannot change the result. Under RVO2's rule, the
    neighbours are those of ``rvo2_neighbours``, none dropped. Each agent's
    half-planes are ordered nearest neighbour first (ties by index), so
    relabelling the agents relabels the result (up to the ties). The feasible optimum is
    unique; the fallback's minimum violation is unique, its velocity may not be.
    Obstacles whose half-plane provably contains the whole speed disc are
    skipped likewise (``_ignorable_obstacles``). When the obstacle half-planes
    alone leave nothing of the disc, the velocity minimises their largest
    violation and the agents' half-planes are not used (``fallback`` is True).
    """
    rule = neighbour_rule(neighbor_dist, max_neighbors)
    extra = () if obstacles is None else obstacle_arrays(obstacles)
    if not all_neighbours(*rule):
        extra = (extra or (None, None)) + rule
    result = _solve(positions, velocities, preferred, radius, v_max, tau, time_step, *extra)
    if result is None:
        # Not the fast kind of input, or a bad value: convert and check here.
        result = _solve(*_checked(positions, velocities, preferred, radius, v_max, tau, time_step),
                        *extra)
        if result is None:
            raise RuntimeError("lvca._orca refused inputs that lvca.orca accepted")
    new_velocities, fallback, violation, offsets, points, directions, neighbours = result
    return new_velocities, OrcaDiagnostics(fallback, violation, offsets, points, directions,
                                           neighbours)


_solve = _orca.solve
