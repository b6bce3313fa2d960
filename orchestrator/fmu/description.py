"""Reading an FMU's model description: the file, its interfaces, its variables' units."""
from __future__ import annotations

import os
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

from .modelxml import Description, parse_description

if TYPE_CHECKING:  # fmpy's reader is imported only for what ours leaves to it (modelxml.py)
    from fmpy.model_description import ModelDescription

#: FMI types a role can be mapped to (FMI 2, FMI 3).
REAL_TYPES = ("Real", "Float64")
#: base units of the FMI UnitDefinitions, in the order they are shown
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

_DIMENSION_NAMES = {frozenset(d.items()): name for d, name in (
    ({}, "dimensionless"), ({"m": 1}, "a length"), ({"rad": 1}, "an angle"), ({"s": 1}, "a time"),
    ({"m": 1, "s": -1}, "a speed"), ({"rad": 1, "s": -1}, "an angular rate"), ({"s": -1}, "a rate"),
    ({"m": 1, "s": -2}, "an acceleration"), ({"kg": 1}, "a mass"))}
_SHOWN = ("kg", "m", "rad", "s", "A", "K", "mol", "cd")


def read_description(path: Path) -> tuple[ModelDescription | Description | None, list[str]]:
    """Read an FMU's model description; return it and the problems found.

    The description is read by :func:`~orchestrator.fmu.modelxml.parse_description` (the
    standard library, the attributes of fmpy's ``ModelDescription``); what that reader leaves
    to fmpy (FMI 1.0, a description it does not read the same way, one fmpy refuses) is read
    by ``fmpy.read_model_description(path, validate=False)``, with fmpy's own errors.
    """
    path = Path(path)
    if not path.exists():
        return None, [f"the FMU file {str(path)!r} does not exist; fix the path, or for one of the project's own "
                      "FMUs write it as {fmus}/2.0/<Model>.fmu (`python -m models.build --where` prints that folder, "
                      "`python -m models.build` builds it)"]
    if not zipfile.is_zipfile(path):
        return None, [f"{str(path)!r} is not a zip archive, so it is not an FMU; export it again from your tool"]
    try:
        md = load_description(path)
    except Exception as exc:  # fmpy raises bare exceptions for malformed XML
        return None, [f"{str(path)!r} has no readable modelDescription.xml ({exc}); export it again"]
    return md, []


_BUILD = "sources/buildDescription.xml"


def load_description(path: Path):
    """The model description of the FMU file ``path`` (our reader, else fmpy's); raise what
    fmpy raises for one it cannot read."""
    try:
        with zipfile.ZipFile(path) as zf:
            data = zf.read("modelDescription.xml")
            build = zf.read(_BUILD) if _BUILD in zf.namelist() else None
        return parse_description(data, str(path), build)
    except Exception:  # Unsupported, or anything else ours does not read as fmpy would: fmpy's answer
        import fmpy

        return fmpy.read_model_description(str(path), validate=False)


#: supported_platforms by (path, size, mtime): a fleet's robots share their FMU file
_PLATFORMS: dict[tuple, list[str]] = {}


def supported_platforms(path: Path) -> list[str]:
    """``fmpy.supported_platforms(path)`` (``"linux64"``, ``"c-code"``...), listed once per FMU
    file and version of it, not once per robot."""
    try:
        st = os.stat(path)
        key = (str(path), st.st_size, st.st_mtime_ns, st.st_ino)
    except OSError:
        key = None
    if key is None or key not in _PLATFORMS:
        import fmpy

        found = fmpy.supported_platforms(str(path))
        if key is None:
            return found
        _PLATFORMS[key] = found
    return list(_PLATFORMS[key])


def interfaces(md: ModelDescription) -> list[str]:
    """The FMI interfaces the FMU implements, by name."""
    return [name for name, part in (("Co-Simulation", md.coSimulation), ("Model Exchange", md.modelExchange),
                                    ("Scheduled Execution", md.scheduledExecution)) if part is not None]


def once_per_process(md: ModelDescription) -> bool:
    """Whether the FMU's Co-Simulation interface allows only one instance per process."""
    return bool(md.coSimulation is not None and md.coSimulation.canBeInstantiatedOnlyOncePerProcess)


def unit_of(md: ModelDescription, var) -> tuple[str | None, object]:
    """The variable's unit name and its fmpy BaseUnit (None if not defined)."""
    name = var.unit or (var.declaredType.unit if var.declaredType is not None else None)
    if not name:
        return None, None
    for u in md.unitDefinitions:
        if u.name == name:
            return name, u.baseUnit
    return name, None


def exponents(base) -> dict[str, int]:
    """The non-zero base-unit exponents of an fmpy BaseUnit, e.g. {"m": 1, "s": -1}."""
    return {k: getattr(base, k) for k in BASE_UNITS if getattr(base, k)}


def dimension_name(dims: dict[str, int]) -> str:
    """A readable name of a dimension, e.g. "a speed (m.s-1)"."""
    dims = {k: e for k, e in dims.items() if e}
    text = ".".join(k if dims[k] == 1 else f"{k}{dims[k]}" for k in _SHOWN if k in dims) or "1"
    name = _DIMENSION_NAMES.get(frozenset(dims.items()))
    return f"{name} ({text})" if name and dims else name or f"dimension {text}"


def is_scalar(var) -> bool:
    """False for an FMI 3 array variable (one with <Dimension> elements)."""
    return not var.dimensions
