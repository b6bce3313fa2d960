"""The C row formatter (orchestrator/csrc/format.c) against "%.17g", in the same run.

    python bench/bench_format.py [--quick]

1. Per value: ns to turn float64 values into CSV text, C (one call per block
   of 1024 rows) against the Python fallback ("%.17g" over the block), on the
   paper run's own signals (49 columns), on uniform values in [0, 30) and on
   random bit patterns; the ratio. The text alone, and CSVRows.append (with
   the column stack and the write to a file). Target: C <= 60 ns per value.
2. The whole ``lvca run scenarios/paper_four_robots.toml --step 0.001
   --t-end 30 --quiet --out DIR`` process: default against LVCA_FASTCALL=0
   (no compiled library: plants one by one and rows in Python), and against
   the default with only the rows in Python (``CSVRows(fast=False)``), which
   isolates the formatter; alternated and repeated, medians and ratios.
"""
from __future__ import annotations

import argparse
import ctypes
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

from models import build  # noqa: E402
from orchestrator import fastcall  # noqa: E402
from orchestrator.output import read_rows  # noqa: E402
from orchestrator.output.rows import CSVRows  # noqa: E402

PAPER = ROOT / "scenarios" / "paper_four_robots.toml"
BLOCK = 1024  # rows per block, as the recorder writes them

#: lvca run with the compiled library but rows formatted in Python
ROWS_IN_PYTHON = ("import sys, orchestrator.output.rows as r\n"
                  "init = r.CSVRows.__init__\n"
                  "r.CSVRows.__init__ = lambda self, *a, **k: init(self, *a, **{**k, 'fast': False})\n"
                  "from orchestrator.cli import main\n"
                  "sys.exit(main(sys.argv[1:]))\n")


def lvca_run(out: str) -> list[str]:
    return ["run", str(PAPER), "--step", "0.001", "--t-end", "30", "--quiet", "--out", out]


def per_value(name: str, table: np.ndarray, repeats: int, tmp: Path) -> None:
    """ns per value, C and "%.17g", on blocks of ``table`` (rows, time first): the text alone
    (one block's formatting, as CSVRows does it), and CSVRows.append (the text and its write)."""
    lib = fastcall.library()
    blocks = [np.ascontiguousarray(table[i:i + BLOCK]) for i in range(0, len(table), BLOCK)]
    cap = lib.lvca_format_capacity(BLOCK * table.shape[1])
    buf = ctypes.create_string_buffer(cap)
    line = ",".join(["%.17g"] * table.shape[1]) + "\n"

    def c_text():
        for b in blocks:
            lib.lvca_format_rows(b.ctypes.data, b.shape[0], b.shape[1], buf, cap)

    def py_text():
        for b in blocks:
            ((line * len(b)) % tuple(b.ravel().tolist())).encode()

    def append(fast):
        def run():
            w = CSVRows(tmp / f"{name}-{fast}.csv", [f"c{i}" for i in range(table.shape[1] - 1)], fast=fast)
            for b in blocks:
                w.append(b[:, 0], b[:, 1:])
            w.close()
        return run

    def ns(fn) -> float:
        best = float("inf")
        for _ in range(repeats):
            t = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t)
        return best / table.size * 1e9

    text = {True: ns(c_text), False: ns(py_text)}
    full = {True: ns(append(True)), False: ns(append(False))}
    back = np.column_stack(list(read_rows(tmp / f"{name}-True.csv").values()))  # the C text is exact
    ok = np.isnan(table) | (back.view(np.uint64) == table.view(np.uint64))
    assert ok.all(), f"{name}: {np.count_nonzero(~ok)} values do not round-trip"
    print(f"  {name:34s} text: C {text[True]:5.1f} ns, %.17g {text[False]:5.1f} ns, ratio "
          f"{text[False] / text[True]:4.1f}x | append: C {full[True]:5.1f} ns, %.17g {full[False]:5.1f} ns, "
          f"ratio {full[False] / full[True]:4.1f}x")


def whole_process(args: list[str], env: dict | None = None) -> float:
    t = time.perf_counter()
    subprocess.run(args, check=True, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer repeats")
    args = p.parse_args()
    assert fastcall.library() is not None, "the C library could not be compiled here"
    build.ensure_built(quiet=True)
    repeats = 2 if args.quick else 5
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        lvca = [sys.executable, "-m", "orchestrator.cli"]
        whole_process([*lvca, *lvca_run(str(tmp / "warm"))])  # warm the caches; its rows for part 1
        signals = np.column_stack(list(read_rows(tmp / "warm" / "signals.csv").values()))

        print(f"ns per value, blocks of {BLOCK} rows, best of {repeats} (text: the formatting alone; "
              "append: CSVRows.append, with its write):")
        per_value(f"paper signals ({signals.shape[0]} x {signals.shape[1]})", signals, repeats, tmp)
        per_value("uniform [0, 30) (30720 x 49)", rng.random((30 * BLOCK, 49)) * 30, repeats, tmp)
        bits = rng.integers(0, 2**64, (30 * BLOCK, 49), dtype=np.uint64).view(np.float64)
        per_value("random bit patterns (30720 x 49)", bits, repeats, tmp)

        variants = {
            "default": ([*lvca, *lvca_run(str(tmp / "a"))], None),
            "LVCA_FASTCALL=0": ([*lvca, *lvca_run(str(tmp / "b"))], {**os.environ, "LVCA_FASTCALL": "0"}),
            "rows in Python only": ([sys.executable, "-c", ROWS_IN_PYTHON, *lvca_run(str(tmp / "c"))], None),
        }
        walls = {k: [] for k in variants}
        for _ in range(repeats):
            for k, (cmd, env) in variants.items():
                walls[k].append(whole_process(cmd, env))
        med = {k: statistics.median(v) for k, v in walls.items()}
        print(f"\nlvca run {PAPER.relative_to(ROOT)} --step 0.001 --t-end 30, whole process, "
              f"median of {repeats}:")
        for k, w in med.items():
            print(f"  {k:20s} {w:6.3f} s  ({30 / w:5.1f}x real time)   / default {w / med['default']:5.2f}")
        same = all(read_rows(tmp / d / "signals.csv")[c].tobytes() == read_rows(tmp / "a" / "signals.csv")[c].tobytes()
                   for d in "bc" for c in ("time", "robot1.x", "robot4.force"))
        print(f"  the three runs' signals parse to the same doubles: {same}")


if __name__ == "__main__":
    main()
