"""The safe variant's contract measured: adversarial episodes through ``lvca sweep``, both variants.

For each plant (the Unicycle, KinematicLag at their default parameters), each fleet size (4 and 8
robots in a dense arena, ``_scenario``), with and without obstacles (a pillar and the arena's walls), and at two safety
radii (the paper's 0.5 m, and "auto": the braking model's recommendation), this runs
``lvca sweep --scenario S --operator adversarial --methods lvca,lvca-paper`` and prints, per
method: footprint contacts (episodes and events), obstacle contacts, and the minimum footprint
separation (worst, 1st and 10th percentile, median) over the episodes.

The adversarial operator (docs/operators.md) drives at full speed at the nearest robot or obstacle,
turns toward it when held, spins, reverses and switches bang-bang at random times. Its stall and
completion figures mean nothing; its contacts mean everything.

    python bench/bench_safety.py                 # 100 episodes per case
    python bench/bench_safety.py --episodes 1000 # the issue's count (hours on 2 cores)
    python bench/bench_safety.py --quick         # 10 episodes, 4 robots, no obstacles

The results files go to ``runs/bench_safety/`` (rerunning resumes them).
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "runs" / "bench_safety"
PLANTS = {"Unicycle": ("x0", "y0", "theta0"), "KinematicLag": ("start_x", "start_y", "start_heading")}
#: KinematicLag has its own names (and its heading in degrees): the ports that map them
PORTS = {"Unicycle": [], "KinematicLag": ["[defaults.ports]", 'v_ref = "speed_cmd"', 'omega_ref = "yaw_rate_cmd"',
                                          'x = "pos_x"', 'y = "pos_y"', 'theta = "heading"', 'v = "speed"',
                                          "omega = false"]}


def _scenario(plant: str, n: int, obstacles: bool, radius, folder: Path) -> Path:
    """n robots of ``plant`` in a square arena of side 1.5 m * ceil(sqrt(n)) + 1 m (dense: 4 robots
    in 16 m^2, 8 in 30 m^2), starts and goals drawn per episode, LVCA on (the sweep sets the variant)."""
    side = 1.5 * math.ceil(math.sqrt(n)) + 1.0
    half = side / 2
    x, y, th = PLANTS[plant]
    r = '"auto"' if radius == "auto" else repr(float(radius))
    lines = [f'name = "safety_{plant}_{n}_{"obst" if obstacles else "open"}_{radius}"', "h = 0.01", "t_end = 20.0",
             "start_delay = 0.0", "[filter]", 'braking = "auto"', "tau = 5.0", "k_v = 25.0",
             "[defaults]", f'fmu = "{{fmus}}/2.0/{plant}.fmu"', f"safety_radius = {r}", "footprint_radius = 0.3",
             "v_max = 0.5", *PORTS[plant]]
    ring = half - 0.6  # the scenario's own starts on a ring inside the walls, clear of the pillar
    for i in range(n):
        a = 2 * math.pi * i / n
        lines += ["[[robots]]", f'name = "r{i + 1}"', f"goal = [{-ring * math.cos(a)!r}, {-ring * math.sin(a)!r}]",
                  "[robots.parameters]", f"{x} = {ring * math.cos(a)!r}", f"{y} = {ring * math.sin(a)!r}",
                  f"{th} = 0.0", "[robots.operator]", 'type = "adversarial"']
    if obstacles:
        lines += ["[arena]", f"x = [{-half}, {half}]", f"y = [{-half}, {half}]", "walls = true",
                  "[[obstacles]]", 'name = "pillar"', "center = [0.0, 0.0]", "radius = 0.3"]
    path = folder / f"{plant}_{n}_{'obst' if obstacles else 'open'}_{radius}.toml"
    path.write_text("\n".join(lines) + "\n")
    # a sweep config: starts anywhere in the arena (headings at the goals), kept apart by the sweep
    inner = half - 0.45
    config = folder / (path.stem + "_sweep.toml")
    config.write_text("[randomize]\n" f"start_region = {{ x = [{-inner}, {inner}], y = [{-inner}, {inner}] }}\n"
                      f"goal_region = {{ x = [{-inner}, {inner}], y = [{-inner}, {inner}] }}\n"
                      'operator_type = "adversarial"\n')
    return path


def _sweep(scenario: Path, episodes: int, workers: int) -> Path:
    results = OUT / (scenario.stem + ".jsonl")
    cmd = [sys.executable, "-m", "orchestrator.cli", "sweep", "--scenario", str(scenario),
           "--config", str(scenario.with_name(scenario.stem + "_sweep.toml")), "--episodes", str(episodes),
           "--methods", "lvca,lvca-paper", "--results", str(results), "--quiet", "--workers", str(workers)]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)}\nfailed ({r.returncode}):\n{r.stderr[-3000:]}")
    return results


def _figures(results: Path) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for line in results.read_text().splitlines()[1:]:
        rec = json.loads(line)
        if rec.get("type") != "record" or rec.get("status", "ok") != "ok":
            continue
        m = out.setdefault(rec["method"], {"episodes": 0, "contact_episodes": 0, "events": 0, "obstacle_events": 0,
                                           "sep": [], "clearance": []})
        m["episodes"] += 1
        m["contact_episodes"] += bool(rec.get("collided"))
        m["events"] += int(rec.get("overlap_events") or 0)
        oc = rec.get("obstacle_contacts") or {}
        m["obstacle_events"] += int(oc.get("events", 0) or 0)
        if rec.get("min_separation") is not None:
            m["sep"].append(rec["min_separation"])
        cl = (rec.get("obstacle_clearance") or {}).get("min")
        if cl is not None:
            m["clearance"].append(cl)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="10 episodes, 4 robots, no obstacles, both plants")
    args = parser.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    cases = [(p, n, o, r) for p in PLANTS for n in ((4,) if args.quick else (4, 8))
             for o in ((False,) if args.quick else (False, True)) for r in (0.5, "auto")]
    episodes = 10 if args.quick else args.episodes
    print(f"adversarial episodes, {episodes} per case, methods lvca (safe) and lvca-paper; 20 s each\n")
    print("| plant | robots | obstacles | safety radius | method | episodes | contact episodes | contact events | "
          "obstacle contacts | min sep. worst (m) | 1 % | 10 % | median | obstacle clearance worst (m) |")
    print("|---|---:|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    t0 = time.perf_counter()
    for plant, n, obst, radius in cases:
        scenario = _scenario(plant, n, obst, radius, OUT)
        figures = _figures(_sweep(scenario, episodes, args.workers))
        for method in ("lvca", "lvca-paper"):
            m = figures.get(method)
            if not m:
                continue
            sep = np.array(m["sep"]) if m["sep"] else np.array([np.nan])
            q = np.percentile(sep, [1, 10, 50])
            cl = f"{min(m['clearance']):.3f}" if m["clearance"] else "–"
            print(f"| {plant} | {n} | {'pillar + walls' if obst else 'none'} | {radius} | {method} | {m['episodes']} | "
                  f"{m['contact_episodes']} | {m['events']} | {m['obstacle_events']} | {sep.min():.3f} | {q[0]:.3f} | "
                  f"{q[1]:.3f} | {q[2]:.3f} | {cl} |", flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s in all")


if __name__ == "__main__":
    main()
