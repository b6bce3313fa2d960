"""Safety against network delay, per filter site: the table of docs/delays.md.

Runs the random arena episodes of ``lvca sweep`` (its defaults: 4 robots, an 8 m arena, human
operators, LVCA, 40 s) with the same constant delay on every robot's command and feedback
channels, at filter site "robot" and "operator", and prints, per site and delay, the share of
episodes with a footprint overlap, the smallest and the median minimum footprint separation,
the share of robots that arrived, and the haptic force: the median over robots of its
standard deviation (N), and the oscillation: the median frequency (Hz) of the robots whose
force oscillates (a spectral peak in 0.3–5 Hz that stands 8 times above the band's median),
with how many robots do, "–" when none does. Each run is bit-reproducible (the episodes come from
``--seed``; the channels' streams from each robot's ``delays.seed``, 0).

    nice python bench/delay_sweep.py --episodes 50          # ~5 min on one core
    nice python bench/delay_sweep.py --episodes 5 --delays 0,0.2 --jitter 0.02 --loss 0.05
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

from models import build
from orchestrator.run import simulate
from orchestrator import load_scenario
from orchestrator.summary import summarize
from orchestrator.sweep.config import SweepConfig
from orchestrator.sweep.episodes import make_episode
from orchestrator.sweep.tasks import metrics, scenario_toml


def episode_metrics(config: SweepConfig, index: int, site: str, delays: dict, fmu: Path) -> dict:
    """The sweep's metrics of one arena episode run with LVCA at ``site`` and ``delays`` on every robot."""
    raw = tomllib.loads(scenario_toml(config, make_episode(config, index), "lvca", fmu))
    raw["filter"]["site"] = site
    raw["defaults"] = {"delays": delays}
    scenario = load_scenario(raw, base_dir=fmu.parent)
    result = simulate(scenario)
    if result.error is not None:
        raise RuntimeError(f"episode {index}, site {site}: {result.error}")
    return {**metrics(summarize(result, scenario)), "force_swing": force_swing(result.signal("force"), scenario.h)}


#: Hz: the band in which delay makes the force loop oscillate (the slower encounters, and the
#: filter's one-step cuts, lie outside it)
BAND = (0.3, 5.0)
#: a force oscillates when its largest peak in BAND stands this many times above the band's median
PROMINENT = 8.0


def force_swing(force: np.ndarray, h: float) -> list[tuple[float, float]]:
    """(std (N), frequency (Hz) of the largest spectral peak in BAND when it is prominent,
    else NaN) of each robot's force, ``force`` of shape (rows, robots) sampled every ``h`` s."""
    out = []
    for f in np.asarray(force, dtype=float).T:
        spectrum = np.abs(np.fft.rfft(f - f.mean()))
        freqs = np.fft.rfftfreq(len(f), h)
        band = (freqs > BAND[0]) & (freqs < BAND[1])
        peak = math.nan
        if band.any():
            i = int(np.argmax(spectrum[band]))
            if spectrum[band][i] > PROMINENT * np.median(spectrum[band]):
                peak = float(freqs[band][i])
        out.append((float(f.std()), peak))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0, help="master seed of the episodes (as lvca sweep)")
    parser.add_argument("--delays", default="0,0.05,0.1,0.2,0.5", help="s, comma-separated, each way")
    parser.add_argument("--jitter", type=float, default=0.0, help="s, on every channel")
    parser.add_argument("--loss", type=float, default=0.0, help="packet-loss probability, every channel")
    parser.add_argument("--sites", default="robot,operator")
    args = parser.parse_args(argv)
    config = SweepConfig(episodes=args.episodes, methods=("lvca",), seed=args.seed)
    fmu = build.fmu_path("Unicycle", 2)
    print(f"# {args.episodes} arena episodes (seed {args.seed}) of {config.robots} robots, LVCA, "
          f"tau = {config.tau} s, v_max = {config.v_max} m/s; the delay on each way, jitter {args.jitter} s, "
          f"loss {args.loss}", file=sys.stderr)
    print("| site | delay each way [ms] | episodes with overlap | min separation [m] | "
          "median min separation [m] | arrived | force std [N] | oscillation [Hz] |")
    print("|---|---|---|---|---|---|---|---|")
    for site in args.sites.split(","):
        for delay in (float(d) for d in args.delays.split(",")):
            channel = {"delay": delay, "jitter": args.jitter, "loss": args.loss}
            wall = time.perf_counter()
            rows = [episode_metrics(config, i, site, {"command": channel, "feedback": channel}, fmu)
                    for i in range(args.episodes)]
            seps = [r["min_separation"] for r in rows]
            collided = sum(bool(r["collided"]) for r in rows)
            arrived = statistics.fmean(r["completion_rate"] for r in rows)
            swings = [s for r in rows for s in r["force_swing"]]
            std = statistics.median(s for s, _ in swings)
            peaks = [f for _, f in swings if not math.isnan(f)]
            hz = f"{statistics.median(peaks):.2g} ({len(peaks)}/{len(swings)} robots)" if peaks else "–"
            print(f"| {site} | {delay * 1000:g} | {collided}/{len(rows)} | {min(seps):.3f} | "
                  f"{statistics.median(seps):.3f} | {arrived:.0%} | {std:.2f} | {hz} |", flush=True)
            print(f"#   {site} {delay} s: {time.perf_counter() - wall:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
