"""One sweep task's run in a forked process of its own, watched for a hung FMU.

A Dask task runs in a worker thread, where neither a signal nor the watchdog of
:mod:`orchestrator.guard` can stop an FMU call that never returns. So
:func:`run_watched` forks a child that runs the whole scenario (its plants stepped
in that process, as ``lvca run`` steps them, at no cost per step) and sends the
task's figures back on a pipe. A thread of the child watches the master: when no
row has been recorded for the scenario's ``step_timeout`` s while one FMU call was under way
all that time (never for the master's own work), it names the robot,
its FMU, the FMI call and the time (as ``lvca run``'s watchdog does) and the child
ends; a crashing FMU takes down only the child. The parent keeps a backstop of
its own (the child ticks in a shared page from its start, while it builds its
units too) and cleans up the FMUs' extracted copies either way.

Plants in isolation workers (a scenario's ``isolation = "process"``) time each call
themselves and raise the hang with the robot, FMU, call and time their worker names
(:class:`~orchestrator.isolation.IsolatedPlants`). While the master calls such a unit the
watcher is only their backstop, at :func:`backstop` (as ``lvca run``'s watchdog is): two
clocks of the same ``step_timeout`` on one call would race, and the watcher, which sees
only "get outputs" of the whole unit, could win under load.

A plant stepped through the isolation workers of :mod:`orchestrator.isolation`
would be watched per call as well, but costs a pipe round trip per step: 2.3 times
the wall time of a default sweep task on two cores (docs/sweep.md).
"""
from __future__ import annotations

import ctypes
import dataclasses
import json
import mmap
import os
import select
import signal
import struct
import threading
import time
from typing import Callable

import numpy as np

#: s between two looks of the child's watcher at the master.
WATCH_PERIOD = 0.05
#: The shared page: the watcher's ticks and the rows recorded so far.
_BEAT = struct.Struct("<qq")
_CALLS = {"start": "instantiation and initialisation", "read": "get outputs", "step": "doStep"}


def backstop(step_timeout: float) -> float:
    """s without a tick of the child's watcher after which the parent kills the child."""
    return 2 * step_timeout + 5.0


def run_watched(scenario, figures: Callable[[object, object], dict]) -> dict:
    """Run ``scenario`` in a forked child and return what the task records of it.

    ``figures(result, scenario)`` runs in the child after a finished run (also one
    stopped by an error) and returns a JSON-ready dict: the record's figures.

    Returns
    -------
    dict
        ``figures(...)`` plus ``error`` (``"Type: message"`` or None), ``status``
        (``"ok"``, ``"error"``, ``"hung"``) and ``hung`` (``robot``, ``fmu``,
        ``call``, ``t`` in s, ``step_timeout`` in s, or None). For a hung or
        crashed child the figures are None (``figures({})`` is the caller's).
    """
    import gc

    from .. import fastcall, run, summary  # noqa: F401 - imported and loaded here, not again in every child
    from ..fmu import FMUCache

    fastcall.library()
    cache = FMUCache()
    for r in scenario.robots:  # extracted here, so the parent removes them even if the child is killed
        try:
            cache.get(r.plant.fmu)
        except Exception:
            pass  # the child's build_units reports it, naming the robot
    beat = mmap.mmap(-1, _BEAT.size)
    read_fd, write_fd = os.pipe()
    try:
        pid = -1
        gc.freeze()  # the child's collector then leaves the worker's objects alone: no copy-on-write of them
        try:
            pid = os.fork()
        finally:
            if pid != 0:
                gc.unfreeze()
        if pid == 0:  # the child: never returns
            os.close(read_fd)
            _child(scenario, cache, figures, write_fd, beat)
        os.close(write_fd)
        return _parent(scenario, pid, read_fd, beat)
    finally:
        os.close(read_fd)
        beat.close()
        cache.close()


