"""Recorded commands: replay of a CSV ``time,v_ref,omega_ref`` (docs/operators.md source 1)."""
from __future__ import annotations

import array
import bisect
import io
import math
import pathlib
import re
import warnings
from typing import Iterable, Sequence

from orchestrator.errors import Problem, ScenarioError

from .base import _check_step

#: Header line of a recorded-command CSV file.
RECORDED_HEADER = "time,v_ref,omega_ref"

_MAX_CSV_PROBLEMS = 20
#: the most steps a source tables at reset (16 bytes a step: 16 MB at most)
_GRID_STEPS = 1_000_000


class RecordedSource:
    """Replay of recorded commands (docs/operators.md source 1).

    Outside the recorded time range the nearest row is held. Recorded values
    are replayed as they are, without clamping, so that a run's own commands
    come back bit-identically.

    Parameters
    ----------
    times : sequence of float
        Sample times (s), finite and strictly increasing, at least one.
    v_ref : sequence of float
        Linear velocity commands (m/s), one per time.
    omega_ref : sequence of float
        Angular velocity commands (rad/s), one per time.
    interpolation : {"zoh", "linear"}
        ``"zoh"``: the last row with ``time <= t`` (within
        :func:`time_tolerance`). ``"linear"``: linear between the two rows
        around ``t``; a row time hit within the tolerance returns that row
        exactly.
    """

    __slots__ = ("times", "v_ref", "omega_ref", "interpolation", "_linear", "_grid")

    def __init__(self, times: Sequence[float], v_ref: Sequence[float],
                 omega_ref: Sequence[float], interpolation: str = "zoh"):
        times = [float(t) for t in times]
        v_ref = [float(v) for v in v_ref]
        omega_ref = [float(w) for w in omega_ref]
        if not (len(times) == len(v_ref) == len(omega_ref)) or not times:
            raise ValueError("times, v_ref and omega_ref must be non-empty and of equal length, got "
                             f"{len(times)}, {len(v_ref)}, {len(omega_ref)}")
        if not _finite_increasing(times):
            for i, t in enumerate(times):  # the first row that is not, for the message
                if not math.isfinite(t) or (i and t <= times[i - 1]):
                    raise ValueError(f"times must be finite and strictly increasing; row {i} has time {t!r}")
        if interpolation not in ("zoh", "linear"):
            raise ValueError(f'interpolation must be "zoh" or "linear", got {interpolation!r}')
        self.times = times
        self.v_ref = v_ref
        self.omega_ref = omega_ref
        self.interpolation = interpolation
        self._linear = interpolation == "linear"
        self._grid = None  # (h, v_ref, omega_ref at k * h), set by reset

    @classmethod
    def from_csv(cls, path: str | pathlib.Path, interpolation: str = "zoh") -> "RecordedSource":
        """Load a CSV written by :func:`write_recorded_csv` (raises ``ScenarioError``)."""
        times, v_ref, omega_ref = read_recorded_csv(path)
        return cls(times, v_ref, omega_ref, interpolation)

    def on_grid(self, t0: float, h: float, n_steps: int):
        """``(v_ref, omega_ref)``, two float64 arrays of ``n_steps + 1`` (m/s, rad/s): what
        :meth:`step` returns at ``t = t0 + k * h`` (the master's times) for k = 0 .. n_steps, bit
        for bit (the same operations, elementwise), so that a block may replay the whole table by
        one array read per step instead of a Python call per robot and step."""
        import numpy as np

        k = np.arange(n_steps + 1, dtype=np.float64)
        t = t0 + k * h
        times = np.asarray(self.times, dtype=np.float64)
        v = np.asarray(self.v_ref, dtype=np.float64)
        w = np.asarray(self.omega_ref, dtype=np.float64)
        slack = 1e-9 * np.maximum(1.0, np.abs(t))
        i = np.searchsorted(times, t + slack, side="right") - 1
        held = np.clip(i, 0, len(times) - 1)
        out_v, out_w = v[held].copy(), w[held].copy()
        if self._linear:
            between = (i >= 0) & (i < len(times) - 1)
            j = np.nonzero(between)[0]
            j = j[(t[j] - times[i[j]]) > slack[j]]  # a row time hit within the tolerance: that row
            if len(j):
                lo = i[j]
                t_lo = times[lo]
                frac = (t[j] - t_lo) / (times[lo + 1] - t_lo)
                out_v[j] = v[lo] + (v[lo + 1] - v[lo]) * frac
                out_w[j] = w[lo] + (w[lo + 1] - w[lo]) * frac
        return out_v, out_w

    def reset(self, h: float) -> None:
        """The output is a function of ``t`` only: nothing to reset. The commands at the times
        ``k * h`` of a run (from t0 = 0) up to the last row are tabled now (:meth:`on_grid`), so
        that :meth:`step` at those times is a look-up; any other time is computed by :meth:`at`."""
        _check_step(h)
        self._grid = None
        steps = (self.times[-1] - min(0.0, self.times[0])) / h
        if 0.0 <= steps < _GRID_STEPS:
            v, w = self.on_grid(0.0, h, int(steps) + 2)
            self._grid = (h, array.array("d", v.tobytes()), array.array("d", w.tobytes()))

    def step(self, k: int, t: float, x: float, y: float, theta: float,
             v: float, omega: float, force: float) -> tuple[float, float]:
        """Return the recorded ``(v_ref, omega_ref)`` (m/s, rad/s) at time ``t`` (s)."""
        grid = self._grid
        if grid is not None and 0 <= k < len(grid[1]) and k * grid[0] == t:  # the run's t = 0 + k h
            return grid[1][k], grid[2][k]
        return self.at(t)

    def at(self, t: float) -> tuple[float, float]:
        """The recorded ``(v_ref, omega_ref)`` (m/s, rad/s) at time ``t`` (s): the rule itself."""
        times = self.times
        i = bisect.bisect_right(times, t + 1e-9 * max(1.0, abs(t))) - 1
        if i < 0:
            return self.v_ref[0], self.omega_ref[0]
        if not self._linear or i == len(times) - 1:
            return self.v_ref[i], self.omega_ref[i]
        t0 = times[i]
        if t - t0 <= 1e-9 * max(1.0, abs(t)):
            return self.v_ref[i], self.omega_ref[i]
        s = (t - t0) / (times[i + 1] - t0)
        v0 = self.v_ref[i]
        w0 = self.omega_ref[i]
        return v0 + (self.v_ref[i + 1] - v0) * s, w0 + (self.omega_ref[i + 1] - w0) * s


