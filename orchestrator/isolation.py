"""Plant FMUs in worker processes (``isolation = "process"``, ``lvca run --isolate``).

Each :class:`IsolatedPlant` runs one robot's :class:`~orchestrator.fmu.FMUPlant`
in a forked worker process and talks to it over a pipe, so that an FMU that
crashes (a segfault, an abort) or hangs takes down only its worker. The master
then gets an :class:`~orchestrator.errors.FMUError` naming the robot, the FMU,
the FMI call and the time, with the FMU's last log lines, and the run folder
keeps every row up to then.

``step`` sends the inputs and returns; the next ``read`` waits for the outputs,
so all workers advance in parallel. A reply that does not come within
``step_timeout`` s means a hung FMU: the worker is killed. The results are
bit-identical to the in-process path, since the worker runs the same code on
the same values.
"""
from __future__ import annotations

import multiprocessing
import os
import signal
import struct
from collections import deque
from pathlib import Path

from fmpy.model_description import ModelDescription

from .errors import FMUError
from .fmu import FMUPlant, PlantSpec
from .units import COLUMN, PLANT_INPUTS, PLANT_OUTPUTS, Bus, Unit

_STEP = struct.Struct("<qddd")  # k, t (s), v_new (m/s), omega_new (rad/s)
_OUT = struct.Struct(f"<{len(PLANT_OUTPUTS)}d")
_OK, _FAIL = b"O", b"F"


def _worker(conn, spec: PlantSpec, unzip_dir: Path, md: ModelDescription, h: float, t0: float) -> None:
    """The worker's loop: start the plant, then step it on request until told to quit."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_IGN)  # the parent stops us; a Ctrl-C is for it
    signal.pthread_sigmask(signal.SIG_UNBLOCK, (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
    bus = Bus([spec.robot])
    plant = FMUPlant(spec, 0, unzip_dir, md)
    out = slice(COLUMN[PLANT_OUTPUTS[0]], COLUMN[PLANT_OUTPUTS[-1]] + 1)
    row = bus.data[0]

    def reply() -> None:
        # the FMU's new log lines travel with the outputs, so a crash loses none
        logs = "\n".join(plant.log).encode()
        plant.log.clear()
        conn.send_bytes(_OK + _OUT.pack(*row[out]) + logs)

    try:
        plant.start(bus, h, t0)
        plant.read(0)
        reply()
        while True:
            msg = conn.recv_bytes()
            if msg == b"Q":
                break
            k, t, v, w = _STEP.unpack(msg)
            row[COLUMN[PLANT_INPUTS[0]]], row[COLUMN[PLANT_INPUTS[1]]] = v, w
            plant.step(k, t)
            plant.read(k + 1)
            reply()
    except (EOFError, BrokenPipeError):
        pass  # the parent is gone
    except FMUError as exc:
        conn.send_bytes(_FAIL + str(exc).encode())
    except Exception as exc:
        conn.send_bytes(_FAIL + plant._message(f"failed ({type(exc).__name__}: {exc})", 0.0).encode())
    finally:
        plant.stop()
        conn.close()


class IsolatedPlant(Unit):
    """One robot's plant FMU stepped in its own process (see the module docstring)."""

    advances_time = True

    def __init__(self, spec: PlantSpec, row: int, unzip_dir: Path, md: ModelDescription,
                 step_timeout: float = 10.0):
        self.name = spec.robot
        self.spec = spec
        self.row = row
        self.unzip_dir = Path(unzip_dir)
        self.md = md
        self.step_timeout = step_timeout
        self.log: deque[str] = deque(maxlen=20)
        self._proc = None
        self._call = "instantiation and initialisation"
        self._t = 0.0

    def start(self, bus: Bus, h: float, t0: float) -> None:
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_worker, args=(child, self.spec, self.unzip_dir, self.md, h, t0),
                                 name=f"lvca-plant-{self.name}", daemon=True)
        self._proc.start()
        child.close()
        self._bus = bus.data[self.row]
        self._out = slice(COLUMN[PLANT_OUTPUTS[0]], COLUMN[PLANT_OUTPUTS[-1]] + 1)
        self._vin, self._win = COLUMN[PLANT_INPUTS[0]], COLUMN[PLANT_INPUTS[1]]
        self._t = t0
        self._pending = self._receive()

    def read(self, k: int) -> None:
        if self._pending is None:
            self._pending = self._receive()
        self._bus[self._out] = _OUT.unpack(self._pending)
        self._pending = None

    def step(self, k: int, t: float) -> None:
        self._call, self._t = "doStep", t
        try:
            self._conn.send_bytes(_STEP.pack(k, t, self._bus[self._vin], self._bus[self._win]))
        except (BrokenPipeError, OSError):
            self._died()

    def _receive(self) -> bytes:
        if not self._conn.poll(self.step_timeout):
            self._kill()
            raise FMUError(self._message(
                f"did not return from {self._call} within step_timeout = {self.step_timeout:g} s; its worker "
                "process was stopped (raise step_timeout if the FMU is only slow)"))
        try:
            msg = self._conn.recv_bytes()
        except (EOFError, OSError):
            self._died()
        if msg[:1] == _FAIL:
            self._kill()
            raise FMUError(msg[1:].decode(errors="replace"))
        logs = msg[1 + _OUT.size:]
        if logs:
            self.log.extend(logs.decode(errors="replace").split("\n"))
        return msg[1:1 + _OUT.size]

    def _died(self):
        self._proc.join(2.0)
        code = self._proc.exitcode
        if code is not None and code < 0:
            how = f"was killed by {signal.Signals(-code).name}"
        else:
            how = f"exited with status {code}"
        raise FMUError(self._message(f"crashed during {self._call}: its worker process {how}"))

    def _message(self, what: str) -> str:
        log = "; ".join(self.log) if self.log else "no log message"
        return f"robot {self.name!r} (FMU {str(self.spec.fmu)!r}) {what} at t = {self._t:.6g} s. FMU log: {log}"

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
                self._conn.send_bytes(b"Q")
                proc.join(self.step_timeout if self.step_timeout < 5 else 5)
        except (BrokenPipeError, OSError):
            pass
        finally:
            if proc.is_alive():
                proc.kill()
                proc.join(2.0)
            self._conn.close()
        self._proc = None
