"""Where a run departs from its reference: per signal, the first departure, the largest, how often.

The project's one comparison of signal traces: that of ``lvca regress``, and of
the tests that hold a plant FMU to its reference result
(``models/<Model>/<Model>_out.csv``, :mod:`models.reference`). A row departs when
``|run - reference| > atol + rtol * |reference|``, NaN on one side only
counting as a departure. Each departure is a record, so that a failure can be
summed up in one line (how many signals, the worst, when it began).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .tolerances import UNITS, show


@dataclass(frozen=True)
class Departure:
    """One signal outside its tolerance. Times in s, errors in the signal's unit."""

    column: str
    tolerance: tuple[float, float]
    rows: int
    total: int
    first_time: float
    first_error: float
    worst_time: float
    worst_error: float
    #: the largest error over what the tolerance allows there (inf for a NaN or a zero tolerance)
    excess: float

    @property
    def robot(self) -> str:
        return self.column.rpartition(".")[0]

    @property
    def signal(self) -> str:
        return self.column.rpartition(".")[2]

    @property
    def unit(self) -> str:
        return UNITS.get(self.signal, "")

    def size(self, error: float) -> str:
        return "NaN on one side" if math.isnan(error) else f"{error:.3g} {self.unit}".strip()

    def __str__(self) -> str:
        return (f"{self.column}: {self.rows} of {self.total} rows outside {show(self.tolerance, self.unit)}; "
                f"first departs at t = {self.first_time:g} s by {self.size(self.first_error)}; "
                f"largest {self.size(self.worst_error)} at t = {self.worst_time:g} s"
                + (f" ({self.excess:.3g}x its tolerance)" if math.isfinite(self.excess) else ""))


def departures(run: dict[str, np.ndarray], reference: dict[str, np.ndarray],
               tolerance: Callable[[str], tuple[float, float]]) -> tuple[list[Departure], list[str]]:
    """Every column of ``reference`` that ``run`` leaves, worst first, and the structural
    differences (columns missing or new, another number of rows, another time grid) that
    make a comparison meaningless."""
    missing = [c for c in reference if c not in run]
    new = [c for c in run if c not in reference]
    problems = []
    if missing:
        problems.append(f"{len(missing)} signal(s) of the reference are missing from the run: {_robots(missing)}")
    if new:
        problems.append(f"{len(new)} signal(s) of the run are not in the reference: {_robots(new)}")
    lengths = {len(v) for v in run.values()}
    rows = len(reference.get("time", ()))
    if lengths != {rows}:
        problems.append(f"the run has {max(lengths, default=0)} rows, the reference {rows}")
        return [], problems
    times = np.asarray(reference["time"])
    found = []
    for column, expected in reference.items():
        if column not in run:
            continue
        actual = np.asarray(run[column], dtype=float)
        atol, rtol = tolerance(column)
        error = np.abs(actual - expected)
        allowed = atol + rtol * np.abs(expected)
        bad = ~(error <= allowed) & ~(np.isnan(actual) & np.isnan(expected))
        if not bad.any():
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.isnan(error), np.inf, error / allowed)
        ratio = np.where(bad, ratio, -np.inf)
        first, worst = int(np.argmax(bad)), int(np.argmax(ratio))
        found.append(Departure(column, (atol, rtol), int(bad.sum()), len(expected), float(times[first]),
                               float(error[first]), float(times[worst]), float(error[worst]),
                               float(ratio[worst])))
    if "time" in {d.column for d in found}:
        problems.append("the time grid differs from the reference's")
    found.sort(key=lambda d: (-d.excess, d.first_time))
    return found, problems


def _robots(columns: list[str]) -> str:
    """Columns named by robot: ``left (12 signals), right.force``."""
    by_robot: dict[str, list[str]] = {}
    for c in columns:
        robot, _, signal = c.rpartition(".")
        by_robot.setdefault(robot, []).append(signal)
    return ", ".join(f"robot {r} ({len(s)} signals)" if len(s) > 1 else (f"{r}.{s[0]}" if r else s[0])
                     for r, s in by_robot.items())