def _finite_increasing(times: list[float]) -> bool:
    """Whether every time is finite and each greater than the one before (numpy for a long table)."""
    if len(times) < 64:
        return all(math.isfinite(t) for t in times) and all(b > a for a, b in zip(times, times[1:]))
    import numpy as np

    t = np.array(times, dtype=np.float64)
    return bool(np.isfinite(t).all() and (t[1:] > t[:-1]).all())


def write_recorded_csv(path: str | pathlib.Path, times: Iterable[float],
                       v_ref: Iterable[float], omega_ref: Iterable[float]) -> None:
    """Write commands as a recorded-source CSV ``time,v_ref,omega_ref``.

    Floats are written with ``repr``, which round-trips exactly, so replaying
    the file at the same communication step reproduces the commands
    bit-identically. Non-finite values are written as they are (``nan``);
    reading such a file reports the line.

    Parameters
    ----------
    path : path-like
        Output file, overwritten.
    times : iterable of float
        Communication times (s).
    v_ref, omega_ref : iterable of float
        Commands (m/s, rad/s), one per time.
    """
    times = list(times)
    v_ref = list(v_ref)
    omega_ref = list(omega_ref)
    if not (len(times) == len(v_ref) == len(omega_ref)):
        raise ValueError("times, v_ref and omega_ref must have equal length, got "
                         f"{len(times)}, {len(v_ref)}, {len(omega_ref)}")
    # float() first: repr of a numpy scalar is "np.float64(...)" in numpy 2.
    lines = [RECORDED_HEADER]
    lines.extend(f"{float(t)!r},{float(v)!r},{float(w)!r}" for t, v, w in zip(times, v_ref, omega_ref))
    pathlib.Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def _parse_recorded_csv(path: pathlib.Path, key: str, value: object
                        ) -> tuple[list[float], list[float], list[float], list[Problem]]:
    """Parse a recorded CSV; problems name the file, the line and the value.

    A file as lvca writes it (the header, then rows of plain decimal numbers) is read by
    numpy (:func:`_parse_fast`); any other, and any file with a problem, by the line-by-line
    reader :func:`_parse_text`, the reference, which says what is wrong where. Both give the
    same floats, those of ``float(cell)`` (tests/test_recorded_csv.py)."""
    file = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return [], [], [], [Problem(file, key, value,
                                    "file not found; give a path relative to the scenario file")]
    except (OSError, UnicodeDecodeError) as exc:
        return [], [], [], [Problem(file, key, value, f"cannot read the file ({exc}); give a readable UTF-8 CSV")]
    fast = _parse_fast(text)
    if fast is not None:
        return (*fast, [])
    return _parse_text(text, file, key, value)


