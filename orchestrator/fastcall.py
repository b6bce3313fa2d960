"""One call per communication step for all plant FMUs.

Every ctypes call costs about a microsecond, which is more than one RK4
sub-step of our plant. :class:`FMUFleet` therefore hands the FMI functions
that fmpy loaded (their addresses, with the instances and the prepared arrays
of every :class:`~orchestrator.fmu.FMUPlant`) to a small C loop,
``csrc/fastcall.c``, that makes the same calls in the same order. Results are
bit-identical to stepping the plants one by one; only the Python overhead goes.

The same library holds ``csrc/format.c``, the CSV formatter of the run
folder's rows (:class:`~orchestrator.output.rows.CSVRows`): shortest
round-trip digits (Grisu2), one call per block.

The library is compiled on first use with the machine's C compiler (``CC``, as
for the FMUs) into a cache folder (``$XDG_CACHE_HOME/lvca-cosim``). Without a
compiler, or with ``LVCA_FASTCALL=0``, the master steps the plants one by one
and the rows are formatted in Python.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shlex
import subprocess
import tempfile
from pathlib import Path

from .errors import FMUError
from .fmu import FMUPlant
from .units import Bus, Unit

CSRC = Path(__file__).resolve().parent / "csrc"
SOURCES = [CSRC / "fastcall.c", CSRC / "format.c"]
#: what the sources include; part of the cache key
HEADERS = [CSRC / "format_powers.h", CSRC / "fmi_plant.h"]
TERMINATE_REQUESTED = 100


class PlantRecord(ctypes.Structure):
    """Mirror of ``plant_t`` in fastcall.c."""

    _fields_ = [
        ("fmi_version", ctypes.c_int),
        ("instance", ctypes.c_void_p),
        ("get", ctypes.c_void_p),
        ("set", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("vr_out", ctypes.c_void_p),
        ("n_out", ctypes.c_size_t),
        ("out", ctypes.c_void_p),
        ("vr_in", ctypes.c_void_p),
        ("n_in", ctypes.c_size_t),
        ("in_", ctypes.c_void_p),
    ]


_lib: ctypes.CDLL | None | bool = False  # False: not tried yet


def library() -> ctypes.CDLL | None:
    """The compiled loop, or None when it cannot be had here."""
    global _lib
    if _lib is False:
        _lib = None if os.environ.get("LVCA_FASTCALL", "1") == "0" else _load()
    return _lib


def _load() -> ctypes.CDLL | None:
    cc = shlex.split(os.environ.get("CC", "cc"))
    flags = ["-O2", "-shared", "-fPIC", "-std=c99"]
    try:
        code = b"".join(p.read_bytes() for p in [*SOURCES, *HEADERS])
    except OSError:
        return None
    key = hashlib.sha256(code + " ".join(cc + flags).encode()).hexdigest()[:16]
    from models.build import user_cache_dir  # one rule for every cache of lvca-cosim

    cache = user_cache_dir()
    lib_path = cache / f"fastcall-{key}.so"
    if not lib_path.exists():
        try:
            cache.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=cache) as tmp:
                tmp_lib = Path(tmp) / lib_path.name
                subprocess.run([*cc, *flags, "-o", str(tmp_lib), *map(str, SOURCES)], check=True,
                               capture_output=True, text=True)
                os.replace(tmp_lib, lib_path)  # atomic, so parallel runs never load half a file
        except (OSError, subprocess.CalledProcessError):
            return None
    lib = ctypes.CDLL(str(lib_path))
    for name in ("lvca_read_all", "lvca_advance_all"):
        getattr(lib, name).restype = ctypes.c_long
    c_int_p, c_long_p = ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_long)
    lib.lvca_read_all.argtypes = [ctypes.c_void_p, ctypes.c_size_t, c_int_p, c_long_p]
    lib.lvca_advance_all.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_double, ctypes.c_double,
                                     c_int_p, c_int_p, c_long_p]
    lib.lvca_format_max_bytes.restype = ctypes.c_size_t
    lib.lvca_format_max_bytes.argtypes = []
    lib.lvca_format_capacity.restype = ctypes.c_size_t
    lib.lvca_format_capacity.argtypes = [ctypes.c_size_t]
    lib.lvca_format_rows.restype = ctypes.c_size_t
    lib.lvca_format_rows.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t, ctypes.c_void_p,
                                     ctypes.c_size_t]
    return lib


def _address(obj) -> int:
    return ctypes.cast(obj, ctypes.c_void_p).value


class FMUFleet(Unit):
    """Several :class:`FMUPlant` stepped by one C call per phase."""

    advances_time = True
    name = "plants"

    def __init__(self, plants: list[FMUPlant], lib: ctypes.CDLL, current: ctypes.c_long | None = None):
        self.plants = list(plants)
        self.lib = lib
        #: index of the plant being called; may live in memory shared with another process
        self._current = ctypes.c_long(-1) if current is None else current

    def start(self, bus: Bus, h: float, t0: float) -> None:
        self._started: list[FMUPlant] = []
        for i, p in enumerate(self.plants):
            self._current.value = i
            self._started.append(p)
            p.start(bus, h, t0)
        n = len(self.plants)
        self._records = (PlantRecord * n)()
        for rec, p in zip(self._records, self.plants):
            rec.fmi_version = 3 if p.fmi3 else 2
            rec.instance = p._c
            rec.get, rec.set, rec.do_step = _address(p._get), _address(p._set), _address(p._do)
            rec.vr_out, rec.n_out, rec.out = _address(p._vr_out), p._n_out, _address(p._out)
            rec.vr_in, rec.n_in, rec.in_ = _address(p._vr_in), 2, _address(p._in)
        self._n = n
        self._h = h
        self._status = ctypes.c_int(0)
        self._phase = ctypes.c_int(0)
        self._status_p = ctypes.byref(self._status)
        self._phase_p = ctypes.byref(self._phase)
        self._current_p = ctypes.byref(self._current)
        self._scaled = [p for p in self.plants if not p._direct]
        self._fresh = False

    def read(self, k: int) -> None:
        if self._fresh:  # step() already read the outputs of this point
            self._fresh = False
            return
        i = self.lib.lvca_read_all(self._records, self._n, self._status_p, self._current_p)
        if i >= 0:
            self.plants[i]._fail("get outputs", self._status.value, k)
        for p in self._scaled:
            p._scatter_outputs()

    def step(self, k: int, t: float) -> None:
        """Advance every plant by h and read its outputs at t + h, in one C call.

        Reading right after the step makes the same FMI calls in the same order
        as the next ``read`` would: the row of t was recorded before the step.
        """
        for p in self._scaled:
            p._gather_inputs()
        i = self.lib.lvca_advance_all(self._records, self._n, t, self._h, self._status_p, self._phase_p,
                                      self._current_p)
        if i >= 0:
            p = self.plants[i]
            if self._status.value == TERMINATE_REQUESTED:
                raise FMUError(p._message("asked to terminate the simulation", t))
            phase = self._phase.value
            p._fail(("set inputs", "doStep", "get outputs")[phase], self._status.value, k + (phase == 2))
        for p in self._scaled:
            p._scatter_outputs()
        self._fresh = True

    @property
    def current(self) -> FMUPlant | None:
        """The plant being called (read from another thread by a watchdog)."""
        i = self._current.value
        return self.plants[i] if 0 <= i < len(self.plants) else None

    def stop(self) -> None:
        for p in getattr(self, "_started", []):
            p.stop()
