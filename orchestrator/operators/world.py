"""What an operator source may see of the run besides its own robot: :class:`WorldView`
(docs/operators.md, "What a source sees").

A source with a ``see(world, row)`` method is given one view at the start of each run, before
``reset(h)``; the view's state arrays are read-only windows onto the bus the sources run on, so
at step k they hold every robot's measured state of step k (as the source's own arguments do),
with no copy. Sources without ``see`` are called as before and never see it.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

import lvca

#: The plant outputs a view holds per robot, in the bus's column order.
STATE_SIGNALS = ("x", "y", "theta", "v", "omega")


def _frozen(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


class WorldView:
    """The run as the operator sources see it, read-only.

    Parameters
    ----------
    names : sequence of str
        The robots' names, in bus-row order.
    footprint_radii : sequence of float
        Each robot's footprint radius (m).
    obstacles : lvca.Obstacles
        The scenario's static obstacles, arena walls included (circles and segments, m).
    states : numpy.ndarray
        Shape (n_robots, 5): x, y (m), theta (rad), v (m/s), omega (rad/s) of every robot,
        a view into the bus (not copied: the view follows the run step by step).

    Attributes
    ----------
    names : tuple of str
    footprint_radii : numpy.ndarray
        (n,) in m, read-only.
    obstacles : lvca.Obstacles
    states : numpy.ndarray
        (n, 5) read-only view of the bus: the plant outputs of the current step.
    x, y, theta, v, omega : numpy.ndarray
        (n,) read-only columns of ``states`` (m, m, rad, m/s, rad/s).
    """

    __slots__ = ("names", "footprint_radii", "obstacles", "states", "x", "y", "theta", "v", "omega")

    def __init__(self, names: Sequence[str], footprint_radii: Sequence[float], obstacles: lvca.Obstacles,
                 states: np.ndarray):
        names = tuple(str(n) for n in names)
        radii = np.array(footprint_radii, dtype=np.float64).reshape(-1)
        if states.ndim != 2 or states.shape != (len(names), len(STATE_SIGNALS)):
            raise ValueError(f"states must have shape ({len(names)}, {len(STATE_SIGNALS)}), got {states.shape}")
        if len(radii) != len(names):
            raise ValueError(f"{len(radii)} footprint radii for {len(names)} robots")
        if not all(math.isfinite(r) and r >= 0 for r in radii):
            raise ValueError(f"footprint radii must be finite and >= 0 (m), got {radii.tolist()}")
        self.names = names
        self.footprint_radii = _frozen(radii)
        self.obstacles = obstacles
        self.states = _frozen(states)
        for j, signal in enumerate(STATE_SIGNALS):
            setattr(self, signal, self.states[:, j])

    def __len__(self) -> int:
        return len(self.names)

    def state(self, row: int) -> tuple[float, float, float, float, float]:
        """Robot ``row``'s ``(x, y, theta, v, omega)`` now (m, m, rad, m/s, rad/s)."""
        x, y, theta, v, omega = self.states[row].tolist()
        return x, y, theta, v, omega

    def __repr__(self) -> str:
        return (f"WorldView({len(self.names)} robots {list(self.names)}, "
                f"{len(self.obstacles)} obstacle shapes)")
