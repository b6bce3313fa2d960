"""Running a sweep on Dask: the tasks not in the results file yet, each record appended as it arrives.

The tasks run on a local ``dask.distributed`` cluster (processes, one thread each) unless
``scheduler`` names an existing one; its workers must be able to import this package (and,
for a scenario sweep, reach its FMUs and files at the same paths).

Each task runs its episode in a forked process of its own (:mod:`.watch`), so a hung or
crashing FMU ends only its run. A run that still kills its Dask worker process is
a failed record too: the local cluster gives each worker one task at a time and no
retries, so the KilledWorker names the episode, the method and the signal, and the nanny
restarts the worker. After Ctrl-C the local cluster's workers are killed rather than
asked to finish their tasks, so the sweep ends at once; every record it reported is on disk.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import LVCAError
from .config import SweepConfig
from .episodes import Episode, make_episode
from .results import DEFAULT_RESULTS, ResultsFile, ResultsMismatch, read_results
from .table import describe_hang, write_tables
from .tasks import finite, metrics, run_task, status


class SchedulerError(LVCAError, OSError):
    """``--scheduler`` is malformed (``malformed`` True) or no Dask scheduler answers there."""

    def __init__(self, message: str, malformed: bool = False):
        super().__init__(message)
        self.malformed = malformed


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did.

    ``ran`` tasks finished now (their records appended), ``skipped`` were in
    the file already, ``failed`` lists ``(episode, method, message)`` of tasks
    whose worker failed (not written, so a rerun retries them); ``errored`` those
    written now with an error (a run that failed, or killed its worker process); ``records``
    are the file's records of the requested tasks; ``interrupted`` after Ctrl-C;
    ``tables`` the aggregate written beside the results file (see :func:`.table.write_tables`).
    """

    path: Path
    total: int
    ran: int = 0
    skipped: int = 0
    failed: list[tuple[int, str, str]] = field(default_factory=list)
    #: (episode, method, error) of the records written now with an error (a crash included)
    errored: list[tuple[int, str, str]] = field(default_factory=list)
    #: (episode, method, what hung) of the records written now with status "hung"
    hung: list[tuple[int, str, str]] = field(default_factory=list)
    interrupted: bool = False
    records: list[dict] = field(default_factory=list)
    #: the Markdown and CSV tables written beside the results file (None if there was no record)
    tables: tuple[Path, Path] | None = None
    #: why the tables could not be written, if so
    table_error: str | None = None


def run_sweep(config: SweepConfig, results: str | Path = DEFAULT_RESULTS, *, client=None,
              scheduler: str | None = None, workers: int = 2,
              progress: Callable[[int, int], None] | None = None, log=None) -> SweepOutcome:
    """Run the tasks of ``config`` not yet in ``results``, appending each record as it finishes.

    Parameters
    ----------
    config : SweepConfig
        The sweep (validated here).
    results : path
        JSON Lines results file; created with its header, or resumed.
    client : distributed.Client, optional
        Use this client (left open); else connect to ``scheduler``, else start a
        ``LocalCluster`` of ``workers`` processes with one thread each. What is
        opened here is closed here.
    progress : callable, optional
        Called as ``progress(done, failed)`` after each finished task (and once
        before the first); a KeyboardInterrupt from it stops the sweep like Ctrl-C.
    log : stream, optional
        Where to say what runs (default stderr).

    The aggregate of the file's records of this sweep is written beside ``results``
    (``results.md``, ``results.csv``) when it returns, after an interruption too.

    Raises
    ------
    SweepConfigError, ResultsMismatch, ResultsLocked
        Before anything runs.
    """
    log = sys.stderr if log is None else log
    config.validated()
    wanted = [(i, m) for i in range(config.episodes) for m in config.methods]
    outcome = SweepOutcome(Path(results), len(wanted))
    with ResultsFile(results, config) as out:
        done = out.done()
        todo = [(i, m) for i, m in wanted if (i, m) not in done]
        outcome.skipped = len(wanted) - len(todo)
        try:
            if todo:
                _dispatch(config, todo, out, outcome, client, scheduler, workers, progress, log)
        finally:  # after Ctrl-C or a failure too: the tables of what the file holds
            wanted_set = set(wanted)
            seen: set = set()
            try:  # what the file holds: a Ctrl-C may land between a record's fsync and its count in memory
                on_disk = read_results(results)[1]
            except (OSError, ResultsMismatch):
                on_disk = out.records
            for r in on_disk:
                key = (r["episode"], r["method"])
                if key in wanted_set and key not in seen:
                    seen.add(key)
                    outcome.records.append(r)
            if outcome.records:
                note = "interrupted; rerun to resume" if outcome.interrupted or len(seen) < len(wanted) else ""
                try:
                    outcome.tables = write_tables(results, outcome.records, outcome.total, note)
                except OSError as exc:
                    outcome.table_error = f"cannot write the tables beside {results}: {exc}"
    return outcome


