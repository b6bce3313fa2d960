"""Scenarios: a TOML file (or a dict) describing the robots, their plants and operators, and the run.

This is the data model, the floor at the bottom of the orchestrator: it imports only the
standard library, numpy, ``lvca``, ``orchestrator.errors`` and ``orchestrator.units``
(docs/architecture.md). :func:`parse_scenario` reads and validates one into a :class:`Scenario`
(:mod:`.load`) as data; ``orchestrator.load_scenario`` adds the checks of the plant FMUs and
builds the operator sources, which it hands in (:mod:`.hooks`). The keys, with type, unit,
default and meaning, are in :mod:`.keys` and ``docs/scenario.md``; :mod:`.plant` holds the
port roles, :class:`~.plant.Port` and :class:`~.plant.PlantSpec`; :mod:`.world` the
``[[obstacles]]`` and the ``arena``; :mod:`.toml` writes values and scenario dicts as TOML;
:mod:`.layouts` writes the starting scenarios of ``lvca new``.
"""
from .fmus import FMUS_PLACEHOLDER, fmus_folder, resolve_fmu
from .keys import (FILTER_KEYS, FILTER_METHODS, ISOLATION_MODES, MERGED_KEYS, NAME_PATTERN, OUTPUT_FORMATS,
                   ROBOT_KEYS, TOP_KEYS, Key)
from .load import (DICT_FILE, FilterConfig, RobotConfig, Scenario, merge_defaults, ordinal, parse_scenario,
                   robot_label)
from .plant import PlantSpec, Port
from .toml import TomlValueError, dumps, toml_value
from .world import Arena, Shape, World, read_world

__all__ = [
    "DICT_FILE", "FILTER_KEYS", "FILTER_METHODS", "FMUS_PLACEHOLDER", "ISOLATION_MODES", "MERGED_KEYS",
    "NAME_PATTERN", "OUTPUT_FORMATS", "ROBOT_KEYS", "TOP_KEYS", "FilterConfig", "Key", "PlantSpec", "Port",
    "RobotConfig", "Scenario", "TomlValueError", "dumps", "fmus_folder", "merge_defaults", "ordinal",
    "parse_scenario", "resolve_fmu", "robot_label", "toml_value", "Arena", "Shape", "World", "read_world",
]
