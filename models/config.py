"""A model folder's ``config.h`` and model descriptions: the value references they define.

The bottom of ``models/``: the build (:mod:`models.build`), the LVCA FMU's generator
(:mod:`models.lvca_fmu`) and the reference runs (:mod:`models.reference`) import it, and it
imports nothing of the project. A model folder (``models/<Name>/``) holds ``config.h``
(``MODEL_IDENTIFIER``, ``INSTANTIATION_TOKEN`` and the ``vr_<name> = <n>,`` value
references), ``model.c``, and a description per FMI version, ``FMI2.xml`` and ``FMI3.xml``.
"""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

#: the folder of the model folders (models/ itself)
MODELS_DIR = Path(__file__).resolve().parent
#: the FMI versions every model folder describes (FMI2.xml, FMI3.xml)
FMI_VERSIONS = (2, 3)

VR_ENTRY = re.compile(r"^\s*vr_(\w+)\s*=\s*(\d+)\s*,", re.MULTILINE)
TOKEN = re.compile(r'#define\s+INSTANTIATION_TOKEN\s+"([^"]+)"')
IDENTIFIER = re.compile(r"#define\s+MODEL_IDENTIFIER\s+(\w+)")
#: a per-robot field of a config.h with robot blocks: ``ro_<field> = <offset>,``
ROBOT_FIELD = re.compile(r"^\s*ro_(\w+)\s*=\s*(\d+)\s*,?", re.MULTILINE)


class BuildError(RuntimeError):
    """A model's sources are inconsistent, or compiling them failed."""


def define(text: str, name: str) -> int | None:
    """The whole number of ``#define <name> <n>`` in a config.h's text, or None."""
    found = re.search(rf"#define\s+{name}\s+(\d+)", text)
    return int(found.group(1)) if found else None


def obstacle_layout(config: str) -> dict:
    """The obstacle block of a config.h (the LVCA FMU's, after its robot blocks): ``{"counts":
    {name: vr}, "circle": {(c, field): vr}, "segment": {(s, field): vr}, "fields": {"circle":
    {co_ names}, "segment": {so_ names}}}``, c and s 1-based; empty without N_CIRCLES."""
    keys = ("N_ROBOTS", "ROBOT_BASE", "ROBOT_STRIDE", "N_CIRCLES", "N_SEGMENTS", "CIRCLE_STRIDE", "SEGMENT_STRIDE")
    n, base, stride, nc, ns, cs, ss = (define(config, key) for key in keys)
    if None in (n, base, stride, nc, ns, cs, ss):
        return {"counts": {}, "circle": {}, "segment": {}, "fields": {"circle": set(), "segment": set()}}
    at = base + stride * n
    circle_base = at + 2
    segment_base = circle_base + cs * nc
    circle = {name: int(k) for name, k in re.findall(r"^\s*co_(\w+)\s*=\s*(\d+)", config, re.MULTILINE)}
    segment = {name: int(k) for name, k in re.findall(r"^\s*so_(\w+)\s*=\s*(\d+)", config, re.MULTILINE)}
    return {"counts": {"n_circles": at, "n_segments": at + 1},
            "circle": {(c, f): circle_base + cs * (c - 1) + k for c in range(1, nc + 1) for f, k in circle.items()},
            "segment": {(s, f): segment_base + ss * (s - 1) + k for s in range(1, ns + 1)
                        for f, k in segment.items()},
            "fields": {"circle": set(circle), "segment": set(segment)}}


def config_value_references(model: str, folder: Path | None = None) -> dict[str, int]:
    """``{name: value reference}`` from the ``vr_<name> = <n>,`` entries of config.h.

    A config.h with per-robot blocks (``N_ROBOTS``, ``ROBOT_BASE``,
    ``ROBOT_STRIDE`` and ``ro_<field> = <k>,`` entries, as models/LVCA has)
    also gives ``robot<i>.<field>`` = ROBOT_BASE + ROBOT_STRIDE (i - 1) + k
    for i = 1..N_ROBOTS.
    """
    text = ((folder or MODELS_DIR / model) / "config.h").read_text()
    result = {name: int(vr) for name, vr in VR_ENTRY.findall(text)}
    n, base, stride = (define(text, key) for key in ("N_ROBOTS", "ROBOT_BASE", "ROBOT_STRIDE"))
    if None not in (n, base, stride):
        for i in range(1, n + 1):
            for field, k in ROBOT_FIELD.findall(text):
                result[f"robot{i}.{field}"] = base + stride * (i - 1) + int(k)
    obstacles = obstacle_layout(text)
    result |= obstacles["counts"]
    for kind in ("circle", "segment"):
        result |= {f"{kind}{i}.{field}": vr for (i, field), vr in obstacles[kind].items()}
    return result


def description_value_references(description: Path) -> list[tuple[str, int]]:
    """``[(name, value reference)]`` in the order of ModelVariables."""
    root = ET.parse(description).getroot()
    variables = root.find("ModelVariables")
    if variables is None:
        return []
    return [(v.get("name"), int(v.get("valueReference"))) for v in variables]
