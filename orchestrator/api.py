"""The Python API's run functions and their result: signals as numpy arrays, by robot and name.

:func:`simulate` keeps every row in memory; :func:`run_to_folder` streams them
into a run folder (``lvca run``'s layout) and reads them back only when asked;
:func:`open_run` opens a run folder written earlier. Each returns a :class:`Result`.
The guide, with a quick start and examples, is docs/api.md.
"""
from __future__ import annotations

import os
from pathlib import Path
from types import MappingProxyType

import numpy as np

from . import run
from .errors import LVCAError
from .load import load_scenario
from .master import ProgressCallback, RunResult
from .output import read_signals, read_summary, status_of
from .scenario import Scenario
from .summary import summarize as _summarize
from .units import COLUMN, SIGNALS

__all__ = ["Result", "simulate", "run_to_folder", "open_run", "summarize", "SIGNAL_UNITS"]

SIGNAL_UNITS = MappingProxyType(dict(SIGNALS))
"""Every recorded signal of a robot and its unit, in the column order of signals.csv (a read-only mapping).

``x`` m, ``y`` m, ``theta`` rad, ``v`` m/s, ``omega`` rad/s (the plant's outputs); ``v_ref`` m/s,
``omega_ref`` rad/s (the operator's command); ``v_filter`` m/s, ``omega_filter`` rad/s (the avoidance
filter's output); ``force`` N (the haptic force); ``v_new`` m/s, ``omega_new`` rad/s (what the plant
received, after the transport delay if any)."""

PANDAS_HINT = 'to_dataframe() needs pandas: pip install "lvca-cosim[pandas]"'


