"""Time of the ORCA baseline: the C kernel against the numpy reference, and in a sweep task.

    python bench/bench_orca.py [--quick]

1. One ``lvca.orca.orca_velocities`` call (the C kernel, ``lvca._orca``)
   against ``orca_velocities_reference`` (the numpy code that ran before),
   timed in the same run, n = 4, 100, 1000. Scenes: n agents at one per
   4 m^2 (uniform in a square of side sqrt(4 n) m), random velocities of up
   to 0.5 m/s, preferred velocities of 0.5 m/s near them, r = 0.5 m,
   v_max = 0.5 m/s, tau = 5 s, time step 0.01 s. Both results are checked
   to be the same bits. Best and median time per call over several batches
   (the machine is shared: the best is the least disturbed figure).
2. The cost of static obstacles: n = 1000 agents (the scene above) with 200
   random segments of 1 to 3 m in the same square (``walls``) against none,
   kernel and reference, as the ratio with / without.
3. ORCA with RVO2's neighbour rule (neighbor_dist 3.5 m = 2 r + tau v_max,
   max_neighbors 10, the [filter] defaults) against RVO2 itself, built from a
   fetched copy by ``bench/rvo2_build.py`` (skipped with a message when it
   cannot be): on random crowds (the scene above, n = 100, 1000, 3000, three
   seeds each) every agent's neighbours must be RVO2's, in RVO2's order; the
   velocities equal RVO2's double-precision build to 1e-12 where the 2-D program
   is feasible (its optimum is unique), and the 3-D fallback's minimised
   violation to 1e-9 (its velocity need not be unique, and the two builds
   construct its bisector lines differently); RVO2's float build is reported
   against ours, as the float error it is.
4. The same call against Python-RVO2 (its Cython module ``rvo2``, built by
   ``bench/rvo2_build.py``) with the state set and read, the contract of one
   filter step: set every agent's position, velocity and preferred velocity,
   ``doStep``, read every velocity; and without the read. n = 100, 1000, 10^4,
   in interleaved rounds.
   Target: ours <= Python-RVO2 with state set and read.
5. One ``lvca sweep`` task (``orchestrator.sweep.run_task``, default config:
   4 robots, 40 s at h = 0.01 s, episode 0) per method: lvca, orca with the
   kernel, orca with the numpy reference (patched into the ORCA block), none.
   Wall time of the task (FMU loading included), best of a few runs, as
   ratios to the lvca task; the kernel's and the reference's ORCA records
   must agree.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_lvca import _fmt as fmt, per_call  # noqa: E402
from lvca import orca  # noqa: E402


def crowd(n, seed=0):
    """The scene of one call (see the module docstring)."""
    rng = np.random.default_rng(seed)
    side = math.sqrt(4.0 * n)
    angle = rng.uniform(-math.pi, math.pi, n)
    speed = rng.uniform(0.0, 0.5, n)
    heading = np.column_stack((np.cos(angle), np.sin(angle)))
    pref = angle + rng.normal(0.0, 0.3, n)
    preferred = 0.5 * np.column_stack((np.cos(pref), np.sin(pref)))
    return rng.uniform(0.0, side, (n, 2)), speed[:, None] * heading, preferred, 0.5, 0.5, 5.0, 0.01


def bench_calls(quick):
    print("orca_velocities per call: C kernel vs numpy reference (same run)")
    print(f"{'n':>5} | {'kernel best / median':>22} | {'numpy best / median':>22} | {'numpy / kernel':>14} | fallbacks")
    for n in (4, 100, 1000):
        args = crowd(n)
        got, d_got = orca.orca_velocities(*args)
        ref, d_ref = orca.orca_velocities_reference(*args)
        assert got.tobytes() == ref.tobytes() and d_got.points.tobytes() == d_ref.points.tobytes()
        k_best, k_med = per_call(orca.orca_velocities, args, 0.5 if quick else 2.0)
        r_best, r_med = per_call(orca.orca_velocities_reference, args, 0.5 if quick else 2.0)
        print(f"{n:>5} | {fmt(k_best):>10} / {fmt(k_med):>9} | {fmt(r_best):>10} / {fmt(r_med):>9} | "
              f"{r_best / k_best:>13.0f}x | {int(d_got.fallback.sum())}/{n}")


def walls(n, count=200, seed=1):
    """``count`` random segments, 1 to 3 m long, in the square of ``crowd(n)``."""
    from lvca import Obstacles

    rng = np.random.default_rng(seed)
    side = math.sqrt(4.0 * n)
    a = rng.uniform(0.0, side, (count, 2))
    angle = rng.uniform(-math.pi, math.pi, count)
    b = a + rng.uniform(1.0, 3.0, count)[:, None] * np.column_stack((np.cos(angle), np.sin(angle)))
    return Obstacles(segments=np.column_stack((a, b)))


def bench_obstacles(quick, n=1000):
    args = crowd(n)
    obstacles = walls(n)
    print(f"\nstatic obstacles: n = {n}, {len(obstacles.segments)} segments vs none (best per call)")
    print(f"{'solver':<10} | {'none':>10} | {'segments':>10} | {'with / none':>11} | obstacle lines | fallbacks")
    got, d_got = orca.orca_velocities(*args, obstacles=obstacles)
    ref, d_ref = orca.orca_velocities_reference(*args, obstacles=obstacles)
    assert got.tobytes() == ref.tobytes() and d_got.points.tobytes() == d_ref.points.tobytes()
    lines = int((d_got.neighbours < 0).sum())
    for name, fn in (("kernel", orca.orca_velocities), ("numpy", orca.orca_velocities_reference)):
        none, _ = per_call(fn, args, 0.5 if quick else 2.0)
        with_, _ = per_call(lambda *a: fn(*a, obstacles=obstacles), args, 0.5 if quick else 2.0)
        print(f"{name:<10} | {fmt(none):>10} | {fmt(with_):>10} | {with_ / none:>10.2f}x | "
              f"{lines:>14} | {int(d_got.fallback.sum())}/{n}")


#: RVO2's neighbour settings of the paper's scenario: 2 r + tau v_max = 3.5 m, 10 neighbours.
RULE = dict(neighbor_dist=3.5, max_neighbors=10)


def bench_rvo2_equality(quick):
    from rvo2_build import RVO2, rvo2_library

    print(f"\nORCA (RVO2's rule: {RULE}) against RVO2 built in double and in float (bench/rvo2_build.py)")
    libraries = {p: rvo2_library(p) for p in ("double", "float")}
    if libraries["double"] is None:
        print("  skipped: RVO2 could not be built (the reason is above)")
        return
    print(f"{'build':<7} | {'n':>5} | seed | neighbours equal | feasible max|dv| | fallback max|dv| | "
          f"max |viol - RVO2's| | fallbacks")
    ok = True
    for precision, lib in libraries.items():
        if lib is None:
            continue
        for n in (100, 1000) if quick else (100, 1000, 3000):
            for seed in range(1 if quick else 3):
                pos, vel, pref, r, vm, tau, dt = crowd(n, seed)
                theirs, their_nb = RVO2(lib, dt, RULE["neighbor_dist"], RULE["max_neighbors"], tau).solve(
                    pos, vel, pref, r, vm)
                ours, d = orca.orca_velocities(pos, vel, pref, r, vm, tau, dt, **RULE)
                same = sum(np.array_equal(a, hp.neighbours) for a, hp in zip(their_nb, d.half_planes))
                dv = np.abs(theirs - ours).max(axis=1)
                # RVO2's velocity in our half-planes: the fallback's objective
                theirs_viol = np.array([max(0.0, float(hp.violation(theirs[i]).max())) if len(hp.neighbours)
                                        else 0.0 for i, hp in enumerate(d.half_planes)])
                fb = d.fallback
                feasible = float(dv[~fb].max()) if (~fb).any() else 0.0
                fallback = float(dv[fb].max()) if fb.any() else 0.0
                viol = float(np.abs(theirs_viol - d.violation)[fb].max()) if fb.any() else 0.0
                print(f"{precision:<7} | {n:>5} | {seed:>4} | {same:>7}/{n:<8} | {feasible:>16.2g} | "
                      f"{fallback:>16.2g} | {viol:>20.2g} | {int(fb.sum())}/{n}")
                if precision == "double":
                    ok &= same == n and feasible <= 1e-12 and viol <= 1e-9
    print(f"equal to RVO2's double build (neighbours, feasible velocities to 1e-12, fallback violation "
          f"to 1e-9): {'yes' if ok else 'NO'}")


def bench_python_rvo2(quick):
    from rvo2_build import python_rvo2

    print(f"\nORCA (RVO2's rule: {RULE}) per call against Python-RVO2 (same run, 1 robot per 4 m^2)")
    rvo2 = python_rvo2()
    if rvo2 is None:
        print("  skipped: Python-RVO2 could not be built (the reason is above)")
        return
    print(f"{'n':>6} | {'ours best / median':>20} | {'RVO2 set+step+read':>20} | {'RVO2 set+step':>20} | "
          f"ours / RVO2 (set+step+read)")
    for n in (100, 1000, 10_000):
        pos, vel, pref, r, vm, tau, dt = crowd(n)
        sim = rvo2.PyRVOSimulator(dt, RULE["neighbor_dist"], RULE["max_neighbors"], tau, tau, r, vm)
        for p in pos.tolist():
            sim.addAgent(tuple(p))

        def set_state():
            for i, (p, v, w) in enumerate(zip(pos.tolist(), vel.tolist(), pref.tolist())):
                sim.setAgentPosition(i, tuple(p))
                sim.setAgentVelocity(i, tuple(v))
                sim.setAgentPrefVelocity(i, tuple(w))

        def theirs():
            set_state()
            sim.doStep()
            return np.array([sim.getAgentVelocity(i) for i in range(n)])

        def set_and_step():  # doStep moves the agents: each call starts from the same state
            set_state()
            sim.doStep()

        # interleaved rounds: the machine is shared, so each figure is the best (and the median
        # of the medians) over rounds that alternate the solvers
        seconds, rounds = (0.3, 1) if quick else (1.0, 3)
        ours_call = (lambda *a: orca.orca_velocities(*a, **RULE)), (pos, vel, pref, r, vm, tau, dt)
        figures = {"ours": [], "set+step+read": [], "set+step": []}
        for _ in range(rounds):
            figures["ours"].append(per_call(*ours_call, seconds))
            figures["set+step+read"].append(per_call(theirs, (), seconds))
            figures["set+step"].append(per_call(set_and_step, (), seconds))
        best = {k: min(b for b, _ in v) for k, v in figures.items()}
        med = {k: statistics.median(m for _, m in v) for k, v in figures.items()}
        cells = " | ".join(f"{fmt(best[k]):>9} / {fmt(med[k]):>8}" for k in figures)
        print(f"{n:>6} | {cells} | {best['ours'] / best['set+step+read']:>6.2f} (target <= 1)")


def bench_sweep_task(quick):
    from orchestrator.sweep import SweepConfig, make_episode, run_task

    config = SweepConfig(episodes=1)
    episode = make_episode(config, 0)
    runs = 1 if quick else 3

    kernel = orca.orca_velocities

    def timed(method, solver):
        orca.orca_velocities = solver  # what the ORCA block imports when it starts
        try:
            records = [run_task(config, episode, method) for _ in range(runs)]
        finally:
            orca.orca_velocities = kernel
        for r in records:
            assert not r.get("error"), r["error"]
        return min(r["wall_time"] for r in records), records[0]

    print(f"\none lvca sweep task (robots={config.robots}, t_end={config.t_end} s, h={config.h} s, "
          f"episode 0), wall time, best of {runs}")
    lvca_t, _ = timed("lvca", kernel)
    orca_t, orca_rec = timed("orca", kernel)
    numpy_t, numpy_rec = timed("orca", orca.orca_velocities_reference)
    none_t, _ = timed("none", kernel)
    same = {k: v for k, v in orca_rec.items() if k != "wall_time"} == \
        {k: v for k, v in numpy_rec.items() if k != "wall_time"}
    assert same, "the kernel's and the reference's ORCA sweep records differ"
    steps = round(config.t_end / config.h)
    print(f"{'method':<14} | {'task [s]':>8} | {'/ lvca':>7} | ORCA solver per step (task - none)")
    for name, t in (("lvca", lvca_t), ("orca (kernel)", orca_t), ("orca (numpy)", numpy_t),
                    ("none", none_t)):
        extra = f"{fmt((t - none_t) / steps)}" if name.startswith("orca") else ""
        print(f"{name:<14} | {t:>8.3f} | {t / lvca_t:>6.2f}x | {extra}")
    print(f"orca task, numpy / kernel: {numpy_t / orca_t:.2f}x; records identical: {same}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="shorter timings")
    args = p.parse_args(argv)
    bench_calls(args.quick)
    bench_obstacles(args.quick)
    bench_rvo2_equality(args.quick)
    bench_python_rvo2(args.quick)
    bench_sweep_task(args.quick)


if __name__ == "__main__":
    main()
