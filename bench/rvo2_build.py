"""RVO2 and Python-RVO2 built from fetched copies in a temporary folder, for the ORCA benchmarks.

    python bench/rvo2_build.py          # builds (or finds) them and says where

Nothing of RVO2 is vendored or committed: the sources come from a copy on this machine
and are built under the system's temporary folder (``lvca-rvo2-<key>/``, reused while the
sources and this script are unchanged).

- **RVO2** (github.com/snape/RVO2, C++): ``LVCA_RVO2_SRC``, a clone (its work tree or its
  git directory); by default the copy that the session tools fetch to
  ``/work/.mirror/snape+RVO2/repo``. Built twice into shared libraries with a small C
  wrapper (``WRAPPER`` below): as shipped, in float, and patched to double precision
  (every ``float`` of src/ becomes ``double``, and its ``1.0F`` literals lose their
  suffix; RVO_EPSILON stays 1e-5). :func:`rvo2_library` loads one with ctypes and
  :class:`RVO2` runs it on one snapshot, with its neighbours.
- **Python-RVO2** (github.com/sybrenstuvel/Python-RVO2, Cython, with its own copy of RVO2's
  sources): ``LVCA_PYRVO2_SRC``, by default ``/work/.mirror/sybrenstuvel+Python-RVO2/repo``;
  needs Cython importable (``pip install --target DIR cython`` and ``PYTHONPATH=DIR``; not
  a dependency of the project). :func:`python_rvo2` imports the built module ``rvo2``.
  No registry has it as a wheel for this Python (``pip download rvo2`` and ``pyrvo2`` find
  nothing), hence the build.

Each function returns None and says why (one line on stderr) when a copy, g++ or Cython
is missing: the benchmarks then skip what needs it. Built with g++ -O2 -ffp-contract=off,
serial (no OpenMP), as our kernel is.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

import numpy as np

#: Where the session tools put the fetched copies (overridden by the environment variables).
DEFAULT_RVO2 = Path("/work/.mirror/snape+RVO2/repo")
DEFAULT_PYRVO2 = Path("/work/.mirror/sybrenstuvel+Python-RVO2/repo")

#: extern "C" entry points over RVOSimulator, compiled with each build; REAL is its float type.
WRAPPER = r"""
#include <cstddef>
#include "RVOSimulator.h"
#include "Vector2.h"

