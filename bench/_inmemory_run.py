"""The baseline of bench_run_folder.py: a run recorded in memory and written at the end.

    python bench/_inmemory_run.py SCENARIO --step H --t-end T --out DIR

This is how `lvca run` recorded before its rows were streamed: every row kept
in one array for the whole run, then signals.csv, the commands and
summary.json written at the end. ``--writer savetxt`` writes them as it did
then (``np.savetxt``, ``write_recorded_csv``); ``--writer rows`` (default)
with the streamed run's own row writer, so that the difference is the
streaming alone. Kept only as the benchmark's baseline.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator.operators import RECORDED_HEADER, write_recorded_csv  # noqa: E402
from orchestrator.output import CSVRows  # noqa: E402
from orchestrator.run import replay_toml, simulate  # noqa: E402
from orchestrator import load_scenario  # noqa: E402
from orchestrator.summary import summarize  # noqa: E402
from orchestrator.units import SIGNALS  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("scenario")
    p.add_argument("--step", type=float)
    p.add_argument("--t-end", type=float)
    p.add_argument("--out", required=True)
    p.add_argument("--writer", choices=("rows", "savetxt"), default="rows")
    args = p.parse_args()
    scenario = load_scenario(args.scenario, h=args.step, t_end=args.t_end)
    result = simulate(scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = [f"{r}.{s}" for r in result.robot_names for s, _ in SIGNALS]
    (out / "commands").mkdir(exist_ok=True)
    v, w = result.signal("v_ref"), result.signal("omega_ref")
    if args.writer == "savetxt":
        table = np.column_stack([result.times, result.signals.reshape(len(result.times), -1)])
        np.savetxt(out / "signals.csv", table, fmt="%.17g", delimiter=",", header=",".join(["time", *names]),
                   comments="")
        for i, name in enumerate(result.robot_names):
            write_recorded_csv(out / "commands" / f"{name}.csv", result.times, v[:, i], w[:, i])
    else:
        signals = CSVRows(out / "signals.csv", names)
        signals.append(result.times, result.signals)
        signals.close()
        for i, name in enumerate(result.robot_names):
            f = CSVRows(out / "commands" / f"{name}.csv", ["v_ref", "omega_ref"], header=RECORDED_HEADER)
            f.append(result.times, np.column_stack([v[:, i], w[:, i]]))
            f.close()
    (out / "scenario.toml").write_text(scenario.text)
    (out / "replay.toml").write_text(replay_toml(scenario))
    (out / "summary.json").write_text(json.dumps(summarize(result, scenario), indent=2))


if __name__ == "__main__":
    main()
