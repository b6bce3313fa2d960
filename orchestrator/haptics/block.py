"""Where the device's layer runs in a run's schedule (docs/haptics.md, "Passivity").

The layer belongs to the operator station, where the handle is. Where the force loop is local
(no link, or the filter at site "operator") the haptic block computes the force there and the
layer renders it at once, so the bus's ``force`` column is the force felt. At site "robot" with
links the force is computed beside the robot and travels back over the feedback channel: the
layer then renders what arrives, just before the operator sources read it
(:class:`StationLayer`), and ``force`` stays the force computed at the robot
(docs/delays.md); ``force_felt`` is the force felt in both cases.
"""
from __future__ import annotations

from ..units import Bus, HapticBlock, Unit
from .layer import HandleLayer, extra_columns
from .local import LocalStation, SourcesWrapper, local_rows


class StationLayer(SourcesWrapper):
    """The operator sources ``sources``, with the devices' ``layer`` rendering the force that
    reached the station (the bus's ``force`` column, in place) before they read it."""

    def __init__(self, sources: Unit, layer: HandleLayer):
        self.sources, self.layer = sources, layer
        self.name = sources.name

    def start(self, bus: Bus, h: float, t0: float) -> None:
        self._force, self._v_ref = bus["force"], bus["v_ref"]  # v_ref: the commands of the step before
        self.layer.start(h)
        self.sources.start(bus, h, t0)

    def step(self, k: int, t: float) -> None:
        self.layer.render(self._force, self._v_ref)
        self.sources.step(k, t)


def station_at_robot(scenario) -> bool:
    """Whether the force is computed beside the robot and reaches the station over a link
    (orchestrator.delays.wire_blocks: site "robot" and some robot with ``delays``)."""
    return scenario.filter.site == "robot" and any(r.delays is not None for r in scenario.robots)


def haptic_units(scenario, sources: Unit, bus: Bus) -> tuple[Unit, Unit]:
    """The operator sources and the haptic block of a run on ``bus`` (made with
    ``extra=extra_columns(scenario)``): unchanged, and the plain :class:`HapticBlock`, when no
    robot has a layer or a saturating device."""
    if not extra_columns(scenario):
        return sources, HapticBlock(scenario.filter.k_v)
    local = local_rows(scenario)
    if local:  # these devices render the force themselves, at their rate (docs/haptics.md)
        sources = LocalStation(scenario, sources, local, bus)
    layer = HandleLayer(scenario, bus, tuple(local))
    if station_at_robot(scenario):
        return StationLayer(sources, layer), HapticBlock(scenario.filter.k_v)
    return sources, HapticBlock(scenario.filter.k_v, layer)
