"""Which FMU parameters set a robot's start pose: the one place that decides them.

The start pose is no part of a plant's dynamics, so the braking measurement's cache key
(:func:`~orchestrator.avoidance.measure.cache_key`) and ``lvca analyze``'s plant cases
(``analysis.fleet``, which takes these functions from here) leave those parameters out.
"""
from __future__ import annotations

import functools
from pathlib import Path

__all__ = ["robot_start_parameters", "start_parameters"]

#: The pose outputs whose initial values a start-pose parameter sets.
_POSE_ROLES = ("x", "y", "theta")


def robot_start_parameters(robot) -> frozenset[str]:
    """The names of ``robot``'s start-pose parameters: the one place that decides them.

    ``robot`` is a scenario robot (its ``plant`` a :class:`~orchestrator.fmu.PlantSpec`) or a
    PlantSpec. The scenario's ``start_parameters`` come first
    (:func:`orchestrator.fmu.start_names`); else :func:`start_parameters` of its FMU and port
    mapping, which also reads what the FMU itself declares.
    """
    spec = getattr(robot, "plant", robot)
    if spec.start is not None:
        from ...fmu import start_names

        declared = start_names(spec)
        if declared:
            return frozenset(declared.values())
    pose = tuple(spec.ports[r].variable if r in spec.ports else r for r in _POSE_ROLES)
    return start_parameters(Path(spec.fmu).resolve(), pose)


@functools.lru_cache(maxsize=None)
def start_parameters(fmu: Path, pose: tuple[str, str, str] = _POSE_ROLES) -> frozenset[str]:
    """The FMU's start-pose parameters, given the variables of its x, y, theta outputs ``pose``.

    The first set of KNOWN_START_PARAMETERS (our plants' names) whose x and y the FMU has (the
    names of that set it has); else what the FMU declares in its ModelStructure: for each pose
    output, the parameters its initial value depends on (``<InitialUnknown dependencies>``) that
    no other initial unknown depends on (so a parameter shared by x and y, such as an offset of
    the reference point, or one of the speed, is dynamics, not start). None if neither tells.
    """
    from ...fmu import KNOWN_START_PARAMETERS, read_description

    md, _ = read_description(fmu)
    if md is None:
        return frozenset()
    names = {v.name for v in md.modelVariables if v.causality == "parameter"}
    for known in KNOWN_START_PARAMETERS:
        if known["x"] in names and known["y"] in names:
            return frozenset(n for n in known.values() if n in names)
    depends: dict[str, set[str] | None] = {}
    for unknown in md.initialUnknowns:
        deps = unknown.dependencies  # None: undeclared, it may depend on anything
        depends[unknown.variable.name] = (None if deps is None else
                                          {d.name for d in deps if d.causality == "parameter"})
    if any(d is None for d in depends.values()):
        return frozenset()
    start = set()
    for variable in pose:
        own = depends.get(variable) or set()
        others = set().union(*(d for v, d in depends.items() if v != variable))
        start |= own - others
    return frozenset(start)
