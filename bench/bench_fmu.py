"""Microseconds per 1 ms doStep of the plant FMU, from the C floor to fmpy.

Run from the repository root::

    python bench/bench_fmu.py [--steps N]

Measures, for fmus/2.0/Unicycle.fmu (built on demand):

1. C in-process: bench/bench_plant.c, compiled now, dlopen()s the FMU binary
   and calls fmi2DoStep in a loop (the floor; target <= 0.3 us per 1 ms step);
2. fmpy ``FMU2Slave.doStep`` for 1 instance (the baseline of the ratios);
3. fmpy ``FMU2Slave.doStep`` for 100 instances, per instance and step;
4. fmpy's loaded ctypes functions (``slave._functions["fmi2DoStep"]``) called
   directly, with preallocated ctypes arrays for the inputs and outputs.

Each is timed for doStep alone and for a full exchange (set the two inputs,
doStep, get the seven outputs), which is what the orchestrator does per robot
and step. The best of three repetitions is reported.
"""
from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from models.build import FMI_HEADERS, ensure_built, fmu_path, host_platform  # noqa: E402

H = 0.001  # s, the communication step being measured
REPEATS = 3


def best_of(fn, repeats: int = REPEATS) -> float:
    return min(fn() for _ in range(repeats))


def c_floor(unzipdir: Path, token: str, steps: int, workdir: Path) -> dict[str, float]:
    exe = workdir / "bench_plant"
    cc = os.environ.get("CC", "cc")
    command = [cc, "-std=c99", "-O2", f"-I{FMI_HEADERS}", str(REPO / "bench" / "bench_plant.c"),
               "-o", str(exe), "-ldl"]
    subprocess.run(command, check=True)
    binary = unzipdir / "binaries" / host_platform().fmi2_dir / f"Unicycle{host_platform().extension}"
    results: dict[str, list[float]] = {}
    for _ in range(REPEATS):
        out = subprocess.run([str(exe), str(binary), token, str(steps)], check=True,
                             capture_output=True, text=True).stdout
        for line in out.splitlines():
            key, value = line.split()
            results.setdefault(key, []).append(float(value))
    return {key: min(values) for key, values in results.items()}


def new_slave(md, unzipdir: Path, name: str) -> FMU2Slave:
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave


def fmpy_slaves(md, unzipdir: Path, n_instances: int, steps: int, exchange: bool) -> float:
    """us per doStep per instance through FMU2Slave's friendly methods."""
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    in_vr = [vrs["v_ref"], vrs["omega_ref"]]
    out_vr = [vrs[n] for n in ("x", "y", "theta", "v", "omega", "tau_left", "tau_right")]
    slaves = [new_slave(md, unzipdir, f"robot{i}") for i in range(n_instances)]
    try:
        start = time.perf_counter()
        for k in range(steps):
            t = k * H
            for slave in slaves:
                if exchange:
                    slave.setReal(in_vr, [0.5, 0.3])
                slave.doStep(t, H)
                if exchange:
                    slave.getReal(out_vr)
        elapsed = time.perf_counter() - start
    finally:
        for slave in slaves:
            slave.terminate()
            slave.fmi2FreeInstance(slave.component)
    return 1e6 * elapsed / (steps * n_instances)


def fmpy_raw(md, unzipdir: Path, steps: int, exchange: bool) -> float:
    """us per doStep through the loaded ctypes functions, arrays preallocated."""
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    slave = new_slave(md, unzipdir, "raw")
    do_step = slave._functions["fmi2DoStep"]
    set_real = slave._functions["fmi2SetReal"]
    get_real = slave._functions["fmi2GetReal"]
    component = slave.component
    in_vr = (ctypes.c_uint * 2)(vrs["v_ref"], vrs["omega_ref"])
    inputs = (ctypes.c_double * 2)(0.5, 0.3)
    out_names = ("x", "y", "theta", "v", "omega", "tau_left", "tau_right")
    out_vr = (ctypes.c_uint * 7)(*[vrs[n] for n in out_names])
    outputs = (ctypes.c_double * 7)()
    try:
        start = time.perf_counter()
        if exchange:
            for k in range(steps):
                set_real(component, in_vr, 2, inputs)
                if do_step(component, k * H, H, 1):
                    raise RuntimeError("fmi2DoStep failed")
                get_real(component, out_vr, 7, outputs)
        else:
            for k in range(steps):
                if do_step(component, k * H, H, 1):
                    raise RuntimeError("fmi2DoStep failed")
        elapsed = time.perf_counter() - start
    finally:
        slave.terminate()
        slave.fmi2FreeInstance(component)
    return 1e6 * elapsed / steps


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps per Python measurement")
    parser.add_argument("--c-steps", type=int, default=2_000_000, help="steps per C measurement")
    args = parser.parse_args()

    ensure_built()
    fmu = fmu_path("Unicycle", 2)
    md = read_model_description(str(fmu))
    workdir = Path(tempfile.mkdtemp(prefix="bench_fmu_"))
    try:
        unzipdir = Path(extract(str(fmu), unzipdir=workdir / "fmu"))
        c = c_floor(unzipdir, md.guid, args.c_steps, workdir)
        rows = []  # (label, doStep only, full exchange)
        rows.append(("C in-process (dlopen, fmi2DoStep)", c["doStep_us"], c["cycle_us"]))
        base_step = best_of(lambda: fmpy_slaves(md, unzipdir, 1, args.steps, False))
        base_cycle = best_of(lambda: fmpy_slaves(md, unzipdir, 1, args.steps, True))
        rows.append(("fmpy FMU2Slave, 1 instance", base_step, base_cycle))
        n100 = max(args.steps // 100, 50)
        rows.append(("fmpy FMU2Slave, 100 instances (per instance)",
                     best_of(lambda: fmpy_slaves(md, unzipdir, 100, n100, False)),
                     best_of(lambda: fmpy_slaves(md, unzipdir, 100, n100, True))))
        rows.append(("fmpy loaded functions, preallocated ctypes arrays",
                     best_of(lambda: fmpy_raw(md, unzipdir, args.steps, False)),
                     best_of(lambda: fmpy_raw(md, unzipdir, args.steps, True))))
    finally:
        shutil.rmtree(workdir, ignore_errors=True)

    print("Unicycle FMU (FMI 2.0), microseconds per 1 ms doStep (one RK4 sub-step); "
          "ratio = time / FMU2Slave 1-instance time")
    print(f"{'':52s} {'doStep':>9s} {'ratio':>7s}   {'set+doStep+get':>14s} {'ratio':>7s}")
    for label, step, cycle in rows:
        print(f"{label:52s} {step:9.3f} {step / base_step:7.3f}   {cycle:14.3f} {cycle / base_cycle:7.3f}")
    target = 0.3
    verdict = "meets" if c["doStep_us"] <= target else "MISSES"
    print(f"C floor {c['doStep_us']:.3f} us {verdict} the target of {target} us per 1 ms step")
    return 0


if __name__ == "__main__":
    sys.exit(main())
