"""A reference on disk: where it lies, what it holds, and what changed since it was made.

A reference folder holds ``signals.csv`` (every signal, one row every
:data:`STORED_EVERY` s), ``metadata.json`` (the SHA-256 of the scenario text
and of every FMU, h, t_end, the row stride), ``scenario.toml`` (the scenario
text it was made from, so that a report can show what changed) and a
``.gitignore`` that keeps the check's ``report.txt`` out of version control.
By default it is ``<scenario folder>/references/<scenario file name without
.toml>/``; the built-in cases keep theirs in ``tests/references/<case>/``.
"""
from __future__ import annotations

import difflib
import hashlib
import json
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..output import read_signals
from ..fmu.paths import portable_path
from ..scenario import Scenario

PROJECT = Path(__file__).resolve().parents[2]
#: the built-in cases, examples of regression tests of the shipped scenarios
REFERENCES = PROJECT / "tests" / "references"
CASES = {name: PROJECT / "scenarios" / f"{name}.toml"
         for name in ("paper_four_robots", "mixed_fleet", "scripted_head_on")}
#: Time between stored rows (s): enough to see any departure, small files.
STORED_EVERY = 0.1
FORMAT = 2
REPORT = "report.txt"


def default_folder(scenario_path: Path) -> Path:
    """Where a scenario's reference lies unless told otherwise."""
    path = Path(scenario_path).resolve()
    for case, case_path in CASES.items():
        if path == case_path.resolve():
            return REFERENCES / case
    return path.parent / "references" / path.stem


def readable(path: Path) -> str:
    """A path as a user would type it: relative to the working folder when under it."""
    path = Path(path).resolve()
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def metadata(scenario: Scenario, stride: int) -> dict:
    """What a reference is computed from: the scenario's and every FMU's SHA-256, h, t_end, stride."""
    fmus: dict[str, dict] = {}
    for r in scenario.robots:
        key = portable_path(r.plant.fmu, Path(scenario.path).parent)
        if key not in fmus:
            fmus[key] = {"sha256": sha256(r.plant.fmu), "robots": []}
        fmus[key]["robots"].append(r.name)
    return {
        "format": FORMAT,
        "scenario": Path(scenario.path).name,
        "scenario_sha256": hashlib.sha256(scenario.text.encode()).hexdigest(),
        "fmus": fmus,
        "h": scenario.h,
        "t_end": scenario.t_end,
        "stored_every": stride * scenario.h,
        "stride": stride,
    }


def stride_of(h: float) -> int:
    """Steps between stored rows: the whole number of steps nearest to STORED_EVERY."""
    return max(1, round(STORED_EVERY / h))


def exists(folder: Path) -> bool:
    return (folder / "signals.csv").is_file() and (folder / "metadata.json").is_file()


class Unreadable(Exception):
    """A reference folder whose files cannot be read (edited by hand, cut short, another format)."""


def read(folder: Path) -> tuple[dict[str, np.ndarray], dict, str | None]:
    """The stored signals, the metadata and the scenario text (None if not kept); raise Unreadable."""
    try:
        meta = json.loads((folder / "metadata.json").read_text(encoding="utf-8"))
        if not isinstance(meta, dict) or not isinstance(meta.get("fmus", {}), dict):
            raise ValueError("metadata.json is not an object with an 'fmus' object")
        text_file = folder / "scenario.toml"
        text = text_file.read_text(encoding="utf-8") if text_file.is_file() else None
        signals = read_signals(folder / "signals.csv")
        if "time" not in signals:
            raise ValueError("signals.csv has no time column")
    except (OSError, ValueError) as exc:
        raise Unreadable(f"{type(exc).__name__}: {exc}") from exc
    return signals, meta, text


def write(folder: Path, columns: dict[str, np.ndarray], meta: dict, scenario_text: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    table = np.column_stack([columns[n] for n in names])
    np.savetxt(folder / "signals.csv", table, fmt="%.17g", delimiter=",", header=",".join(names), comments="")
    meta = {**meta, "rows": int(table.shape[0])}
    (folder / "metadata.json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    (folder / "scenario.toml").write_text(scenario_text, encoding="utf-8")
    (folder / ".gitignore").write_text(f"# written by every failing `lvca regress`\n{REPORT}\n", encoding="utf-8")


def _short(digest: str | None) -> str:
    return f"{digest[:12]}..." if digest else "none"


class Change(NamedTuple):
    """One change of a run's inputs since its reference: the sentence, and the cause it names
    (None for a consequence of another change, such as a new t_end of a changed scenario)."""

    text: str
    cause: str | None


def changes(old: dict, new: dict) -> list[Change]:
    """What changed in the inputs of a run since the reference: the scenario, then the FMUs."""
    found = []
    if old.get("scenario_sha256") != new["scenario_sha256"]:
        found.append(Change(f"the scenario changed since the reference was made (SHA-256 "
                            f"{_short(old.get('scenario_sha256'))} -> {_short(new['scenario_sha256'])})",
                            "the scenario changed since the reference"))
    for key in ("h", "t_end", "stored_every"):
        if old.get(key) != new[key]:
            found.append(Change(f"{key} is {new[key]!r}, the reference's {old.get(key)!r}", None))
    old_fmus = {k: v if isinstance(v, dict) else {"sha256": v, "robots": []} for k, v in old.get("fmus", {}).items()}
    gone = {k: v["sha256"] for k, v in old_fmus.items() if k not in new["fmus"]}
    for key, entry in new["fmus"].items():
        robots = ("robot " if len(entry["robots"]) == 1 else "robots ") + ", ".join(entry["robots"])
        was = old_fmus.get(key, {}).get("sha256")
        if was is None:
            same = [k for k, digest in gone.items() if digest == entry["sha256"]]
            if same:  # the same file under another name: not a change of the run's inputs
                del gone[same[0]]
                continue
            found.append(Change(f"FMU {key} ({robots}) is not in the reference", f"FMU {key} ({robots}) is new"))
        elif was != entry["sha256"]:
            found.append(Change(f"FMU {key} ({robots}) changed: SHA-256 {_short(was)} -> {_short(entry['sha256'])}",
                                f"FMU {key} ({robots}) changed"))
    found += [Change(f"FMU {key} of the reference is no longer used", None) for key in sorted(gone)]
    return found


def scenario_diff(old_text: str | None, new_text: str) -> list[str]:
    """The scenario's lines that changed since the reference (a unified diff)."""
    if old_text is None or old_text == new_text:
        return []
    return [line.rstrip("\n") for line in difflib.unified_diff(
        old_text.splitlines(), new_text.splitlines(), "reference", "now", lineterm="", n=1)]
