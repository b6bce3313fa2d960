"""The LVCA block: v_filter from the snapshot and v_ref (docs/method.md); ω passes untouched."""
from __future__ import annotations

import numpy as np

import lvca

from ..units import COLUMN, Bus, Unit, copy_columns

_V_REF, _OMEGA_REF, _V_FILTER, _OMEGA_FILTER = (COLUMN[s] for s in ("v_ref", "omega_ref", "v_filter", "omega_filter"))


class LVCABlock(Unit):
    """The LVCA filter (docs/method.md): v_filter from the snapshot and v_ref.

    omega_filter is omega_ref, copied: LVCA never touches the angular velocity.
    With ``enabled=False`` the commands pass through (the "none" baseline).
    ``obstacles`` (an :class:`lvca.Obstacles`, or None) are the static circles and
    segments the filter also avoids (docs/method.md, "Static obstacles").

    ``variant`` is "paper" (the paper's filter exactly) or "safe" (docs/method.md, "The safe
    variant": it needs each robot's ``footprint`` radius, m, and ``braking``, an
    :class:`lvca.Braking`, and keeps a :class:`lvca.HoldState` for the run).
    """

    name = "lvca"

    def __init__(self, safety_radius, v_max, tau: float, enabled: bool = True, obstacles=None,
                 variant: str = "paper", footprint=None, braking=None):
        self.radius = np.asarray(safety_radius, dtype=float)
        self.v_max = np.asarray(v_max, dtype=float)
        self.tau = float(tau)
        self.enabled = bool(enabled)
        if variant not in ("paper", "safe"):
            raise lvca.InputError(f"LVCABlock: variant = {variant!r}: must be 'paper' or 'safe'")
        if variant == "safe" and (footprint is None or not isinstance(braking, lvca.Braking)):
            raise lvca.InputError("LVCABlock: the safe variant needs footprint (m) and braking (an lvca.Braking)")
        self.variant = variant
        self.footprint = None if footprint is None else np.asarray(footprint, dtype=float)
        self.braking = braking
        if obstacles is not None and not isinstance(obstacles, lvca.Obstacles):
            raise lvca.InputError(f"LVCABlock: obstacles must be an lvca.Obstacles or None; "
                                  f"got {type(obstacles).__name__}")
        self.obstacles = obstacles if obstacles is not None and len(obstacles) else None

    def start(self, bus: Bus, h: float, t0: float) -> None:
        c = COLUMN
        self._pos = bus.data[:, c["x"] : c["y"] + 1]
        self._theta, self._v = bus["theta"], bus["v"]
        self._v_ref, self._v_filter = bus["v_ref"], bus["v_filter"]
        self._data = bus.data
        self._inputs = (self._pos, self._theta, self._v, self._v_ref, self.radius, self.v_max, self.tau)
        if self.variant == "safe":
            n = bus.data.shape[0]
            self.state = lvca.HoldState(n)
            # checked once here, as (n,) float64 arrays: lvca_filter_safe then takes its fast path
            braking = lvca.Braking(*self.braking.arrays(n))
            full = lambda a: np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), (n,)))  # noqa: E731
            self._inputs = (self._pos, self._theta, self._v, self._v_ref, full(self.radius), full(self.v_max),
                            self.tau, h, full(self.footprint), braking, self.state, self.obstacles)
            self._filter = lvca.lvca_filter_safe
        else:
            self._filter = lvca.lvca_filter
            if self.obstacles is not None:
                self._inputs += (self.obstacles,)

    def step(self, k: int, t: float) -> None:
        if not self.enabled:  # (v_ref, omega_ref) and (v_filter, omega_filter) are adjacent
            copy_columns(self._data, _V_REF, _V_FILTER, 2)
            return
        copy_columns(self._data, _OMEGA_REF, _OMEGA_FILTER, 1)
        self._v_filter[...] = self._filter(*self._inputs)