def _dispatch(config, todo, out: ResultsFile, outcome: SweepOutcome, client, scheduler, workers,
              progress, log) -> None:
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    from models import build

    build.ensure_built()  # once here, rather than racing in every worker
    episodes = {i: make_episode(config, i) for i in sorted({i for i, _ in todo})}
    deaths = _WorkerDeaths()
    local = False
    hurry = threading.Event()  # set on Ctrl-C: kill the local workers rather than wait for their tasks
    with contextlib.ExitStack() as stack:
        if client is None:
            if scheduler:
                client = stack.enter_context(connect(scheduler))
                where = f"the cluster at {scheduler}"
            else:
                client = _local_cluster(stack, workers, deaths, hurry)
                local = True
                where = f"a local cluster of {workers} worker process(es)"
        else:
            where = f"the cluster at {client.scheduler.address}"
        print(f"lvca sweep: {outcome.total} tasks ({config.episodes} episodes x {len(config.methods)} methods, "
              f"{config.n_robots} robots{'' if config.fleet is None else ' of ' + config.fleet.path}, "
              f"{config.t_end} s), {outcome.skipped} already in {out.path}, "
              f"{len(todo)} to run on {where}", file=log, flush=True)
        futures = {}
        queue = list(reversed(todo))

        def submit() -> None:
            i, m = queue.pop()
            # pure=False: every submission runs; the key names the task in the dashboard
            f = client.submit(run_task, config, episodes[i], m, pure=False, key=f"sweep-e{i}-{m}-{os.urandom(4).hex()}")
            futures[f] = (i, m)
            running.add(f)

        running = as_completed()
        # the local cluster gets one task per idle worker thread, so that a worker that dies
        # takes only the task it ran with it (a queued task would be charged its death too)
        throttle = local
        while queue and (not throttle or len(running.futures) < max(1, _threads(client))):
            submit()
        if progress is not None:
            progress(0, 0)
        try:
            for future in running:
                if throttle and queue:
                    if _threads(client) == 0:
                        client.wait_for_workers(1, timeout=60)  # the nannies restart dead workers
                    while queue and len(running.futures) < max(1, _threads(client)):
                        submit()
                i, m = futures[future]
                if future.status != "finished":
                    exc = future.exception()
                    if isinstance(exc, KilledWorker):
                        # the run took its worker process down (a crashing FMU): a failed record
                        record = _killed_record(config, episodes[i], m, exc, deaths)
                        out.append(record)
                        outcome.ran += 1
                        outcome.errored.append((i, m, record["error"]))
                    else:
                        outcome.failed.append((i, m, f"{type(exc).__name__}: {exc}"))
                else:
                    record = future.result()
                    if record.get("interrupted"):
                        outcome.interrupted = True  # a worker got the Ctrl-C first
                        break
                    record.pop("interrupted", None)
                    out.append(record)
                    outcome.ran += 1
                    if status(record) == "hung":
                        outcome.hung.append((i, m, describe_hang(record.get("hung"))))
                    elif record.get("error"):
                        outcome.errored.append((i, m, record["error"]))
                if progress is not None:
                    progress(outcome.ran, len(outcome.failed))
        except KeyboardInterrupt:
            outcome.interrupted = True
        finally:
            if outcome.interrupted and local:
                hurry.set()
            pending = [f for f in futures if not f.done()]
            if pending and not hurry.is_set():
                with contextlib.suppress(Exception):
                    client.cancel(pending)


def _threads(client) -> int:
    """Worker threads the cluster has now (0 while its workers restart)."""
    return sum(client.nthreads().values())


