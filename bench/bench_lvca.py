"""Time of one ``lvca.lvca_filter`` call (the C kernel) against the Python paths it replaced.

    python bench/bench_lvca.py [--quick]

Scenes: a crowd of n robots at one robot per 4 m^2 (uniform in a square of
side sqrt(4 n) m), random headings, speeds uniform in [0, 0.5] m/s, every
operator asking for v_ref = 0.5 m/s, r = 0.5 m, v_max = 0.5 m/s, tau = 5 s;
n = 4, 16, 100, 1000, 10000.

For each n it prints the best and the median time per call over several
batches (the machine is shared: the best is the least disturbed figure),
input checks included, with float64 arrays as the co-simulation passes
them; the share of the n (n - 1) / 2 pairs the kernel evaluated in full;
and the baseline, timed in the same run: lvca_filter as it was before the
kernel (bench/_baseline_lvca.py: pure Python for n <= 16, a cKDTree-pruned
numpy search from n = 100), whose v_new is checked to be the kernel's, bit
for bit. Then the exponent of time against n (least squares on log-log,
from 4 to 10000, and from 100 to 10000), and the whole process
``python -c "import lvca; lvca.lvca_filter(...)"`` against ``python -c pass``.

Then the safe variant (``lvca.lvca_filter_safe``: the paper filter, then the
last-resort pass in the C kernel lvca/csrc/lvca_safe.c) on the same crowds at
n = 4, 100, 1000, with footprints of 0.2 m, h = 0.05 s and one braking model
for all (lag 0.1 s, decel 2 m/s^2, delay 0.02 s, creep 0.01 m/s), the hold's
state carried from call to call: its time per call, the ratio safe/paper, the
share of the n (n - 1) robot-robot constraints its pass evaluated, and the
numpy path it replaced (lvca_filter, then lvca.safe_reference.solve), whose
v_new is checked to be the kernel's, bit for bit. ``--safe-only`` runs this
part alone.
"""
from __future__ import annotations

import argparse
import math
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _baseline_lvca as baseline  # noqa: E402
import lvca  # noqa: E402
from lvca import _kernel  # noqa: E402

SIZES = (4, 16, 100, 1000, 10000)
TARGETS_S = {4: 1e-6, 100: 20e-6, 1000: 0.3e-3, 10000: 4e-3}
SPEED_MAX, V_REF, RADIUS, V_MAX, TAU = 0.5, 0.5, 0.5, 0.5, 5.0


def crowd(n: int, seed: int = 0):
    """The benchmark scene: lvca_filter's seven arguments."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(4.0 * n)
    return (rng.uniform(0.0, side, (n, 2)), rng.uniform(-math.pi, math.pi, n),
            rng.uniform(0.0, SPEED_MAX, n), np.full(n, V_REF), RADIUS, V_MAX, TAU)


def per_call(fn, args, budget_s: float):
    """Best and median seconds per call of fn(*args), over batches filling about budget_s."""
    fn(*args)
    t0 = time.perf_counter()
    fn(*args)
    once = max(time.perf_counter() - t0, 1e-7)
    per_batch = max(1, int(0.02 / once))
    batches = max(5, int(budget_s / (once * per_batch)))
    means = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(per_batch):
            fn(*args)
        means.append((time.perf_counter() - t0) / per_batch)
    return min(means), statistics.median(means)


def exponent(ns, times):
    """Slope of log(time) against log(n), least squares."""
    return float(np.polyfit(np.log(ns), np.log(times), 1)[0])


def process_time(code: str, repeats: int = 5) -> float:
    """Best wall time (s) of a whole ``python -c code`` process."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)
        best = min(best, time.perf_counter() - t0)
    return best


def timing_budget(doc: str, argv=None) -> float:
    """Parse ``--quick`` and print the scene paragraph of ``doc`` (a benchmark's docstring);
    the timing budget per measurement, s."""
    parser = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="shorter timing budget")
    opts = parser.parse_args(argv)
    print(doc.split("\n\n")[2].replace("\n", " ") + "\n")
    return 0.2 if opts.quick else 1.0


SAFE_SIZES = (4, 100, 1000)
SAFE_H, SAFE_FOOTPRINT = 0.05, 0.2
SAFE_BRAKING = lvca.Braking(lag=0.1, decel=2.0, delay=0.02, creep=0.01)


