"""Running a scenario and writing what it computed.

:func:`simulate` builds the units of a :class:`~orchestrator.scenario.Scenario`
and runs the master with every row in memory; :func:`run_to_folder` streams
the rows into a run folder instead (memory independent of the run's length):

- ``signals.csv`` (or ``signals.parquet/``, ``output_format = "parquet"``):
  ``time`` and ``<robot>.<signal>`` columns (see
  :data:`orchestrator.units.SIGNALS`), every ``output_interval``;
  ``v_new`` and ``omega_new`` are exactly what the plant received;
- ``summary.json``: ``"status": "running"`` from the start, then the final
  status with the safety, transparency and timing figures, and the error if
  the run stopped early;
- ``scenario.toml``: a verbatim copy of the scenario;
- ``commands/<robot>.csv`` and ``replay.toml``: the operator commands of the
  run at every step, and a scenario that replays them bit-identically.

A caller may give :class:`RunHooks` to add units around the blocks and a section to
the summary (``lvca live``: :mod:`orchestrator.live.session`).

Whatever stops a run (an FMU error, a crash in an isolated FMU, a hung FMU,
Ctrl-C, SIGTERM, SIGHUP, a full disk), the folder holds every row computed up
to the last write, and a summary that says so. See
:mod:`orchestrator.output.folder` for the folder's life cycle.
"""
from __future__ import annotations

import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Callable

import numpy as np

from . import fastcall, machine
from .avoidance import make_avoidance, prepare
from .delays import wire_blocks
from .errors import FMUError, OutputError, Terminated
from .fastcall import FMUFleet
from .fmu import FMUCache, FMUPlant, mapping_warnings, once_per_process
from .fmu.paths import portable_path
from .fmu.ports import listing
from .isolation import IsolatedPlants, plan
from .master import Interrupted, Master, ProgressCallback, RunResult
from .operators import operator_delayed
from .output import Recorder, RunFolder, read_signals, status_of
from .output.folder import BYTES_PER_VALUE, run_file
from .output.recorder import FLUSH_EVERY
from .scenario import Scenario, toml_value
from .scenario.keys import FILTER_KEYS, TOP_KEYS
from .scenario.world import world_toml
from .summary import SummaryBuilder, finish, header
from .haptics.block import haptic_units
from .haptics.layer import extra_columns
from .units import SIGNALS, Bus, SourcesBlock, Unit

__all__ = ["build_units", "simulate", "run_to_folder", "read_signals", "replay_toml", "RunHooks"]


class RunHooks:
    """What a caller adds to :func:`run_to_folder`; this base adds nothing."""

    #: s of wall time between two writes of the rows at most (:class:`~orchestrator.output.Recorder`)
    flush_every: float = FLUSH_EVERY

    def units(self, units: list[Unit]) -> list[Unit]:
        """The units to run, given those of the scenario in schedule order."""
        return units

    def heartbeat(self) -> int:
        """A count that grows while the run waits on purpose (the hung-FMU watchdog adds it to the rows)."""
        return 0

    def summary(self, result: RunResult | None, error: BaseException | None) -> dict:
        """Keys to add to summary.json when the run ends (``result`` None when the folder is
        written from the watchdog's thread)."""
        return {}


def build_units(scenario: Scenario, cache: FMUCache, fast: bool = True,
                note: Callable[[str], None] | None = None) -> tuple[list[Unit], Bus]:
    """The units of a scenario in schedule order, and their bus.

    With ``fast`` the plants are stepped together by one C call per phase
    (:mod:`orchestrator.fastcall`) where it can be compiled, else one by one;
    with ``scenario.isolation == "process"`` in worker processes (:mod:`orchestrator.isolation`).
    A robot whose FMU may be instantiated only once per process gets a worker of its own
    in any case. ``note`` receives what the user should know, once: the mapping's
    warnings (see :func:`orchestrator.fmu.mapping_warnings`) and those workers.
    """
    bus = Bus(scenario.robot_names, extra=extra_columns(scenario))
    robots = scenario.robots
    sources = SourcesBlock([r.source for r in robots], t_start=scenario.start_delay,
                           delayed=[operator_delayed(r.operator) for r in robots],
                           footprint_radii=[r.footprint_radius for r in robots], obstacles=scenario.obstacles)
    sources, haptic = haptic_units(scenario, sources, bus)  # the paper's HapticBlock without [haptic]
    units: list[Unit] = wire_blocks(scenario, sources, make_avoidance(scenario), haptic)
    loaded = []
    for i, r in enumerate(robots):
        try:
            loaded.append((r.plant, i, *cache.get(r.plant.fmu)))
        except Exception as exc:
            raise FMUError(f"robot {r.name!r} (FMU {str(r.plant.fmu)!r}) could not be loaded: "
                           f"{type(exc).__name__}: {exc}") from exc
    once = [once_per_process(md) for _, _, _, md in loaded]
    here, workers = plan(scenario.robot_names, [r.plant.fmu for r in robots], once,
                         scenario.isolation == "process")
    if note is not None:
        for text in _notes(loaded, [g for g in workers if once[g[0]]]):
            note(text)
    units += [IsolatedPlants([loaded[i] for i in g], scenario.step_timeout) for g in workers]
    if here:
        plants = [FMUPlant(*loaded[i]) for i in here]
        lib = fastcall.library() if fast else None
        units += [FMUFleet(plants, lib)] if lib is not None else plants
    return units, bus


