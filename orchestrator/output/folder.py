"""A run folder that tells the truth about its run.

Life cycle (:class:`RunFolder`):

1. :meth:`RunFolder.prepare` checks that the folder can be written and has room
   for the estimated output, and clears it when it holds an earlier run (a
   folder with other files is refused, so nothing of the user's is deleted).
   It writes ``summary.json`` with ``"status": "running"`` (and this process's
   pid), ``scenario.toml`` and ``replay.toml``, each atomically, and keeps a
   small reserve file so that the final summary can be written even on a full
   disk.
2. The :class:`~orchestrator.output.recorder.Recorder` streams the rows.
3. :meth:`RunFolder.finish` rewrites ``summary.json`` atomically with the final
   ``status``: ``completed``, ``ended`` (its operators ended it before t_end: a live
   run whose people are all done), ``failed``, ``interrupted`` or ``terminated``.

After a SIGKILL the status stays ``running``; :func:`rebuild_summary` (``lvca
summarize DIR``) recomputes the figures from the rows on disk and marks the run
``killed`` (its process is gone) or ``incomplete`` (no usable summary at all).
"""
from __future__ import annotations

import json
import os
import shutil
import socket
import time
from pathlib import Path

from ..errors import OutputError, Terminated
from ..master import Interrupted
from .rows import describe_os_error

SUMMARY = "summary.json"
#: Files and folders a run writes; a folder holding only these (and figures) is an earlier run.
RUN_FILES = ("summary.json", "signals.csv", "signals.parquet", "scenario.toml", "replay.toml", "commands", "live")
RESERVE = ".reserve"
RESERVE_BYTES = 1 << 18
#: Bytes of CSV per recorded value, a generous estimate ("%.17g" and a comma).
BYTES_PER_VALUE = 24


class FolderRefused(OutputError):
    """The output folder cannot be used (not empty and not a run folder, or in use)."""


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(exc.errno, describe_os_error(exc, path, 0)) from exc


def read_summary(folder: Path) -> dict | None:
    """summary.json of a folder, or None when it is missing or unreadable."""
    try:
        return json.loads((Path(folder) / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def _alive(pid) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _is_run_folder(folder: Path) -> bool:
    names = {p.name for p in folder.iterdir()}
    return SUMMARY in names and all(n in RUN_FILES or n.endswith((".png", ".gif", ".md")) or n.startswith(".")
                                    for n in names)


class RunFolder:
    """The folder of one run (see the module docstring)."""

    def __init__(self, path: Path, head: dict):
        self.path = Path(path)
        self.head = dict(head)
        self.started = time.time()

    @classmethod
    def prepare(cls, path: Path, head: dict, files: dict[str, str], estimate_bytes: int) -> "RunFolder":
        """Check, clear and initialise ``path``; ``files`` are written atomically.

        Raises
        ------
        FolderRefused
            The folder holds files of something other than a run, or a run
            that is still going.
        OutputError
            It cannot be created or written, or has less free space than
            ``estimate_bytes``.
        """
        path = Path(path)
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(exc.errno, f"cannot create the output folder {path}: {os.strerror(exc.errno)}; "
                                         "give another --out") from exc
        if any(path.iterdir()):
            if not _is_run_folder(path):
                raise FolderRefused(0, f"the output folder {path} is not empty and holds files that no run wrote; "
                                       "give an empty or new --out (nothing was deleted)")
            old = read_summary(path) or {}
            if old.get("status") == "running" and old.get("host") == socket.gethostname() and _alive(old.get("pid")):
                raise FolderRefused(0, f"another run (pid {old['pid']}) is writing into {path}; "
                                       "wait for it, stop it, or give another --out")
            for p in path.iterdir():  # an earlier run: none of its files may mix with this one's
                shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
        try:
            probe = path / RESERVE
            with open(probe, "wb") as f:
                f.write(b"\0" * RESERVE_BYTES)
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:
            (path / RESERVE).unlink(missing_ok=True)
            raise OutputError(exc.errno, f"cannot write into the output folder {path}: {os.strerror(exc.errno)}; "
                                         "give another --out") from exc
        free = shutil.disk_usage(path).free
        if free < estimate_bytes:
            (path / RESERVE).unlink(missing_ok=True)
            raise OutputError(28, f"the output folder {path} has {free / 1e6:.1f} MB free, and this run needs about "
                                  f"{estimate_bytes / 1e6:.1f} MB; free some space, give another --out, or record fewer "
                                  "rows (--output-interval, --format parquet)")
        folder = cls(path, head)
        folder.write_summary({**folder.head, "status": "running"})
        for name, text in files.items():
            write_atomic(path / name, text)
        return folder

    def write_summary(self, summary: dict) -> None:
        body = {**summary, "pid": os.getpid(), "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(self.started))}
        write_atomic(self.path / SUMMARY, json.dumps(body, indent=2))

    def finish(self, summary: dict, status: str) -> None:
        """The final summary.json; the reserve makes room for it on a full disk."""
        (self.path / RESERVE).unlink(missing_ok=True)
        self.write_summary({**self.head, **summary, "status": status})


def status_of(error: BaseException | None, ended: str | None = None) -> str:
    """The final status for a run stopped by ``error`` (None: completed, or ended early by
    its units for the reason ``ended``)."""
    if error is None:
        return "completed" if ended is None else "ended"
    if isinstance(error, Interrupted):
        return "interrupted"
    if isinstance(error, Terminated):
        return "terminated"
    return "failed"
