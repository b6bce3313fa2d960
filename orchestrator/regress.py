"""Fixed-step regression references of whole runs.

Each case is a scenario whose run is kept under ``tests/references/<case>/``:
``signals.csv`` (every signal, one row every 0.1 s) and ``metadata.json`` (the
scenario's SHA-256, each FMU's SHA-256, h, t_end, the row stride). A check
reruns the scenario and compares it with the reference through the project's
one comparison helper (:func:`models.reference.compare`), with a tolerance per
signal; each difference names the signal, the first time it departs and by
how much. An FMU whose hash changed is reported too, so that a silently rebuilt
FMU whose behaviour changed is recognised as such.

    lvca regress [CASE ...]            # compare
    lvca regress [CASE ...] --update   # deliberately regenerate, printing what changed
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.reference import compare

from .output import read_signals
from .run import simulate
from .scenario import Scenario, load_scenario
from .units import SIGNALS

PROJECT = Path(__file__).resolve().parent.parent
REFERENCES = PROJECT / "tests" / "references"
CASES = {
    "paper_four_robots": PROJECT / "scenarios" / "paper_four_robots.toml",
    "mixed_fleet": PROJECT / "scenarios" / "mixed_fleet.toml",
    "scripted_head_on": PROJECT / "scenarios" / "scripted_head_on.toml",
}
#: Time between stored rows (s): enough to see any departure, small files.
STORED_EVERY = 0.1
#: (atol, rtol) per signal, in the signal's unit. One machine reproduces runs bit
#: for bit; these leave room for another compiler or libm, not for a change.
TOLERANCES = {
    "x": (1e-6, 0.0), "y": (1e-6, 0.0), "theta": (1e-6, 0.0), "v": (1e-6, 0.0), "omega": (1e-5, 0.0),
    "v_ref": (1e-6, 0.0), "omega_ref": (1e-6, 0.0), "v_filter": (1e-6, 0.0), "force": (2.5e-5, 0.0),
    "v_new": (1e-6, 0.0), "omega_new": (1e-6, 0.0), "time": (1e-12, 0.0),
}


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _relative(path: Path) -> str:
    path = Path(path).resolve()
    return str(path.relative_to(PROJECT)) if PROJECT in path.parents else str(path)


@dataclass
class Report:
    """Outcome of checking (or updating) one case."""

    case: str
    differences: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.differences

    def __str__(self) -> str:
        head = f"{self.case}: {'OK' if self.ok else f'{len(self.differences)} difference(s)'}"
        return "\n".join([head] + [f"  - {d}" for d in self.differences] + [f"  note: {n}" for n in self.notes])


def metadata(scenario: Scenario, fmu_map: dict[Path, Path] | None = None) -> dict:
    """What a reference was computed from: scenario and FMU hashes, h, t_end, stride."""
    fmus = {}
    for r in scenario.robots:
        path = (fmu_map or {}).get(r.plant.fmu, r.plant.fmu)
        fmus[_relative(r.plant.fmu)] = sha256(path)
    return {
        "scenario": _relative(scenario.path),
        "scenario_sha256": hashlib.sha256(scenario.text.encode()).hexdigest(),
        "fmus": fmus,
        "h": scenario.h,
        "t_end": scenario.t_end,
        "stored_every": STORED_EVERY,
    }


def run_case(case: str, fmu_map: dict[Path, Path] | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """Run a case; its stored rows as columns, and its metadata.

    ``fmu_map`` replaces FMU files (resolved path -> other path), to test a
    rebuilt FMU against the reference.
    """
    scenario = load_scenario(CASES[case])
    for r in scenario.robots:
        r.plant.fmu = Path(r.plant.fmu).resolve()
    meta = metadata(scenario, fmu_map)
    if fmu_map:
        for r in scenario.robots:
            r.plant.fmu = fmu_map.get(r.plant.fmu, r.plant.fmu)
    result = simulate(scenario)
    if result.error is not None:
        raise result.error
    stride = round(STORED_EVERY / scenario.h)
    columns = {"time": result.times[::stride]}
    for i, name in enumerate(result.robot_names):
        for j, (signal, _) in enumerate(SIGNALS):
            columns[f"{name}.{signal}"] = result.signals[::stride, i, j]
    return columns, meta


def _meta_notes(old: dict, new: dict) -> list[str]:
    notes = []
    if old.get("scenario_sha256") != new["scenario_sha256"]:
        notes.append(f"the scenario {new['scenario']} changed since the reference was made")
    for fmu, digest in new["fmus"].items():
        was = old.get("fmus", {}).get(fmu)
        if was is None:
            notes.append(f"FMU {fmu} is new in this case")
        elif was != digest:
            notes.append(f"FMU {fmu} was rebuilt or replaced: SHA-256 {was[:12]}... is now {digest[:12]}...")
    for key in ("h", "t_end", "stored_every"):
        if old.get(key) != new[key]:
            notes.append(f"{key} changed from {old.get(key)!r} to {new[key]!r}")
    return notes


def check(case: str, fmu_map: dict[Path, Path] | None = None) -> Report:
    """Rerun a case and compare it with its reference."""
    folder = REFERENCES / case
    report = Report(case)
    if not (folder / "signals.csv").exists():
        report.differences.append(f"no reference in {_relative(folder)}; create it with `lvca regress {case} --update`")
        return report
    old_meta = json.loads((folder / "metadata.json").read_text())
    columns, meta = run_case(case, fmu_map)
    report.notes = _meta_notes(old_meta, meta)
    report.differences = compare(columns, read_signals(folder / "signals.csv"), tolerances=TOLERANCES)
    rebuilt = [n for n in report.notes if "rebuilt or replaced" in n]
    if report.differences and rebuilt:
        report.differences.insert(0, "the results changed and " + "; ".join(rebuilt)
                                  + ": the new FMU behaves differently")
    return report


def update(case: str) -> Report:
    """Regenerate a case's reference; the report says what changed against the old one."""
    folder = REFERENCES / case
    columns, meta = run_case(case)
    report = Report(case)
    if (folder / "signals.csv").exists():
        old_meta = json.loads((folder / "metadata.json").read_text())
        report.notes = _meta_notes(old_meta, meta)
        report.differences = compare(columns, read_signals(folder / "signals.csv"), tolerances=TOLERANCES)
    else:
        report.notes = ["new reference"]
    folder.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    table = np.column_stack([columns[n] for n in names])
    np.savetxt(folder / "signals.csv", table, fmt="%.17g", delimiter=",", header=",".join(names), comments="")
    meta["rows"] = int(table.shape[0])
    (folder / "metadata.json").write_text(json.dumps(meta, indent=2) + "\n")
    return report


__all__ = ["CASES", "REFERENCES", "TOLERANCES", "Report", "check", "update", "run_case"]
