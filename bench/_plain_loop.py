"""The baseline of bench_cosim.py: a scenario stepped by a plain hand-written fmpy loop.

    python bench/_plain_loop.py SCENARIO --step H --t-end T --out DIR

What one would write without the project's master, as one process: read the
scenario TOML, load each robot's FMU through fmpy's ``FMU2Slave`` (FMI 2.0
plants only), and at every communication point getReal the outputs, step the
same human-operator models (``orchestrator.operators.HumanOperator``, one call
per robot), call ``lvca.lvca_filter`` and ``lvca.haptic_force``, then setReal
the inputs and doStep; the rows go to ``DIR/signals.csv`` (the run folder's
columns, written by ``numpy.savetxt``). No transport delay, unit scales or
port mapping: the bench gives it the paper's scenario, which needs none.
"""
from __future__ import annotations

import argparse
import math
import sys
import tomllib
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import lvca  # noqa: E402
from orchestrator.scenario.fmus import resolve_fmu  # noqa: E402  ("{fmus}/..." or relative)
from orchestrator.operators import HumanOperator, HumanParameters  # noqa: E402

SIGNALS = ("x", "y", "theta", "v", "omega", "v_ref", "omega_ref", "v_filter", "omega_filter", "force",
           "v_new", "omega_new")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario")
    parser.add_argument("--step", type=float, required=True, help="h in s")
    parser.add_argument("--t-end", type=float, required=True, help="end time in s")
    parser.add_argument("--out", required=True, help="folder of signals.csv")
    args = parser.parse_args()
    path = Path(args.scenario)
    scenario = tomllib.loads(path.read_text())
    h, t_end = args.step, args.t_end
    steps = round(t_end / h)
    robots = scenario["robots"]
    n = len(robots)

    fmus, operators = [], []
    for r in robots:
        fmu = str(resolve_fmu(r.get("fmu", scenario.get("defaults", {}).get("fmu", "")), path.parent))
        md = fmpy.read_model_description(fmu)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        f = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(fmu),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=r["name"])
        f.instantiate()
        for name, value in r.get("parameters", {}).items():
            f.setReal([vr[name]], [float(value)])
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmus.append(f)
        spec = {k: v for k, v in r["operator"].items() if k != "type"}
        spec.setdefault("goal", tuple(r["goal"]))
        op = HumanOperator(HumanParameters(**spec), v_max=r["v_max"])
        op.reset(h)
        operators.append(op)
    out_vr = [vr[s] for s in ("x", "y", "theta", "v", "omega")]
    in_vr = [vr["v_ref"], vr["omega_ref"]]
    radius = np.array([r["safety_radius"] for r in robots])
    v_max = np.array([r["v_max"] for r in robots])
    tau, k_v = scenario["filter"]["tau"], scenario["filter"]["k_v"]
    k_start = math.ceil(scenario.get("start_delay", 0.0) / h - 1e-9)

    rows = np.empty((steps + 1, 1 + n * len(SIGNALS)))
    force = np.zeros(n)
    for k in range(steps + 1):
        t = k * h
        state = np.array([f.getReal(out_vr) for f in fmus])
        v_ref, w_ref = np.zeros(n), np.zeros(n)
        if k >= k_start:
            for i, op in enumerate(operators):
                v_ref[i], w_ref[i] = op.step(k, t, *state[i], force[i])
        v_new = lvca.lvca_filter(state[:, :2], state[:, 2], state[:, 3], v_ref, radius, v_max, tau)
        force = lvca.haptic_force(v_ref, v_new, k_v)
        rows[k, 0] = t
        rows[k, 1:] = np.column_stack([state, v_ref, w_ref, v_new, w_ref, force, v_new, w_ref]).ravel()
        if k == steps:
            break
        for i, f in enumerate(fmus):
            f.setReal(in_vr, [v_new[i], w_ref[i]])
            f.doStep(t, h)
    for f in fmus:
        f.terminate()
        f.freeInstance()

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    header = ",".join(["time"] + [f"{r['name']}.{s}" for r in robots for s in SIGNALS])
    np.savetxt(out / "signals.csv", rows, fmt="%.17g", delimiter=",", header=header, comments="")


if __name__ == "__main__":
    main()
