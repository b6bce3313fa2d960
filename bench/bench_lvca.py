"""Time of one ``lvca.lvca_filter`` call, against an all-pairs pure-Python loop.

    python bench/bench_lvca.py [--quick]

Scenes: a crowd of n robots at one robot per 4 m^2 (uniform in a square of
side sqrt(4 n) m), random headings, speeds uniform in [0, 0.5] m/s, every
operator asking for v_ref = 0.5 m/s, r = 0.5 m, v_max = 0.5 m/s, tau = 5 s;
n = 4, 16, 100, 1000, 10000.

For each n it prints the execution path ``lvca_filter`` chose, the best and
the median time per call over several batches (the machine is shared: the
best is the least disturbed figure), and the baseline: a plain Python loop
over all ordered pairs (i, j), no pruning, evaluating the same per-pair
bound. For n >= 1000 the baseline runs on a subset of the robots (each
against all n) and is scaled to n robots; the subset's v_new is checked
against ``lvca_filter``'s.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import lvca  # noqa: E402
from lvca import _scalar  # noqa: E402

SIZES = (4, 16, 100, 1000, 10000)
TARGETS_MS = {4: 0.040, 1000: 2.0, 10000: 30.0}
SPEED_MAX, V_REF, RADIUS, V_MAX, TAU = 0.5, 0.5, 0.5, 0.5, 5.0


def crowd(n: int, seed: int = 0):
    """The benchmark scene: positions (m), headings (rad), speeds and v_ref (m/s)."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(4.0 * n)
    return (rng.uniform(0.0, side, (n, 2)), rng.uniform(-math.pi, math.pi, n),
            rng.uniform(0.0, SPEED_MAX, n), np.full(n, V_REF))


def time_filter(args, budget_s: float):
    """Best and median seconds per call, over batches filling about budget_s."""
    lvca.lvca_filter(*args)
    t0 = time.perf_counter()
    lvca.lvca_filter(*args)
    once = max(time.perf_counter() - t0, 1e-7)
    per_batch = max(1, int(0.05 / once))
    batches = max(5, int(budget_s / (once * per_batch)))
    means = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(per_batch):
            lvca.lvca_filter(*args)
        means.append((time.perf_counter() - t0) / per_batch)
    return min(means), statistics.median(means)


def baseline(P, th, v, v_ref, robots):
    """v_new of the given robots by a pure-Python loop over all their pairs.

    The same per-pair bound as the filter (lvca._scalar's helpers), with no
    pruning of any kind: every (i, j), j != i, is classified and bounded.
    """
    n = len(P)
    P = P.tolist()
    hx, hy = np.cos(th).tolist(), np.sin(th).tolist()
    v, v_ref = v.tolist(), v_ref.tolist()
    vx = [v[i] * hx[i] for i in range(n)]
    vy = [v[i] * hy[i] for i in range(n)]
    R = RADIUS + RADIUS
    R2 = R * R
    out = []
    for i in robots:
        sig = _scalar._sign(v_ref[i])
        u = min(abs(v_ref[i]), V_MAX)
        xi, yi = P[i]
        bxi, byi = sig * hx[i], sig * hy[i]
        for j in range(n):
            if j == i:
                continue
            px, py = P[j][0] - xi, P[j][1] - yi
            d2 = px * px + py * py
            if d2 <= R2:
                dn = math.sqrt(d2)
                ux, uy = (hx[i], hy[i]) if dn == 0 else (px / dn, py / dn)
                b = _scalar._overlap(sig, hx[i], hy[i], vx[j], vy[j], ux, uy)
            else:
                a_i = _scalar._in_cone(vx[i], vy[i], px, py, R2)
                a_j = _scalar._in_cone(vx[j], vy[j], -px, -py, R2)
                if a_i and a_j:
                    tc = _scalar._contact_time(vx[i] - vx[j], vy[i] - vy[j], px, py, R2, d2)
                    lam = math.inf if tc == math.inf else tc / TAU
                    b = lam * abs(v[i]) if sig == _scalar._sign(v[i]) else math.inf
                elif sig != 0 and (a_i or (not a_j and (abs(v[i]) < abs(v[j])
                                                        or (abs(v[i]) == abs(v[j]) and i > j)))):
                    tol = lvca.geometry.TOL * (abs(bxi) + abs(byi) + abs(vx[j]) + abs(vy[j]))
                    b = _scalar._line_entry(-vx[j], -vy[j], bxi, byi, px, py, R, R2, d2, TAU, tol)
                else:
                    b = math.inf
            if b < u:
                u = b
        out.append(sig * u + 0.0)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="shorter timing budget")
    opts = parser.parse_args(argv)
    budget = 0.3 if opts.quick else 1.5
    print(__doc__.split("\n\n")[2].replace("\n", " ") + "\n")
    print(f"{'n':>6} {'path':>10} {'best':>11} {'median':>11} {'target':>9}  "
          f"{'python loop':>12} {'ratio':>7}  baseline")
    for n in SIZES:
        P, th, v, v_ref = crowd(n)
        args = (P, th, v, v_ref, RADIUS, V_MAX, TAU)
        best, median = time_filter(args, budget)
        m = n if n <= 100 else (200 if n <= 1000 else 40)
        robots = list(np.random.default_rng(1).choice(n, m, replace=False)) if m < n else list(range(n))
        t0 = time.perf_counter()
        ref = baseline(P, th, v, v_ref, robots)
        loop = (time.perf_counter() - t0) * n / m
        v_new = lvca.lvca_filter(*args)
        assert ref == v_new[robots].tolist(), "baseline and lvca_filter disagree"
        target = TARGETS_MS.get(n)
        note = "all robots" if m == n else f"{m} robots x {n}, scaled to {n}"
        print(f"{n:6d} {lvca.choose_path(n, TAU):>10} {_fmt(best):>11} {_fmt(median):>11} "
              f"{_fmt(target / 1000) if target else '-':>9}  {_fmt(loop):>12} {loop / best:7.0f}x  {note}")
    return 0


def _fmt(seconds: float) -> str:
    if seconds < 1e-3:
        return f"{seconds * 1e6:.1f} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


if __name__ == "__main__":
    sys.exit(main())