def _parent(scenario, pid: int, fd: int, beat: mmap.mmap) -> dict:
    """Read the child's message until it ends; kill it if its watcher stops ticking."""
    limit = backstop(scenario.step_timeout)
    data = b""
    tick, since = -1, time.monotonic()
    poller = select.poll()
    poller.register(fd, select.POLLIN | select.POLLHUP)
    killed = False
    while True:
        if poller.poll(int(WATCH_PERIOD * 4000)):
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                break
            data += chunk
            continue
        now_tick, _ = _BEAT.unpack(beat[:])
        now = time.monotonic()
        if now_tick != tick:
            tick, since = now_tick, now
        elif now - since >= limit:
            os.kill(pid, signal.SIGKILL)
            killed = True
            break
    _, code = os.waitpid(pid, 0)
    if data and not killed:
        try:
            return json.loads(data.decode())
        except ValueError:
            pass  # torn by a crash right while it was written
    _, rows = _BEAT.unpack(beat[:])
    t = max(rows - 1, 0) * scenario.h
    plants = ", ".join(sorted({repr(str(r.plant.fmu)) for r in scenario.robots}))
    if killed:
        return _hung_outcome(f"FMUError: the run stopped answering at about t = {t:.6g} s (its watcher did not "
                             f"tick for {limit:g} s); its process was killed; plant FMU(s) {plants}",
                             {"robot": None, "fmu": None, "call": None, "t": t,
                              "step_timeout": scenario.step_timeout})
    how = (f"was killed by {signal.Signals(-os.waitstatus_to_exitcode(code)).name}"
           if os.WIFSIGNALED(code) else f"exited with status {os.waitstatus_to_exitcode(code)}")
    return {"error": f"FMUError: the run's process {how} at about t = {t:.6g} s; most likely a plant FMU "
                     f"crashed ({plants}); its own output, if any, is in the worker's stderr",
            "status": "error", "hung": None, "figures": None}


def _hung_outcome(message: str, hung: dict) -> dict:
    return {"error": message, "status": "hung", "hung": hung, "figures": None}


def _child(scenario, cache, figures, fd: int, beat: mmap.mmap) -> None:
    """The forked child: run, send the outcome as JSON, exit without running the worker's atexit hooks."""
    code = 0
    try:
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(s, signal.SIG_IGN)  # the sweep stops us; a Ctrl-C is for it
        try:  # Linux: die with the worker, even a SIGKILLed one, rather than linger in an FMU
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
        _send(fd, _run(scenario, cache, figures, fd, beat))
    except BaseException as exc:  # noqa: BLE001 - whatever it is, the parent must hear of it
        try:
            _send(fd, {"error": f"{type(exc).__name__}: {exc}", "status": "error", "hung": None,
                       "figures": None})
        except BaseException:
            code = 1
    finally:
        os._exit(code)


def _send(fd: int, message: dict) -> None:
    from .results import finite

    view = memoryview(json.dumps(finite(message), allow_nan=False).encode())
    while view:
        view = view[os.write(fd, view):]


def _run(scenario, cache, figures, fd: int, beat: mmap.mmap) -> dict:
    from ..isolation import workers_per_run
    from ..master import Master, MemoryRecorder, RunResult
    from ..run import build_units
    from ..units import SIGNALS

    # the parent's backstop counts from the fork: tick while the units are built too (a first task
    # imports and loads more, which on a busy machine can take longer than the backstop)
    built = threading.Event()
    ticker = threading.Thread(target=_tick, args=(beat, built), name="lvca-sweep-tick", daemon=True)
    ticker.start()
    try:
        with workers_per_run(1):  # a scenario's isolated plants: the cluster runs a task per core already
            units, bus = build_units(scenario, cache)
    except Exception as exc:  # an FMU that cannot be loaded: recorded as simulate() records it
        signals = np.empty((0, len(scenario.robots), len(SIGNALS)))
        result = RunResult(scenario.robot_names, scenario.h, np.empty(0), signals, scenario.n_steps, 0.0, exc, 0)
        return _finished(result, scenario, figures)
    finally:
        built.set()
        ticker.join()  # the watcher ticks from here on
    master = Master(units, bus, scenario.h)

    class SharedRows(MemoryRecorder):
        """Every row in memory, and their count in the shared page (the time of a crash)."""

        shared = ctypes.c_int64.from_buffer(beat, 8)

        def row(self, data) -> None:
            super().row(data)
            self.shared.value = self.rows

    recorder = SharedRows(scenario.n_steps + 1, bus.data.shape)
    done = threading.Event()
    sent = threading.Lock()  # the watcher or the main thread sends, not both
    watcher = threading.Thread(target=_watch, args=(master, recorder, scenario, fd, beat, done, sent),
                               name="lvca-sweep-watch", daemon=True)
    watcher.start()
    result = master.run(scenario.n_steps, recorder=recorder)
    done.set()
    if not sent.acquire(blocking=False):
        threading.Event().wait()  # the watcher is reporting a hang and ends the process
    rows = result.rows  # the rows simulate() would keep in memory
    result = dataclasses.replace(result, times=np.arange(rows) * scenario.h, signals=recorder.data[:rows])
    out = _finished(result, scenario, figures)
    hung = getattr(result.error, "hung", None)  # a scenario with isolation = "process" times out by itself
    if hung is not None:
        out.update(status="hung", hung=dict(hung))
    return out


