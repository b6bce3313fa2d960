"""The results file of a sweep (JSON Lines): a header with the config, then one record per task.

Each record is flushed and fsync'd when it arrives, so an interrupted sweep loses nothing;
rerunning the same command runs only the (episode, method) pairs not in the file yet.
``episodes`` and ``methods`` may grow between runs; any other difference of the config
(with a scenario: its SHA-256) is refused (:class:`ResultsMismatch`). A complete line
that is not JSON, or a record without its keys, is moved to ``<results>.rejected`` with a
warning and its task runs again; a new results file gets its header with its first
record, so a sweep that fails before that leaves no file.
"""
from __future__ import annotations

import contextlib
import datetime
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from ..errors import LVCAError
from .config import EXTENSIBLE_KEYS, INFO_KEYS, SweepConfig, is_int

#: Results file written when ``--results`` is not given (relative to the working directory).
DEFAULT_RESULTS = Path("runs") / "sweep" / "results.jsonl"
#: Format tag of the header line; bumped when the record layout changes.
RESULTS_FORMAT = "lvca-sweep/1"


class ResultsMismatch(LVCAError, ValueError):
    """A results file was written by a sweep with a different config, or is not a results file."""


class ResultsLocked(LVCAError, RuntimeError):
    """Another sweep is appending to the same results file."""


