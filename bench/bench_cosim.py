"""Co-simulation speed: the master against a plain fmpy loop, in the same run.

    python bench/bench_cosim.py [--quick] [--repeat R] [--processes-only]

1. Whole processes (imports, FMU loading and output included), each timed
   R times, alternating, best and median reported:

   - ``lvca run`` on the paper scenario at h = 1 ms, 30 s, and the real-time
     factor (the target is 50x: 0.6 s);
   - beside it ``bench/_plain_loop.py``: a plain hand-written fmpy
     ``FMU2Slave`` loop (getReal / setReal / doStep per robot per step) with
     the same human-operator models stepped one by one in Python,
     ``lvca_filter`` and ``haptic_force``, writing signals.csv with
     ``numpy.savetxt``; its rows are checked equal to the run's; the ratio
     plain / lvca run (the target is 4x);
   - ``lvca run`` on the 100-robot fleet (robots on a circle swapping to the
     antipodes) at h = 10 ms: real-time factor and wall time per FMU-step.

   The processes cache their bytecode as a user's would (in the temporary
   folder, even where PYTHONDONTWRITEBYTECODE is set), after one unmeasured
   run each. CPU time (user + system) is given beside the wall time: on a
   shared machine it is the steadier figure.

2. In this process, the master's loop alone (no output: rows kept in memory)
   against the same plain loop, for the paper at h = 10 ms and 1 ms and the
   100-robot fleet: real-time factor, wall time per FMU-step (the loop divided
   by robots x steps), the time per FMU-step of the FMU calls alone, ratios.

Machines here are noisy (and shared): compare the ratios, taken in one run.
"""
from __future__ import annotations

import argparse
import math
import re
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import fmpy  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

import lvca  # noqa: E402
from models import build  # noqa: E402
from orchestrator.fmu import FMUCache  # noqa: E402
from orchestrator.master import Master  # noqa: E402
from orchestrator.run import build_units  # noqa: E402
from orchestrator import load_scenario  # noqa: E402

PAPER = ROOT / "scenarios" / "paper_four_robots.toml"
#: The plain loop calls the paper's filter (lvca.lvca_filter): the runs it is compared with use the
#: paper variant too, so that both loops compute the same thing.
VARIANT = "paper"


def paper_scenario(folder: Path) -> Path:
    """The paper's scenario with ``filter.variant = VARIANT`` (the shipped file says "safe")."""
    path = folder / "paper_four_robots.toml"
    text = PAPER.read_text(encoding="utf-8")
    path.write_text(re.sub(r'(?m)^variant = "\w+"', f'variant = "{VARIANT}"', text), encoding="utf-8")
    return path
PLAIN_LOOP = ROOT / "bench" / "_plain_loop.py"


def lvca_command() -> list[str]:
    """``lvca``, the console script beside this interpreter (else ``python -m orchestrator.cli``)."""
    script = Path(sys.executable).with_name("lvca")
    return [str(script)] if script.exists() else [sys.executable, "-m", "orchestrator.cli"]