def _notes(loaded: list, alone: list[list[int]]) -> list[str]:
    """The mapping warnings, once per FMU and mapping, and the robots given a worker of their own."""
    shared: dict[tuple, list] = {}
    for spec, _, _, md in loaded:
        key = (str(Path(spec.fmu).resolve()), tuple(sorted((r, p.variable, p.scale) for r, p in spec.ports.items())))
        shared.setdefault(key, [spec, md, []])[2].append(spec.robot)
    notes = [f"warning: {w}" for spec, md, names in shared.values() for w in mapping_warnings(spec, md, names)]
    by_fmu: dict[str, list[str]] = {}
    for (i,) in alone:
        by_fmu.setdefault(str(loaded[i][0].fmu), []).append(loaded[i][0].robot)
    for fmu, names in by_fmu.items():
        who = (f"robot {names[0]!r} runs in a worker process of its own" if len(names) == 1 else
               f"robots {listing(names)} run in worker processes of their own, one each")
        notes.append(f"FMU {fmu!r} may be instantiated only once per process "
                     f"(canBeInstantiatedOnlyOncePerProcess), so {who}")
    return notes


def simulate(scenario: Scenario, progress: ProgressCallback | None = None) -> RunResult:
    """Run a scenario from t = 0 to t_end with every row in memory; the result holds any error."""
    cache = FMUCache()
    try:
        prepare(scenario)
        units, bus = build_units(scenario, cache)
        return Master(units, bus, scenario.h).run(scenario.n_steps, progress)
    except Exception as exc:  # an FMU that cannot even be extracted or loaded
        return _empty(scenario, exc)
    finally:
        cache.close()


def estimate_bytes(scenario: Scenario) -> int:
    """A generous estimate of a run folder's size (bytes), for the free-space check."""
    n = len(scenario.robots)
    rows = scenario.n_steps // scenario.output_stride + 1
    per_value = BYTES_PER_VALUE if scenario.output_format == "csv" else 8
    signals = rows * (1 + n * (len(SIGNALS) + len(extra_columns(scenario)))) * per_value
    commands = (scenario.n_steps + 1) * n * 3 * BYTES_PER_VALUE
    return signals + commands


