"""What a station shows its operator beside the numbers: why the robot is slowed, which way is
free, how far the goal is, whether it has arrived, and what its footprint touches.

:class:`Cues` is built once per live run from :func:`orchestrator.live.info.run_info` and asked
once per state (:meth:`Cues.update` of a snapshot's rows): the distances, overlaps and arrivals
of every robot are computed then, in one go for all robots (numpy, n^2 pairs); the reason a
robot is slowed (:meth:`Cues.you`) only for the robots a station drives, and the LVCA
diagnostics behind it at most once per snapshot, when some driven robot is cut. The fields are
those of ``state.you`` and ``state.robots[]`` in docs/live-protocol.md ("state"):

- ``slowed_by``: {name, kind robot | obstacle} or null. The robot is slowed when its allowed
  speed |v_new| is more than :data:`SLOWED` (m/s) below its command |v_ref| (a v_new against
  v_ref, the safe variant's braking hold, allows 0); what slows it is
  the neighbour or obstacle whose bound binds in LVCA's diagnostics
  (``lvca.lvca_filter_diagnostics`` on the snapshot, as :func:`orchestrator.stall.binding_neighbour`
  does), else the nearest robot or obstacle ahead along the commanded direction (as
  :func:`orchestrator.stall.nearest_ahead` and :func:`~orchestrator.stall.nearest_obstacle_ahead`).
- ``free_side``: "left" | "right" | null, the side (seen along the commanded direction of
  motion) away from what slows the robot: turning that way gets past it.
- ``goal_distance``: m from the robot's centre to its goal, null without a goal.
- ``arrived``: the robot has been within ``goal_tolerance`` (m, the scenario's key) of its goal
  at some state of this run (it stays arrived, as summary.json's completion time counts the
  first arrival).
- ``overlap``: the names of the robots (first, in bus order) and obstacles whose footprint
  its footprint overlaps now (centre distance below the two footprint radii; an obstacle's
  clearance below the footprint radius).
"""
from __future__ import annotations

import math

import numpy as np

from ..scenario.world import Shape, World
from ..stall import nearest_ahead
from ..units import COLUMN

#: m/s: |v_new| this far below |v_ref| counts as slowed
SLOWED = 0.02
#: m: a blocker this close to straight ahead (sideways) has no side; the freer side is said
AHEAD = 1e-3

_X, _Y, _THETA, _V, _V_REF, _V_NEW = (COLUMN[s] for s in ("x", "y", "theta", "v", "v_ref", "v_new"))


def world_of(info: dict) -> World | None:
    """The :class:`~orchestrator.scenario.world.World` of ``run_info``'s ``world`` (walls are
    among its shapes already), None without obstacles."""
    shapes = tuple(Shape(s["name"], s["kind"], tuple(tuple(float(c) for c in p) for p in s["points"]),
                         float(s.get("radius") or 0.0)) for s in (info.get("world") or {}).get("shapes", []))
    return World(shapes) if shapes else None


