"""Plant FMUs in worker processes (``isolation = "process"``, ``lvca run --isolate``).

The plants are spread over a few forked worker processes (one per CPU core at
most); each :class:`IsolatedPlants` unit drives one worker, which steps its
robots' :class:`~orchestrator.fmu.FMUPlant` in turn. An FMU that crashes (a
segfault, an abort) or hangs takes down only its worker: the master gets an
:class:`~orchestrator.errors.FMUError` naming the robot, the FMU, the FMI call,
the signal and the time, with the FMU's last log lines, and the run folder
keeps every row up to then. The worker names the robot it is calling in a
small shared memory block, so the parent knows whom a crash belongs to.

``step`` sends the inputs and returns; the next ``read`` waits for the outputs,
so the workers advance in parallel. A reply that does not come within
``step_timeout`` s means a hung FMU: the worker is killed. The results are
bit-identical to the in-process path, since the workers run the same code on
the same values. Each worker steps its plants with the same C loop as the
in-process path (:mod:`orchestrator.fastcall`); the messages are fixed-size
structs on two plain pipes, with one ``poll`` for the timeout.
"""
from __future__ import annotations

import ctypes
import mmap
import multiprocessing
import os
import select
import signal
import struct
import threading
from collections import deque
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from fmpy.model_description import ModelDescription

from . import fastcall
from .errors import FMUError
from .fastcall import FMUFleet
from .fmu import FMUPlant, PlantSpec
from .fmu.ports import listing
from .units import COLUMN, PLANT_INPUTS, PLANT_OUTPUTS, Bus, Unit

_HEAD = struct.Struct("<qd")  # k (-1: quit), t (s); then v_new, omega_new per robot (m/s, rad/s)
_REPLY = struct.Struct("<BI")  # ok (1) or failed (0), length of the text after the outputs
_MARK = struct.Struct("<qq")   # robot being called (index in the worker), call (see _CALLS)
_CALLS = ("instantiation and initialisation", "doStep", "get outputs")
_OUT = slice(COLUMN[PLANT_OUTPUTS[0]], COLUMN[PLANT_OUTPUTS[-1]] + 1)
_IN = slice(COLUMN[PLANT_INPUTS[0]], COLUMN[PLANT_INPUTS[-1]] + 1)