def run_to_folder(scenario: Scenario, out_dir: Path, progress: ProgressCallback | None = None,
                  guard: bool = False, log=None, hooks: RunHooks | None = None) -> tuple[RunResult, dict]:
    """Run a scenario, streaming its rows into ``out_dir``; return the result and the summary.

    The result holds no rows (they are on disk; see :func:`read_signals`).
    With ``guard`` (for the process that owns the terminal: the command line),
    SIGINT, SIGTERM and SIGHUP stop the run cleanly, and an FMU call that does
    not return within ``scenario.step_timeout`` s ends the run as failed
    (:mod:`orchestrator.guard`). ``hooks`` adds units and summary keys (:class:`RunHooks`).

    Raises
    ------
    OutputError
        Before the run: the folder cannot be used (see
        :meth:`orchestrator.output.RunFolder.prepare`), or a robot's name would put its
        file outside it (:func:`orchestrator.output.folder.run_file`).
    """
    log = sys.stderr if log is None else log
    hooks = RunHooks() if hooks is None else hooks
    prepare(scenario, note=lambda text: print(f"lvca: note: {text}", file=log))
    n = scenario.n_steps
    head = {**header(scenario, n), "scenario_file": str(Path(scenario.path).resolve()),
            "output_format": scenario.output_format,
            "output_interval": scenario.output_interval, "isolation": scenario.isolation,
            "machine": machine.machine(machine.load(), None)}  # its load_end comes with the final summary
    for name in scenario.robot_names:  # before anything is written or cleared
        run_file(out_dir, "commands", f"{name}.csv")
    files = {"scenario.toml": scenario.text, "replay.toml": replay_toml(scenario, out_dir)}
    folder = RunFolder.prepare(out_dir, head, files, estimate_bytes(scenario))
    builder = SummaryBuilder(scenario, warn=lambda text: print(f"lvca: warning: {text}", file=log))
    wall0 = time.perf_counter()
    try:
        recorder = Recorder(out_dir, scenario.robot_names, scenario.h, builder,
                            stride=scenario.output_stride, fmt=scenario.output_format,
                            flush_every=hooks.flush_every, extra=extra_columns(scenario))
    except OutputError as exc:
        result = _empty(scenario, exc)
        return result, _final(folder, builder, n, 0.0, exc, extra=hooks.summary(result, exc))
    cache = FMUCache()
    try:
        try:
            units, bus = build_units(scenario, cache, note=lambda text: print(f"lvca: {text}", file=log))
            units = hooks.units(units)
            master = Master(units, bus, scenario.h)
        except Exception as exc:
            return _close(_empty(scenario, exc), recorder, folder, builder, n, wall0, hooks)
        except KeyboardInterrupt:  # before the guard: the folder is prepared, it must not stay "running"
            stop = Interrupted("interrupted by the user (Ctrl-C) while the run was set up, before its first step")
            return _close(_empty(scenario, stop), recorder, folder, builder, n, wall0, hooks)
        if not guard:
            return _close(master.run(n, progress, recorder), recorder, folder, builder, n, wall0, hooks)
        from .guard import RunGuard

        def abandon(message: str, code: int) -> None:
            try:
                recorder.flush(timeout=2.0, owner=False)
            except Exception:  # noqa: S110 - a failed write is cut back; the summary covers the rows on disk
                pass
            stop = FMUError(message) if code == 1 else _signal_error(message, code)
            _final(folder, builder, n, time.perf_counter() - wall0, stop, recorder.rows_written,
                   extra=hooks.summary(None, stop))

        with RunGuard(lambda: recorder.rows + hooks.heartbeat(), lambda: _describe(master, recorder), abandon,
                      step_timeout=_watchdog_timeout(scenario, units), stream=log,
                      on_idle=lambda: recorder.flush(timeout=0, owner=False), fmu_state=master.fmu_state) as g:
            recorder.shield = g.deferred  # a signal never parts a block from its summary
            result = master.run(n, progress, recorder)
            with g.finishing():
                closed = _close(result, recorder, folder, builder, n, wall0, hooks)
                cache.close()  # here, where a repeated signal is only acknowledged
                return closed
    finally:
        cache.close()


def _empty(scenario: Scenario, error: BaseException) -> RunResult:
    """The result of a run that stopped before its first row."""
    signals = np.empty((0, len(scenario.robots), len(SIGNALS)))
    return RunResult(scenario.robot_names, scenario.h, np.empty(0), signals, scenario.n_steps, 0.0, error, 0)


def _close(result: RunResult, recorder: Recorder, folder: RunFolder, builder: SummaryBuilder,
           n: int, wall0: float, hooks: RunHooks) -> tuple[RunResult, dict]:
    try:
        recorder.close()
    except OutputError as exc:
        if result.error is None:
            result.error = exc
    if recorder.error is not None:
        result.error = result.error or recorder.error
        # a failed write was cut back: what the run recorded (the live pacing, the short replay) ends there
        result.rows = min(result.rows, builder.rows)
    return result, _final(folder, builder, n, time.perf_counter() - wall0, result.error, recorder.rows_written,
                          result.ended, hooks.summary(result, result.error))


def _final(folder: RunFolder, builder: SummaryBuilder, n: int, wall: float, error, rows_written: int = 0,
           ended: str | None = None, extra: dict | None = None) -> dict:
    summary = finish(builder, n, wall, error)
    summary["rows_written"] = rows_written
    summary["machine"] = {**folder.head["machine"], "load_end": machine.load()}
    if ended is not None:
        summary["ended"] = ended
    summary.update(extra or {})
    status = status_of(error, ended)
    folder.finish(summary, status)
    return {**folder.head, **summary, "status": status}


def _signal_error(message: str, code: int) -> BaseException:
    return Interrupted(message) if code == 130 else Terminated(message, code - 128)


def _watchdog_timeout(scenario: Scenario, units: list[Unit]) -> float:
    # plants in workers time out by themselves, with a precise message; this is the backstop
    t = scenario.step_timeout
    return 2 * t + 5.0 if any(isinstance(u, IsolatedPlants) for u in units) else t


