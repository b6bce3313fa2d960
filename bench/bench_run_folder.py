"""What the run folder's safety costs, in the same run.

    python bench/bench_run_folder.py [--quick] [--only streaming|isolation|sim-flush]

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
"""
from __future__ import annotations

import argparse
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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    p.add_argument("--only", choices=("streaming", "isolation", "sim-flush"), help="run one part only")
    args = p.parse_args()
    build.ensure_built(quiet=True)
    if args.only in (None, "streaming"):
        streaming(3 if args.quick else 5, 10.0 if args.quick else 30.0)
    if args.only in (None, "isolation"):
        isolation(1 if args.quick else 3, args.quick)
    if args.only in (None, "sim-flush"):
        sim_flush(3 if args.quick else 7, 10.0 if args.quick else 30.0)


if __name__ == "__main__":
    main()