class Result:
    """What one run computed, with the scenario it ran: returned by :func:`simulate`,
    :func:`run_to_folder` and :func:`open_run`.

    ``time`` (s) has one entry per recorded row, ``k * h`` for the integer step
    ``k`` (every step, or every ``output_interval`` from :func:`run_to_folder`); every
    signal has the same length. A run that stopped early holds the rows up to its last
    one, and ``error`` says why.

    The arrays (``time``, ``data``, ``signal()``, ``result[...]``, ``signals``) are
    read-only views of the result's data, not copies: copy one (``.copy()``) to change it.
    """

    def __init__(self, scenario: Scenario, run_result: RunResult, *, folder: Path | None = None,
                 summary: dict | None = None):
        self.scenario = scenario
        """The :class:`~orchestrator.scenario.Scenario` that ran."""
        self.error: BaseException | None = run_result.error
        """The exception that stopped the run (an :class:`~orchestrator.errors.LVCAError`: FMUError,
        SourceError, OutputError, ...), or None. From :func:`open_run`, an LVCAError whose message
        is the type and message summary.json recorded (``"FMUError: robot 'west' ..."``)."""
        self.folder = folder
        """The run folder (a Path) of :func:`run_to_folder` and :func:`open_run`, or None for :func:`simulate`."""
        self._run = run_result
        self._summary = summary
        self._time: np.ndarray | None = None
        self._data: np.ndarray | None = None
        if folder is None:
            self._load(run_result.times, run_result.signals)

    # -- what the run was ---------------------------------------------------------------

    @property
    def robots(self) -> list[str]:
        """The robot names, in the scenario's order."""
        return self.scenario.robot_names

    @property
    def completed(self) -> bool:
        """Whether the run reached t_end without an error."""
        return self._run.completed

    @property
    def status(self) -> str:
        """``"completed"``, ``"failed"``, ``"interrupted"`` or ``"terminated"``, as in summary.json
        (which also says ``"running"``, ``"killed"`` or ``"incomplete"`` for a folder of :func:`open_run`,
        and ``"ended"`` for a live run its operators ended before t_end)."""
        if self.folder is not None and "status" in self.summary():
            return self.summary()["status"]
        return status_of(self.error)

    @property
    def h(self) -> float:
        """The communication step h (s)."""
        return self.scenario.h

    @property
    def wall_time(self) -> float:
        """Wall-clock time of the run (s)."""
        return self._run.wall_time

    # -- the signals --------------------------------------------------------------------

    @property
    def time(self) -> np.ndarray:
        """(n_rows,) time of each recorded row (s), ``k * h`` for the integer step k, read-only."""
        self._ensure()
        return self._time

    @property
    def data(self) -> np.ndarray:
        """(n_rows, n_robots, n_signals) every signal, robots in :attr:`robots` order and
        signals in :data:`SIGNAL_UNITS` order, read-only (for vectorised work)."""
        self._ensure()
        return self._data

    def signal(self, robot: str, name: str) -> np.ndarray:
        """(n_rows,) history of one signal of one robot, in the unit of :data:`SIGNAL_UNITS`, read-only.

        Raises KeyError naming the unknown robot or signal and listing the known ones.
        """
        if robot not in self.robots:
            raise KeyError(f"no robot {robot!r} in scenario {self.scenario.name!r}; robots: {self.robots}")
        if name not in COLUMN:
            raise KeyError(f"no signal {name!r}; signals: {list(SIGNAL_UNITS)}")
        return self.data[:, self.robots.index(robot), COLUMN[name]]

    def __getitem__(self, key) -> np.ndarray:
        """``result["robot1", "v"]``, ``result["robot1.v"]`` (a column of signals.csv) or ``result["time"]``:
        the arrays of :meth:`signal` and :attr:`time`. Raises KeyError for anything else."""
        if isinstance(key, tuple) and len(key) == 2:
            return self.signal(*key)
        if key == "time":
            return self.time
        if isinstance(key, str) and "." in key:
            return self.signal(*key.rsplit(".", 1))
        raise KeyError(f"{key!r}: give (robot, signal), 'robot.signal' or 'time'")

    @property
    def signals(self) -> dict[str, np.ndarray]:
        """A dict of ``time`` and every ``<robot>.<signal>`` column: the same keys and values as
        :func:`read_signals` gives for the run folder of the same run."""
        out = {"time": self.time}
        for robot in self.robots:
            out.update({f"{robot}.{name}": self.signal(robot, name) for name in SIGNAL_UNITS})
        return out

    def to_dataframe(self):
        """The signals as a new pandas DataFrame: ``<robot>.<signal>`` columns, indexed by ``time`` (s).

        pandas is imported here only. Raises ImportError saying ``pip install "lvca-cosim[pandas]"``
        when it is not installed.
        """
        try:
            import pandas as pd
        except ImportError as exc:
            raise ImportError(PANDAS_HINT) from exc
        columns = self.signals
        index = pd.Index(columns.pop("time"), name="time")
        return pd.DataFrame(columns, index=index)

    # -- the figures --------------------------------------------------------------------

    def summary(self) -> dict:
        """The figures of summary.json as a dict (docs/cli.md, "The run folder").

        Safety: ``min_distance`` and ``min_separation`` (m), per ``pairs``, ``footprint_overlaps``;
        per ``robots`` the completion time (s) and ``mean_abs_v_ref_minus_v_new`` (m/s);
        ``transparency`` (m/s, rad/s); ``force`` (N); ``completed``, ``error`` (type, message,
        time), ``wall_time`` (s), ``real_time_factor``. From :func:`run_to_folder` and
        :func:`open_run`, the run's own summary.json, computed over every step also when
        ``output_interval`` thins the rows.
        """
        if self._summary is None:
            self._summary = _summarize(self._run, self.scenario)
        return self._summary

    def __repr__(self) -> str:
        rows = self._run.rows
        span = f"0-{(rows - 1) * self.h:g} s" if rows else "no rows"
        where = f", folder {str(self.folder)!r}" if self.folder is not None else ""
        return (f"<Result {self.scenario.name!r}: {len(self.robots)} robots, {rows} steps computed ({span}), "
                f"{self.status}{where}>")

    # -- internals ----------------------------------------------------------------------

    def _load(self, time: np.ndarray, data: np.ndarray) -> None:
        for a in (time, data):
            a.flags.writeable = False
        self._time, self._data = time, data

    def _ensure(self) -> None:
        """Read a run folder's rows on first use."""
        if self._data is not None:
            return
        columns = read_signals(self.folder)
        data = np.empty((len(columns["time"]), len(self.robots), len(SIGNAL_UNITS)))
        for i, robot in enumerate(self.robots):
            for name, j in COLUMN.items():
                data[:, i, j] = columns[f"{robot}.{name}"]
        self._load(np.ascontiguousarray(columns["time"]), data)


def _scenario(source) -> Scenario:
    return source if isinstance(source, Scenario) else load_scenario(source)


