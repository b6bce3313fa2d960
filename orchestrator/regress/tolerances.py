"""Tolerances of a regression check: the defaults, the scenario's ``[regress]`` table, overrides.

A tolerance is written ``ABS`` (absolute, in the signal's SI unit), ``REL%``
(relative to the reference value) or ``ABS+REL%``: a row departs when
``|run - reference| > ABS + REL/100 * |reference|``. In a scenario a bare
number is ``ABS``, a string may use all three forms::

    [regress]
    tolerances = { x = 1e-6, force = "1e-4+0.1%", "left.v" = 1e-5 }

A key is a signal (every robot's) or ``ROBOT.SIGNAL`` (one robot's). The
command line (``--tolerance v=1e-6``) and ``assert_matches_reference(...,
tolerances=...)`` take the same keys and values and win over the scenario for
the same key; a robot's own key wins over the signal's, wherever each is given.
"""
from __future__ import annotations

import math
import re

from ..errors import Problem, ProblemsError
from ..scenario.keys import Key, did_you_mean
from ..units import SIGNALS

#: Each signal's unit; a tolerance is in the signal's unit.
UNITS: dict[str, str] = {"time": "s", **dict(SIGNALS)}

#: (atol, rtol) per signal, in the signal's unit. One machine reproduces runs bit
#: for bit; these leave room for another compiler or libm, not for a change.
DEFAULT_TOLERANCES: dict[str, tuple[float, float]] = {
    "x": (1e-6, 0.0), "y": (1e-6, 0.0), "theta": (1e-6, 0.0), "v": (1e-6, 0.0), "omega": (1e-5, 0.0),
    "v_ref": (1e-6, 0.0), "omega_ref": (1e-6, 0.0), "v_filter": (1e-6, 0.0), "omega_filter": (1e-6, 0.0),
    "force": (2.5e-5, 0.0), "v_new": (1e-6, 0.0), "omega_new": (1e-6, 0.0), "time": (1e-12, 0.0),
}

#: The keys of a scenario's ``[regress]`` table.
SETTINGS = {"tolerances": "tolerances per signal: a table of SIGNAL or ROBOT.SIGNAL = ABS (in the signal's SI unit), "
                          "\"REL%\" or \"ABS+REL%\"; see docs/regress.md"}
#: The same keys as a key table (docs/scenario.md's ``[regress]`` section is written from it).
KEYS: dict[str, Key] = {name: Key({}, "", "table", doc) for name, doc in SETTINGS.items()}

_NUMBER = r"(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_VALUE = re.compile(rf"(?P<abs>{_NUMBER})(?:\s*\+\s*(?P<both>{_NUMBER})\s*%)?|(?P<rel>{_NUMBER})\s*%")
SYNTAX = "ABS (in the signal's unit), REL% or ABS+REL%, e.g. 1e-6, 0.1% or 1e-4+0.1%"


class RegressError(ProblemsError):
    """Regression settings are malformed. ``problems`` lists every problem found."""

    subject = "regression settings"


def parse_tolerance(value) -> tuple[float, float]:
    """``(atol, rtol)`` of one tolerance: a number (absolute) or ``"ABS"``, ``"REL%"``, ``"ABS+REL%"``.

    Raises ValueError saying what is accepted.
    """
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        atol, rtol = float(value), 0.0
    elif isinstance(value, str) and (m := _VALUE.fullmatch(value.strip())):
        atol = float(m["abs"]) if m["abs"] else 0.0
        rel = m["both"] or m["rel"]
        rtol = float(rel) / 100 if rel else 0.0
    else:
        raise ValueError(f"must be {SYNTAX}")
    if not (math.isfinite(atol) and math.isfinite(rtol)) or atol < 0:
        raise ValueError(f"must be finite and >= 0: {SYNTAX}")
    return atol, rtol


def show(tolerance: tuple[float, float], unit: str) -> str:
    """A tolerance as written: ``1e-06 m``, ``0.1%``, ``0.0001 N + 0.1%``."""
    atol, rtol = tolerance
    parts = ([f"{atol:g} {unit}".strip()] if atol or not rtol else []) + ([f"{100 * rtol:g}%"] if rtol else [])
    return " + ".join(parts)


def _key_problem(key: str, robots: list[str]) -> str | None:
    robot, _, signal = key.rpartition(".")
    if signal not in UNITS or signal == "time":
        known = [s for s in UNITS if s != "time"]
        hint = did_you_mean(signal, known, f"the signals are {', '.join(known)}")
        return f"{signal!r} is not a signal; {hint} (a key is SIGNAL or ROBOT.SIGNAL)"
    if robot and robot not in robots:
        return f"no robot {robot!r} in the scenario; the robots are {', '.join(robots)}"
    return None


def _parse_table(table: dict, robots: list[str], where: str, prefix: str,
                 problems: list[Problem]) -> dict[str, tuple[float, float]]:
    parsed = {}
    for key, value in table.items():
        message = _key_problem(str(key), robots)
        if message is None:
            try:
                parsed[key] = parse_tolerance(value)
                continue
            except ValueError as exc:
                message = str(exc)
        problems.append(Problem(where, f"{prefix}{key}", value, message))
    return parsed


def scenario_tolerances(settings: dict, robots: list[str], file: str) -> dict[str, tuple[float, float]]:
    """The tolerances of a scenario's ``[regress]`` table (as loaded), checked; raise RegressError."""
    problems: list[Problem] = []
    if not isinstance(settings, dict):
        raise RegressError([Problem(file, "regress", settings, "must be a table: [regress]")])
    for key, value in settings.items():
        if key not in SETTINGS:
            hint = did_you_mean(key, SETTINGS, f"the keys are {', '.join(SETTINGS)}")
            problems.append(Problem(file, f"regress.{key}", value, f"unknown key; {hint}"))
    table = settings.get("tolerances", {})
    if not isinstance(table, dict):
        problems.append(Problem(file, "regress.tolerances", table, f"must be {SETTINGS['tolerances']}"))
        table = {}
    parsed = _parse_table(table, robots, file, "regress.tolerances.", problems)
    if problems:
        raise RegressError(problems)
    return parsed


def override_tolerances(overrides, robots: list[str]) -> dict[str, tuple[float, float]]:
    """Tolerances given by a caller: a dict ``{key: value}`` (``tolerances=``), or ``KEY=VALUE``
    strings (``--tolerance``); checked against the scenario's robots; raise RegressError."""
    problems: list[Problem] = []
    if isinstance(overrides, dict):
        table, where = dict(overrides), "tolerances"
    else:
        table, where = {}, "--tolerance"
        for spec in overrides or ():
            key, sep, value = str(spec).partition("=")
            if not sep or not key.strip():
                problems.append(Problem("command line", where, spec, "must be SIGNAL=TOLERANCE or "
                                                                     f"ROBOT.SIGNAL=TOLERANCE, the tolerance {SYNTAX}"))
                continue
            table[key.strip()] = value.strip()
    parsed = _parse_table(table, robots, where, "", problems)
    if problems:
        raise RegressError(problems)
    return parsed


def tolerance_of(column: str, *layers: dict[str, tuple[float, float]]) -> tuple[float, float]:
    """``(atol, rtol)`` of a column (``robot.signal`` or ``time``): the first layer holding the
    column, then the first holding its signal, then the default."""
    signal = column.rpartition(".")[2]
    for key in (column, signal):
        for layer in layers:
            if key in layer:
                return layer[key]
    return DEFAULT_TOLERANCES.get(signal, (1e-6, 0.0))