extern "C" {

void *lv_new(double time_step, double neighbor_dist, long max_neighbors, double tau)
{
    return new RVO::RVOSimulator((REAL)time_step, (REAL)neighbor_dist, (std::size_t)max_neighbors,
                                 (REAL)tau, (REAL)tau, (REAL)0.5, (REAL)1.0);
}

void lv_free(void *sim) { delete (RVO::RVOSimulator *)sim; }

/* One snapshot: set every agent's state, doStep, read the new velocities and the
 * neighbours (counts[i], then ids[i * max_ids + k]). */
void lv_solve(void *handle, long n, const double *pos, const double *vel, const double *pref,
              const double *radius, const double *v_max, double *out, long *counts, long *ids,
              long max_ids)
{
    RVO::RVOSimulator *sim = (RVO::RVOSimulator *)handle;
    while ((long)sim->getNumAgents() < n)
        sim->addAgent(RVO::Vector2((REAL)0, (REAL)0));
    for (long i = 0; i < n; i++) {
        sim->setAgentPosition(i, RVO::Vector2((REAL)pos[2 * i], (REAL)pos[2 * i + 1]));
        sim->setAgentVelocity(i, RVO::Vector2((REAL)vel[2 * i], (REAL)vel[2 * i + 1]));
        sim->setAgentPrefVelocity(i, RVO::Vector2((REAL)pref[2 * i], (REAL)pref[2 * i + 1]));
        sim->setAgentRadius(i, (REAL)radius[i]);
        sim->setAgentMaxSpeed(i, (REAL)v_max[i]);
    }
    sim->doStep();
    for (long i = 0; i < n; i++) {
        const RVO::Vector2 &v = sim->getAgentVelocity(i);
        out[2 * i] = v.x();
        out[2 * i + 1] = v.y();
        if (counts) {
            long m = (long)sim->getAgentNumAgentNeighbors(i);
            counts[i] = m;
            for (long k = 0; k < m && k < max_ids; k++)
                ids[i * max_ids + k] = (long)sim->getAgentAgentNeighbor(i, k);
        }
    }
}
}
"""

#: Bumped when the patch, the wrapper or the flags change (part of the cache key).
BUILD_VERSION = "2"
FLAGS = ["-O2", "-std=c++14", "-fPIC", "-ffp-contract=off"]


def _say(message: str) -> None:
    print(f"rvo2_build: {message}", file=sys.stderr)


def _sources(path: Path, subdir: str, into: Path) -> str | None:
    """Copy ``subdir`` of a clone (work tree or git directory) into ``into``; its content key."""
    if (path / subdir).is_dir():
        shutil.copytree(path / subdir, into / subdir, dirs_exist_ok=True)
    elif (path / "HEAD").is_file():
        archive = subprocess.run(["git", f"--git-dir={path}", "archive", "HEAD", subdir],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    else:
        return None
    digest = hashlib.sha256(BUILD_VERSION.encode())
    for f in sorted((into / subdir).rglob("*")):
        if f.is_file():
            digest.update(f.name.encode() + f.read_bytes())
    return digest.hexdigest()[:16]


def _staged(env: str, default: Path, subdir: str, what: str) -> tuple[Path, Path] | None:
    """(the build folder, its copy of the sources) for the clone named by ``env``, or None."""
    root = Path(os.environ.get(env, default))
    if not root.exists():
        _say(f"no copy of {what} at {root}: fetch it (github:{what}) or set {env} to a clone; skipping")
        return None
    if shutil.which("g++") is None:
        _say("g++ not found: cannot build RVO2; skipping")
        return None
    stage = Path(tempfile.mkdtemp(prefix="lvca-rvo2-src-"))
    try:
        key = _sources(root, subdir, stage)
    except (subprocess.CalledProcessError, OSError) as exc:
        _say(f"cannot read {what} at {root} ({exc}); skipping")
        return None
    if key is None:
        shutil.rmtree(stage, ignore_errors=True)
        _say(f"{root} is neither a work tree with {subdir}/ nor a git directory; skipping")
        return None
    build = Path(tempfile.gettempdir()) / f"lvca-rvo2-{what.replace('/', '+')}-{key}"
    build.mkdir(exist_ok=True)
    return build, stage / subdir


def _cleaned(function):
    """``function(build, src)`` on the staged sources, which are removed afterwards."""
    def run(staged):
        if staged is None:
            return None
        build, src = staged
        try:
            return function(build, src)
        finally:
            shutil.rmtree(src.parent, ignore_errors=True)
    return run


def _double(text: str) -> str:
    """RVO2's source in double precision: float -> double, 1.0F -> 1.0."""
    text = re.sub(r"\bfloat\b", "double", text)
    return re.sub(r"\b(\d+\.\d*(?:[eE][-+]?\d+)?)[Ff]\b", r"\1", text)


def rvo2_library(precision: str = "double"):
    """RVO2 with :data:`WRAPPER` as a ctypes library, built if needed; None (and why) if it cannot be."""
    return _cleaned(lambda build, src: _build_rvo2(build, src, precision))(
        _staged("LVCA_RVO2_SRC", DEFAULT_RVO2, "src", "snape/RVO2"))


def _build_rvo2(build: Path, src: Path, precision: str):
    lib = build / f"librvo2_{precision}.so"
    if not lib.exists():
        work = build / precision
        shutil.rmtree(work, ignore_errors=True)
        shutil.copytree(src, work)
        real = "double" if precision == "double" else "float"
        if precision == "double":
            for f in list(work.glob("*.h")) + list(work.glob("*.cc")):
                f.write_text(_double(f.read_text()))
        (work / "lvca_wrapper.cc").write_text(WRAPPER)
        sources = sorted(str(f) for f in work.glob("*.cc"))
        cmd = ["g++", *FLAGS, "-shared", f"-DREAL={real}", f"-I{work}", *sources, "-o", str(lib) + ".tmp"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode:
            _say(f"building RVO2 ({precision}) failed: {done.stderr.strip()[-800:]}; skipping")
            return None
        os.replace(str(lib) + ".tmp", lib)
    so = ctypes.CDLL(str(lib))
    dp, lp = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_long)
    so.lv_new.restype = ctypes.c_void_p
    so.lv_new.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_double]
    so.lv_free.argtypes = [ctypes.c_void_p]
    so.lv_solve.argtypes = [ctypes.c_void_p, ctypes.c_long, dp, dp, dp, dp, dp, dp, lp, lp, ctypes.c_long]
    return so


