"""Test-only: every attribute of our model description reader's result against fmpy's."""
from __future__ import annotations

import attrs

from orchestrator.fmu import modelxml

#: attributes that point at a variable: compared by name and value reference (no cycles)
_VARIABLE_LINKS = {"derivative", "alias", "variable"}


def differences(ours, theirs, where: str = "md") -> list[str]:
    """Where ``ours`` (a modelxml record) differs from ``theirs`` (fmpy's), as "path: a != b"."""
    out: list[str] = []
    _compare(ours, theirs, where, out)
    return out


def _variable_key(v):
    return None if v is None else (type(v).__name__, v.name, v.valueReference)


def _compare(a, b, where, out):
    if isinstance(a, modelxml._Record):
        if not attrs.has(type(b)):
            out.append(f"{where}: {type(a).__name__} against {type(b).__name__}")
            return
        names = [f.name for f in attrs.fields(type(b))]
        missing = [n for n in names if n not in a._defaults and not hasattr(type(a), n)]
        if missing:
            out.append(f"{where}: {type(a).__name__} lacks fmpy's fields {missing}")
        if {"Description": "ModelDescription"}.get(type(a).__name__, type(a).__name__) != type(b).__name__:
            out.append(f"{where}: class {type(a).__name__} against {type(b).__name__}")
        for name in names:
            if name == "buildConfigurations":
                continue  # compared by the test itself (fmpy reads FMI 3's from another file)
            x, y = getattr(a, name), getattr(b, name)
            here = f"{where}.{name}"
            if name in _VARIABLE_LINKS or (name in ("dependencies", "clocks") and isinstance(y, list)
                                           and y and hasattr(y[0], "valueReference")):
                xs = [_variable_key(v) for v in x] if isinstance(x, list) else _variable_key(x)
                ys = [_variable_key(v) for v in y] if isinstance(y, list) else _variable_key(y)
                if xs != ys:
                    out.append(f"{here}: {xs!r} != {ys!r}")
                continue
            _compare(x, y, here, out)
        if hasattr(b, "_python_type") or hasattr(a, "_python_type") and a._python_type is not None:
            if getattr(a, "_python_type", None) != getattr(b, "_python_type", None):
                out.append(f"{where}._python_type: {a._python_type!r} != {getattr(b, '_python_type', None)!r}")
        return
    if isinstance(b, (list, tuple)):
        if type(a) is not type(b) or len(a) != len(b):
            out.append(f"{where}: {a!r} != {b!r}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            _compare(x, y, f"{where}[{i}]", out)
        return
    if type(a) is not type(b) or a != b:
        out.append(f"{where}: {a!r} ({type(a).__name__}) != {b!r} ({type(b).__name__})")
