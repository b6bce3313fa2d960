"""``lvca summarize DIR``: summary.json rebuilt from the rows on disk.

A run killed by SIGKILL (or a power cut, or a segfault in process) leaves
``"status": "running"`` in summary.json and every row up to its last write. This
recomputes the figures from those rows and marks the run ``killed`` (its process is
gone) or ``incomplete`` (summary.json was missing or unreadable). A finished run keeps
its status, and its ``live`` section; a killed live run gets one rebuilt from
``live/commands.csv``.

A kill in the middle of a write can leave part of a line at the end of a CSV file
(Linux stops a write part-way for a fatal signal), as long as the block being written:
a row of 400 robots is some 80 kB. The file's last newline is looked for backwards, in
chunks of :data:`CHUNK` bytes, as far as needed, and what follows it is cut off: a row is
whole if it ends in a newline and has the header's number of fields, so no whole row is
lost. A file that is wrong elsewhere (a line of another length, or not numbers, before its
end; no header) is never changed: its whole rows go to a repaired copy beside it
(``signals.repaired.csv``), which the summary is computed from, and the note says so.
"""
from __future__ import annotations

import csv
import io
import os
import socket
import warnings
from pathlib import Path

import numpy as np

from .folder import RunFolder, _alive, read_summary, run_file
from .rows import read_rows
from ..load import load_scenario
from ..summary import SummaryBuilder, finish
from ..units import SIGNALS

#: Bytes read at a time when looking for a file's header or its last newline.
CHUNK = 1 << 20
#: ``live/commands.csv``'s fields (:mod:`orchestrator.live.record`).
LIVE_FIELDS = 9
COMMANDS_HEADER = "time,v_ref,omega_ref"


def rebuild_summary(folder: Path) -> tuple[dict, str]:
    """Rewrite ``folder/summary.json`` from its rows; return it and what was done, in lines.

    Raises
    ------
    ValueError
        The run is still going (its process is alive on this host), or signals.csv's
        header does not match the robots of scenario.toml.
    FileNotFoundError
        The folder has no scenario.toml.
    """
    folder = Path(folder)
    old = read_summary(folder)
    if old and old.get("status") == "running" and old.get("host") == socket.gethostname() and _alive(old.get("pid")):
        raise ValueError(f"the run in {folder} is still going (pid {old['pid']}); wait for it or stop it first")
    copy = folder / "scenario.toml"
    if not copy.exists():
        raise FileNotFoundError(f"{copy} not found; give a folder written by `lvca run`")
    original = Path(old["scenario_file"]) if old and old.get("scenario_file") else copy
    scenario = load_scenario(original, check_fmus=False, text=copy.read_text(encoding="utf-8"))
    names = scenario.robot_names
    notes: list[str] = []
    from ..haptics.layer import extra_columns

    per_robot = [*(s for s, _ in SIGNALS), *extra_columns(scenario)]  # the haptic layer's after SIGNALS
    columns = _signals(folder, ["time", *[f"{r}.{s}" for r in names for s in per_robot]], notes)
    for r in names:
        if (folder / "commands" / f"{r}.csv").exists():
            repair_rows(folder, ("commands", f"{r}.csv"), COMMANDS_HEADER.split(","), notes)
    times = columns["time"]
    builder = SummaryBuilder(scenario)
    if len(times) > 1 and round((times[1] - times[0]) / scenario.h) > 1:
        _commands(folder, builder, names)  # rows that skip steps: the filter's input from the commands
    if len(times):
        rows = np.stack([np.column_stack([columns[f"{r}.{s}"] for s in per_robot]) for r in names], axis=1)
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
    summary.update(rows_written=len(times), completed=bool(status == "completed" and len(times) and
                                                          round(times[-1] / scenario.h) == n),
                   rebuilt_from_rows=f"every {stride} step(s); figures between recorded rows are not seen")
    if old and old.get("error"):
        summary["error"] = old["error"]
    if old and old.get("live") is not None:
        summary["live"] = old["live"]  # the pacing and latencies are not in the rows
    elif (folder / "live" / "commands.csv").exists():
        summary["live"] = _live_section(folder, scenario, summary["rows_computed"], notes)
    head = {k: v for k, v in (old or {}).items() if k in ("output_format", "output_interval", "isolation",
                                                          "scenario_file")}
    out = RunFolder(folder, head)
    out.finish(summary, status)
    last = f"{times[-1]:.6g} s" if len(times) else "no row"
    note = "\n".join([f"{folder}/summary.json rebuilt from {len(times)} row(s) on disk (last at {last}); "
                      f"status {status!r}", *notes])
    return {**head, **summary, "status": status}, note


