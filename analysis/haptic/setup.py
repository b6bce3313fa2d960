"""A scenario robot's haptic loop: its handle and arm, its step, its site and its delays.

What the analysis assumes (docs/haptics.md, "The loop"): at the wall the filter's cut holds
v_filter at the bound the obstacle sets, which does not depend on v_ref, so the plant is not
in the force loop (its position moves the bound only as slowly as the robot creeps); the
loop is the handle → v_ref → (command channel) → f → (feedback channel) → handle. The
operator's ``reaction_delay`` delays what the person decides, not the force, so it is not
in the loop either.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from orchestrator.haptics import device_for, haptic_for
from orchestrator.haptics.local import local_rows
from orchestrator.operators import HumanOperator, HumanParameters

from ..errors import AnalysisError
from .arms import Arm
from .loop import HandleLoop

__all__ = ["RobotLoop", "robot_loop", "steps"]

#: The delays each way (s) every analysis lists, besides the scenario's own.
DELAYS_EACH_WAY = (0.0, 0.010, 0.025, 0.050, 0.100, 0.200, 0.500)

#: What "each way" means at each filter site (also written into haptic.json).
EACH_WAY = {
    "robot": ("site \"robot\": the filter and the force are computed beside the robot; the command v_ref "
              "travels over the command channel and the force returns over the feedback channel, so the "
              "force loop's round trip is command + feedback delay, and 'each way' is that delay on both "
              "channels"),
    "local": ("a local rendering loop: the device renders the force itself at its rate from the handle's own "
              "command, f = -k_v (v_ref(t) - v_new received); the network carries v_new, which the cut holds at "
              "the wall, so the force loop is local (round trip 0 whatever the channels) at the device's tick, "
              "and the delay each way acts on v_new only"),
    "operator": ("site \"operator\": the filter and the force are computed at the operator station, so the "
                 "force loop is local (round trip 0 whatever the channels); the delay each way acts on the "
                 "filter's view of the robot (feedback) and on the way to the plant (command), not on the "
                 "force"),
}

PLANT_ASSUMPTION = ("at the wall the filter's cut holds v_filter at the obstacle's bound, which does not depend "
                    "on v_ref: the plant (its v loop) is not in the force loop, for any plant FMU; the bound "
                    "moves only as the robot creeps, far slower than the handle")


def steps(delay: float, h: float) -> int:
    """A constant channel delay (s) in whole steps, rounded as the run does (docs/delays.md)."""
    return math.floor(delay / h + 0.5)


@dataclass(frozen=True)
class RobotLoop:
    """What the analysis of one robot starts from.

    ``params`` are the operator model's (or the defaults', ``modelled`` False); ``site`` the
    filter site; ``command_s`` / ``feedback_s`` the channels' nominal constant delays (s, the
    delay plus the jitter where a ``buffer`` holds the channel there), ``jitter_s`` their
    jitter (s) where not buffered.
    """

    name: str
    params: HumanParameters | None
    defaults: dict
    modelled: bool
    operator_type: str
    h: float
    k_v: float
    site: str
    method: str
    command_s: float
    feedback_s: float
    jitter_s: tuple[float, float]
    loss: tuple[float, float]
    #: the robot's [haptic] settings (docs/haptics.md, Passivity and Devices), as haptic.json shows them
    haptic: dict = dataclasses.field(default_factory=dict)
    #: the device's rate (Hz) where it renders the force locally (docs/haptics.md, "The local loop"), else None
    local_rate: float | None = None

    @property
    def local(self) -> bool:
        """Whether the force loop is local: site "operator", or a device rendering at its own rate."""
        return self.site == "operator" or self.local_rate is not None

    @property
    def loop_kind(self) -> str:
        """Which loop is analysed: "local" (the device's own), "operator" or "robot" (the site's)."""
        return "local" if self.local_rate is not None else self.site

    @property
    def loop_step(self) -> float:
        """The step (s) the force is held over: the device's tick h / round(h * rate) where it
        renders locally (as the run ticks it), else h."""
        if self.local_rate is None:
            return self.h
        return self.h / max(1, round(self.h * self.local_rate))

    def signature(self) -> str:
        """What the analysis depends on, without the robot's name, goal or seed: robots with
        equal signatures share one analysis."""
        handle = tuple(self.handle(k) for k in ("m_d", "b_d", "g", "k_h", "b_h", "reaction_delay"))
        return repr((handle, self.modelled, self.operator_type, self.h, self.k_v, self.site, self.method,
                     self.command_s, self.feedback_s, self.jitter_s, self.loss, sorted(self.haptic.items()),
                     self.local_rate))

    def handle(self, key: str) -> float:
        return float(getattr(self.params, key) if self.params is not None else self.defaults[key])

    def default_arm(self) -> Arm:
        """The operator model's own arm: K = k_h, B = b_h, no mass of its own."""
        source = ("the operator model's own k_h, b_h" if self.modelled else
                  f"HumanParameters defaults (the operator is {self.operator_type!r}, not a human model)")
        return Arm("default", 0.0, self.handle("b_h"), self.handle("k_h"), source)

    def loop(self, arm: Arm) -> HandleLoop:
        """The handle held by ``arm``: mass m_d + M, damping B + b_d, stiffness K."""
        return HandleLoop(self.handle("m_d") + arm.mass, arm.damping + self.handle("b_d"), arm.stiffness,
                          self.handle("g"), self.loop_step)

    def round_trip_steps(self, each_way: float | None = None) -> int:
        """The force loop's round trip in whole steps: both channels ``each_way`` (s), or the
        scenario's own; 0 where the loop is local (site "operator", or a device rendering locally)."""
        if self.local:
            return 0
        if each_way is None:
            return steps(self.command_s, self.h) + steps(self.feedback_s, self.h)
        return 2 * steps(each_way, self.h)

    def jitter_round_trip_steps(self) -> int:
        """The scenario's round trip (steps) with every packet at its largest jitter."""
        if self.local:
            return 0
        return (steps(self.command_s + self.jitter_s[0], self.h)
                + steps(self.feedback_s + self.jitter_s[1], self.h))