#: the rows of a file lvca writes: digits, signs, points, exponents, commas and line ends only
#: (no blank, comment, CR, inf or nan: such a file is the line-by-line reader's)
_PLAIN_ROWS = re.compile(r"[0-9eE+\-.,\n]*")


def _parse_fast(text: str) -> tuple[list[float], list[float], list[float]] | None:
    """``(times, v_ref, omega_ref)`` of a well-formed file of plain rows, parsed by numpy; None
    for anything else (another layout, a cell numpy does not take, a problem of any kind), which
    :func:`_parse_text` then reads or reports. numpy's decimal parser rounds correctly, as
    ``float`` does: the same bits."""
    head = RECORDED_HEADER + "\n"
    if not text.startswith(head) or not _PLAIN_ROWS.fullmatch(text, len(head)):
        return None
    import numpy as np

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # numpy warns of an empty file: the reader says it
            table = np.loadtxt(io.StringIO(text[len(head):]), delimiter=",", dtype=np.float64, ndmin=2,
                               comments=None)
    except (ValueError, Warning):
        return None
    if table.ndim != 2 or table.shape[0] == 0 or table.shape[1] != 3 or not np.isfinite(table).all():
        return None
    times = table[:, 0]
    if not (times[1:] > times[:-1]).all():
        return None
    return times.tolist(), table[:, 1].tolist(), table[:, 2].tolist()


def _parse_text(text: str, file: str, key: str, value: object
                ) -> tuple[list[float], list[float], list[float], list[Problem]]:
    """The line-by-line reader of a recorded CSV's text, the reference of :func:`_parse_fast`:
    blank and ``#`` lines skipped, cells stripped, each problem at its line."""
    problems: list[Problem] = []
    times: list[float] = []
    v_ref: list[float] = []
    omega_ref: list[float] = []
    header_seen = False
    extra = 0

    def report(line_no: int, shown: object, message: str) -> None:
        nonlocal extra
        if len(problems) < _MAX_CSV_PROBLEMS:
            problems.append(Problem(file, key, shown, f"line {line_no}: {message}"))
        else:
            extra += 1

    for line_no, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        cells = [c.strip() for c in stripped.split(",")]
        if not header_seen:
            header_seen = True
            if cells != RECORDED_HEADER.split(","):
                report(line_no, stripped, f'the header must be "{RECORDED_HEADER}"; fix the first line')
            continue
        if len(cells) != 3:
            report(line_no, stripped, f"expected 3 comma-separated numbers ({RECORDED_HEADER}), got {len(cells)}")
            continue
        row = []
        for name, cell in zip(("time", "v_ref", "omega_ref"), cells):
            try:
                number = float(cell)
            except ValueError:
                report(line_no, cell, f"{name} is not a number; write a decimal number")
                break
            if not math.isfinite(number):
                report(line_no, cell, f"{name} is not finite; write a finite number")
                break
            row.append(number)
        else:
            if times and row[0] <= times[-1]:
                report(line_no, cells[0], f"time must be strictly increasing (previous time {times[-1]!r}); "
                                          "sort the rows and remove duplicates")
            else:
                times.append(row[0])
                v_ref.append(row[1])
                omega_ref.append(row[2])
    if not header_seen:
        report(1, "", f'the file is empty; it needs the header "{RECORDED_HEADER}" and at least one row')
    elif not times and not problems:
        report(1, "", "the file has a header but no data rows; add at least one row")
    if extra:
        problems.append(Problem(file, key, value, f"... and {extra} more problem line(s) in this file"))
    return times, v_ref, omega_ref, problems


def read_recorded_csv(path: str | pathlib.Path) -> tuple[list[float], list[float], list[float]]:
    """Read a recorded CSV into ``(times, v_ref, omega_ref)`` (s, m/s, rad/s).

    Raises
    ------
    orchestrator.errors.ScenarioError
        Listing every malformed line.
    """
    path = pathlib.Path(path)
    times, v_ref, omega_ref, problems = _parse_recorded_csv(path, "file", str(path))
    if problems:
        raise ScenarioError(problems)
    return times, v_ref, omega_ref


_RECORDED_PARAMETERS = {
    "file": (None, "", "CSV with header time,v_ref,omega_ref (s, m/s, rad/s), relative to the scenario "
                       "file; required"),
    "interpolation": ("zoh", "", '"zoh" (hold the last row with time <= t) or "linear"'),
}