class RVO2:
    """One RVO2 simulator (``rvo2_library(precision)``) with RVO2's neighbour settings."""

    def __init__(self, library, time_step: float, neighbor_dist: float, max_neighbors: int, tau: float):
        self.lib = library
        self.max_neighbors = max_neighbors
        self.sim = library.lv_new(time_step, neighbor_dist, max_neighbors, tau)

    def __del__(self):
        if getattr(self, "sim", None):
            self.lib.lv_free(self.sim)

    def solve(self, positions, velocities, preferred, radius, v_max):
        """New velocities (n, 2) m/s of one snapshot and each agent's neighbours (a list of
        index arrays, in RVO2's order); inputs in m, m/s, m, m/s as ``orca_velocities``."""
        n = len(positions)

        def c(a, shape):
            return np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), shape))

        pos, vel, pref = (c(a, (n, 2)) for a in (positions, velocities, preferred))
        r, vm = c(radius, (n,)), c(v_max, (n,))
        out = np.empty((n, 2))
        counts = np.zeros(n, dtype=np.int64)
        width = max(self.max_neighbors, 1)
        ids = np.zeros((n, width), dtype=np.int64)
        dp, lp = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_long)
        self.lib.lv_solve(self.sim, n, *(a.ctypes.data_as(dp) for a in (pos, vel, pref, r, vm, out)),
                          counts.ctypes.data_as(lp), ids.ctypes.data_as(lp), width)
        return out, [ids[i, :counts[i]].copy() for i in range(n)]


def python_rvo2():
    """Python-RVO2's module ``rvo2``, built if needed; None (and why) if it cannot be."""
    return _cleaned(_build_python_rvo2)(_staged("LVCA_PYRVO2_SRC", DEFAULT_PYRVO2, "src", "sybrenstuvel/Python-RVO2"))


def _build_python_rvo2(build: Path, src: Path):
    suffix = sysconfig.get_config_var("EXT_SUFFIX")
    module = build / f"rvo2{suffix}"
    if not module.exists():
        try:
            import Cython  # noqa: F401
        except ImportError:
            _say("Cython is not importable: `pip install --target DIR cython` and put DIR on PYTHONPATH "
                 "to build Python-RVO2; skipping")
            return None
        work = build / "python"
        shutil.rmtree(work, ignore_errors=True)
        shutil.copytree(src, work)
        done = subprocess.run([sys.executable, "-m", "cython", "--cplus", "-3", "rvo2.pyx", "-o", "rvo2.cpp"],
                              cwd=work, capture_output=True, text=True,
                              env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
        if done.returncode:
            _say(f"cythonizing Python-RVO2 failed: {done.stderr.strip()[-800:]}; skipping")
            return None
        sources = ["rvo2.cpp"] + sorted(f.name for f in work.glob("*.cpp") if f.name != "rvo2.cpp")
        cmd = ["g++", *FLAGS, "-shared", f"-I{sysconfig.get_paths()['include']}", f"-I{work}", *sources,
               "-o", str(module) + ".tmp"]
        done = subprocess.run(cmd, cwd=work, capture_output=True, text=True)
        if done.returncode:
            _say(f"building Python-RVO2 failed: {done.stderr.strip()[-800:]}; skipping")
            return None
        os.replace(str(module) + ".tmp", module)
    import importlib.util

    spec = importlib.util.spec_from_file_location("rvo2", module)
    rvo2 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rvo2)
    return rvo2


def main():
    for precision in ("double", "float"):
        lib = rvo2_library(precision)
        print(f"RVO2 ({precision}):", lib._name if lib is not None else "not built")
    module = python_rvo2()
    print("Python-RVO2:", module.__file__ if module is not None else "not built")


if __name__ == "__main__":
    main()
