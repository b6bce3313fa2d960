"""The ORCA baseline block: a holonomic ORCA velocity turned into (v, ω) commands."""
from __future__ import annotations

import numpy as np

from ..units import COLUMN, Bus, Unit


class ORCABlock(Unit):
    """The ORCA baseline (van den Berg et al. 2009) for unicycles, in zero time.

    The operator's command is read as a preferred holonomic velocity along the
    heading, v_pref = v_ref*(cos theta, sin theta) (m/s); the robots' current
    velocities are v*(cos theta, sin theta). ORCA (``lvca.orca``) returns a new
    holonomic velocity v_o per robot, which a heading-tracking law turns back
    into commands, relative to the operator's own:

    - omega_filter = clamp(omega_ref + k_theta*e, +-omega_max), with
      e = wrap(angle(v_o) - angle(v_pref)) (rad): the robot turns toward v_o;
    - v_filter = sign(v_ref)*min(|v_o|*max(0, cos e), v_max): it slows down
      when v_o is far off the direction it is driving in.

    Where ORCA leaves v_pref unchanged the commands pass through exactly, so
    ORCA and LVCA differ only where they act.

    ``obstacles`` (an ``lvca.Obstacles``, optional): static circles and segments,
    each one more half-plane with the obstacle taking none of the avoidance
    (``docs/baselines.md``).

    ``neighbor_dist`` (m) and ``max_neighbors`` are RVO2's neighbour rule (each robot
    takes the at most ``max_neighbors`` nearest robots nearer than ``neighbor_dist``);
    the defaults (inf, None) take every robot that can bind, the exact mode. A
    scenario's block gets ``filter.orca_neighbor_dist`` and ``filter.orca_max_neighbors``
    (``make_avoidance``), 2 r + tau v_max and 10 by default.
    """

    name = "orca"

    def __init__(self, safety_radius, v_max, tau: float, k_theta: float = 2.0, omega_max: float = 1.0,
                 obstacles=None, neighbor_dist: float = float("inf"), max_neighbors: int | None = None):
        from lvca import Obstacles
        from lvca.errors import InputError

        if obstacles is not None and not isinstance(obstacles, Obstacles):
            raise InputError(f"ORCABlock: obstacles must be an lvca.Obstacles or None, "
                             f"got {type(obstacles).__name__}")
        # none at all is the call without obstacles, bit for bit
        self.obstacles = obstacles if obstacles is not None and len(obstacles) else None
        self.radius = np.asarray(safety_radius, dtype=float)
        self.v_max = np.asarray(v_max, dtype=float)
        self.tau = float(tau)
        self.k_theta = float(k_theta)
        self.omega_max = float(omega_max)
        from lvca.orca.neighbours import neighbour_rule

        neighbour_rule(neighbor_dist, max_neighbors)  # an InputError naming the bad value, before the run
        self.neighbor_dist = float(neighbor_dist)
        self.max_neighbors = max_neighbors

    def start(self, bus: Bus, h: float, t0: float) -> None:
        from lvca.orca import orca_velocities  # only ORCA runs need it

        self._orca = orca_velocities
        self.bus = bus
        self.h = h

    def step(self, k: int, t: float) -> None:
        b = self.bus
        theta, v, v_ref, omega_ref = b["theta"], b["v"], b["v_ref"], b["omega_ref"]
        heading = np.column_stack([np.cos(theta), np.sin(theta)])
        pos = b.data[:, COLUMN["x"] : COLUMN["y"] + 1]
        preferred = v_ref[:, None] * heading
        v_o, _ = self._orca(pos, v[:, None] * heading, preferred, self.radius, self.v_max,
                            self.tau, self.h, obstacles=self.obstacles, neighbor_dist=self.neighbor_dist,
                            max_neighbors=self.max_neighbors)
        e = np.remainder(np.arctan2(v_o[:, 1], v_o[:, 0]) - np.arctan2(preferred[:, 1], preferred[:, 0])
                         + np.pi, 2 * np.pi) - np.pi
        speed = np.hypot(v_o[:, 0], v_o[:, 1])
        omega = np.clip(omega_ref + self.k_theta * e, -self.omega_max, self.omega_max)
        v_new = np.sign(v_ref) * np.minimum(speed * np.maximum(0.0, np.cos(e)), self.v_max)
        same = (v_o == preferred).all(axis=1) | (speed == 0.0) & (v_ref == 0.0)
        b["v_filter"][:] = np.where(same, v_ref, v_new)
        b["omega_filter"][:] = np.where(same, omega_ref, omega)