def _commands(folder: Path, builder: SummaryBuilder, names: list[str]) -> None:
    """Give ``builder`` the operators' commands of every step from ``commands/<robot>.csv``
    (docs/delays.md, "Transparency"), as far as every robot's file goes; nothing when one is
    missing."""
    paths = [run_file(folder, "commands", f"{r}.csv") for r in names]
    if not all(p.exists() for p in paths):
        return
    files = [read_rows(p) for p in paths]
    steps = min(len(f["time"]) for f in files)
    builder.commands(np.column_stack([f["v_ref"][:steps] for f in files]),
                     np.column_stack([f["omega_ref"][:steps] for f in files]))


def _signals(folder: Path, expected: list[str], notes: list[str]) -> dict[str, np.ndarray]:
    """The signals on disk, repaired where need be; no file (or no part yet): no row."""
    empty = {name: np.empty(0) for name in expected}
    parquet = folder / "signals.parquet"
    if parquet.is_dir():
        if not any(parquet.glob("part-*.parquet")):  # parts are renamed into place whole
            notes.append(f"{parquet} holds no part yet: no row")
            return empty
        return read_rows(parquet)
    path = folder / "signals.csv"
    if not path.exists():
        notes.append(f"{path} is missing (the run stopped before it was made): no row")
        return empty
    source = repair_rows(folder, ("signals.csv",), expected, notes)
    columns = read_rows(source)
    if list(columns) != expected:
        raise ValueError(f"{source}: its columns are not those of the robots in {folder}/scenario.toml "
                         f"({len(columns)} columns, {len(expected)} expected); give the folder as `lvca run` wrote it")
    return columns


def repair_rows(folder: Path, parts: tuple[str, ...], expected: list[str], notes: list[str]) -> Path:
    """Make the CSV row file ``folder/parts...`` end on a whole row; return the file to read.

    A torn last line is cut off in place. A file that cannot be parsed otherwise is left as
    it is, and its whole rows (those with the header's number of fields, all numbers) are
    written to ``<stem>.repaired.csv`` beside it, which is returned (with the ``expected``
    columns if it has no header). ``notes`` gets a line for what was done.
    """
    path = run_file(folder, *parts)
    copy = run_file(folder, *parts[:-1], f"{Path(parts[-1]).stem}.repaired.csv")
    with open(path, "rb") as f:
        size = f.seek(0, os.SEEK_END)
        header_end = _header_end(f, size)
        if header_end is None:
            return _repaired_copy(path, copy, ",".join(expected).encode(), [], notes,
                                  "has no whole header line" if size else "is empty")
        end = _after_last_newline(f, size, header_end)
        f.seek(0)
        header = f.read(header_end)
        body = f.read(end - header_end)
    width = header.count(b",") + 1
    bad = _bad_lines(body, width)
    if bad:
        good = [line for line in body.split(b"\n")[:-1] if _whole(line, width)]
        return _repaired_copy(path, copy, header.rstrip(b"\n"), good, notes,
                              f"has {len(bad)} line(s) that are not whole rows of {width} numbers (the first is line "
                              f"{bad[0] + 2})")
    if end < size:
        with open(path, "rb+") as f:
            f.truncate(end)
        notes.append(f"cut a torn last line ({size - end} bytes) off {path}")
    return path


