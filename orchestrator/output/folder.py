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

import contextlib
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
RUN_FILES = ("summary.json", "signals.csv", "signals.parquet", "scenario.toml", "replay.toml", "commands", "live",
             "signals.repaired.csv")
RESERVE = ".reserve"
RESERVE_BYTES = 1 << 18
#: Bytes of CSV per recorded value, a generous estimate ("%.17g" and a comma).
BYTES_PER_VALUE = 24


class FolderRefused(OutputError):
    """The output folder cannot be used (not empty and not a run folder, or in use)."""


class OutsideRunFolder(FolderRefused):
    """A file of the run would lie outside its folder (a robot's name made a path)."""


def run_file(folder: Path, *parts: str) -> Path:
    """``folder/part/...``, the one way to name a file a run writes.

    Each part must be one plain name (no ``/``, not ``..``), and the path, with its
    symbolic links resolved, must lie inside ``folder``: a scenario's robot names become
    file names (``commands/<robot>.csv``), and no name may write elsewhere.

    Raises
    ------
    OutsideRunFolder
        The path would leave the folder; the message names it and what to do.
    """
    folder = Path(folder)
    parts = tuple(map(str, parts))
    path = folder.joinpath(*parts)
    bad = [p for p in parts if p in ("", ".", "..") or "\0" in p or os.sep in p or (os.altsep or os.sep) in p]
    if bad:
        why = f"{bad[0]!r} is not a plain file name"
    else:
        try:
            if folder.resolve() in path.resolve().parents:
                return path
            why = "it resolves to a place outside the folder (through a symbolic link)"
        except (OSError, RuntimeError, ValueError) as exc:  # a symlink loop, an unreadable parent
            why = f"it cannot be resolved ({exc})"
    raise OutsideRunFolder(0, f"refusing to write {path}: a file of the run would lie outside its folder {folder}, "
                              f"since {why}; give each robot a plain name (letters, digits, '_', '-', '.': its "
                              "commands go to commands/<name>.csv), and keep symbolic links out of the folder")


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
        with contextlib.suppress(OSError):  # a read-only folder refuses the unlink too
            tmp.unlink(missing_ok=True)
        raise OutputError(exc.errno, describe_os_error(exc, path, 0)) from exc


def _strerror(exc: OSError) -> str:
    return os.strerror(exc.errno) if exc.errno else str(exc)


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


def holds_run(path: Path) -> bool:
    """Whether ``path`` holds an earlier run's rows, which ``lvca live`` must never clear.

    A run folder whose summary says it wrote no row (a live run whose server could not
    listen, a run stopped in its lobby) holds none; a summary still ``running`` (a run
    killed, or one going on) or missing beside rows counts as holding rows.
    """
    path = Path(path)
    try:
        names = {p.name for p in path.iterdir()} if path.is_dir() else set()
    except OSError:
        return False  # RunFolder.prepare says why it cannot be used
    if not names & {SUMMARY, "signals.csv", "signals.parquet"}:
        return False
    old = read_summary(path)
    return not (old is not None and old.get("status") != "running" and not old.get("rows_written"))


def _free(path: Path) -> bool:
    """Whether a new run may take ``path``: missing, empty, or a run folder of no row."""
    if not path.exists():
        return True
    try:
        return path.is_dir() and (not any(path.iterdir()) or (_is_run_folder(path) and not holds_run(path)))
    except OSError:
        return False


def free_folder(path: Path) -> Path:
    """``path`` if a new run may take it, else the first free of ``path-2``, ``path-3`` ...
    (``lvca live``'s default folder: a trial never clears an earlier one, docs/live.md)."""
    path = Path(path)
    n = 1
    found = path
    while not _free(found):
        n += 1
        found = path.with_name(f"{path.name}-{n}")
    return found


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
            try:
                for p in path.iterdir():  # an earlier run: none of its files may mix with this one's
                    shutil.rmtree(p) if p.is_dir() and not p.is_symlink() else p.unlink()
            except OSError as exc:
                raise OutputError(exc.errno, f"cannot clear the earlier run in the output folder {path}: "
                                             f"{_strerror(exc)}; make the folder writable, or give another --out "
                                             "(a new or empty folder)") from exc
        probe = run_file(path, RESERVE)
        try:
            with open(probe, "wb") as f:
                f.write(b"\0" * RESERVE_BYTES)
                f.flush()
                os.fsync(f.fileno())
        except OSError as exc:
            with contextlib.suppress(OSError):  # a read-only folder refuses the unlink too
                probe.unlink(missing_ok=True)
            raise OutputError(exc.errno, f"cannot write into the output folder {path}: {_strerror(exc)}; "
                                         "make it writable, or give another --out") from exc
        free = shutil.disk_usage(path).free
        if free < estimate_bytes:
            probe.unlink(missing_ok=True)
            raise OutputError(28, f"the output folder {path} has {free / 1e6:.1f} MB free, and this run needs about "
                                  f"{estimate_bytes / 1e6:.1f} MB; free some space, give another --out, or record fewer "
                                  "rows (--output-interval, --format parquet)")
        folder = cls(path, head)
        folder.write_summary({**folder.head, "status": "running"})
        for name, text in files.items():
            write_atomic(run_file(path, name), text)
        return folder

    def write_summary(self, summary: dict) -> None:
        body = {**summary, "pid": os.getpid(), "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z", time.localtime(self.started))}
        write_atomic(run_file(self.path, SUMMARY), json.dumps(body, indent=2))

    def finish(self, summary: dict, status: str) -> None:
        """The final summary.json; the reserve makes room for it on a full disk."""
        with contextlib.suppress(OSError):  # if it cannot go, the summary's own write says why
            run_file(self.path, RESERVE).unlink(missing_ok=True)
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
