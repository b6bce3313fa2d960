"""What the run folder's safety costs, in the same run.

    python bench/bench_run_folder.py [--quick] [--only streaming|isolation|sim-flush|recorder|fleet]
                                     [--baseline TREE]

1. Streaming: the whole ``lvca run`` process on the paper scenario at
   h = 1 ms (30 s simulated), against the previous in-memory recording
   (``bench/_inmemory_run.py``: all rows in one array, written at the end
   with the same row writer, and as it was then, with ``np.savetxt``),
   alternated and repeated; the ratio of the medians. Target: <= 1.05
   against the same writer.
2. Process isolation (``--isolate``): the cost per FMU-step of running each
   plant FMU in its own worker process, at n = 4 (the paper scenario) and
   n = 100 (robots on a circle), from the master's wall time with and
   without isolation.
3. Writes every 0.1 s of simulated time (what an in-process crash may lose):
   the same ``lvca run`` as in 1 with the default, against writes only every
   second of wall time or 1024 rows (``SIM_FLUSH`` = inf, as before),
   alternated and repeated; the ratio of the medians. Target: <= 1.03.
4. The recorder's cost on the master's thread (``--only recorder``): the rows
   of a run of the paper scenario (4 robots, h = 1 ms, 30 001 rows) and of a
   1000-robot fleet (h = 10 ms, 1001 rows) given again to ``Recorder.row``
   one by one, and (where the recorder has it) through ``buffer``/``commit``:
   wall time per row of the master's loop less that of the same loop without a
   recorder, bare (the master then waits for the writer thread: its work is
   under the GIL in part) and with a step of GIL-free work per row (as a step
   in C or the FMUs' ctypes calls), and of the ``close`` that waits for the
   writer; each in a process of its own (``--baseline TREE``: the same in a
   copy of an earlier tree, side by side).
5. The 1000-robot fleet (``--only fleet``): ``lvca new random --robots 1000
   --arena 63``, then ``lvca run --t-end 10`` (h = 10 ms, default settings),
   whole process: wall time, peak RSS (``/usr/bin/time -f %M``, or
   getrusage), summary.json bytes, and the master's own wall time from its
   report; with ``--baseline TREE``, the earlier tree's too. Target for the
   whole run: <= 8 s, <= 1 GiB.
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace  # noqa: F401
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench_cosim import PAPER, circle_scenario  # noqa: E402
from models import build  # noqa: E402
from orchestrator.fmu import FMUCache  # noqa: E402
from orchestrator.master import Master  # noqa: E402
from orchestrator.run import build_units  # noqa: E402
from orchestrator import load_scenario  # noqa: E402


def whole_process(cmd: list[str]) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of a command, s."""
    r0, t = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall, r1 = time.perf_counter() - t, resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def streaming(repeats: int, t_end: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        stream = [sys.executable, "-m", "orchestrator.cli", "run", str(PAPER), "--step", "0.001",
                  "--t-end", str(t_end), "--quiet", "--out", f"{tmp}/stream"]
        memory = [sys.executable, str(ROOT / "bench" / "_inmemory_run.py"), str(PAPER), "--step", "0.001",
                  "--t-end", str(t_end), "--out", f"{tmp}/memory"]
        savetxt = memory + ["--writer", "savetxt"]
        whole_process(stream)  # warm the caches (FMU build, compiled helpers)
        runs = {"stream": [], "memory": [], "savetxt": []}
        for _ in range(repeats):
            for name, cmd in (("stream", stream), ("memory", memory), ("savetxt", savetxt)):
                runs[name].append(whole_process(cmd))
        med = {k: [statistics.median(x) for x in zip(*v)] for k, v in runs.items()}
        (wa, ca), (wb, cb), (wc, cc) = med["stream"], med["memory"], med["savetxt"]
        print(f"paper scenario, h = 1 ms, {t_end:g} s simulated, whole process, median of {repeats} "
              "(wall; CPU = user + system):")
        print(f"  streamed (lvca run)               wall {wa:6.3f} s ({t_end / wa:5.1f}x real time), CPU {ca:6.3f} s")
        print(f"  in memory, same writer at the end wall {wb:6.3f} s ({t_end / wb:5.1f}x real time), CPU {cb:6.3f} s")
        print(f"  in memory, savetxt at the end     wall {wc:6.3f} s ({t_end / wc:5.1f}x real time), CPU {cc:6.3f} s")
        print(f"  streamed / in memory (same writer) wall {wa / wb:6.3f}, CPU {ca / cb:6.3f}   (target <= 1.05)")
        print(f"  streamed / in memory (savetxt)     wall {wa / wc:6.3f}, CPU {ca / cc:6.3f}")


# lvca with the recorder's simulated-time writes off (the earlier rule: a block of 1024 rows or 1 s)
_NO_SIM_FLUSH = ("import runpy, sys\n"
                 "import orchestrator.output.recorder as recorder\n"
                 "recorder.SIM_FLUSH = float('inf')\n"
                 "sys.argv = ['lvca', *sys.argv[1:]]\n"
                 "runpy.run_module('orchestrator.cli', run_name='__main__')\n")


def sim_flush(repeats: int, t_end: float) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        args = ["run", str(PAPER), "--step", "0.001", "--t-end", str(t_end), "--quiet", "--out", f"{tmp}/o"]
        cmds = {"every 0.1 s simulated": [sys.executable, "-m", "orchestrator.cli", *args],
                "every 1 s of wall time": [sys.executable, "-c", _NO_SIM_FLUSH, *args]}
        whole_process(cmds["every 0.1 s simulated"])
        runs = {k: [] for k in cmds}
        for _ in range(repeats):
            for name, cmd in cmds.items():
                runs[name].append(whole_process(cmd))
        # the minimum as well: on a shared machine the median moves with the neighbours' load
        print(f"writes of the rows, paper scenario, h = 1 ms, {t_end:g} s simulated, whole process, {repeats} runs "
              "each, alternated (wall; CPU = user + system):")
        for label, pick in (("median", statistics.median), ("minimum", min)):
            fig = {k: [pick(x) for x in zip(*v)] for k, v in runs.items()}
            for name, (w, c) in fig.items():
                print(f"  {label:7s} {name:24s} wall {w:6.3f} s, CPU {c:6.3f} s")
            (wa, ca), (wb, cb) = fig.values()
            print(f"  {label:7s} ratio{'':20s}wall {wa / wb:6.3f}, CPU {ca / cb:6.3f}   (target <= 1.03)")


def master_wall(path: Path, isolation: str, t_end: float) -> tuple[float, int, int]:
    sc = load_scenario(path, t_end=t_end, isolation=isolation)
    cache = FMUCache()
    try:
        units, bus = build_units(sc, cache)
        result = Master(units, bus, sc.h).run(sc.n_steps)
        assert result.error is None, result.error
        return result.wall_time, sc.n_steps, len(sc.robots)
    finally:
        cache.close()


def isolation(repeats: int, quick: bool) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cases = [("n = 4 (paper, h = 10 ms)", PAPER, 10.0 if quick else 40.0),
                 ("n = 100 (circle, h = 10 ms)", circle_scenario(100, 12.0, 2.0, Path(tmp)), 2.0 if quick else 10.0)]
        print("process isolation, master wall time (median of %d):" % repeats)
        for label, path, t_end in cases:
            inproc = [master_wall(path, "none", t_end) for _ in range(repeats)]
            iso = [master_wall(path, "process", t_end) for _ in range(repeats)]
            (wi, steps, n), (ws, _, _) = inproc[0], iso[0]
            wi = statistics.median(w for w, _, _ in inproc)
            ws = statistics.median(w for w, _, _ in iso)
            per = (ws - wi) / (steps * n) * 1e6
            print(f"  {label}: in process {wi:6.3f} s, isolated {ws:6.3f} s ({ws / wi:4.1f}x); "
                  f"isolation costs {per:5.1f} us per FMU-step")


# Run in a process of its own, with the tree to measure first on the path: argv = tree, scenario,
# t_end, run folder (its rows are given again), protocol ("row" or "block"), bytes hashed per row
# (a step's work with the GIL released, as a C step or the FMUs' ctypes calls do it; 0: none);
# prints the master's loop, the close, and the same loop without a recorder, s.
_RECORDER = r"""
import hashlib, sys, tempfile, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from orchestrator import load_scenario
from orchestrator.output import Recorder, read_signals
from orchestrator.summary import SummaryBuilder
from orchestrator.units import SIGNALS
sc = load_scenario(sys.argv[2], check_fmus=False, t_end=float(sys.argv[3]))
protocol, work = sys.argv[5], bytes(int(sys.argv[6]))
got = read_signals(sys.argv[4])
rows = np.stack([np.column_stack([got[f"{r}.{s}"] for s, _ in SIGNALS]) for r in sc.robot_names], axis=1)
m = len(rows)
with tempfile.TemporaryDirectory() as tmp:
    rec = Recorder(tmp, sc.robot_names, sc.h, SummaryBuilder(sc))
    sha = hashlib.sha256
    t0 = time.perf_counter()
    if protocol == "row":
        for k in range(m):
            if work:
                sha(work)
            rec.row(rows[k])
    else:  # as a master in C fills them row by row
        k = 0
        while k < m:
            block = rec.buffer()
            b = min(len(block), m - k)
            for q in range(b):
                if work:
                    sha(work)
                block[q] = rows[k + q]
            rec.commit(b)
            k += b
    t1 = time.perf_counter()
    rec.close()
    t2 = time.perf_counter()
    for k in range(m):
        if work:
            sha(work)
        rows[k].copy()
    t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def fleet_file(folder: Path, tree: Path) -> Path:
    path = folder / "r1000.toml"
    if not path.exists():
        subprocess.run([sys.executable, "-m", "orchestrator.cli", "new", "random", "--robots", "1000", "--arena", "63",
                        "-o", str(path)], check=True, cwd=tree, stdout=subprocess.DEVNULL,
                       env={**os.environ, "PYTHONPATH": str(tree)})
    return path


def _warm_env(tree: Path, cache: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPATH": str(tree), "PYTHONPYCACHEPREFIX": cache}


def recorder_cost(trees: dict[str, Path], repeats: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cases = [("paper, 4 robots, h = 1 ms", PAPER, 30.0, ["--step", "0.001"]),
                 ("fleet, 1000 robots, h = 10 ms", fleet_file(Path(tmp), ROOT), 10.0, [])]
        print(f"the recorder on the master's thread, the rows of a run given again, median of {repeats} processes: "
              "the loop's time per row less the same loop's without a recorder, with no step (the master then "
              "waits for the writer) and with a step of GIL-free work (sha256 of 16 kB); then the close, which "
              "waits for the writer:")
        for label, path, t_end, extra in cases:
            folder = Path(tmp) / f"rows-{path.stem}"
            subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--t-end", str(t_end), *extra,
                            "--quiet", "--out", str(folder)], check=True, cwd=ROOT, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
            m = round(t_end / float(extra[1]) if extra else t_end / 0.01) + 1
            for work in (0, 16384):
                for name, tree in trees.items():
                    protocols = ["row", "block"] if "def buffer(" in (tree / "orchestrator" / "output" /
                                                                     "recorder.py").read_text() else ["row"]
                    for protocol in protocols:
                        got = []
                        for _ in range(repeats):
                            out = subprocess.run([sys.executable, "-c", _RECORDER, str(tree), str(path), str(t_end),
                                                  str(folder), protocol, str(work)], check=True, capture_output=True,
                                                 text=True, env=_warm_env(tree, f"{tmp}/pyc-{name}"))
                            got.append([float(v) for v in out.stdout.split()])
                        loop, close, bare = (statistics.median(v) for v in zip(*got))
                        step = "bare loop" if not work else f"step {bare / m * 1e6:5.1f} us"
                        print(f"  {label:30s} {step:14s} {name:9s} {protocol:5s}: on the master's thread "
                              f"{(loop - bare) / m * 1e6:7.2f} us/row, close {close / m * 1e6:7.2f} us/row ({m} rows)")


def fleet_run(trees: dict[str, Path], repeats: int) -> None:
    timer = "/usr/bin/time" if Path("/usr/bin/time").exists() else None
    with tempfile.TemporaryDirectory() as tmp:
        path = fleet_file(Path(tmp), ROOT)
        print(f"1000 robots (lvca new random --robots 1000 --arena 63), h = 10 ms, t_end = 10 s, default settings, "
              f"whole process, median of {repeats}:")
        for name, tree in trees.items():
            env = _warm_env(tree, f"{tmp}/pyc-{name}")
            figures = []
            for r in range(repeats + 1):  # the first warms the bytecode and the FMU cache
                out = Path(tmp) / f"o-{name}"
                cmd = [sys.executable, "-m", "orchestrator.cli", "run", str(path), "--t-end", "10", "--out", str(out)]
                cmd = [timer, "-f", "%M", *cmd] if timer else cmd
                t0 = time.perf_counter()
                proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
                wall = time.perf_counter() - t0
                if proc.returncode:
                    print(f"  {name}: exit status {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}")
                    break
                rss = int(proc.stderr.strip().splitlines()[-1]) * 1024 if timer else \
                    resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
                master = re.search(r"wall time ([0-9.]+) s", proc.stdout)
                if r:
                    figures.append((wall, rss, (out / "summary.json").stat().st_size,
                                    float(master.group(1)) if master else float("nan")))
            if figures:
                wall, rss, size, master = (statistics.median(v) for v in zip(*figures))
                print(f"  {name:9s}: wall {wall:6.2f} s (master {master:6.2f} s), peak RSS {rss / 2**30:5.2f} GiB, "
                      f"summary.json {size / 1e6:7.3f} MB   (target <= 8 s, <= 1 GiB)")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    p.add_argument("--only", choices=("streaming", "isolation", "sim-flush", "recorder", "fleet"),
                   help="run one part only")
    p.add_argument("--baseline", type=Path, metavar="TREE",
                   help="recorder, fleet: also measure a copy of an earlier tree (with its compiled kernels)")
    args = p.parse_args()
    trees = {"this": ROOT, **({"baseline": args.baseline.resolve()} if args.baseline else {})}
    build.ensure_built(quiet=True)
    if args.only in (None, "streaming"):
        streaming(3 if args.quick else 5, 10.0 if args.quick else 30.0)
    if args.only in (None, "isolation"):
        isolation(1 if args.quick else 3, args.quick)
    if args.only in (None, "sim-flush"):
        sim_flush(3 if args.quick else 7, 10.0 if args.quick else 30.0)
    if args.only in (None, "recorder"):
        recorder_cost(trees, 3 if args.quick else 5)
    if args.only in (None, "fleet"):
        fleet_run(trees, 1 if args.quick else 3)


if __name__ == "__main__":
    main()
