"""Figures of a run folder, in the spirit of the paper's Figs. 9 to 11.

They read only ``signals.csv`` and ``summary.json``, so any run folder, also a
partial one, can be plotted later.
"""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from .output import read_signals  # noqa: E402


def _load(run_dir: Path):
    run_dir = Path(run_dir)
    sig = read_signals(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    names = list(summary["robots"])
    return sig, summary, names


def plot_run(run_dir: Path) -> list[Path]:
    """Write fig9_velocities.png, fig10_force.png and fig11_trajectories.png."""
    run_dir = Path(run_dir)
    sig, summary, names = _load(run_dir)
    t = sig["time"]
    written = []

    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.9 * len(names) + 0.6), squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        ax.plot(t, sig[f"{name}.v_ref"], label="$v^{ref}$ (operator)", color="tab:blue")
        ax.plot(t, sig[f"{name}.v_new"], label="$v^{new}$ (LVCA)", color="tab:red")
        ax.plot(t, sig[f"{name}.v"], label="$v$ (robot)", color="k", lw=0.9, ls="--")
        ax.set_ylabel(f"{name}\n[m/s]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", ncol=3, fontsize=8)
    axes[0, 0].set_title("Fig. 9: operator reference, LVCA reference and robot speed")
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    written.append(_save(fig, run_dir / "fig9_velocities.png"))

    fig, axes = plt.subplots(len(names), 1, sharex=True, figsize=(8, 1.6 * len(names) + 0.6), squeeze=False)
    for ax, name in zip(axes[:, 0], names):
        ax.plot(t, sig[f"{name}.force"], color="tab:purple")
        ax.set_ylabel(f"{name}\n[N]")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title("Fig. 10: force fed back to each operator, $f = -k_v (v^{ref} - v^{new})$")
    axes[-1, 0].set_xlabel("time [s]")
    fig.tight_layout()
    written.append(_save(fig, run_dir / "fig10_force.png"))

    fig, ax = plt.subplots(figsize=(7, 6.5))
    norm = plt.Normalize(t[0], t[-1])
    k_min = _closest_approach_row(summary, t)
    for i, name in enumerate(names):
        x, y = sig[f"{name}.x"], sig[f"{name}.y"]
        seg = np.stack([np.column_stack([x[:-1], y[:-1]]), np.column_stack([x[1:], y[1:]])], axis=1)
        lc = LineCollection(seg, cmap="viridis", norm=norm, lw=2)
        lc.set_array(t[:-1])
        ax.add_collection(lc)
        info = summary["robots"][name]
        color = f"C{i}"
        ax.plot(x[0], y[0], "o", color=color, ms=8, mec="k")
        ax.annotate(name, (x[0], y[0]), textcoords="offset points", xytext=(6, 6), fontsize=9)
        if info.get("goal") is not None:
            # hollow, since each goal is another robot's start
            ax.plot(*info["goal"], "*", mfc="none", mec=color, mew=1.8, ms=18)
        if k_min is not None:
            c = (x[k_min], y[k_min])
            ax.add_patch(plt.Circle(c, info["footprint_radius"], color=color, alpha=0.35))
            ax.add_patch(plt.Circle(c, info["safety_radius"], color=color, fill=False, ls="--"))
    fig.colorbar(lc, ax=ax, label="time [s]")
    title = "Fig. 11: trajectories (o start, * goal)"
    if k_min is not None:
        title += f"\ndiscs at the closest approach, t = {t[k_min]:.2f} s, d = {summary['min_distance']:.2f} m"
    ax.set_title(title, fontsize=10)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.08)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    written.append(_save(fig, run_dir / "fig11_trajectories.png"))
    return written


def _closest_approach_row(summary: dict, t: np.ndarray) -> int | None:
    pairs = [p for p in summary.get("pairs", []) if p["min_distance"] is not None]
    if not pairs:
        return None
    best = min(pairs, key=lambda p: p["min_distance"])
    return int(np.argmin(np.abs(t - best["time"])))


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
