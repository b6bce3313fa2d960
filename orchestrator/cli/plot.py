"""``lvca plot``: a run folder's figures, and on request its animation."""
from __future__ import annotations

import math
import sys
from pathlib import Path

from .commands import HELP


def add_parser(sub) -> None:
    plot = sub.add_parser("plot", help=HELP["plot"])
    plot.add_argument("dir", nargs="?", default="runs/paper_four_robots", help="run folder")
    plot.add_argument("--animate", action="store_true",
                      help="also write DIR/animation.gif: footprints, safety circles, headings, trails, goals")
    plot.add_argument("--fps", type=float, default=10.0, help="frames per second of the GIF (default 10)")
    plot.add_argument("--duration", type=float, default=10.0, metavar="S",
                      help="longest GIF in s (default 10): a longer run is sped up to fit")
    plot.set_defaults(func=cmd_plot)


def cmd_plot(args) -> int:
    run_dir = Path(args.dir)
    if not any((run_dir / name).exists() for name in ("signals.csv", "signals.parquet")):
        print(f"lvca plot: {run_dir}/signals.csv (or signals.parquet) not found; give a folder written by "
              "`lvca run`", file=sys.stderr)
        return 2
    if not (run_dir / "summary.json").exists():
        print(f"lvca plot: {run_dir}/summary.json not found; rebuild it with `lvca summarize {run_dir}`",
              file=sys.stderr)
        return 2
    for option, value in (("--fps", args.fps), ("--duration", args.duration)):
        if not (value > 0 and math.isfinite(value)):
            print(f"lvca plot: {option} {value:g} must be a positive number", file=sys.stderr)
            return 2
    from ..plots import animate_run, plot_run

    for path in plot_run(run_dir):
        print(f"wrote {path}")
    if args.animate:
        gif = animate_run(run_dir, fps=args.fps, max_duration=args.duration)
        w, h = gif["size"]
        print(f"wrote {gif['path']} ({gif['frames']} frames at {args.fps:g} fps, {w}x{h} px, "
              f"{gif['speed']:.3g}x real time)")
    return 0