def _tick(beat: mmap.mmap, built: threading.Event) -> None:
    """Tick in the shared page every WATCH_PERIOD s until ``built`` is set (the units are built)."""
    ticks = 0
    while not built.wait(WATCH_PERIOD):
        ticks -= 1  # negative: never a value the watcher's own count (from 1) takes
        beat[:8] = _BEAT.pack(ticks, 0)[:8]


def _finished(result, scenario, figures) -> dict:
    from ..master import Interrupted

    error = result.error
    return {"figures": figures(result, scenario),
            "error": None if error is None else f"{type(error).__name__}: {error}",
            "interrupted": isinstance(error, Interrupted),
            "status": "ok" if error is None else "error", "hung": None}


def _watch(master, recorder, scenario, fd: int, beat: mmap.mmap, done: threading.Event,
           sent: threading.Lock) -> None:
    """The child's watcher: tick until the process ends (the summary too is work), and report a
    master that records no row for step_timeout s while one FMU call is under way all that time
    (:meth:`~orchestrator.master.Master.fmu_state`: the master's own work, a slow block, is never
    blamed on an FMU, as in ``lvca run``'s watchdog)."""
    rows, calls, since, ticks = -1, -1, time.monotonic(), 0
    while True:
        time.sleep(WATCH_PERIOD)
        ticks += 1
        beat[:8] = _BEAT.pack(ticks, 0)[:8]
        now_rows, now = recorder.rows, time.monotonic()
        in_call, now_calls = master.fmu_state()
        if done.is_set() or now_rows != rows or not in_call or now_calls != calls:
            rows, calls, since = now_rows, now_calls, now
            continue
        if now - since < _limit(master.unit, scenario.step_timeout) or not sent.acquire(blocking=False):
            continue
        hung = _describe(master, scenario)
        where = f"robot {hung['robot']!r} (FMU {hung['fmu']!r})" if hung["robot"] else f"unit {hung['unit']!r}"
        log = hung.pop("log")
        if hung["robot"] is not None:
            hung.pop("unit")  # a robot's plant: named by the robot and its FMU
        _send(fd, _hung_outcome(
            f"FMUError: {where} did not return from {hung['call']} within step_timeout = "
            f"{scenario.step_timeout:g} s; its run was stopped (raise step_timeout if the FMU is only slow) "
            f"at t = {hung['t']:.6g} s. FMU log: {log}", hung))
        os._exit(0)


def _limit(unit, step_timeout: float) -> float:
    """s without a new row after which the watcher reports ``unit`` (the one the master calls) as hung:
    ``step_timeout``, or only the backstop for plants that time their calls themselves."""
    from ..isolation import IsolatedPlants

    return backstop(step_timeout) if isinstance(unit, IsolatedPlants) else step_timeout


def _describe(master, scenario) -> dict:
    """Who the master is calling now: robot, FMU, call, t (s), as ``lvca run``'s watchdog says it."""
    from ..fastcall import FMUFleet
    from ..fmu import FMUPlant

    unit, phase = master.unit, master.phase
    t = max(master.current_step, 0) * master.h  # exact, where the recorder's count may lag a block
    if isinstance(unit, FMUFleet):
        unit = unit.current or unit
    out = {"robot": None, "fmu": None, "call": _CALLS.get(phase, phase), "t": t,
           "step_timeout": scenario.step_timeout, "unit": getattr(unit, "name", "the master"),
           "log": "no log message"}
    if isinstance(unit, FMUPlant):
        out.update(robot=unit.name, fmu=str(unit.spec.fmu), log="; ".join(unit.log) if unit.log else out["log"])
    return out
