"""The study's manifest, ``DIR/study.json``: the protocol, the design and each trial's status.

Written atomically after every change of a trial's status, so that a crash, a kill or a
Ctrl-C leaves it saying which trials are done and which one was under way; the next ``lvca
study`` into the same folder reads it and resumes (docs/study.md, "Resuming"). A folder whose
manifest holds another protocol (or another scenario text, or a pilot where this is a live
study, or the reverse) is refused: its trials would mix two studies.
"""
from __future__ import annotations

import hashlib
import json
import os
import socket
import time
from pathlib import Path

from ..errors import LVCAError
from ..output.folder import write_atomic
from ..sweep.config import jsonable
from . import design

FORMAT = "lvca-study/1"
MANIFEST = "study.json"


class StudyRefused(LVCAError):
    """The output folder cannot take this study; the message says why and what to do."""


def sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def new(protocol, pilot: bool, parameters: dict | None) -> dict:
    """A fresh manifest of ``protocol`` (every trial pending); ``parameters``: a pilot's participants'."""
    plan = design.build(protocol)
    out = {
        "format": FORMAT,
        "protocol": str(protocol.path), "protocol_text": protocol.text,
        "scenario": str(protocol.scenario_path), "scenario_sha256": sha256(protocol.scenario_text),
        "pilot": pilot, "seed": protocol.seed, "seats": list(protocol.seats),
        "participants": list(protocol.participants),
        "order": protocol.order, "design": plan["design"], "repetitions": protocol.repetitions,
        "conditions": [{"name": c.name, "set": jsonable(c.set)} for c in protocol.conditions],  # inf as "inf"
        "questionnaire": protocol.questionnaire,
        "groups": plan["groups"], "trials": plan["trials"], "practice": plan["practice"],
        "status": "pending", "interrupted": None, "created": _now(), "updated": _now(),
    }
    if pilot:
        out["pilot_operators"] = parameters
    return out


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def save(out: Path, manifest: dict) -> None:
    """Write the manifest atomically, with this process's pid and host (a second study into the folder
    is refused while this one runs)."""
    manifest.update(updated=_now(), pid=os.getpid(), host=socket.gethostname())
    write_atomic(Path(out) / MANIFEST, json.dumps(manifest, indent=2, allow_nan=False))


def load(out: Path) -> dict | None:
    """The manifest of ``out``, None when it has none. Raises :class:`StudyRefused` for an unreadable one."""
    path = Path(out) / MANIFEST
    if not path.exists():
        return None
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StudyRefused(f"{path} cannot be read ({exc}): it is not a study's manifest; give another --out "
                           "(nothing was changed)") from exc
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise StudyRefused(f"{path} is not a manifest of format {FORMAT}; give another --out (nothing was changed)")
    return manifest


def open_study(out: Path, protocol, pilot: bool, parameters: dict | None) -> tuple[dict, bool]:
    """(manifest, resumed): the manifest of ``out`` when it holds this study, else a new one.

    Raises :class:`StudyRefused` when ``out`` holds another study, or files that no study wrote.
    """
    out = Path(out)
    old = load(out)
    if old is None:
        if out.exists() and any(out.iterdir()):
            raise StudyRefused(f"the output folder {out} is not empty and holds no study.json: give a new or "
                               "empty --out (nothing was changed)")
        return new(protocol, pilot, parameters), False
    pid = old.get("pid")
    if (old.get("status") == "running" and old.get("host") == socket.gethostname() and isinstance(pid, int)
            and pid != os.getpid() and _alive(pid)):
        raise StudyRefused(f"another lvca study (pid {pid}) is running into {out}; wait for it, stop it (Ctrl-C "
                           "there), or give another --out (nothing was changed)")
    where = f"the output folder {out} holds another study"
    if old.get("protocol_text") != protocol.text:
        raise StudyRefused(f"{where}: its protocol ({old.get('protocol')}) differs from {protocol.path}; give "
                           "another --out for a new study, or the same protocol file to resume (nothing was "
                           "changed)")
    if old.get("scenario_sha256") != sha256(protocol.scenario_text):
        raise StudyRefused(f"{where}: the scenario file {protocol.scenario_path} has changed since the study "
                           "began; restore it to resume, or give another --out for a new study (nothing was "
                           "changed)")
    if bool(old.get("pilot")) != pilot:
        was, now = ("a pilot", "a live study") if old.get("pilot") else ("a live study", "a pilot")
        raise StudyRefused(f"{where}: it is {was} and this is {now}; give another --out (nothing was changed)")
    return old, True
