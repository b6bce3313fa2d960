"""The adversarial operator (``type = "adversarial"``, docs/operators.md source 4): it drives at
the nearest robot or obstacle to find contacts the filter lets happen.

It needs the world, so it is a :class:`~orchestrator.operators.base.WorldSource`: the master
gives it a :class:`~orchestrator.operators.world.WorldView` before the run. Every random draw
(the modes, their durations, the spin direction) comes from one ``numpy.random.Generator``
seeded by ``seed``, so the same seed and world give the same commands.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from orchestrator.errors import SourceError

from .base import _check_step, _is_real, _param, _positive, wrap_angle
from .human import _seed

#: The modes, in the order of their index.
MODES = ("charge", "spin", "reverse")
CHARGE, SPIN, REVERSE = range(3)
#: The next mode drawn at a switch, from the current one: (modes, probabilities). Charging is
#: drawn twice as often as each of the others: it is what makes contacts.
_NEXT = {CHARGE: ((SPIN, REVERSE), (0.5, 0.5)),
         SPIN: ((CHARGE, REVERSE), (2 / 3, 1 / 3)),
         REVERSE: ((CHARGE, SPIN), (2 / 3, 1 / 3))}


def _switch_time(value: object) -> str | None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0 and not math.isnan(value)
    return None if ok else "must be a number > 0, or inf to charge for the whole run"


def _fraction(value: object) -> str | None:
    return None if _is_real(value) and 0 <= value <= 1 else "must be a number in [0, 1]"


def _held_force(value: object) -> str | None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0 and not math.isnan(value)
    return None if ok else "must be a number > 0, or inf to judge by the speed alone"


def _held_time(value: object) -> str | None:
    return None if _is_real(value) and value >= 0 else "must be a finite number >= 0"


@dataclass(frozen=True)
class AdversarialParameters:
    """Parameters of the adversarial operator; each is a scenario key (docs/operators.md)."""

    seed: int = _param(0, "", "seed of its one random generator (modes, their durations, the spin "
                              "direction); give each robot its own", _seed)
    omega_max: float = _param(1.0, "rad/s", "largest magnitude of ω_ref (the paper's 1 rad/s): the turn rate "
                                            "on the spot and when held", _positive)
    switch_time: float = _param(3.0, "s", "mean time between mode switches (exponential intervals, whole "
                                          "steps); inf: it charges for the whole run", _switch_time)
    k_theta: float = _param(5.0, "1/s", "heading gain of the charge: ω_ref = clamp(k_theta·e, ±omega_max), "
                                        "e the bearing error to the target", _positive)
    held_speed: float = _param(0.1, "", "fraction of v_max: a measured abs(v) below held_speed·v_max while it "
                                        "drives counts as held", _fraction)
    held_force: float = _param(2.5, "N", "a haptic force magnitude at least this while it drives counts as "
                                         "held (cut); inf: the speed alone tells", _held_force)
    held_time: float = _param(0.3, "s", "held this long (whole steps), it turns toward the target at "
                                        "±omega_max, bang-bang", _held_time)

    def __post_init__(self):
        messages = [f"{name} = {value!r} {message}" for name, value, message in self.problems()]
        if messages:
            raise ValueError("invalid adversarial-operator parameters: " + "; ".join(messages))
        for f in dataclasses.fields(self):  # TOML gives 1 for 1.0: store floats
            if f.type in ("float", float):
                object.__setattr__(self, f.name, float(getattr(self, f.name)))

    def problems(self) -> list[tuple[str, object, str]]:
        """``(name, value, message)`` for every invalid field."""
        return [(f.name, getattr(self, f.name), message) for f in dataclasses.fields(self)
                if (message := f.metadata["check"](getattr(self, f.name)))]


def _adversarial_parameters_table() -> dict[str, tuple[object, str, str]]:
    return {f.name: (f.default, f.metadata["unit"], f.metadata["doc"])
            for f in dataclasses.fields(AdversarialParameters)}


class AdversarialSource:
    """Commands (m/s, rad/s) built to make contacts: see docs/operators.md, source 4.

    Each step it picks the target nearest by footprint gap (another robot's centre, or the
    nearest point of an obstacle) and, by its mode:

    - charge: v_ref = v_max, ω_ref = clamp(k_theta·e, ±omega_max) with e the bearing error
      of the target from its heading; held (below) it turns at ±omega_max toward the target;
    - spin: v_ref = 0, ω_ref = ±omega_max (the sign drawn when the spin starts);
    - reverse: v_ref = −v_max, steering its back at the target as the charge steers its front.

    It counts as held on each step it drives (charge or reverse) with the measured
    |v| < held_speed·v_max or the haptic |f| >= held_force; after held_time of consecutive
    held steps ω_ref is omega_max·sign(e) (+ for e = 0) until a step is not held. The run
    starts charging; the mode switches after exponential intervals of mean ``switch_time``
    (in whole steps, at least one), to one of the other two (:data:`_NEXT`).

    Parameters
    ----------
    params : AdversarialParameters
    v_max : float
        The robot's largest |v_ref| (m/s).
    """

    def __init__(self, params: AdversarialParameters | None = None, *, v_max: float):
        if not (math.isfinite(v_max) and v_max >= 0):
            raise ValueError(f"v_max must be finite and >= 0 (m/s), got {v_max!r}")
        self.params = AdversarialParameters() if params is None else params
        self.v_max = float(v_max)
        self.world = None
        self.row: int | None = None
        self._h = None

    # -- the protocol -------------------------------------------------------------------------

    def see(self, world, row: int) -> None:
        """Keep the run's :class:`~orchestrator.operators.world.WorldView`; ``row`` is its robot."""
        if not 0 <= row < len(world):
            raise ValueError(f"row {row} is not a robot of the world ({len(world)} robots)")
        self.world, self.row = world, int(row)
        r = float(world.footprint_radii[row])
        self._radius = r
        # the others' rows and radii, and the obstacles as Python floats: one step is a few
        # dozen float operations per neighbour, where numpy would cost a microsecond per call
        self._others = [(j, float(world.footprint_radii[j])) for j in range(len(world)) if j != row]
        obstacles = world.obstacles
        self._circles = [tuple(c) for c in obstacles.circles.tolist()]
        self._segments = []
        for ax, ay, bx, by in obstacles.segments.tolist():
            dx, dy = bx - ax, by - ay
            self._segments.append((ax, ay, dx, dy, 1.0 / (dx * dx + dy * dy)))
        self._x, self._y = world.x, world.y

    def reset(self, h: float) -> None:
        """Start the generator from ``seed`` and the run charging."""
        self._h = _check_step(h)
        if self.world is None:
            raise SourceError('an adversarial operator (type = "adversarial") needs the world: call '
                              "see(world, row) before reset, as the master does (docs/operators.md)")
        p = self.params
        self._rng = np.random.default_rng(p.seed)
        self._held_steps = max(0, math.ceil(p.held_time / self._h - 1e-9))
        self.mode = CHARGE
        self._spin_sign = 1.0
        self._held = 0
        self._k_switch: int | None = None  # set at the first call, from its k
        self._first = True

    def step(self, k: int, t: float, x: float, y: float, theta: float,
             v: float, omega: float, force: float) -> tuple[float, float]:
        """Return ``(v_ref, omega_ref)`` (m/s, rad/s) at step ``k``; see the class docstring."""
        if self._h is None:
            raise SourceError("AdversarialSource.step called before reset(h)")
        p = self.params
        if self._first:
            self._first = False
            self._k_switch = self._interval(k)
        elif self._k_switch is not None and k >= self._k_switch:
            self._switch(k)
        w_max = p.omega_max
        if self.mode == SPIN:
            self._held = 0
            return 0.0, self._spin_sign * w_max
        forward = self.mode == CHARGE
        v_ref = self.v_max if forward else -self.v_max
        target = self.target(x, y)
        if target is None:  # nothing to aim at: straight on
            e = 0.0
        else:
            heading = theta if forward else theta + math.pi
            e = wrap_angle(math.atan2(target[1] - y, target[0] - x) - heading)
        held = abs(v) < p.held_speed * self.v_max or abs(force) >= p.held_force
        self._held = self._held + 1 if held else 0
        if self._held > self._held_steps:  # held for held_time before this step, and now
            omega_ref = w_max if e >= 0.0 else -w_max
        else:
            omega_ref = min(w_max, max(-w_max, p.k_theta * e))
        return v_ref, omega_ref

    # -- what it aims at, when it switches ----------------------------------------------------

    def target(self, x: float, y: float) -> tuple[float, float] | None:
        """The point (m) it aims at from ``(x, y)``: the centre of the robot, or the nearest point
        of the obstacle, with the smallest footprint gap (robots first, then circles, then
        segments, by row, on a tie); None with neither."""
        r = self._radius
        xs, ys = self._x.tolist(), self._y.tolist()
        best, point = math.inf, None
        for j, rj in self._others:
            gap = math.hypot(xs[j] - x, ys[j] - y) - r - rj
            if gap < best:
                best, point = gap, (xs[j], ys[j])
        for cx, cy, cr in self._circles:
            gap = math.hypot(cx - x, cy - y) - cr - r
            if gap < best:
                best, point = gap, (cx, cy)  # its nearest point lies on this bearing
        for ax, ay, dx, dy, inv in self._segments:
            s = min(1.0, max(0.0, ((x - ax) * dx + (y - ay) * dy) * inv))
            qx, qy = ax + s * dx, ay + s * dy
            gap = math.hypot(qx - x, qy - y) - r
            if gap < best:
                best, point = gap, (qx, qy)
        return point

    def _interval(self, k: int) -> int | None:
        """The step of the next switch, drawn from ``k``; None when it never switches."""
        mean = self.params.switch_time
        if math.isinf(mean):
            return None
        seconds = float(self._rng.exponential(mean))
        return k + max(1, math.ceil(seconds / self._h - 1e-9))

    def _switch(self, k: int) -> None:
        modes, probabilities = _NEXT[self.mode]
        self.mode = modes[0] if float(self._rng.random()) < probabilities[0] else modes[1]
        if self.mode == SPIN:
            self._spin_sign = 1.0 if float(self._rng.random()) < 0.5 else -1.0
        self._held = 0
        self._k_switch = self._interval(k)


_ADVERSARIAL_PARAMETERS = _adversarial_parameters_table()
