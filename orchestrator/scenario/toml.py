"""Writing scenario values and whole scenario dicts as TOML that ``tomllib`` reads back equal.

Floats are written with ``repr`` (round-trip precision; ``inf``, ``-inf``, ``nan``), strings as
basic strings with every control character escaped, tables as ``[a.b]`` and lists of tables as
``[[a]]`` down to :data:`HEADER_DEPTH`, deeper ones and tables inside lists as inline tables.
"""
from __future__ import annotations

import math
import re

__all__ = ["TomlValueError", "dumps", "toml_key", "toml_value"]

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
_ESCAPES = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


class TomlValueError(TypeError):
    """A value TOML cannot hold (None, an object...); ``key`` is its dotted key."""

    def __init__(self, key: str, value, reason: str = ""):
        self.key = key
        self.value = value
        self.reason = reason or (f"cannot write {value!r} as TOML (TOML has strings, numbers, booleans, "
                                 "lists and tables; leave a key out for its default)")
        super().__init__(f"{key or '<value>'}: {self.reason}")


def _string(text: str) -> str:
    out = []
    for ch in text:
        code = ord(ch)
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif code < 0x20 or code == 0x7F:
            out.append(f"\\u{code:04x}")
        elif code > 0x7F:  # ASCII output, as json.dumps writes it
            out.append(f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_key(key: str, where: str = "") -> str:
    """A table key, bare when TOML allows it, else quoted; ``where`` is its table, for the error."""
    if not isinstance(key, str):
        raise TomlValueError(_join(where, repr(key)), key, f"a key must be a string, not {type(key).__name__}")
    return key if _BARE_KEY.fullmatch(key) else _string(key)


def toml_value(value, key: str = "") -> str:
    """A Python value written as one TOML value (tables inline), floats with round-trip precision."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        if not -2**63 <= value < 2**63:
            raise TomlValueError(key, value)
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return "nan" if math.isnan(value) else repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v, f"{key}[{i}]") for i, v in enumerate(value)) + "]"
    if isinstance(value, dict):
        items = ", ".join(f"{toml_key(k, key)} = {toml_value(v, _join(key, k))}" for k, v in value.items())
        return "{ " + items + " }" if items else "{}"
    raise TomlValueError(key, value)


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else str(key)


def _is_table_list(value) -> bool:
    return isinstance(value, (list, tuple)) and bool(value) and all(isinstance(v, dict) for v in value)


#: Tables and lists of tables deeper than this are written inline: ``[robots.operator]`` holds
#: ``v_ref = [{type = "step", ...}]``, as a person writes it.
HEADER_DEPTH = 2


def _table(lines: list[str], path: list[str], table: dict, key: str, header: str | None) -> None:
    deep = len(path) >= HEADER_DEPTH
    plain = [(k, v) for k, v in table.items() if deep or not (isinstance(v, dict) or _is_table_list(v))]
    subtables = [] if deep else [(k, v) for k, v in table.items() if isinstance(v, dict)]
    arrays = [] if deep else [(k, v) for k, v in table.items() if _is_table_list(v)]
    if header is not None and (header.startswith("[[") or plain or not (subtables or arrays)):
        if lines:
            lines.append("")
        lines.append(header)
    for k, v in plain:
        lines.append(f"{toml_key(k, key)} = {toml_value(v, _join(key, k))}")
    for k, v in subtables:
        sub = path + [toml_key(k, key)]
        _table(lines, sub, v, _join(key, k), "[" + ".".join(sub) + "]")
    for k, v in arrays:
        sub = path + [toml_key(k, key)]
        for i, item in enumerate(v):
            _table(lines, sub, item, f"{_join(key, k)}[{i}]", "[[" + ".".join(sub) + "]]")


def dumps(document: dict) -> str:
    """A whole TOML document (str) for ``document`` (a scenario dict); ``tomllib.loads`` gives it back equal
    (tuples come back as lists; floats round-trip exactly, ``inf`` and ``nan`` included).

    Exported as ``orchestrator.scenario_to_toml``: to save a scenario built in code as a file for
    ``lvca run``; :func:`load_scenario` fills ``Scenario.text`` of a dict with it. Raises
    :class:`TomlValueError` (a TypeError) naming the key of a value TOML cannot hold (None, an object)."""
    if not isinstance(document, dict):
        raise TomlValueError("", document)
    lines: list[str] = []
    _table(lines, [], document, "", None)
    return "\n".join(lines) + "\n"
