"""The delay in a robot's loop, from the scenario's ``delay``, ``[robots.delays]`` and ``filter.site``
(docs/delays.md)."""
from __future__ import annotations

import math

__all__ = ["loop_delay"]


def _channel_worst(channel, h: float) -> float:
    """The channel's longest delay (s): delay + jitter rounded to the step as it travels (docs/delays.md)."""
    if channel is None:
        return 0.0
    return math.floor((channel.delay + channel.jitter) / h + 0.5) * h


def loop_delay(scenario, robot) -> dict:
    """The delay in ``robot``'s loop (s), and what it is made of.

    At ``filter.site = "robot"`` the filter cuts on the true state and its output reaches the
    plant after the top-level ``delay``; the command channel only delays what the operator
    asks, which the filter then judges on fresh state. At site "operator" the filter sees the
    state the feedback channel delivered and its output travels the command channel: both
    channels' delays (with their jitter's worst) add to the top-level ``delay``.
    """
    h = scenario.h
    site = getattr(scenario.filter, "site", "robot")
    links = getattr(robot, "delays", None)
    command = _channel_worst(links.command if links else None, h)
    feedback = _channel_worst(links.feedback if links else None, h)
    loss = max(links.command.loss, links.feedback.loss) if links else 0.0
    top = float(scenario.delay)
    counted = top + (command + feedback if site == "operator" else 0.0)
    return {"site": site, "delay_s": top, "command_s": command, "feedback_s": feedback, "loss": loss,
            "counted_s": counted}
