"""Time of ``lvca.lvca_filter`` with static obstacles against the same call without them.

    python bench/bench_lvca_obstacles.py [--quick]

Scene: bench/bench_lvca.py's crowd of n = 1000 robots (one per 4 m^2 in a
square of side sqrt(4 n) m, speeds in [0, 0.5] m/s, v_ref = 0.5 m/s, r = 0.5 m,
v_max = 0.5 m/s, tau = 5 s) and 200 wall segments of length 1 to 6 m, uniform
over the same square, tau = 5 s and tau = inf. Both calls are timed in the same
run (best and median per call over batches) and printed as a ratio, with the
share of the (robot, obstacle) bounds the kernel evaluated; then the C kernel
against the numpy reference (lvca.obstacles_reference.diagnose, every pair),
whose v_new is checked to be the kernel's, bit for bit.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_lvca  # noqa: E402
import lvca  # noqa: E402
from lvca import _kernel, obstacles_reference  # noqa: E402

N_ROBOTS, N_SEGMENTS = 1000, 200


def walls(n_robots: int, m: int, seed: int = 1) -> lvca.Obstacles:
    """m segments (m) of length 1 to 6 m, uniform over the crowd's square."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(4.0 * n_robots)
    a = rng.uniform(0.0, side, (m, 2))
    ang = rng.uniform(-math.pi, math.pi, m)
    length = rng.uniform(1.0, 6.0, m)
    b = a + length[:, None] * np.c_[np.cos(ang), np.sin(ang)]
    return lvca.Obstacles(segments=np.c_[a, b])


def main(argv=None) -> int:
    budget = bench_lvca.timing_budget(__doc__, argv)
    ob = walls(N_ROBOTS, N_SEGMENTS)
    fmt = bench_lvca._fmt
    print(f"{'tau':>5} {'no obstacles':>13} {'200 segments':>13} {'median':>10} {'ratio':>6} {'bounds':>7} "
          f"{'cut':>5}")
    best_with = {}
    for tau in (5.0, math.inf):
        args = (*bench_lvca.crowd(N_ROBOTS)[:6], tau)
        plain, _ = bench_lvca.per_call(lvca.lvca_filter, args, budget)
        best, median = bench_lvca.per_call(lambda *a: lvca.lvca_filter(*a, obstacles=ob), args, budget)
        v0 = lvca.lvca_filter(*args)
        v1 = lvca.lvca_filter(*args, obstacles=ob)
        share = _kernel.obstacles_evaluated() / (N_ROBOTS * N_SEGMENTS)
        print(f"{tau:5g} {fmt(plain):>13} {fmt(best):>13} {fmt(median):>10} {best / plain:5.2f}x "
              f"{share:7.2%} {int(np.sum(v1 != v0)):5d}")
        best_with[tau] = (args, best, v1)
    args, kernel, v_kernel = best_with[5.0]  # the tau = 5 s call timed above
    t0 = time.perf_counter()
    ref = obstacles_reference.diagnose(*args, ob)[3]
    t_ref = time.perf_counter() - t0
    assert ref.tobytes() == v_kernel.tobytes(), "the kernel and the reference disagree"
    print(f"\nC kernel {fmt(kernel)} against the numpy reference (every pair and obstacle) {fmt(t_ref)}: "
          f"{t_ref / kernel:.0f}x; v_new identical")
    print("(cut: robots whose v_new the obstacles lower; bounds: share of the 200 000 (robot, obstacle) "
          "bounds evaluated)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