def safe_args(n: int, seed: int = 0):
    """The safe variant's benchmark scene: lvca_filter_safe's ten arguments (the crowd's seven,
    h, the footprint and the braking model)."""
    return (*crowd(n, seed), SAFE_H, SAFE_FOOTPRINT, SAFE_BRAKING)


def numpy_safe(args, state):
    """lvca_filter_safe as it was before the kernel: the paper filter, then the numpy pass."""
    from lvca import safe_reference

    P, th, v, vr, r, vm, tau, h, fp, braking = args
    n = len(P)
    v_paper = lvca.lvca_filter(P, th, v, vr, r, vm, tau)
    lag, decel, delay, creep = braking.arrays(n)
    return safe_reference.solve(P, th, v, vr, np.full(n, vm), np.abs(v_paper), h, np.full(n, fp), lag, decel,
                                delay, creep, state.anchor, state.anchored)[0]


def safe_table(budget: float) -> None:
    """The safe variant's table (see the module docstring)."""
    print(f"\nsafe variant: lvca_filter_safe (paper filter + last-resort pass)\n"
          f"{'n':>6} {'paper':>10} {'safe':>10} {'median':>10} {'safe/paper':>10} {'pairs':>7}  "
          f"{'numpy path':>10} {'ratio':>7}")
    for n in SAFE_SIZES:
        args = safe_args(n)
        paper, _ = per_call(lvca.lvca_filter, args[:7], budget)
        state = lvca.HoldState(n)
        best, median = per_call(lambda *a: lvca.lvca_filter_safe(*a, state=state), args, budget)
        state.reset()
        v_new = lvca.lvca_filter_safe(*args, state=state)
        share = _kernel.safe_evaluated() / max(1, n * (n - 1))
        old_state = lvca.HoldState(n)
        assert numpy_safe(args, old_state).tobytes() == v_new.tobytes(), "the kernel and the numpy pass disagree"
        old_best, _ = per_call(lambda *a: numpy_safe(a, old_state), args, budget)
        print(f"{n:6d} {_fmt(paper):>10} {_fmt(best):>10} {_fmt(median):>10} {best / paper:9.1f}x "
              f"{share:7.1%}  {_fmt(old_best):>10} {old_best / best:6.0f}x")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="shorter timing budget")
    parser.add_argument("--safe-only", action="store_true", help="only the safe variant's table")
    opts = parser.parse_args(argv)
    budget = 0.2 if opts.quick else 1.0
    if opts.safe_only:
        safe_table(budget)
        return 0
    print(__doc__.split("\n\n")[2].replace("\n", " ") + "\n")
    print(f"{'n':>6} {'best':>10} {'median':>10} {'target':>9} {'pairs':>7}  "
          f"{'old path':>9} {'old best':>10} {'ratio':>7}")
    bests = []
    for n in SIZES:
        args = crowd(n)
        best, median = per_call(lvca.lvca_filter, args, budget)
        v_new = lvca.lvca_filter(*args)
        share = _kernel.evaluated() / max(1, n * (n - 1) // 2)
        old = baseline.lvca_filter_path("auto", *args)
        assert old.tobytes() == v_new.tobytes(), "the kernel and the old paths disagree"
        old_best, _ = per_call(lambda *a: baseline.lvca_filter_path("auto", *a), args,
                               budget if n < 10000 else 2 * budget)
        bests.append(best)
        target = TARGETS_S.get(n)
        print(f"{n:6d} {_fmt(best):>10} {_fmt(median):>10} {_fmt(target) if target else '-':>9} "
              f"{share:7.1%}  {baseline.choose_path(n, TAU):>9} {_fmt(old_best):>10} {old_best / best:6.0f}x")
    print(f"\ntime ~ n^k: k = {exponent(SIZES, bests):.2f} (n = 4 ... 10000), "
          f"k = {exponent(SIZES[2:], bests[2:]):.2f} (n = 100 ... 10000)")
    call = ("import lvca, numpy as np; lvca.lvca_filter(np.array([[0., 0.], [3., 0.]]), np.array([0., 3.1]), "
            "np.array([.5, .5]), np.array([.5, .5]), .5, .5, 5.)")
    whole, bare = process_time(call), process_time("pass")
    print(f"whole process `python -c \"import lvca; lvca.lvca_filter(...)\"`: {_fmt(whole)} "
          f"(`python -c pass`: {_fmt(bare)}, so {_fmt(whole - bare)} for importing lvca and one call)")
    safe_table(budget)
    return 0


def _fmt(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.2f} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


if __name__ == "__main__":
    sys.exit(main())
