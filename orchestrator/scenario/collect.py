"""The problems of one scenario file, gathered: :class:`Collector` and its typed getters.

Every parser of the data model (:mod:`.load`, :mod:`.delays`, :mod:`.world`, :mod:`.haptic`)
adds its problems to one collector, so that a scenario's problems are raised together,
each naming the file, the key and the value.
"""
from __future__ import annotations

import math

from ..errors import Problem
from .keys import did_you_mean


class Collector:
    """Gathers problems of one file, with typed getters that never raise."""

    def __init__(self, file: str):
        self.file = file
        self.problems: list[Problem] = []

    def add(self, key: str, value, message: str) -> None:
        self.problems.append(Problem(self.file, key, value, message))

    def unknown(self, table: dict, known, prefix: str) -> None:
        for key in table:
            if key not in known:
                hint = did_you_mean(key, known, f"known keys: {sorted(known)}")
                self.add(f"{prefix}{key}", table[key], "unknown key; " + hint)

    def key(self, table: dict, key: str, keys: dict, prefix: str, **kw) -> float:
        """A number whose default and unit are those of ``keys[key]``."""
        return self.number(table, key, keys[key].default, prefix, unit=keys[key].unit, **kw)

    def number(self, table: dict, key: str, default, prefix: str, *, minimum=None,
               strict=False, allow_inf=False, unit="") -> float:
        if key not in table:
            if default is None:
                self.add(f"{prefix}{key}", None, f"missing; give a number{' in ' + unit if unit else ''}")
                return math.nan
            return float(default)
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.add(f"{prefix}{key}", value, f"must be a number{' in ' + unit if unit else ''}")
            return math.nan
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            self.add(f"{prefix}{key}", value, "must be finite" + (" (or inf)" if allow_inf else ""))
            return math.nan
        if minimum is not None and (value < minimum or (strict and value == minimum)):
            rel = ">" if strict else ">="
            self.add(f"{prefix}{key}", value, f"must be {rel} {minimum}{' ' + unit if unit else ''}")
            return math.nan
        return value
