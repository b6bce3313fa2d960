"""Plant FMUs: checking them before a run, and stepping them fast during it.

This is the one boundary between the orchestrator and fmpy, one module per concern:

- :mod:`.description`: reading an FMU's model description, its interfaces and units;
- :mod:`.ports`: the roles, a robot's port mapping, :func:`check_plant_fmu` (every
  refusal at once) and :func:`mapping_warnings` (what is assumed, such as SI);
- :mod:`.start`: a robot's start pose, :func:`start_names` (which parameters hold it) and
  :func:`start_pose` (its value in SI);
- :mod:`.onboard`: the port mapping and start parameters ``lvca new --fmu`` proposes;
- :mod:`.info`: :func:`describe_fmu` for ``lvca fmu info``;
- :mod:`.validate`: fmpy's validation, our checks and a load check, for ``lvca fmu validate``;
- :mod:`.plant`: :class:`FMUPlant`, one instance stepped in place on the bus;
- :mod:`.sources`: :class:`FMUCache`, extraction, and building source-only FMUs.
"""
from .description import interfaces, once_per_process, read_description
from .info import describe_fmu
from .plant import FMUPlant
from .ports import (DEFAULT_PORTS, INPUT_ROLES, KNOWN_START_PARAMETERS, OPTIONAL_ROLES, OUTPUT_ROLES, ROLE_UNITS, PlantSpec, Port,
                    candidates, check_plant_fmu, mapping_warnings, resolve_port)
from .start import START_ROLES, guess_start, resolve_start, start_names, start_pose, start_ports
from .sources import FMUCache, compile_from_sources
from .validate import LOAD_CHECK_TIMEOUT, Findings, load_check, load_check_isolated, validate_plant, validate_plant_fmu

__all__ = [
    "DEFAULT_PORTS", "INPUT_ROLES", "KNOWN_START_PARAMETERS", "OPTIONAL_ROLES", "OUTPUT_ROLES", "ROLE_UNITS", "LOAD_CHECK_TIMEOUT",
    "FMUCache", "FMUPlant", "Findings", "PlantSpec", "Port", "START_ROLES",
    "candidates", "check_plant_fmu", "compile_from_sources", "describe_fmu", "interfaces", "load_check",
    "load_check_isolated", "mapping_warnings", "once_per_process", "read_description", "resolve_port",
    "guess_start", "resolve_start", "start_names", "start_pose", "start_ports",
    "validate_plant", "validate_plant_fmu",
]
