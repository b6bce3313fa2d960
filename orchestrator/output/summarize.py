"""``lvca summarize DIR``: summary.json rebuilt from the rows on disk.

A run killed by SIGKILL (or a power cut) leaves ``"status": "running"`` in
summary.json and every row up to its last write. This recomputes the figures
from those rows and marks the run ``killed`` (its process is gone) or
``incomplete`` (summary.json was missing or unreadable). A finished run keeps
its status. A kill in the middle of a write can leave part of a line at the
end of a CSV file (Linux stops a write part-way for a fatal signal); the
readers skip it, and this cuts it off, so every file ends on a whole row.
"""
from __future__ import annotations

import socket
from pathlib import Path

import numpy as np

from . import read_signals
from .folder import RunFolder, _alive, read_summary
from ..scenario import load_scenario
from ..summary import SummaryBuilder, finish
from ..units import SIGNALS


def rebuild_summary(folder: Path) -> tuple[dict, str]:
    """Rewrite ``folder/summary.json`` from its rows; return it and a one-line note.

    Raises
    ------
    ValueError
        The run is still going (its process is alive on this host).
    FileNotFoundError
        The folder has no scenario.toml or no signals.
    """
    folder = Path(folder)
    old = read_summary(folder)
    if old and old.get("status") == "running" and old.get("host") == socket.gethostname() and _alive(old.get("pid")):
        raise ValueError(f"the run in {folder} is still going (pid {old['pid']}); wait for it or stop it first")
    torn = [p.relative_to(folder) for p in [folder / "signals.csv", *sorted((folder / "commands").glob("*.csv"))]
            if p.exists() and _cut_torn_line(p)]
    copy = folder / "scenario.toml"
    if not copy.exists():
        raise FileNotFoundError(f"{copy} not found; give a folder written by `lvca run`")
    original = Path(old["scenario_file"]) if old and old.get("scenario_file") else copy
    scenario = load_scenario(original, check_fmus=False, text=copy.read_text(encoding="utf-8"))
    columns = read_signals(folder)
    times = columns["time"]
    names = scenario.robot_names
    rows = np.stack([np.column_stack([columns[f"{r}.{s}"] for s, _ in SIGNALS]) for r in names], axis=1)
    builder = SummaryBuilder(scenario)
    builder.update(times, rows)
    n = scenario.n_steps
    if old is None:
        status = "incomplete"
    elif old.get("status") == "running":
        status = "killed"
    else:
        status = old["status"]
    summary = finish(builder, n, None, None)
    stride = round((times[1] - times[0]) / scenario.h) if len(times) > 1 else 1
    summary.update(rows_written=len(times), completed=status == "completed" and len(times) and
                   round(times[-1] / scenario.h) == n,
                   rebuilt_from_rows=f"every {stride} step(s); figures between recorded rows are not seen")
    if old and old.get("error"):
        summary["error"] = old["error"]
    head = {k: v for k, v in (old or {}).items() if k in ("output_format", "output_interval", "isolation",
                                                          "scenario_file")}
    out = RunFolder(folder, head)
    out.finish(summary, status)
    last = f"{times[-1]:.6g} s" if len(times) else "no row"
    cut = f"; cut a torn last line off {', '.join(map(str, torn))}" if torn else ""
    return {**head, **summary, "status": status}, (
        f"{folder}/summary.json rebuilt from {len(times)} row(s) on disk (last at {last}); status {status!r}{cut}")


def _cut_torn_line(path: Path) -> bool:
    """Truncate ``path`` after its last newline; True if there was anything after it."""
    with open(path, "rb+") as f:
        size = f.seek(0, 2)
        back = min(size, 1 << 16)
        f.seek(size - back)
        tail = f.read(back)
        keep = size - back + tail.rfind(b"\n") + 1 if b"\n" in tail else 0
        if keep == size:
            return False
        f.truncate(keep)
        return True
