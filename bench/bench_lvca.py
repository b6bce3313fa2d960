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
n = 4, 100, 1000, 10000, with footprints of 0.2 m, h = 0.05 s and one braking model
for all (lag 0.1 s, decel 2 m/s^2, delay 0.02 s, creep 0.01 m/s), the hold's
state carried from call to call: its time per call, the ratio safe/paper, the
share of the n (n - 1) robot-robot constraints its pass evaluated, and the
numpy path it replaced (lvca_filter, then lvca.safe_reference.solve; up to
n = 1000), whose v_new is checked to be the kernel's, bit for bit.
``--safe-only`` runs this part alone.

Both tables set the kernel of today against a baseline kernel timed in the
same run: lvca._kernel built from the sources of commit ``--baseline``
(default BASELINE_REV, the kernel before issue 22's tighter screening; with
the flags of setup.py, into a temporary directory) and called through
today's lvca_filter and lvca_filter_safe, so that only the C differs. Their
v_new are checked to be equal, bit for bit; the rounds alternate between the
two, timed by the thread's CPU time (robust on a shared machine), and the
tables' ratios (today / baseline) are of the medians. The
issue's targets for the kernel from Python (n = 100, 1000, 10000) are
printed at the end, against today's median and best and with both ratios. Without git or a C compiler the baseline is
skipped with a message (``--no-baseline`` skips it too).
"""
from __future__ import annotations

import argparse
import contextlib
import importlib.util
import math
import shutil
import statistics
import subprocess
import sys
import sysconfig
import tempfile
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
#: per-call targets (s), lvca_filter from Python: issue 22 for n = 100, 1000, 10000
TARGETS_S = {4: 1e-6, 100: 18e-6, 1000: 0.3e-3, 10000: 3.5e-3}
#: the commit whose kernel is the baseline: before issue 22's tighter screening
BASELINE_REV = "0f13ca9"
#: the kernel's C sources, and the flags of setup.py (KERNEL_CFLAGS)
KERNEL_SOURCES = ("_kernelmodule.c", "lvca_kernel.c", "lvca_obstacles.c", "lvca_safe.c")
KERNEL_CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-fno-fast-math")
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


def alternating(entries, args, budget_s: float, rounds: int = 7):
    """Best and median seconds per call of each (fn, kernel) entry's fn(*args), with that
    build of lvca._kernel in use (kernel_in_use; None: today's), the entries timed in turn in
    each of `rounds` rounds, so that a disturbance of the shared machine hits them alike.
    The seconds are the thread's CPU time (time.thread_time): the wall time on an idle
    machine, and not lengthened when other jobs take the core away."""
    def batch(fn, kernel, calls):
        with kernel_in_use(kernel) if kernel else contextlib.nullcontext():
            t0 = time.thread_time()
            for _ in range(calls):
                fn(*args)
            return (time.thread_time() - t0) / calls

    once = max(batch(*entries[0], 1), batch(*entries[0], 1), 1e-7)
    per_batch = max(1, int(budget_s / rounds / once))
    means = [[] for _ in entries]
    for _ in range(rounds):
        for entry, m in zip(entries, means):
            m.append(batch(*entry, per_batch))
    return [(min(m), statistics.median(m)) for m in means]


def build_baseline(rev: str):
    """lvca._kernel built from commit rev's C sources (setup.py's flags), as a module of its
    own; None, after a message, when git, the commit or a C compiler is missing."""
    tmp = Path(tempfile.mkdtemp(prefix="lvca_baseline_"))
    try:
        tar = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "lvca/csrc"], capture_output=True,
                             check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(tmp)], input=tar, check=True)
        import numpy

        csrc = tmp / "lvca" / "csrc"
        out = tmp / ("_kernel" + sysconfig.get_config_var("EXT_SUFFIX"))
        cc = (sysconfig.get_config_var("CC") or "cc").split()
        subprocess.run([*cc, "-shared", "-fPIC", *KERNEL_CFLAGS, f"-I{csrc}", f"-I{numpy.get_include()}",
                        f"-I{sysconfig.get_paths()['include']}", *(str(csrc / f) for f in KERNEL_SOURCES),
                        "-o", str(out), "-lm"], check=True, capture_output=True)
        spec = importlib.util.spec_from_file_location("lvca_baseline._kernel", out)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    except (OSError, subprocess.CalledProcessError, ImportError) as exc:
        detail = getattr(exc, "stderr", b"") or b""
        print(f"(no baseline: building lvca._kernel of commit {rev} failed: {exc} "
              f"{detail.decode(errors='replace')[-300:]})")
        return None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)  # the loaded module stays mapped


@contextlib.contextmanager
def kernel_in_use(kernel):
    """lvca_filter and lvca_filter_safe on `kernel` (a build of lvca._kernel) for a while."""
    from lvca import filter as filter_module
    from lvca import safe as safe_module

    saved = filter_module._solve, filter_module._solve_obstacles, safe_module._kernel
    filter_module._solve, filter_module._solve_obstacles = kernel.solve, kernel.solve_obstacles
    safe_module._kernel = kernel
    try:
        yield
    finally:
        filter_module._solve, filter_module._solve_obstacles, safe_module._kernel = saved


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


SAFE_SIZES = (4, 100, 1000, 10000)
SAFE_H, SAFE_FOOTPRINT = 0.05, 0.2
SAFE_BRAKING = lvca.Braking(lag=0.1, decel=2.0, delay=0.02, creep=0.01)
#: above this n the numpy path of the safe variant (O(n^2) memory) is not timed
SAFE_NUMPY_MAX_N = 1000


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


def safe_table(budget: float, base) -> None:
    """The safe variant's table (see the module docstring); base: the baseline kernel or None."""
    print(f"\nsafe variant: lvca_filter_safe (paper filter + last-resort pass), today"
          f"{' against the baseline (' + BASELINE_REV + ')' if base else ''}\n"
          f"{'n':>6} {'paper':>10} {'safe':>10} {'median':>10} {'safe/paper':>10} {'pairs':>7}  "
          f"{'baseline':>10} {'today/base':>10}  {'numpy path':>10} {'ratio':>7}")
    for n in SAFE_SIZES:
        args = safe_args(n)
        states = [lvca.HoldState(n), lvca.HoldState(n)]
        entries = [(lambda *a: lvca.lvca_filter_safe(*a, state=states[0]), None)]
        if base:
            entries.append((lambda *a: lvca.lvca_filter_safe(*a, state=states[1]), base))
        times = alternating([(lvca.lvca_filter, None)], args[:7], budget / 2)
        paper = times[0][0]
        times = alternating(entries, args, budget * len(entries))
        best, median = times[0]
        states[0].reset()
        v_new = lvca.lvca_filter_safe(*args, state=states[0])
        share = _kernel.safe_evaluated() / max(1, n * (n - 1))
        base_cols = f"{'-':>10} {'-':>10}"
        if base:
            states[1].reset()
            with kernel_in_use(base):
                assert lvca.lvca_filter_safe(*args, state=states[1]).tobytes() == v_new.tobytes(), \
                    "today's kernel and the baseline disagree"
            base_cols = f"{_fmt(times[1][1]):>10} {median / times[1][1]:9.2f}x"
        old_cols = f"{'-':>10} {'-':>7}"
        if n <= SAFE_NUMPY_MAX_N:
            old_state = lvca.HoldState(n)
            assert numpy_safe(args, old_state).tobytes() == v_new.tobytes(), \
                "the kernel and the numpy pass disagree"
            old_best, _ = per_call(lambda *a: numpy_safe(a, old_state), args, budget)
            old_cols = f"{_fmt(old_best):>10} {old_best / best:6.0f}x"
        print(f"{n:6d} {_fmt(paper):>10} {_fmt(best):>10} {_fmt(median):>10} {best / paper:9.1f}x "
              f"{share:7.1%}  {base_cols}  {old_cols}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="shorter timing budget")
    parser.add_argument("--safe-only", action="store_true", help="only the safe variant's table")
    parser.add_argument("--baseline", default=BASELINE_REV, metavar="REV",
                        help=f"the commit whose kernel is the baseline (default {BASELINE_REV})")
    parser.add_argument("--no-baseline", action="store_true", help="no baseline kernel")
    opts = parser.parse_args(argv)
    budget = 0.2 if opts.quick else 1.0
    base = None if opts.no_baseline else build_baseline(opts.baseline)
    if opts.safe_only:
        safe_table(budget, base)
        return 0
    print(__doc__.split("\n\n")[2].replace("\n", " ") + "\n")
    print(f"{'n':>6} {'best':>10} {'median':>10} {'target':>9} {'pairs':>7}  {'baseline':>10} {'today/base':>10}  "
          f"{'old path':>9} {'old best':>10} {'ratio':>7}")
    bests, rows = [], {}
    for n in SIZES:
        args = crowd(n)
        entries = [(lvca.lvca_filter, None)] + ([(lvca.lvca_filter, base)] if base else [])
        times = alternating(entries, args, budget * len(entries) * (2 if n >= 10000 else 1))
        best, median = times[0]
        v_new = lvca.lvca_filter(*args)
        share = _kernel.evaluated() / max(1, n * (n - 1) // 2)
        base_cols = f"{'-':>10} {'-':>10}"
        if base:
            with kernel_in_use(base):
                assert lvca.lvca_filter(*args).tobytes() == v_new.tobytes(), "today's kernel and the baseline disagree"
            base_cols = f"{_fmt(times[1][1]):>10} {median / times[1][1]:9.2f}x"
        rows[n] = times
        old = baseline.lvca_filter_path("auto", *args)
        assert old.tobytes() == v_new.tobytes(), "the kernel and the old paths disagree"
        old_best, _ = per_call(lambda *a: baseline.lvca_filter_path("auto", *a), args,
                               budget if n < 10000 else 2 * budget)
        bests.append(best)
        target = TARGETS_S.get(n)
        print(f"{n:6d} {_fmt(best):>10} {_fmt(median):>10} {_fmt(target) if target else '-':>9} "
              f"{share:7.1%}  {base_cols}  {baseline.choose_path(n, TAU):>9} {_fmt(old_best):>10} "
              f"{old_best / best:6.0f}x")
    print(f"\ntime ~ n^k: k = {exponent(SIZES, bests):.2f} (n = 4 ... 10000), "
          f"k = {exponent(SIZES[2:], bests[2:]):.2f} (n = 100 ... 10000)")
    call = ("import lvca, numpy as np; lvca.lvca_filter(np.array([[0., 0.], [3., 0.]]), np.array([0., 3.1]), "
            "np.array([.5, .5]), np.array([.5, .5]), .5, .5, 5.)")
    whole, bare = process_time(call), process_time("pass")
    print(f"whole process `python -c \"import lvca; lvca.lvca_filter(...)\"`: {_fmt(whole)} "
          f"(`python -c pass`: {_fmt(bare)}, so {_fmt(whole - bare)} for importing lvca and one call)")
    safe_table(budget, base)
    print("\nthe targets of issue 22, lvca_filter from Python (today's median and best"
          + (f"; the baseline {opts.baseline} timed in the same rounds" if base else "") + ")")
    for n in (100, 1000, 10000):
        (best, median), target = rows[n][0], TARGETS_S[n]
        ratio = (f"today/baseline {median / rows[n][1][1]:.2f}x (median), {best / rows[n][1][0]:.2f}x (best); "
                 if base else "")
        verdict = "met" if median <= target else ("met by the best only" if best <= target else "NOT met")
        print(f"  n = {n:5d}: target {_fmt(target):>9}; today {_fmt(median)} ({_fmt(best)}); {ratio}{verdict}")
    return 0


def _fmt(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.2f} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


if __name__ == "__main__":
    sys.exit(main())
