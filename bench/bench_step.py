"""The master's step: the C step (orchestrator.chain) against the Python master, same run.

    python bench/bench_step.py [--repeat R] [--t-end T] [--h H] [--scenario PATH] [--processes]

1. In this process: the paper scenario (or ``--scenario``) at h = 1 ms, 30 s, rows kept in
   memory (MemoryRecorder: the C step copies them into its buffer), R times each,
   alternating; microseconds of wall time per communication step (the master's loop alone,
   ``RunResult.wall_time / n_steps``), median and best, and the ratio Python / C. The rows of
   the two are checked equal.
2. With ``--processes``: whole ``lvca run`` processes with signals.csv written, warm bytecode
   (in a temporary PYTHONPYCACHEPREFIX), ``LVCA_STEP=c`` against ``LVCA_STEP=python``: the
   marginal cost per step, (run of T s - run of 0.01 s) / steps, median over R.

Machines here are noisy (and shared): compare the ratios, taken in one run.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

PAPER = ROOT / "scenarios" / "paper_four_robots.toml"


def in_process(path: Path, h: float, t_end: float, repeat: int) -> None:
    from orchestrator import load_scenario
    from orchestrator.run import simulate

    per_step: dict[str, list[float]] = {"python": [], "c": []}
    rows: dict[str, np.ndarray] = {}
    for _ in range(repeat):
        for mode in ("python", "c"):
            os.environ["LVCA_STEP"] = mode
            sc = load_scenario(path, h=h, t_end=t_end)
            result = simulate(sc)
            if result.error is not None:
                raise SystemExit(f"{mode}: {result.error}")
            per_step[mode].append(result.wall_time / sc.n_steps * 1e6)
            rows[mode] = result.signals
    same = np.array_equal(rows["python"], rows["c"], equal_nan=True)
    print(f"{path.name}, h = {h:g} s, {t_end:g} s ({round(t_end / h)} steps), rows in memory; rows equal: {same}")
    for mode, values in per_step.items():
        print(f"  {mode:6s}  median {statistics.median(values):7.2f} us/step   best {min(values):7.2f} us/step")
    ratio = statistics.median(per_step["python"]) / statistics.median(per_step["c"])
    print(f"  Python / C: {ratio:.2f}x")


def _lvca_run(path: Path, h: float, t_end: float, mode: str, cache: str) -> float:
    env = {**os.environ, "LVCA_STEP": mode, "PYTHONPYCACHEPREFIX": cache, "PYTHONPATH": str(ROOT)}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--out", out, "--step", str(h),
                        "--t-end", str(t_end)], env=env, check=True, capture_output=True, cwd=ROOT)
        return time.perf_counter() - t0


def processes(path: Path, h: float, t_end: float, repeat: int) -> None:
    with tempfile.TemporaryDirectory() as cache:
        for mode in ("python", "c"):  # one unmeasured run each: bytecode and FMUs warm
            _lvca_run(path, h, 0.01, mode, cache)
        walls: dict[tuple[str, float], list[float]] = {}
        for _ in range(repeat):
            for mode in ("python", "c"):
                for t in (0.01, t_end):
                    walls.setdefault((mode, t), []).append(_lvca_run(path, h, t, mode, cache))
    steps = round(t_end / h) - round(0.01 / h)
    print(f"lvca run {path.name}, h = {h:g} s, signals.csv written, warm bytecode, median of {repeat}:")
    marginal = {}
    for mode in ("python", "c"):
        fixed, full = statistics.median(walls[(mode, 0.01)]), statistics.median(walls[(mode, t_end)])
        marginal[mode] = (full - fixed) / steps * 1e6
        print(f"  LVCA_STEP={mode:6s}  {t_end:g} s run {full:6.3f} s, fixed {fixed:6.3f} s, "
              f"marginal {marginal[mode]:6.2f} us/step")
    print(f"  marginal Python / C: {marginal['python'] / marginal['c']:.2f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=PAPER)
    ap.add_argument("--h", type=float, default=0.001)
    ap.add_argument("--t-end", type=float, default=30.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--processes", action="store_true", help="also whole lvca run processes")
    args = ap.parse_args()
    in_process(args.scenario, args.h, args.t_end, args.repeat)
    if args.processes:
        processes(args.scenario, args.h, args.t_end, args.repeat)


if __name__ == "__main__":
    main()