def _header_end(f, size: int) -> int | None:
    """Offset just after the first newline, or None if there is none."""
    f.seek(0)
    at = 0
    while at < size:
        chunk = f.read(CHUNK)
        i = chunk.find(b"\n")
        if i >= 0:
            return at + i + 1
        at += len(chunk)
    return None


def _after_last_newline(f, size: int, start: int) -> int:
    """Offset just after the last newline at or after ``start`` (``start`` if none), read
    backwards in chunks of :data:`CHUNK` bytes."""
    hi = size
    while hi > start:
        lo = max(start, hi - CHUNK)
        f.seek(lo)
        i = f.read(hi - lo).rfind(b"\n")
        if i >= 0:
            return lo + i + 1
        hi = lo
    return start


def _bad_lines(body: bytes, width: int) -> list[int]:
    """Indexes of the lines of ``body`` (whole lines) that are not rows of ``width`` numbers."""
    if not body:
        return []
    data = np.frombuffer(body, dtype=np.uint8)
    ends = np.flatnonzero(data == 10)
    commas = np.searchsorted(np.flatnonzero(data == 44), ends)
    per_line = np.diff(commas, prepend=0)
    bad = np.flatnonzero(per_line != width - 1)
    if len(bad):
        return bad.tolist()
    if _numbers(body.replace(b"\n", b","), len(ends) * width):
        return []
    return [i for i, line in enumerate(body.split(b"\n")[:-1]) if not _whole(line, width)]


def _numbers(text: bytes, count: int) -> bool:
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)  # numpy's word for "stopped early"
        try:
            return np.fromstring(text, dtype=float, sep=",").size == count
        except (ValueError, DeprecationWarning):
            return False


def _whole(line: bytes, width: int) -> bool:
    return line.count(b",") == width - 1 and _numbers(line, width)


def _repaired_copy(path: Path, target: Path, header: bytes, lines: list[bytes], notes: list[str], why: str) -> Path:
    """Write ``header`` and ``lines`` to ``target``, atomically; ``path`` is left as it is."""
    tmp = target.with_name(f".{target.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(header + b"\n")
        for line in lines:
            f.write(line + b"\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, target)
    notes.append(f"{path} {why}: it was left as it is, and its {len(lines)} whole row(s) went to {target}; "
                 "the summary is computed from that copy")
    return target


def _live_section(folder: Path, scenario, steps: int, notes: list[str]) -> dict:
    """summary.json's ``live`` of a killed live run, from ``live/commands.csv``: the robots
    and each one's command counts; what only the process knew (pacing lateness, latencies,
    the address) is null."""
    from ..operators import live_robots

    path = run_file(folder, "live", "commands.csv")
    with open(path, "rb") as f:
        size = f.seek(0, os.SEEK_END)
        end = _after_last_newline(f, size, 0)
        f.seek(0)
        text = f.read(end).decode("utf-8", errors="replace")
    rows = list(csv.reader(io.StringIO(text)))[1:]
    whole = [r for r in rows if len(r) == LIVE_FIELDS]
    if end < size and len(whole) == len(rows):
        with open(path, "rb+") as f:
            f.truncate(end)
        notes.append(f"cut a torn last line ({size - end} bytes) off {path}")
    stations: dict[str, dict] = {}
    for r in whole:
        st = stations.setdefault(r[0], {"commands": 0, "applied": 0, "clamped": 0})
        st["commands"] += 1
        st["applied"] += r[5] != ""
        st["clamped"] += r[8] == "1"
    robots = sorted(set(live_robots(scenario)) | set(stations))
    notes.append(f"the live section was rebuilt from {path} ({len(whole)} command(s)); the pacing and "
                 "latency figures died with the process")
    return {
        "host": None, "port": None, "robots": robots, "started_by": None, "ended_by": "killed", "waited": None,
        "pacing": {"h": scenario.h, "steps": steps, "lateness_ms": None, "deadline_misses": None},
        "stations": {name: {**{"commands": 0, "applied": 0, "clamped": 0}, **stations.get(name, {})}
                     for name in robots},
        "run_wall_time": None,
        "rebuilt_from": "live/commands.csv",
    }