def child_env(pycache: Path) -> dict[str, str]:
    """The environment of the timed processes: Python caches bytecode as it does for a user
    (in ``pycache``, outside the tree), even where PYTHONDONTWRITEBYTECODE is set here."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPYCACHEPREFIX": str(pycache), "PYTHONWARNINGS": "ignore"}


def timed(cmd: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system) in s of a whole process; it must succeed."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=ROOT, env=env)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def whole_processes(scenario: Path, h: float, t_end: float, repeat: int, tmp: Path,
                    plain: bool = True) -> dict[str, list[float]]:
    """Wall times of ``lvca run`` (and of the plain loop), alternating, ``repeat`` times each."""
    runs = {"lvca run": lvca_command() + ["run", str(scenario), "--step", str(h), "--t-end", str(t_end),
                                         "--quiet", "--out", str(tmp / "lvca")]}
    if plain:
        runs["plain FMU2Slave"] = [sys.executable, str(PLAIN_LOOP), str(scenario), "--step", str(h),
                                   "--t-end", str(t_end), "--out", str(tmp / "plain")]
    env = child_env(tmp / "pycache")
    walls: dict[str, list[tuple[float, float]]] = {name: [] for name in runs}
    for name, cmd in runs.items():  # once first, unmeasured: bytecode and compiled caches
        timed(cmd, env)
    for _ in range(repeat):
        for name, cmd in runs.items():
            if name == "lvca run":  # a fresh folder, cleared outside the timing
                shutil.rmtree(tmp / "lvca", ignore_errors=True)
            walls[name].append(timed(cmd, env))
    if plain:  # both wrote the same rows, or the comparison means nothing
        a = np.loadtxt(tmp / "lvca" / "signals.csv", delimiter=",", skiprows=1)
        b = np.loadtxt(tmp / "plain" / "signals.csv", delimiter=",", skiprows=1)
        if not np.array_equal(a, b):
            print("WARNING: the plain loop's rows differ from lvca run's")
    return walls


def report_processes(label: str, walls: dict[str, list[tuple[float, float]]], t_end: float,
                     n_fmu_steps: int) -> None:
    """Best and median wall time, best CPU time, the real-time factor and the time per FMU-step
    (whole process / robots x steps) of the best wall time, and the ratio of the two processes."""
    print(f"{label}")
    print(f"  {'process':16s} {'wall best':>9s} {'median':>7s} {'CPU best':>9s} {'RTF':>7s} {'us/FMU-step':>12s}")
    for name, runs in walls.items():
        wall = [w for w, _ in runs]
        best = min(wall)
        print(f"  {name:16s} {best:8.3f}s {statistics.median(wall):6.3f}s {min(c for _, c in runs):8.3f}s "
              f"{t_end / best:6.1f}x {1e6 * best / n_fmu_steps:12.2f}")
    if len(walls) == 2:
        (_, a), (_, b) = walls.items()
        ratio = [min(x[i] for x in b) / min(x[i] for x in a) for i in (0, 1)]
        print(f"  plain / lvca run: {ratio[0]:.2f}x (best wall), {ratio[1]:.2f}x (best CPU)")


def circle_scenario(n: int, radius: float, t_end: float, folder: Path) -> Path:
    """n robots on a circle of ``radius`` (m), each driven to its antipode."""
    fmu = build.fmu_path("Unicycle", 2)
    lines = [f'name = "circle_{n}"', "h = 0.01", f"t_end = {t_end}", "start_delay = 0.0",
             "[filter]", f'variant = "{VARIANT}"', "tau = 5.0", "k_v = 25.0"]
    for i in range(n):
        a = 2 * math.pi * i / n
        x, y = radius * math.cos(a), radius * math.sin(a)
        lines += ["[[robots]]", f'name = "r{i}"', f'fmu = "{fmu}"', f"goal = [{-x!r}, {-y!r}]",
                  "[robots.parameters]", f"x0 = {x!r}", f"y0 = {y!r}", f"theta0 = {a + math.pi!r}",
                  "[robots.operator]", 'type = "human"', f"seed = {i}"]
    path = folder / f"circle_{n}.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def run_master(scenario):
    """Wall time (s) of a whole run of the master, and the run's result."""
    cache = FMUCache()
    try:
        units, bus = build_units(scenario, cache)
        result = Master(units, bus, scenario.h).run(scenario.n_steps)
        assert result.error is None, result.error
        return result.wall_time, result
    finally:
        cache.close()


def fmu_calls_master(scenario, fast: bool = True) -> float:
    """Wall time (s) of the plants' hot path alone: read + step per robot per step.

    ``fast``: one C call per phase for all plants; else one ctypes call per FMI call.
    """
    cache = FMUCache()
    try:
        units, bus = build_units(scenario, cache, fast=fast)
        plants = [u for u in units if u.advances_time]
        for p in plants:
            p.start(bus, scenario.h, 0.0)
        bus["v_new"][:] = 0.3
        bus["omega_new"][:] = 0.1
        h = scenario.h
        t0 = time.perf_counter()
        for k in range(scenario.n_steps):
            t = k * h
            for p in plants:
                p.read(k)
            for p in plants:
                p.step(k, t)
        wall = time.perf_counter() - t0
        for p in plants:
            p.stop()
        return wall
    finally:
        cache.close()