class Cues:
    """The cues of every state of one run (see the module docstring); ``info`` is its run_info."""

    def __init__(self, info: dict):
        robots = info["robots"]
        self.names = [r["name"] for r in robots]
        self.n = len(robots)
        self.footprint = np.array([float(r["footprint_radius"]) for r in robots])
        self.safety = np.array([float(r["safety_radius"]) for r in robots])
        self.v_max = np.array([float(r["v_max"]) for r in robots])
        self.goal = np.array([r["goal"] if r.get("goal") is not None else [math.nan, math.nan] for r in robots],
                             dtype=float).reshape(self.n, 2)
        self.tolerance = float(info.get("goal_tolerance", 0.2))  # m, the scenario key's default
        f = info.get("filter") or {}
        self.lvca = f.get("method") == "lvca"
        self.tau = math.inf if f.get("tau") is None else float(f["tau"])
        self.world = world_of(info)
        self._iu, self._ju = np.triu_indices(self.n, 1)
        self._contact = self.footprint[self._iu] + self.footprint[self._ju]
        self.arrived = np.zeros(self.n, dtype=bool)
        self._k = -1
        self._rows: np.ndarray | None = None
        self._diag = None  # the snapshot's LVCA diagnostics, once asked for (False: none to ask)
        self._near: dict[int, np.ndarray] = {}
        self.goal_distance = np.full(self.n, np.nan)
        self.overlap: list[list[str]] = [[] for _ in range(self.n)]

    def update(self, k: int, rows: np.ndarray) -> None:
        """Take the snapshot of step ``k``: ``rows`` (n_robots, n_signals), columns of
        :data:`orchestrator.units.SIGNALS`. A step before the last one seen starts a new run."""
        if k < self._k:
            self.arrived[:] = False
        self._k = k
        self._rows = rows
        self._diag = None
        self._near: dict[int, np.ndarray] = {}
        pos = rows[:, [_X, _Y]]
        self.goal_distance = np.hypot(pos[:, 0] - self.goal[:, 0], pos[:, 1] - self.goal[:, 1])
        with np.errstate(invalid="ignore"):
            self.arrived |= self.goal_distance <= self.tolerance
        overlap: list[list[str]] = [[] for _ in range(self.n)]
        if self.n > 1:
            d = np.hypot(*(pos[self._ju] - pos[self._iu]).T)
            for q in np.flatnonzero(d < self._contact):
                i, j = self._iu[q], self._ju[q]
                overlap[i].append(self.names[j])
                overlap[j].append(self.names[i])
        if self.world is not None and np.isfinite(pos).all():
            clear = self.world.distances(pos) - self.footprint[:, None]
            for i, o in zip(*np.nonzero(clear < 0)):
                overlap[i].append(self.world.names[o])
        for i in range(self.n):  # robots in bus order first, then obstacles in the world's order
            overlap[i].sort(key=lambda name: (name not in self.names, self.names.index(name)
                                              if name in self.names else self.world.names.index(name)))
        self.overlap = overlap

    def _diagnostics(self):
        if self._diag is None:
            self._diag = False
            if self.lvca:
                import lvca

                r = self._rows
                if np.isfinite(r[:, [_X, _Y, _THETA, _V, _V_REF]]).all():
                    self._diag = lvca.lvca_filter_diagnostics(
                        r[:, [_X, _Y]], r[:, _THETA], r[:, _V], r[:, _V_REF], self.safety, self.v_max, self.tau,
                        obstacles=None if self.world is None else self.world.obstacles)
        return self._diag or None

    def slowed_by(self, j: int) -> tuple[str, str, np.ndarray] | None:
        """(name, kind, nearest point (m)) of what slows robot j now, None if it is not slowed."""
        r = self._rows
        v_ref, v_new = r[j, _V_REF], r[j, _V_NEW]
        if not (math.isfinite(v_ref) and math.isfinite(v_new)):
            return None
        # the safe variant's hold brakes with a command against the motion: that is a cut to 0
        allowed = 0.0 if v_new * v_ref < 0 else v_new
        if abs(allowed) >= abs(v_ref) - SLOWED:
            return None
        pos = r[:, [_X, _Y]]
        diag = self._diagnostics()
        if diag is not None:
            if self.world is not None and diag.binding_obstacle[j] >= 0:
                return self._obstacle(j, self.world.entry_name(diag.obstacle_labels[int(diag.binding_obstacle[j])]))
            if diag.binding[j] >= 0:
                k = int(diag.binding[j])
                return self.names[k], "robot", pos[k]
        if not np.isfinite(pos).all():
            return None
        k = nearest_ahead(pos, r[:, _THETA], r[:, _V_REF], j)
        if self.world is not None:
            # stall.nearest_obstacle_ahead, on the nearest points this state already has
            direction = math.copysign(1.0, v_ref) * np.array([math.cos(r[j, _THETA]), math.sin(r[j, _THETA])])
            rel = self._nearest(j) - pos[j]
            d = np.hypot(rel[:, 0], rel[:, 1])
            d[rel @ direction <= 0] = np.inf
            o = int(np.argmin(d))
            if math.isfinite(d[o]) and (k is None or d[o] < math.hypot(*(pos[k] - pos[j]))):
                return self._obstacle(j, self.world.names[o])
        return None if k is None else (self.names[k], "robot", pos[k])

    def _nearest(self, j: int) -> np.ndarray:
        """The point (m) of each obstacle nearest to robot j, (n_shapes, 2), once per state."""
        if j not in self._near:
            self._near[j] = self.world.nearest_points(self._rows[j, [_X, _Y]])
        return self._near[j]

    def _obstacle(self, j: int, name: str) -> tuple[str, str, np.ndarray]:
        return name, "obstacle", self._nearest(j)[self.world.names.index(name)]

    def free_side(self, j: int, point: np.ndarray) -> str | None:
        """The side ("left" | "right") of robot j's commanded direction away from ``point`` (m)."""
        r = self._rows[j]
        sign = 1.0 if r[_V_REF] >= 0 else -1.0
        ux, uy = sign * math.cos(r[_THETA]), sign * math.sin(r[_THETA])
        dx, dy = point[0] - r[_X], point[1] - r[_Y]
        side = ux * dy - uy * dx  # > 0: the point is on the left of the direction of motion
        if not math.isfinite(side):
            return None
        if abs(side) < AHEAD:  # dead ahead: the side with more room to the others (left on a tie)
            side = -self._room(j, ux, uy) or -1.0
        return "right" if side > 0 else "left"

    def _room(self, j: int, ux: float, uy: float) -> float:
        """> 0 when robot j has more room on its left than on its right (direction (ux, uy)): the
        distance (m) of the nearest other robot on the left against that on the right (none on
        a side: room without end; robots on the line itself count on neither)."""
        r = self._rows
        near = {1: math.inf, -1: math.inf}  # left, right
        for i in range(self.n):
            dx, dy = r[i, _X] - r[j, _X], r[i, _Y] - r[j, _Y]
            s = ux * dy - uy * dx
            if i != j and math.isfinite(s) and abs(s) >= AHEAD:
                key = 1 if s > 0 else -1
                near[key] = min(near[key], math.hypot(dx, dy))
        if near[1] == near[-1]:
            return 0.0
        return 1.0 if near[1] > near[-1] else -1.0

    def robot(self, i: int) -> dict:
        """The cue fields of ``state.robots[i]``."""
        return {"arrived": bool(self.arrived[i])}

    def you(self, j: int) -> dict:
        """The cue fields of ``state.you`` for robot j (call after :meth:`update`)."""
        hit = self.slowed_by(j)
        d = float(self.goal_distance[j])
        return {"slowed_by": None if hit is None else {"name": hit[0], "kind": hit[1]},
                "free_side": None if hit is None else self.free_side(j, hit[2]),
                "goal_distance": d if math.isfinite(d) else None, "arrived": bool(self.arrived[j]),
                "overlap": list(self.overlap[j])}
