"""A person's commands from an operator station (``type = "live"``, docs/live.md).

The source only reads: the station's thread puts each command on the run's
:class:`~orchestrator.live.board.Board`, and :meth:`LiveSource.step` takes, at each step,
the latest one received before it (zero-order hold; (0, 0) after the dead-man time or
once the station let go). The board is attached by ``lvca live``
(:func:`orchestrator.live.session.run_live`); without one the source refuses to run.
"""
from __future__ import annotations

from dataclasses import dataclass

from orchestrator.errors import SourceError

from .base import _check_step, _positive

_LIVE_PARAMETERS = {
    "dead_man": (0.5, "s", "time without a command after which v_ref and omega_ref fall to 0"),
    "omega_max": (1.0, "rad/s", "largest |omega_ref| a station may command; beyond it the value is clamped "
                                "and counted (v_ref is clamped to the robot's v_max)"),
}
#: s without a command after which a live robot's v_ref and omega_ref fall to 0
DEAD_MAN = _LIVE_PARAMETERS["dead_man"][0]


@dataclass(frozen=True)
class LiveLimits:
    """What a live robot accepts: |v_ref| <= v_max (m/s), |omega_ref| <= omega_max (rad/s);
    ``dead_man`` (s) without a command brings both to 0. The seat limits of the run's
    :class:`~orchestrator.live.board.Board`."""

    v_max: float
    omega_max: float
    dead_man: float = DEAD_MAN


class LiveSource:
    """Commands (m/s, rad/s) of a person at an operator station.

    Parameters
    ----------
    v_max : float
        The robot's largest |v_ref| (m/s); a station's v_ref beyond it is clamped.
    omega_max : float
        Largest |omega_ref| (rad/s); beyond it the value is clamped.
    dead_man : float
        s without a command after which both commands fall to 0.
    """

    def __init__(self, v_max: float, omega_max: float = _LIVE_PARAMETERS["omega_max"][0],
                 dead_man: float = _LIVE_PARAMETERS["dead_man"][0]):
        self.v_max, self.omega_max, self.dead_man = float(v_max), float(omega_max), float(dead_man)
        self.board = None
        self.robot: str | None = None

    @property
    def limits(self):
        """The :class:`LiveLimits` of this robot's seat."""
        return LiveLimits(self.v_max, self.omega_max, self.dead_man)

    def attach(self, board, robot: str) -> None:
        """Read ``robot``'s commands from ``board`` (a :class:`~orchestrator.live.board.Board`)."""
        self.board, self.robot = board, robot
        self._take, self._clock = board.take, board.clock

    def reset(self, h: float) -> None:
        """Check that a board is attached; the board holds all state."""
        _check_step(h)
        if self.board is None:
            raise SourceError("a live operator (type = \"live\") is driven by a person at an operator station: "
                              "run the scenario with `lvca live SCENARIO`, or run the replay.toml of a live "
                              "run's folder with `lvca run`")

    def step(self, k: int, t: float, x: float, y: float, theta: float,
             v: float, omega: float, force: float) -> tuple[float, float]:
        """The station's latest command (m/s, rad/s) received before the step's release, held."""
        now = self.board.released
        return self._take(self.robot, k, self._clock() if now is None else now)


def live_robots(scenario) -> list[str]:
    """The names of the robots of ``scenario`` driven by a person (a :class:`LiveSource`)."""
    return [r.name for r in scenario.robots if isinstance(r.source, LiveSource)]


def _live_problems(values: dict) -> dict[str, str]:
    """What is wrong with each given live key (key -> message)."""
    return {name: message + f" ({_LIVE_PARAMETERS[name][1]})" for name, value in values.items()
            if (message := _positive(value))}
