"""Figures of a run folder, in the spirit of the paper's Figs. 9 to 11, and its animation.

They read only ``signals.csv`` (or ``signals.parquet/``) and ``summary.json``,
so any run folder, also a partial one, can be plotted later. Each robot has
the same colour in every figure (:mod:`.colors`), for any number of robots.

- ``fig9_velocities.png``, ``fig10_force.png``: one panel per robot, paged
  beyond four robots (``..._p2.png``, ...; :mod:`.timeseries`);
- ``fig11_trajectories.png`` (:mod:`.trajectories`);
- ``fig_min_separation.png``: the closest pair's separation over time, with
  the contact line (:mod:`.separation`);
- ``animation.gif`` on request (:func:`animate_run`).
"""
from __future__ import annotations

import importlib
from pathlib import Path

__all__ = ["plot_run", "animate_run", "robot_colors", "color_map", "min_separation"]

#: the names of the package, by module: imported on first use, so that ``orchestrator.plots.colors``
#: (a live station's colours) comes without matplotlib.pyplot
_LAZY = {"Run": "_base", "animate_run": "animation", "color_map": "colors", "robot_colors": "colors",
         "min_separation": "separation", "plot_min_separation": "separation", "plot_force": "timeseries",
         "plot_velocities": "timeseries", "plot_trajectories": "trajectories"}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


def plot_run(run_dir: Path) -> list[Path]:
    """Write every figure of the run folder; return their paths."""
    from ._base import Run
    from .separation import plot_min_separation
    from .timeseries import plot_force, plot_velocities
    from .trajectories import plot_trajectories

    run = Run(run_dir)
    written = [*plot_velocities(run), *plot_force(run), plot_trajectories(run)]
    sep = plot_min_separation(run)
    if sep is not None:
        written.append(sep)
    return written