def connect(scheduler: str, timeout: float = 3.0):
    """A ``distributed.Client`` of the scheduler at ``scheduler``, or :class:`SchedulerError`
    within about ``timeout`` s (a malformed address at once, with what is wrong).

    The scheduler is asked who it is before the Client is made: a Client waits for
    good on a port that accepts connections but never answers.
    """
    import asyncio
    import gc
    import socket

    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import backends
    from distributed.core import rpc

    def malformed(why: str) -> SchedulerError:
        return SchedulerError(f"--scheduler {scheduler!r} is not a Dask scheduler address ({why}); "
                              "give it as tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786", malformed=True)

    try:
        scheme, location = parse_address(scheduler)
        if scheme not in backends:
            raise ValueError(f"unknown address scheme {scheme!r}; the schemes are {sorted(backends)}")
        if scheme in ("tcp", "tls", "ws", "wss"):
            host, port = parse_host_port(location)
            if not 0 < int(port) < 65536:
                raise ValueError(f"port {port} is not in 1-65535")
    except (ValueError, TypeError) as exc:
        raise malformed(str(exc)) from None
    where = f"the Dask scheduler at {scheduler}"
    hint = "check that it runs (`dask scheduler` prints its address) and that this machine can reach it"
    deadline = time.monotonic() + timeout
    if scheme in ("tcp", "tls", "ws", "wss"):
        # a plain TCP connection fails at once when refused, where Dask would retry until the timeout
        try:
            socket.create_connection((host, int(port)), timeout=timeout).close()
        except OSError as exc:
            raise SchedulerError(f"cannot reach {where} ({exc or type(exc).__name__}); {hint}") from None

    async def identity():
        async with rpc(scheduler) as remote:
            return await remote.identity()

    try:
        who = asyncio.run(asyncio.wait_for(identity(), max(0.5, deadline - time.monotonic())))
        if not (isinstance(who, dict) and who.get("type") == "Scheduler"):
            raise TypeError(f"it answered as {who.get('type') if isinstance(who, dict) else who!r}")
        return Client(scheduler, timeout=f"{timeout}s")
    except Exception as exc:
        previous, sys.unraisablehook = sys.unraisablehook, lambda *_: None
        try:
            gc.collect()  # a half-built Client's __del__ would print a second traceback
        finally:
            sys.unraisablehook = previous
        why = "no answer" if isinstance(exc, (asyncio.TimeoutError, TimeoutError)) else f"{type(exc).__name__}: {exc}"
        raise SchedulerError(f"cannot connect to {where} within {timeout:g} s ({why}); {hint}") from None


class _WorkerDeaths:
    """What the local cluster's nannies say when a worker process dies: pid -> message
    ("Worker process 123 was killed by signal 11"), kept out of the terminal since the
    sweep reports each death in the record of the task that caused it."""

    #: distributed's own log lines that a KilledWorker record says better
    QUIET = ("was killed by signal", "exited with status", "marked as failed because",
             "Restarting worker")

    def __init__(self):
        import re

        self.by_pid: dict[int, str] = {}
        self._pid = re.compile(r"Worker process (\d+) ")

    def filter(self, record) -> bool:
        message = record.getMessage()
        match = self._pid.search(message)
        if match and ("killed by signal" in message or "exited with status" in message):
            self.by_pid[int(match.group(1))] = message
        return not any(q in message for q in self.QUIET) and record.levelno >= _DASK_LOG_LEVEL

    def describe(self, pid: int | None, wait: float = 2.0) -> str:
        """``exit signal 11, SIGSEGV`` for the worker process ``pid``, if a nanny said so
        within ``wait`` s (the scheduler may report the death before the nanny logs it)."""
        import re
        import signal

        deadline = time.monotonic() + wait
        while pid is not None and pid not in self.by_pid and time.monotonic() < deadline:
            time.sleep(0.02)
        message = self.by_pid.get(pid or -1, "")
        match = re.search(r"killed by signal (\d+)", message)
        if match:
            number = int(match.group(1))
            try:
                return f"exit signal {number}, {signal.Signals(number).name}"
            except ValueError:
                return f"exit signal {number}"
        match = re.search(r"exited with status (-?\d+)", message)
        if match:
            return f"exit status {match.group(1)}"
        return "exit signal unknown: see the worker's log"