def header(config: SweepConfig) -> dict:
    """The first line of a results file."""
    from importlib import metadata

    try:
        version = metadata.version("lvca-cosim")
    except metadata.PackageNotFoundError:
        version = None
    return {"type": "header", "format": RESULTS_FORMAT, "config": config.to_dict(),
            "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "version": version}


def read_results(path: str | Path) -> tuple[dict | None, list[dict]]:
    """The header and valid records of a results file (``(None, [])`` if it is missing or empty).

    A last line without its newline (a sweep killed while writing) is ignored, and
    so are rejected lines (see :func:`record_problem`); :class:`ResultsFile` moves
    those aside.

    Raises
    ------
    ResultsMismatch
        The file is not a results file: its first line is not our header.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None, []
    head, records, _ = _parse(path, text)
    return head, records


#: Keys every record has (see :func:`run_task`); a line without them is rejected.
RECORD_KEYS = ("episode", "method", "collided", "overlap_events", "max_depth", "min_separation",
               "transparency", "force", "completion_times", "error")


def record_problem(row) -> str | None:
    """Why a parsed line after the header is not a usable record, or None."""
    if not isinstance(row, dict) or row.get("type") != "record":
        return "not a record (no \"type\": \"record\")"
    missing = [k for k in RECORD_KEYS if k not in row]
    if missing:
        return f"a record without the key(s) {missing}"
    if not is_int(row["episode"]) or row["episode"] < 0 or not isinstance(row["method"], str):
        return f"episode {row['episode']!r} / method {row['method']!r} are not an integer >= 0 and a name"
    if (not isinstance(row["transparency"], dict) or not isinstance(row["force"], dict)
            or not isinstance(row["completion_times"], list)):
        return "transparency, force or completion_times has the wrong type"
    missing = [f"transparency.{k}" for k in ("omega_rms", "omega_max", "v_rms") if k not in row["transparency"]]
    missing += ["force.mean_abs"] if "mean_abs" not in row["force"] else []
    return f"a record without the key(s) {missing}" if missing else None


def _parse(path: Path, text: str) -> tuple[dict | None, list[dict], list[tuple[int, str, str]]]:
    """The header, the valid records and the rejected lines ``(line number, text, why)``."""
    lines = text.split("\n")
    lines.pop()  # the text after the last newline: "" or a torn write
    if not lines:
        return None, [], []
    try:
        head = json.loads(lines[0])
    except json.JSONDecodeError as exc:
        raise ResultsMismatch(f"{path}:1: not a JSON line ({exc}); this is not a results file "
                              "of lvca sweep, or it was edited; give another --results file") from None
    if not isinstance(head, dict) or head.get("type") != "header" or head.get("format") != RESULTS_FORMAT:
        raise ResultsMismatch(f"{path}: the first line is not a {RESULTS_FORMAT} header; "
                              "give another --results file")
    records, rejected = [], []
    for n, line in enumerate(lines[1:], 2):
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            rejected.append((n, line, f"not a JSON line ({exc})"))
            continue
        problem = record_problem(row)
        if problem:
            rejected.append((n, line, problem))
        else:
            records.append(row)
    return head, records, rejected


def config_differences(old: dict, new: dict) -> list[str]:
    """``"key: file has A, this sweep has B"`` for each key that defines the episodes and differs
    (where a scenario lies is not compared, its SHA-256 is)."""
    keys = sorted((set(old) | set(new)) - set(EXTENSIBLE_KEYS) - set(INFO_KEYS))
    return [f"{k}: file has {json.dumps(old.get(k))}, this sweep has {json.dumps(new.get(k))}"
            for k in keys if old.get(k) != new.get(k)]


class ResultsFile:
    """The append-only results file of one sweep, locked while it is open.

    Opening it checks the header against ``config`` (writing the header to a
    new or empty file) and drops a torn last line; :meth:`append` writes one
    record, flushed and fsync'd.
    """

    def __init__(self, path: str | Path, config: SweepConfig):
        self.path = Path(path)
        self.config = config
        # what this sweep creates, it removes again if it writes no record
        self._new_dir = not self.path.parent.exists()
        self._new_file = not self.path.exists()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "a+", encoding="utf-8")
        try:
            self._lock()
            self._f.seek(0)
            text = self._f.read()
            if text and not text.endswith("\n"):
                # a sweep killed mid-write left half a line; drop it so appends stay valid
                keep = len(text[: text.rfind("\n") + 1].encode("utf-8"))
                print(f"lvca sweep: {self.path}: dropping a torn last line ({len(text.encode()) - keep} bytes)",
                      file=sys.stderr)
                self._f.truncate(keep)
                text = text[: text.rfind("\n") + 1]
            self.header, self.records, rejected = _parse(self.path, text)
            if rejected:
                self._move_aside(text, rejected)
            # the header of a new file is written with its first record, so that a sweep
            # that fails before any record leaves no header-only file behind
            self._header_written = self.header is not None
            if self.header is None:
                self.header = header(config)
            else:
                diff = config_differences(self.header.get("config", {}), config.to_dict())
                if diff:
                    raise ResultsMismatch(
                        f"{self.path} holds a sweep with a different config:\n  " + "\n  ".join(diff)
                        + "\nrerun with the file's settings to resume it, or give another --results file")
        except BaseException:
            self._f.close()
            raise

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock, as before
            return
        try:
            fcntl.flock(self._f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ResultsLocked(f"{self.path}: another lvca sweep is writing this file; "
                                "wait for it or give another --results file") from None

    def done(self) -> set[tuple[int, str]]:
        """The (episode, method) pairs already in the file."""
        return {(r["episode"], r["method"]) for r in self.records}

    def _move_aside(self, text: str, rejected: list[tuple[int, str, str]]) -> None:
        """Append the rejected lines to ``<results>.rejected``, then drop them from the file."""
        aside = self.path.with_name(self.path.name + ".rejected")
        with open(aside, "a", encoding="utf-8") as f:
            f.writelines(line + "\n" for _, line, _ in rejected)
            f.flush()
            os.fsync(f.fileno())  # saved before the results file loses them
        for n, _, why in rejected:
            print(f"lvca sweep: warning: {self.path}:{n}: {why}; moved to {aside}", file=sys.stderr)
        drop = {n for n, _, _ in rejected}
        keep = [line + "\n" for n, line in enumerate(text.split("\n")[:-1], 1) if n not in drop]
        self._f.seek(0)
        self._f.truncate()
        self._f.writelines(keep)
        self._f.flush()
        os.fsync(self._f.fileno())

    def append(self, record: dict) -> None:
        if not self._header_written:
            self._write(self.header)
            self._header_written = True
        self._write(record)
        self.records.append(record)

    def _write(self, row: dict) -> None:
        self._f.seek(0, os.SEEK_END)
        self._f.write(json.dumps(row, separators=(",", ":"), allow_nan=False) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())  # an interrupted sweep keeps every record it reported

    def close(self) -> None:
        if self._new_file and not self._header_written:
            with contextlib.suppress(OSError):
                self.path.unlink()  # still locked by us: nobody else has written to it
            if self._new_dir:
                with contextlib.suppress(OSError):
                    self.path.parent.rmdir()
        self._f.close()

    def __enter__(self) -> "ResultsFile":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def finite(value):
    """JSON-safe copy: non-finite floats become None, numpy scalars Python ones."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value