def _read_exactly(fd: int, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = os.read(fd, n - len(data))
        if not chunk:
            raise EOFError
        data += chunk
    return data


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _worker(fd_in: int, fd_out: int, mark: mmap.mmap, plants: list[tuple[PlantSpec, Path, ModelDescription]],
            h: float, t0: float) -> None:
    """The worker's loop: start its plants, then step them on request until told to quit."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_IGN)  # the parent stops us; a Ctrl-C is for it
    try:  # Linux: die with the parent, even a SIGKILLed one, rather than linger in an FMU
        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    bus = Bus([spec.robot for spec, _, _ in plants])
    units = [FMUPlant(spec, i, unzip, md) for i, (spec, unzip, md) in enumerate(plants)]
    m = len(units)
    inputs = struct.Struct(f"<{2 * m}d")
    # the same C loop as in process, naming the plant it calls in the shared block
    robot = ctypes.c_long.from_buffer(mark)
    lib = fastcall.library()
    fleet = FMUFleet(units, lib, current=robot) if lib is not None else None
    started: list[FMUPlant] = []

    def reply(ok: bool, text: str) -> None:
        data = text.encode()
        _write_all(fd_out, _REPLY.pack(ok, len(data)) + bus.data[:, _OUT].tobytes() + data)

    def logs() -> str:
        # the FMUs' new log lines travel with the outputs, so a crash loses none
        lines = [f"{u.name}: {line}" for u in units for line in u.log]
        for u in units:
            u.log.clear()
        return "\n".join(lines)

    call = ctypes.c_long.from_buffer(mark, 8)

    def each(method: str, *args) -> None:
        for i, u in enumerate(units):
            robot.value = i
            getattr(u, method)(*args)

    parts = [fleet] if fleet is not None else units
    try:
        call.value = 0
        for u in parts:
            started.append(u)
            u.start(bus, h, t0)
        call.value = 2
        fleet.read(0) if fleet is not None else each("read", 0)
        while True:
            reply(True, logs())
            msg = _read_exactly(fd_in, _HEAD.size + inputs.size)
            k, t = _HEAD.unpack_from(msg)
            if k < 0:
                break
            bus.data[:, _IN] = np.frombuffer(msg, offset=_HEAD.size).reshape(m, 2)
            call.value = 1
            fleet.step(k, t) if fleet is not None else each("step", k, t)
            call.value = 2
            fleet.read(k + 1) if fleet is not None else each("read", k + 1)
    except (EOFError, BrokenPipeError):
        pass  # the parent is gone
    except FMUError as exc:
        reply(False, str(exc))
    except Exception as exc:
        reply(False, units[max(robot.value, 0)]._message(f"failed ({type(exc).__name__}: {exc})", 0.0))
    finally:
        for u in started:
            u.stop()


def hung_error(message: str, robot: str, fmu: str, call: str, t: float, step_timeout: float) -> FMUError:
    """The FMUError of an FMU call that did not return within ``step_timeout`` s, with ``hung``:
    ``robot``, ``fmu``, ``call`` ("doStep", ...), ``t`` (s, the time of its step) and
    ``step_timeout`` (s), for callers that record hangs (``lvca sweep``)."""
    error = FMUError(message)
    error.hung = {"robot": robot, "fmu": fmu, "call": call, "t": t, "step_timeout": step_timeout}
    return error


_per_run = threading.local()


@contextmanager
def workers_per_run(n: int):
    """Runs started in this thread meanwhile spread their plants over at most ``n`` workers.

    For callers that already run one simulation per core (the tasks of ``lvca sweep``),
    where a worker per core and run would only add processes and context switches.
    """
    old = getattr(_per_run, "workers", None)
    _per_run.workers = n
    try:
        yield
    finally:
        _per_run.workers = old


def groups(n: int, workers: int | None = None) -> list[range]:
    """Robots 0..n-1 in contiguous groups, one per worker (one per CPU core by default,
    or as :func:`workers_per_run` says)."""
    w = max(1, min(n, workers or getattr(_per_run, "workers", None) or os.cpu_count() or 1))
    bounds = [round(i * n / w) for i in range(w + 1)]
    return [range(a, b) for a, b in zip(bounds, bounds[1:])]


def can_fork() -> bool:
    """Whether worker processes can be forked here (not on Windows)."""
    return "fork" in multiprocessing.get_all_start_methods()


def plan(robots: list[str], fmus: list[Path], once: list[bool], isolate: bool) -> tuple[list[int], list[list[int]]]:
    """The robots (by index) stepped in this process, and the groups stepped in worker processes.

    ``once[i]``: robot i's FMU declares canBeInstantiatedOnlyOncePerProcess, so it gets a
    worker of its own, with or without ``isolate``; with ``isolate`` every other robot runs
    in a worker too (one per CPU core, see :func:`groups`). Without fork, one such robot
    per FMU file can still run in this process; two are refused with an FMUError.
    """
    n = len(robots)
    alone = [i for i in range(n) if once[i]]
    rest = [i for i in range(n) if not once[i]]
    if not can_fork():
        if isolate:
            raise FMUError("isolation = \"process\" (--isolate) needs forked worker processes, which this "
                           "platform does not offer; run without it")
        by_fmu: dict[Path, list[str]] = {}
        for i in alone:
            by_fmu.setdefault(Path(fmus[i]).resolve(), []).append(robots[i])
        clash = {f: names for f, names in by_fmu.items() if len(names) > 1}
        if clash:
            fmu, names = next(iter(clash.items()))
            raise FMUError(f"robots {listing(names)} use FMU {str(fmu)!r}, which may be "
                           "instantiated only once per process (canBeInstantiatedOnlyOncePerProcess), and this "
                           "platform cannot fork a worker process for each: give each robot a copy of the FMU "
                           "exported under another model identifier, or run on Linux or macOS")
        return list(range(n)), []
    if not isolate:
        return rest, [[i] for i in alone]
    return [], [[i] for i in alone] + [[rest[j] for j in g] for g in groups(len(rest)) if len(g)]


class IsolatedPlants(Unit):
    """Some robots' plant FMUs stepped in one worker process (see the module docstring).

    ``plants`` holds (spec, bus row, extracted folder, model description) per robot.
    """

    advances_time = True

    def __init__(self, plants: list[tuple[PlantSpec, int, Path, ModelDescription]], step_timeout: float = 10.0):
        self.specs = [p[0] for p in plants]
        self.rows = [p[1] for p in plants]
        self._payload = [(spec, Path(unzip), md) for spec, _, unzip, md in plants]
        self.name = "plants of " + ", ".join(repr(s.robot) for s in self.specs)
        self.step_timeout = step_timeout
        self.logs = {s.robot: deque(maxlen=20) for s in self.specs}
        self._proc = None
        self._t = 0.0

    def start(self, bus: Bus, h: float, t0: float) -> None:
        ctx = multiprocessing.get_context("fork")
        to_child, self._send = os.pipe()
        self._recv, from_child = os.pipe()
        self._mark = mmap.mmap(-1, _MARK.size)  # shared with the forked child
        self._proc = ctx.Process(target=_worker, args=(to_child, from_child, self._mark, self._payload, h, t0),
                                 name="lvca-plants", daemon=True)
        self._proc.start()
        os.close(to_child)
        os.close(from_child)
        self._poll = select.poll()
        self._poll.register(self._recv, select.POLLIN)
        self._timeout_ms = -1 if self.step_timeout == float("inf") else max(1, int(self.step_timeout * 1000))
        self._bus = bus.data
        self._n_out = len(self.rows) * (_OUT.stop - _OUT.start)
        self._t = t0
        self._pending = self._receive()

    def read(self, k: int) -> None:
        if self._pending is None:
            self._pending = self._receive()
        self._bus[self.rows, _OUT] = self._pending
        self._pending = None

    def step(self, k: int, t: float) -> None:
        self._t = t
        try:
            _write_all(self._send, _HEAD.pack(k, t) + self._bus[self.rows, _IN].tobytes())
        except OSError:
            self._died()

    def _receive(self) -> np.ndarray:
        if not self._poll.poll(self._timeout_ms):
            spec, call = self._marked()
            self._kill()
            raise hung_error(self._message(
                spec, f"did not return from {call} within step_timeout = {self.step_timeout:g} s; its worker "
                "process was stopped (raise step_timeout if the FMU is only slow)"),
                spec.robot, str(spec.fmu), call, self._t, self.step_timeout)
        try:
            ok, n = _REPLY.unpack(_read_exactly(self._recv, _REPLY.size))
            outputs = np.frombuffer(_read_exactly(self._recv, 8 * self._n_out)).reshape(len(self.rows), -1)
            text = _read_exactly(self._recv, n).decode(errors="replace") if n else ""
        except (EOFError, OSError):
            self._died()
        if not ok:
            self._kill()
            raise FMUError(text)
        for line in text.split("\n") if text else ():
            robot, _, message = line.partition(": ")
            self.logs.get(robot, self.logs[self.specs[0].robot]).append(message)
        return outputs

    def _marked(self) -> tuple[PlantSpec, str]:
        i, call = _MARK.unpack(self._mark[:])
        return self.specs[min(max(i, 0), len(self.specs) - 1)], _CALLS[call]

    def _died(self):
        self._proc.join(2.0)
        code = self._proc.exitcode
        how = f"was killed by {signal.Signals(-code).name}" if code is not None and code < 0 else \
            f"exited with status {code}"
        spec, call = self._marked()
        raise FMUError(self._message(spec, f"crashed during {call}: its worker process {how}"))

    def _message(self, spec: PlantSpec, what: str) -> str:
        log = self.logs[spec.robot]
        text = "; ".join(log) if log else "no log message"
        return f"robot {spec.robot!r} (FMU {str(spec.fmu)!r}) {what} at t = {self._t:.6g} s. FMU log: {text}"

    def _kill(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            self._proc.kill()
            self._proc.join(2.0)

    def stop(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            if proc.is_alive():
                _write_all(self._send, _HEAD.pack(-1, 0.0) + bytes(16 * len(self.rows)))
                proc.join(min(self.step_timeout, 5.0))
        except OSError:
            pass
        finally:
            if proc.is_alive():
                proc.kill()
                proc.join(2.0)
            os.close(self._send)
            os.close(self._recv)
            self._mark.close()
