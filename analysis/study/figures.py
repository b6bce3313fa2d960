"""The report's box plots: one figure per metric, a box per condition (matplotlib Figure, no pyplot state)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

__all__ = ["box_plot"]


def box_plot(path: Path, metric: str, levels: list[str], table: np.ndarray, title: str, xlabel: str,
             censored_at: float | None = None) -> Path:
    """Write ``path`` (PNG): a box per column of ``table`` (participants x levels, NaN: no value),
    each participant's values as points joined by a thin line (the design is within-subject).

    The box is matplotlib's: the quartiles, the median, whiskers to the farthest value within
    1.5 IQR of the box. The points are spread sideways by a fixed offset per participant (no
    random jitter: the figure is the same every time). ``censored_at`` (the metric's unit): a
    dashed line where censored values sit (the completion times' t_end).
    """
    t = np.asarray(table, dtype=float)
    n, k = t.shape
    fig = Figure(figsize=(max(4.0, 1.4 * k + 2.0), 3.6), layout="constrained")
    ax = fig.add_subplot()
    cols = [t[~np.isnan(t[:, j]), j] for j in range(k)]
    ax.boxplot([c if c.size else [np.nan] for c in cols], positions=range(1, k + 1), widths=0.5,
               showfliers=False, medianprops={"color": "C1"})
    offsets = np.linspace(-0.15, 0.15, n) if n > 1 else np.zeros(n)
    x = np.arange(1, k + 1)[None, :] + offsets[:, None]
    for i in range(n):
        ax.plot(x[i], t[i], color="0.6", lw=0.6, zorder=1)
    ax.scatter(x.ravel(), t.ravel(), s=12, color="C0", zorder=2)
    if censored_at is not None:
        ax.axhline(censored_at, color="0.3", ls="--", lw=0.8, zorder=0, label=f"censored at t_end = {censored_at:g}")
        ax.legend(fontsize=8, loc="best")
    ax.set_xticks(range(1, k + 1), [f"{lv}\n(n = {c.size})" for lv, c in zip(levels, cols)])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(metric)
    ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    path = Path(path)
    fig.savefig(path, dpi=90)
    return path