#: The level at which distributed's log lines reach the terminal during a local sweep.
_DASK_LOG_LEVEL = 40  # logging.ERROR


def _local_cluster(stack: contextlib.ExitStack, workers: int, deaths: _WorkerDeaths,
                   hurry: threading.Event | None = None):
    """Start a LocalCluster of ``workers`` one-thread processes on ``stack``; return its Client.
    When ``hurry`` is set by the time the stack closes, the workers are killed first.

    A task whose run kills its worker process (a segfaulting FMU) fails at once with
    KilledWorker instead of being retried on the next worker (allowed-failures 0), and
    a worker holds only the task it runs (worker-saturation 1.0), so a death charges
    no innocent queued task. On exit the workers are closed before the scheduler: a
    worker whose heartbeat meets a closed scheduler logs a traceback. The worker processes
    log nothing below CRITICAL: on a loaded machine a late heartbeat logs a traceback that
    tells the user nothing (the sweep records every task's failure itself).
    """
    import logging
    import signal

    import dask
    from distributed import Client, LocalCluster

    # non-daemonic workers may start processes: a scenario's isolation = "process" works in a task
    stack.enter_context(dask.config.set({"distributed.scheduler.allowed-failures": 0,
                                         "distributed.scheduler.worker-saturation": 1.0,
                                         "distributed.worker.daemon": False}))
    for name in ("distributed.nanny", "distributed.scheduler"):
        logger = logging.getLogger(name)
        level = logger.level
        logger.addFilter(deaths.filter)
        stack.callback(logger.removeFilter, deaths.filter)
        stack.callback(logger.setLevel, level)
    # the worker processes inherit an ignored SIGINT, so a Ctrl-C at the
    # terminal reaches only this process, which then stops them cleanly
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = stack.enter_context(LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True,
            dashboard_address=":0", silence_logs=logging.CRITICAL))
    finally:
        signal.signal(signal.SIGINT, previous)
    # the nannies' death notices are INFO: let them reach the filter, which drops them
    logging.getLogger("distributed.nanny").setLevel(logging.INFO)
    client = Client(cluster)
    stack.callback(_close_workers_first, client, cluster, hurry)
    return client


def _close_workers_first(client, cluster, hurry: threading.Event | None = None, timeout: float = 10.0) -> None:
    """Let every worker close itself (it stops its heartbeat first) while the scheduler
    still answers, then close the client; ``timeout`` in s. With ``hurry`` set, kill
    the worker processes first (SIGKILL; the runs they forked die with them)."""
    if hurry is not None and hurry.is_set():
        _kill_workers(cluster)
    with contextlib.suppress(Exception):
        cluster.scale(0)
        deadline = time.monotonic() + timeout
        while client.scheduler_info()["workers"] and time.monotonic() < deadline:
            time.sleep(0.05)
    with contextlib.suppress(Exception):
        client.close()


def _kill_workers(cluster) -> None:
    """SIGKILL the local cluster's worker processes, telling their nannies not to restart them."""
    for nanny in list(getattr(cluster, "workers", {}).values()):
        with contextlib.suppress(Exception):
            nanny.close_gracefully(reason="lvca sweep: Ctrl-C")
            pid = nanny.pid
            if pid:
                os.kill(pid, signal.SIGKILL)


def _killed_record(config: SweepConfig, episode: Episode, method: str, exc, deaths: _WorkerDeaths) -> dict:
    """The failed record of a task that killed its worker process (KilledWorker)."""
    pid = getattr(getattr(exc, "last_worker", None), "pid", None)
    record = {"type": "record", "episode": episode.index, "method": method, "seed": config.seed,
              "params": episode.to_dict(), **metrics({})}
    record["status"] = "error"
    record["error"] = (f"KilledWorker: episode {episode.index}, method {method}: the worker process died "
                       f"({deaths.describe(pid)}) while running it; most likely the plant FMU "
                       f"{_plants(config)} crashed (its own output, if any, is in the "
                       "worker's stderr)")
    record["wall_time"] = None
    return finite(record)


def _plants(config: SweepConfig) -> str:
    """The plant FMU(s) of the sweep's robots, for a message."""
    if config.fleet is not None:
        return ", ".join(sorted({Path(r.fmu).name for r in config.fleet.robots}))
    return config.fmu or "Unicycle"