def simulate(scenario, *, progress: ProgressCallback | None = None) -> Result:
    """Run a scenario from t = 0 to t_end with every row in memory; return its :class:`Result`.

    ``scenario`` is a :class:`~orchestrator.scenario.Scenario`, or a path or dict
    for :func:`~orchestrator.load.load_scenario`. ``progress(k, n_steps)`` is
    called about 200 times during the run (k the step). The rows take about
    8 * 12 * robots * (n_steps + 1) bytes.

    A run that fails (an FMU error, a non-finite plant output, an operator source's bad
    command, Ctrl-C during the run) does not raise: the result holds the rows computed up
    to then and ``error``. Raises ScenarioError for an invalid path or dict. Running the
    same Scenario again gives the same signals (the operator sources restart with the run).
    """
    scenario = _scenario(scenario)
    return Result(scenario, run.simulate(scenario, progress))


def run_to_folder(scenario, out_dir: str | os.PathLike, *, progress: ProgressCallback | None = None) -> Result:
    """Run a scenario into the run folder ``out_dir`` (``str`` or ``os.PathLike``) exactly as
    ``lvca run --out OUT_DIR`` does, in memory bounded whatever the run's length; return its :class:`Result`.

    The folder gets signals.csv (or signals.parquet), summary.json, scenario.toml, commands/
    and replay.toml (docs/cli.md, "The run folder"); the folder of an earlier run is cleared
    first. The result's rows are read back from the folder when first asked for (so only the
    recorded ones: every ``output_interval``), and its ``summary()`` is the run's summary.json
    (figures over every step).

    Raises ScenarioError for an invalid path or dict; OutputError before the run when the
    folder cannot be used (not creatable or writable, too little free space, not empty and
    written by something else than a run, or another run is writing into it). A failing run
    does not raise: ``result.error``, and the folder keeps every row up to the last write.
    Unlike ``lvca run``, it installs no signal handlers and no hung-FMU watchdog (those are
    for the process that owns the terminal; use ``isolation = "process"`` for untrusted FMUs).
    """
    scenario = _scenario(scenario)
    out_dir = Path(out_dir)
    run_result, summary = run.run_to_folder(scenario, out_dir, progress)
    return Result(scenario, run_result, folder=out_dir, summary=summary)


def open_run(folder: str | os.PathLike) -> Result:
    """The :class:`Result` of a run folder (``str`` or ``os.PathLike``) written earlier, by
    ``lvca run`` or :func:`run_to_folder`.

    Its rows are the recorded ones, read when first asked for; ``summary()`` is its
    summary.json and ``status`` the status there (also ``"running"``, ``"killed"`` or
    ``"incomplete"``). Its scenario is the folder's ``scenario.toml``, loaded without checking
    the FMUs (paths relative to where the scenario file was); ``error`` is None, or an
    LVCAError whose message is the type and message summary.json recorded
    (``"FMUError: robot 'west' ..."``). Raises FileNotFoundError when the folder has no
    readable summary.json, ScenarioError when its scenario no longer loads (a recorded
    operator's file that has moved).
    """
    folder = Path(folder)
    summary = read_summary(folder)
    if summary is None:
        raise FileNotFoundError(f"{folder} holds no readable summary.json; give a folder written by `lvca run`")
    text = (folder / "scenario.toml").read_text(encoding="utf-8")
    scenario = load_scenario(summary.get("scenario_file", folder / "scenario.toml"), text=text,
                             check_fmus=False, name=summary.get("scenario"))
    stored = summary.get("error")
    error = None if stored is None else LVCAError(f"{stored.get('type')}: {stored.get('message')}")
    rows = summary.get("rows_computed", 0)
    run_result = RunResult(scenario.robot_names, scenario.h, np.empty(0), np.empty(0),
                           summary.get("steps_planned", scenario.n_steps), summary.get("wall_time", 0.0), error,
                           rows)
    return Result(scenario, run_result, folder=folder, summary=summary)


def summarize(result: Result | RunResult, scenario: Scenario | None = None) -> dict:
    """The figures of summary.json (a dict) of a run: ``result.summary()`` for a :class:`Result`.

    The lower-level :class:`~orchestrator.master.RunResult` of ``orchestrator.run.simulate``
    needs its ``scenario`` too (else TypeError)."""
    if isinstance(result, Result):
        return result.summary()
    if scenario is None:
        raise TypeError("summarize(run_result, scenario): a RunResult needs the scenario it ran")
    return _summarize(result, scenario)