def _describe(master: Master, recorder: Recorder) -> str:
    """What the master is calling now, for the hung-FMU message."""
    unit = master.unit
    k = recorder.rows - 1 if master.phase == "step" else recorder.rows
    t = max(k, 0) * master.h
    if isinstance(unit, FMUFleet):
        unit = unit.current or unit
    call = {"start": "instantiation and initialisation", "read": "get outputs", "step": "doStep"}[master.phase]
    if isinstance(unit, FMUPlant):
        log = "; ".join(unit.log) if unit.log else "no log message"
        return f"robot {unit.name!r} (FMU {str(unit.spec.fmu)!r}) {call} at t = {t:.6g} s (FMU log: {log})"
    if unit is None:
        return f"the master at t = {t:.6g} s"
    return f"unit {unit.name!r} ({call}) at t = {t:.6g} s"


def replay_toml(scenario: Scenario, folder: Path | None = None) -> str:
    """The scenario with each operator replaced by the commands this run recorded, for a
    replay.toml in ``folder`` (the run folder): its FMUs and filter.braking are named by
    ``{fmus}`` or relative to ``folder`` (:func:`.fmu.paths.portable_path`), its commands as
    ``commands/<robot>.csv``, so that the folder replays wherever it is moved."""
    lines = [f"# Replays the run of {portable_path(scenario.path, folder)!r} from commands/<robot>.csv", ""]
    top = {
        "name": scenario.name + "_replay", "h": scenario.h, "t_end": scenario.t_end,
        "start_delay": scenario.start_delay, "delay": scenario.delay,
        "goal_tolerance": scenario.goal_tolerance, "output_format": scenario.output_format,
    }
    if scenario.output_interval is not None:
        top["output_interval"] = scenario.output_interval
    lines += [f"{k} = {toml_value(v)}" for k, v in top.items()]
    if scenario.stall_time != TOP_KEYS["stall_time"].default:
        lines.append(f"stall_time = {toml_value(scenario.stall_time)}")
    # every filter key, so that a replay of any method (NH-ORCA's keys too) is the same run;
    # site only when it is not the default, so that old replays stay byte-identical
    braking = scenario.filter.braking  # "auto", or the analysis.json it read
    braking = braking if isinstance(braking, str) else portable_path(braking, folder)
    # ORCA's neighbour rule only when set (its default follows the robots, as here), "all" for no limit
    f = scenario.filter
    orca = ("orca_neighbor_dist", "orca_max_neighbors")
    lines += ["", "[filter]"] + [f"{k} = {toml_value(braking if k == 'braking' else v)}"
                                 for k, v in asdict(f).items()
                                 if (k != "site" or v != "robot") and k != "braking_model" and k not in orca]
    if f.orca_neighbor_dist is not None or f.orca_max_neighbors != FILTER_KEYS["orca_max_neighbors"].default:
        lines += [f"{k} = {toml_value('all' if v is None or v == float('inf') else v)}"
                  for k, v in zip(orca, (f.orca_neighbor_dist, f.orca_max_neighbors)) if v is not None or k != orca[0]]
    for r in scenario.robots:
        lines += ["", "[[robots]]", f"name = {toml_value(r.name)}",
                  f"fmu = {toml_value(portable_path(r.plant.fmu, folder))}",
                  f"safety_radius = {toml_value(r.safety_radius)}", f"footprint_radius = {toml_value(r.footprint_radius)}",
                  f"v_max = {toml_value(r.v_max)}"]
        if r.goal is not None:
            lines.append(f"goal = {toml_value(list(r.goal))}")
        if r.delays is not None:  # the same channels and seed replay the same arrivals
            lines.append(f"delays = {toml_value(r.delays.table())}")  # buffer only when set
        if r.haptic is not None:  # the same device and layer: the same felt force (docs/haptics.md)
            lines.append(f"haptic = {toml_value(r.haptic.table())}")
        lines += ["[robots.parameters]"] + [f"{k} = {toml_value(v)}" for k, v in r.plant.parameters.items()]
        lines += ["[robots.ports]"]
        for role, port in r.plant.ports.items():
            scale = "" if port.scale is None else f", scale = {toml_value(port.scale)}"
            lines.append(f"{role} = {{ variable = {toml_value(port.variable)}{scale} }}")
        if "omega" not in r.plant.ports:
            lines.append("omega = false")
        lines += ["[robots.operator]", 'type = "recorded"', f"file = {toml_value(f'commands/{r.name}.csv')}",
                  'interpolation = "zoh"']
        if not operator_delayed(r.operator):  # a live robot's commands before start_delay are the run's
            lines.append("delayed = false")
    lines += world_toml(scenario.world)
    return "\n".join(lines) + "\n"
