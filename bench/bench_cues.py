"""What the station cues cost the live server: one state's cues (orchestrator/live/cues.py) for
n robots, each driven by a station and all cut by LVCA, inside an arena of four walls.

Prints the median time of one state's cues (``Cues.update`` and ``you`` for every station) in ms,
and as a fraction of the 20 ms between two states at the default 50 Hz, against the baseline
of the same run: LVCA's diagnostics of the same snapshot alone (the one costly call a state's
cues make). ``python bench/bench_cues.py [--robots 4,20,50]``.
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

import lvca
from orchestrator.live.cues import Cues
from orchestrator.units import COLUMN, SIGNALS

STATE_PERIOD_MS = 20.0  # ms between two states at the default --state-rate of 50 Hz
WALLS = [[[-5, -5], [5, -5]], [[5, -5], [5, 5]], [[5, 5], [-5, 5]], [[-5, 5], [-5, -5]]]


def _case(n: int, seed: int = 4):
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(-math.pi, math.pi, n)])
    info = {"goal_tolerance": 0.2, "filter": {"method": "lvca", "tau": 5.0, "k_v": 25.0},
            "robots": [{"name": f"r{i}", "footprint_radius": 0.3, "safety_radius": 0.5, "v_max": 0.5,
                        "goal": [0.0, 0.0]} for i in range(n)],
            "world": {"arena": None, "shapes": [{"name": f"w{i}", "kind": "wall", "points": p, "radius": 0.0}
                                                 for i, p in enumerate(WALLS)]}}
    rows = np.zeros((n, len(SIGNALS)))
    rows[:, [COLUMN["x"], COLUMN["y"], COLUMN["theta"]]] = poses
    rows[:, COLUMN["v"]] = rows[:, COLUMN["v_ref"]] = 0.5
    rows[:, COLUMN["v_new"]] = 0.1
    return info, rows, poses


def _median_ms(fn, repeats: int) -> float:
    times = []
    for k in range(1, repeats + 1):
        t0 = time.perf_counter()
        fn(k)
        times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", default="4,20,50", help="comma-separated fleet sizes (default 4,20,50)")
    p.add_argument("--repeats", type=int, default=200, help="states per size (default 200)")
    args = p.parse_args()
    print(f"{'robots':>6} {'cues [ms]':>10} {'of 20 ms':>9} {'diagnostics alone [ms]':>23} {'ratio':>6}")
    for n in (int(x) for x in args.robots.split(",")):
        info, rows, poses = _case(n)
        cues = Cues(info)

        def state(k):
            cues.update(k, rows)
            for j in range(n):
                cues.you(j)

        def diagnostics(_k):
            lvca.lvca_filter_diagnostics(poses[:, :2], poses[:, 2], rows[:, COLUMN["v"]], rows[:, COLUMN["v_ref"]],
                                         np.full(n, 0.5), np.full(n, 0.5), 5.0)

        ms, base = _median_ms(state, args.repeats), _median_ms(diagnostics, args.repeats)
        print(f"{n:>6} {ms:>10.3f} {ms / STATE_PERIOD_MS:>9.1%} {base:>23.3f} {ms / base:>6.2f}")


if __name__ == "__main__":
    main()
