"""The baseline of bench_run_folder.py: a run recorded in memory and written at the end.

    python bench/_inmemory_run.py SCENARIO --step H --t-end T --out DIR

This is how `lvca run` recorded before its rows were streamed: every row kept
in one array for the whole run, then signals.csv written by ``np.savetxt``,
the commands by ``write_recorded_csv``, and summary.json. Kept only as the
benchmark's baseline.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator.operators import write_recorded_csv  # noqa: E402
from orchestrator.run import replay_toml, simulate  # noqa: E402
from orchestrator.scenario import load_scenario  # noqa: E402
from orchestrator.summary import summarize  # noqa: E402
from orchestrator.units import SIGNALS  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("scenario")
    p.add_argument("--step", type=float)
    p.add_argument("--t-end", type=float)
    p.add_argument("--out", required=True)
    args = p.parse_args()
    scenario = load_scenario(args.scenario, h=args.step, t_end=args.t_end)
    result = simulate(scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    names = [f"{r}.{s}" for r in result.robot_names for s, _ in SIGNALS]
    table = np.column_stack([result.times, result.signals.reshape(len(result.times), -1)])
    np.savetxt(out / "signals.csv", table, fmt="%.17g", delimiter=",", header=",".join(["time", *names]),
               comments="")
    (out / "commands").mkdir(exist_ok=True)
    v, w = result.signal("v_ref"), result.signal("omega_ref")
    for i, name in enumerate(result.robot_names):
        write_recorded_csv(out / "commands" / f"{name}.csv", result.times, v[:, i], w[:, i])
    (out / "scenario.toml").write_text(scenario.text)
    (out / "replay.toml").write_text(replay_toml(scenario))
    (out / "summary.json").write_text(json.dumps(summarize(result, scenario), indent=2))


if __name__ == "__main__":
    main()
