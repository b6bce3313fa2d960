"""What the parser is handed from above: the checks that need an FMU, and the operator sources.

The data model reads and checks a scenario as data (:func:`~.load.parse_scenario`). Whether
each robot's plant FMU fits its ports and parameters, where its start pose is, and the
operator source each ``[robots.operator]`` table builds are known only to the floors above
(``orchestrator.fmu``, ``orchestrator.operators``); ``orchestrator.load.load_scenario`` hands
them in through these two interfaces (docs/architecture.md).
"""
from __future__ import annotations

from pathlib import Path
from typing import Protocol

from ..errors import Problem
from .plant import PlantSpec


class PlantChecks(Protocol):
    """The checks of a robot's plant FMU against its model description."""

    def problems(self, spec: PlantSpec, fmu: str, prefix: str) -> list[tuple[str, object, str]]:
        """Why ``spec.fmu`` cannot serve ``spec`` (written ``fmu`` in the file): (key, value, message)
        each, the keys under ``prefix`` (``robots[1].``), the messages without the robot's name."""

    def start(self, spec: PlantSpec):
        """Where the plant starts, for the loader's obstacle checks: None if its FMU cannot be read;
        else (found, defaults): ``found`` is ((x, y) in m or None, (the x and y parameters' names))
        when its start parameters are known, None when not, and ``defaults`` the FMU's parameter
        start values by name (what our plants' names read when the robot gives none)."""


class SourceBuilder(Protocol):
    """Builds a robot's operator source from its ``[robots.operator]`` table."""

    def __call__(self, operator: dict, *, scenario_file: Path, key: str, v_max: float,
                 goal_default) -> tuple[object, list[Problem]]:
        """(the source or None, its problems); ``v_max`` in m/s, ``goal_default`` (x, y) in m or None."""