def _plain_fmus(scenario):
    robots = scenario.robots
    md = fmpy.read_model_description(str(robots[0].plant.fmu))
    unzip = fmpy.extract(str(robots[0].plant.fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmus = []
    for r in robots:
        f = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=r.name)
        f.instantiate()
        for name, value in r.plant.parameters.items():
            f.setReal([vr[name]], [value])
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmus.append(f)
    out_vr = [vr[s] for s in ("x", "y", "theta", "v", "omega")]
    in_vr = [vr["v_ref"], vr["omega_ref"]]
    return fmus, out_vr, in_vr


def _free(fmus):
    for f in fmus:
        f.terminate()
        f.freeInstance()


def run_plain(scenario):
    """The same scenario stepped by a plain FMU2Slave loop: wall time (s) and final state."""
    robots = scenario.robots
    n = len(robots)
    fmus, out_vr, in_vr = _plain_fmus(scenario)
    for r in robots:
        r.source.reset(scenario.h)
    h, steps = scenario.h, scenario.n_steps
    radius = np.array([r.safety_radius for r in robots])
    v_max = np.array([r.v_max for r in robots])
    k_start = math.ceil(scenario.start_delay / h - 1e-9)
    force = np.zeros(n)
    t_wall = time.perf_counter()
    for k in range(steps + 1):
        t = k * h
        state = np.array([f.getReal(out_vr) for f in fmus])
        v_ref = np.zeros(n)
        w_ref = np.zeros(n)
        if k >= k_start:
            for i, r in enumerate(robots):
                v_ref[i], w_ref[i] = r.source.step(k, t, *state[i], force[i])
        v_new = lvca.lvca_filter(state[:, :2], state[:, 2], state[:, 3], v_ref, radius, v_max, scenario.filter.tau)
        force = lvca.haptic_force(v_ref, v_new, scenario.filter.k_v)
        if k == steps:
            break
        for i, f in enumerate(fmus):
            f.setReal(in_vr, [v_new[i], w_ref[i]])
            f.doStep(t, h)
    wall = time.perf_counter() - t_wall
    _free(fmus)
    return wall, state


def fmu_calls_plain(scenario) -> float:
    """Wall time (s) of getReal + setReal + doStep per robot per step through FMU2Slave."""
    fmus, out_vr, in_vr = _plain_fmus(scenario)
    h = scenario.h
    t0 = time.perf_counter()
    for k in range(scenario.n_steps):
        t = k * h
        for f in fmus:
            f.getReal(out_vr)
        for f in fmus:
            f.setReal(in_vr, [0.3, 0.1])
            f.doStep(t, h)
    wall = time.perf_counter() - t0
    _free(fmus)
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and shorter in-process runs")
    parser.add_argument("--repeat", type=int, help="whole-process repeats (default 5, 2 with --quick)")
    parser.add_argument("--processes-only", action="store_true", help="part 1 only")
    args = parser.parse_args()
    build.ensure_built()
    repeat = args.repeat or (2 if args.quick else 5)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        print("1. whole processes (imports, FMU loading, output included)\n")
        paper = paper_scenario(tmp)
        print(f"LVCA variant: {VARIANT!r} (what the plain loop computes)\n")
        walls = whole_processes(paper, 0.001, 30.0, repeat, tmp)
        report_processes("paper, h = 1 ms, 30 s (target: <= 0.6 s, >= 4x the plain loop)", walls, 30.0,
                         4 * 30000)
        fleet = circle_scenario(100, 25.0, 20.0, tmp)
        walls = whole_processes(fleet, 0.01, 20.0, repeat, tmp, plain=False)
        report_processes("\n100-robot fleet, h = 10 ms, 20 s", walls, 20.0, 100 * 2000)
        if args.processes_only:
            return

        print("\n2. the loop alone, in this process (rows kept in memory)\n")
        t_end = 10.0 if args.quick else 40.0
        cases = [
            ("paper, h = 0.01 s", load_scenario(paper, h=0.01, t_end=t_end)),
            ("paper, h = 0.001 s", load_scenario(paper, h=0.001, t_end=t_end)),
            ("100-robot circle swap, h = 0.01 s",
             load_scenario(circle_scenario(100, 25.0, t_end, tmp), t_end=t_end / 2)),
        ]
        print(f"{'case':36s} {'loop':>14s} {'RTF':>8s} {'us/FMU-step':>12s} {'us/FMU-step':>12s}")
        print(f"{'':36s} {'':>14s} {'':>8s} {'(whole loop)':>12s} {'(FMU calls)':>12s}")
        for label, sc in cases:
            n_fmu_steps = len(sc.robots) * sc.n_steps
            wall, result = run_master(sc)
            wall_p, state = run_plain(sc)
            fmu, fmu_ct, fmu_p = fmu_calls_master(sc), fmu_calls_master(sc, fast=False), fmu_calls_plain(sc)
            # both loops must compute the same thing, or the comparison means nothing
            same = np.allclose(result.signals[-1][:, :5], state, atol=1e-9)
            rows = (("master", wall, fmu), ("master, ctypes", None, fmu_ct), ("plain FMU2Slave", wall_p, fmu_p))
            for name, w, f in rows:
                rtf = f"{sc.t_end / w:8.1f}" if w else f"{'':8s}"
                whole = f"{1e6 * w / n_fmu_steps:12.2f}" if w else f"{'':12s}"
                print(f"{label:36s} {name:>14s} {rtf} {whole} {1e6 * f / n_fmu_steps:12.2f}")
            print(f"{'':36s} plain/master: whole loop {wall_p / wall:5.2f}x, FMU calls {fmu_p / fmu:5.2f}x "
                  f"(per-unit ctypes path {fmu_p / fmu_ct:4.2f}x)"
                  f"{'' if same else '   (WARNING: final states differ)'}")


if __name__ == "__main__":
    main()
