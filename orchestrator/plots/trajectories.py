"""Fig. 11: each robot's path in its own colour (:mod:`.colors`, as in Figs. 9 and 10), light at
the start and full at the end, with a dot every few seconds; its start, goal and discs at the
closest approach; a legend beside the axes; the static obstacles grey (docs/figures.md).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.collections import LineCollection
from matplotlib.colors import LinearSegmentedColormap
from matplotlib.lines import Line2D

from ._base import Run, plt, save
from .obstacles import draw_obstacles

#: the share of the robot's colour at the start of its path (the rest is white); 1 at the end
START_SHADE = 0.25
#: at most this many time dots along a path (the spacing is the next 1-2-5 step)
MAX_TIME_DOTS = 12
#: legend entries per column
LEGEND_ROWS = 20


def shade(rgb, t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """(len(t), 3) RGB: the colour ``rgb`` mixed with white, START_SHADE of it at time ``t0`` (s)
    rising linearly to all of it at ``t1`` (s)."""
    a = START_SHADE + (1.0 - START_SHADE) * (np.asarray(t, float) - t0) / ((t1 - t0) or 1.0)
    a = np.clip(a, START_SHADE, 1.0)[:, None]
    return (1.0 - a) + a * np.asarray(rgb, float)[None, :]


def dot_interval(duration: float) -> float:
    """s between time dots: the smallest of 1, 2, 5 x 10^k giving at most MAX_TIME_DOTS dots
    over ``duration`` (s)."""
    if not duration > 0:
        return 1.0
    k = math.floor(math.log10(duration / MAX_TIME_DOTS))
    for base in (1, 2, 5, 10):
        step = base * 10.0 ** k
        if duration / step <= MAX_TIME_DOTS:
            return step
    return 10.0 ** (k + 1)


def plot_trajectories(run: Run) -> Path:
    """Write ``fig11_trajectories.png``."""
    sig, summary, t = run.sig, run.summary, run.t
    n = len(run.names)
    cols = max(1, math.ceil(n / LEGEND_ROWS))
    fig, ax = plt.subplots(figsize=(5.9 + 1.3 * cols, 6.5))
    k_min = _closest_approach_row(summary, t)
    draw_obstacles(ax, run.world, zorder=0.5)
    every = dot_interval(float(t[-1] - t[0]))
    # rows nearest to each whole multiple of `every` after the start
    marks = np.searchsorted(t, np.arange(t[0] + every, t[-1] + 1e-9 * every, every) - 1e-9 * every)
    marks = marks[marks < len(t)]
    handles, labels = [], []
    for name in run.names:
        x, y = sig[f"{name}.x"], sig[f"{name}.y"]
        color = run.colors[name]
        tag = f"robot:{name}"
        seg = np.stack([np.column_stack([x[:-1], y[:-1]]), np.column_stack([x[1:], y[1:]])], axis=1)
        ax.add_collection(LineCollection(seg, colors=shade(color, t[1:], t[0], t[-1]), lw=2,
                                         gid=f"path:{name}"))
        ax.plot(x[marks], y[marks], "o", color=color, ms=3, mew=0, gid=tag)
        info = summary["robots"][name]
        ax.plot(x[0], y[0], "o", color=color, ms=8, mec="k", gid=tag)
        if info.get("goal") is not None:
            # hollow, since each goal is another robot's start
            ax.plot(*info["goal"], "*", mfc="none", mec=color, mew=1.8, ms=18, gid=tag)
        if k_min is not None:
            c = (x[k_min], y[k_min])
            ax.add_patch(plt.Circle(c, info["footprint_radius"], color=color, alpha=0.35, gid=tag))
            ax.add_patch(plt.Circle(c, info["safety_radius"], color=color, fill=False, ls="--", gid=tag))
        handles.append(Line2D([], [], color=color, lw=2.5, label=name, gid=tag))
        labels.append(ax.annotate(name, (x[0], y[0]), textcoords="offset points", xytext=(6, 6), fontsize=8,
                                  gid=f"label:{name}"))
    title = (f"Fig. 11: trajectories, light to full colour over time, a dot every {every:g} s "
             f"(o start, * goal{', obstacles grey' if len(run.world) else ''})")
    if k_min is not None:
        title += f"\ndiscs at the closest approach, t = {t[k_min]:.2f} s, d = {summary['min_distance']:.2f} m"
    ax.set_title(title, fontsize=9)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.08)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    # the time scale of the lightness, on grey: white-ish at the start to black at the end
    ramp = LinearSegmentedColormap.from_list("time", shade((0.0, 0.0, 0.0), np.array([0.0, 1.0]), 0.0, 1.0))
    fig.colorbar(ScalarMappable(plt.Normalize(t[0], t[-1]), ramp), ax=ax, location="bottom", shrink=0.6,
                 pad=0.09, aspect=40, label="time [s] (lightness of each path)")
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, ncol=cols,
              fontsize=8 if n > 10 else 9, title="robot", frameon=False)
    fig.tight_layout()
    _drop_piled_labels(fig, labels)
    return save(fig, run.dir / "fig11_trajectories.png")


def _drop_piled_labels(fig, labels) -> None:
    """Remove each start label that overlaps one kept before it (the legend names every robot)."""
    fig.canvas.draw()  # the equal aspect is applied at drawing time: until then the boxes are elsewhere
    renderer = fig.canvas.get_renderer()
    kept = []
    for label in labels:
        box = label.get_window_extent(renderer)
        if any(box.overlaps(other) for other in kept):
            label.remove()
        else:
            kept.append(box)


def _closest_approach_row(summary: dict, t: np.ndarray) -> int | None:
    pairs = [p for p in summary.get("pairs", []) if p["min_distance"] is not None]
    if not pairs:
        return None
    best = min(pairs, key=lambda p: p["min_distance"])
    return int(np.argmin(np.abs(t - best["time"])))
