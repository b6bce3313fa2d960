"""The local rendering loop: a device with a ``rate`` renders the force itself, at its rate, from
the handle's own state (docs/haptics.md, "The local loop"; docs/operators.md, "A device that
renders locally").

Within each communication step the device ticks n = round(h * rate) times; at each tick it
renders

    f = -k_v (v_ref(t) - v_new received)      on the cut's side only, 0 without a cut

with v_ref(t) the handle's current command and v_new the filter's output as the station last
received it, saturates it at f_max and, with ``passivity = "tdpa"``, runs the observer and
controller at the tick on (f, q_dot). The network carries v_new (and, as before, the filter's
force, whose sign says on which side the filter cuts) instead of only the force.

The interface with the operator source is explicit: a source with ``render_locally(device)``
(the human model) is told so once, before its ``reset``; before each ``step`` the station calls
its ``receive(v_new)``; ``step``'s ``force`` is the filter's force as received; afterwards
``rendered`` gives (requested, felt, energy_min, dissipated). Any other source keeps the force
of the step, as without a rate (:mod:`.layer` renders it at h).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..units import COLUMN, Bus, Unit
from .layer import COLUMNS, configs


@dataclass(frozen=True)
class LocalDevice:
    """What a source rendering locally is told once: ``k_v`` (N*s/m), ``f_max`` (N, inf: no
    saturation), ``rate`` (Hz) and ``tdpa`` (the passivity layer at the device rate)."""

    k_v: float
    f_max: float
    rate: float
    tdpa: bool


def local_rows(scenario) -> list[int]:
    """The robots whose device renders the force locally: a device with a ``rate`` and an
    operator source that can (``render_locally``), driving that robot alone."""
    sources = [r.source for r in scenario.robots]
    rows = []
    for i, (r, c) in enumerate(zip(scenario.robots, configs(scenario))):
        s = r.source
        if c.device.rate is not None and hasattr(s, "render_locally") and sum(x is s for x in sources) == 1:
            rows.append(i)
    return rows


def renders_locally(scenario) -> bool:
    """Whether some robot's device renders locally (then the feedback packet carries v_filter)."""
    return bool(local_rows(scenario))


class SourcesWrapper(Unit):
    """A unit around the operator sources ``self.sources``: it stops them, and lends their own
    attributes (their list, their fleet) to whoever asked the sources before."""

    sources: Unit

    def stop(self) -> None:
        self.sources.stop()

    def __getattr__(self, name):
        if name == "sources":
            raise AttributeError(name)
        return getattr(self.sources, name)


class LocalStation(SourcesWrapper):
    """The operator sources ``sources`` (a SourcesBlock), where the sources of ``rows`` render
    the force locally: before each step they receive the filter's output (the ``v_filter``
    column of the bus they run on) and after it their devices' figures go into the run's bus
    ``master`` (the :data:`~.layer.COLUMNS`)."""

    def __init__(self, scenario, sources: Unit, rows: list[int], master: Bus):
        self.sources, self.rows, self._master = sources, list(rows), master
        self.name = sources.name
        cfgs = configs(scenario)
        k_v = scenario.filter.k_v
        self._objects = [scenario.robots[i].source for i in self.rows]
        self._devices = [LocalDevice(k_v, cfgs[i].device.f_max, cfgs[i].device.rate, cfgs[i].passivity == "tdpa")
                         for i in self.rows]
        self._cols = [master.columns[name] for name, _ in COLUMNS]

    def start(self, bus: Bus, h: float, t0: float) -> None:
        for source, device in zip(self._objects, self._devices):
            source.render_locally(device)  # once, before the sources' reset
        self._v_new = bus.data[:, COLUMN["v_filter"]]  # the filter's output as the station holds it
        self.sources.start(bus, h, t0)

    def step(self, k: int, t: float) -> None:
        v_new = self._v_new
        for i, source in zip(self.rows, self._objects):
            source.receive(v_new[i])
        self.sources.step(k, t)
        d, cols = self._master.data, self._cols
        for i, source in zip(self.rows, self._objects):
            req, felt, e_min, diss = source.rendered
            d[i, cols[0]], d[i, cols[1]], d[i, cols[2]], d[i, cols[3]] = req, felt, e_min, diss