def _handle_defaults() -> dict:
    return {f.name: f.default for f in dataclasses.fields(HumanParameters)
            if f.default is not dataclasses.MISSING}


def _haptic(scenario, name: str) -> dict:
    """The passivity layer and device of robot ``name``, and what the analysis makes of them."""
    config = haptic_for(scenario, name)
    device = config.device
    out = {"passivity": config.passivity, "device": device.name,
           "f_max_N": device.f_max if math.isfinite(device.f_max) else None,
           "rate_Hz": device.rate}
    notes = []
    if config.passivity != "none":
        notes.append(f"the bounds are those of the force without the {config.passivity!r} passivity layer, "
                     "which acts on the force when the loop would generate energy")
    if math.isfinite(device.f_max):
        notes.append(f"the device saturates at {device.f_max:g} N: that bounds an oscillation's swing, "
                     "not where it starts")
    out["note"] = "; ".join(notes)
    return out


def robot_loop(scenario, name: str, h: float | None = None) -> RobotLoop:
    """The loop of robot ``name`` of a loaded ``scenario``, at the scenario's step or ``h`` (s)."""
    robots = {r.name: r for r in scenario.robots}
    if name not in robots:
        raise AnalysisError(f"--robot {name!r}: no such robot in {scenario.path}; its robots are "
                            + ", ".join(repr(n) for n in robots))
    r = robots[name]
    source = r.source
    kind = str(r.operator.get("type", "?")) if isinstance(r.operator, dict) else "?"
    params = source.params if isinstance(source, HumanOperator) else None
    d = r.delays
    command = d.command if d is not None else None
    feedback = d.feedback if d is not None else None

    def held(ch) -> tuple[float, float]:
        if ch is None:
            return 0.0, 0.0
        # a buffered channel (docs/delays.md) holds every packet at delay + jitter
        if ch.buffer:
            return ch.delay + ch.jitter, 0.0
        return ch.delay, ch.jitter

    (c_s, c_j), (f_s, f_j) = held(command), held(feedback)
    rate = device_for(scenario, name).rate if list(robots).index(name) in local_rows(scenario) else None
    if h is not None and not (math.isfinite(h) and h > 0):
        raise AnalysisError(f"--step {h!r}: the communication step must be a finite number of seconds > 0")
    return RobotLoop(name=name, params=params, defaults=_handle_defaults(), modelled=params is not None,
                     operator_type=kind, h=scenario.h if h is None else float(h), haptic=_haptic(scenario, name),
                     k_v=scenario.filter.k_v, site=scenario.filter.site,
                     method=scenario.filter.method, command_s=c_s, feedback_s=f_s, jitter_s=(c_j, f_j),
                     loss=(command.loss if command else 0.0, feedback.loss if feedback else 0.0),
                     local_rate=rate)
