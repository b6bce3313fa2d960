"""Check a scenario's run against its reference, or (re)make the reference.

:func:`check` loads the scenario, runs it in memory, notes what changed in its
inputs (the scenario text, an FMU), compares every signal and sums the outcome
up in one line; the per-signal detail goes to ``report.txt`` in the reference
folder. Whether the check passes depends on the signals alone: a changed
scenario or FMU is named as the likely cause of a failure, and only noted when
the results still match.
"""
from __future__ import annotations

import contextlib
import math
import shlex
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from ..run import simulate
from ..load import load_scenario
from ..scenario import Scenario
from ..units import SIGNALS
from . import reference as ref
from .departures import Departure, departures
from .tolerances import override_tolerances, scenario_tolerances, show, tolerance_of


@dataclass
class Outcome:
    """What a check (or an update) found. ``summary`` is one line; ``changes`` names what changed in
    the run's inputs; ``details`` has one line per departed signal, also written to ``report``."""

    name: str
    folder: Path
    #: "passed", "failed", "missing" (no reference), "created" or "updated"
    status: str
    summary: str
    changes: list[str] = field(default_factory=list)
    details: list[str] = field(default_factory=list)
    departures: list[Departure] = field(default_factory=list)
    report: Path | None = None
    #: the command that (re)makes the reference, when it is missing or departed
    hint: str | None = None

    @property
    def ok(self) -> bool:
        return self.status in ("passed", "created", "updated")

    def message(self, verbose: bool = False) -> str:
        """The summary line, then what changed, then where the detail is (or, verbose, the detail)."""
        lines = [self.summary] + [f"  changed: {c}" for c in self.changes]
        if self.details and (verbose or self.report is None):
            lines += [f"  {d}" for d in self.details]
        if self.report is not None:
            lines.append(f"  details: {ref.readable(self.report)}"
                         + ("" if verbose else " (or run `lvca regress` with --verbose)"))
        if self.hint and self.status == "failed":
            lines.append(f"  if the change is intended: `{self.hint}`")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.message()


def update_command(scenario_path: Path, folder: Path, name: str | None = None) -> str:
    """The command that (re)makes a reference."""
    target = name or shlex.quote(ref.readable(scenario_path))
    custom = Path(folder).resolve() != ref.default_folder(scenario_path).resolve()
    return f"lvca regress {target} --update" + (f" --reference {shlex.quote(ref.readable(folder))}" if custom else "")


def _prepare(scenario_path, folder, tolerances, name) -> tuple[Scenario, Path, str, str, list[dict]]:
    """The scenario, its reference folder, the name shown, the update command, the tolerance layers."""
    scenario_path = Path(scenario_path)
    scenario = load_scenario(scenario_path)
    folder = Path(folder) if folder is not None else ref.default_folder(scenario_path)
    layers = [override_tolerances(tolerances or {}, scenario.robot_names),
              scenario_tolerances(scenario.regress, scenario.robot_names, str(scenario_path))]
    command = update_command(scenario_path, folder, name)
    return scenario, folder, name or ref.readable(scenario_path), command, layers


def _run(scenario: Scenario) -> tuple[dict[str, np.ndarray], dict]:
    stride = ref.stride_of(scenario.h)
    meta = ref.metadata(scenario, stride)
    result = simulate(scenario)
    if result.error is not None:
        raise result.error
    columns = {"time": result.times[::stride]}
    for i, robot in enumerate(result.robot_names):
        for j, (signal, _) in enumerate(SIGNALS):
            columns[f"{robot}.{signal}"] = result.signals[::stride, i, j]
    return columns, meta


def _cause(changes: list[ref.Change]) -> str:
    """The likely cause of departures, as the end of ``N signals departed, ...``."""
    named = [c.cause for c in changes if c.cause]
    if named:
        return "likely because " + " and ".join(named)
    return "with the same scenario and FMUs (so lvca-cosim, fmpy, a compiler or the platform changed)"


def _departed(found: list[Departure], total: int, verb: str, cause: str) -> str:
    worst = found[0]
    first = min(found, key=lambda d: d.first_time)
    line = (f"{len(found)} of {total} signals {verb}, {cause}; worst: {worst.signal} of robot {worst.robot}, "
            f"{worst.size(worst.worst_error)} at t = {worst.worst_time:g} s")
    if math.isfinite(worst.excess):
        line += f" ({worst.excess:.3g}x its tolerance {show(worst.tolerance, worst.unit)})"
    line += f", first departing at t = {worst.first_time:g} s"
    if first.first_time < worst.first_time:
        line += f"; first departure of all at t = {first.first_time:g} s ({first.column})"
    return line


@dataclass
class _Comparison:
    summary: str  # after "NAME: FAILED, " or "NAME: OK, "
    changes: list[str]
    details: list[str]
    found: list[Departure]
    diff: list[str]


def _compare(folder: Path, scenario: Scenario, columns, meta, layers, verb: str) -> _Comparison:
    """A run against the reference in ``folder``: what changed in the inputs, which signals left it."""
    old_columns, old_meta, old_text = ref.read(folder)
    changes = ref.changes(old_meta, meta)
    found, problems = departures(columns, old_columns, lambda c: tolerance_of(c, *layers))
    cause = _cause(changes)
    total = len(old_columns) - ("time" in old_columns)
    if problems:
        summary = "; ".join(problems) + f", {cause}"
    elif found:
        summary = _departed(found, total, verb, cause)
    else:
        noted = " (the inputs changed, the results did not)" if changes else ""
        summary = (f"{total} signals match the reference within their tolerances, "
                   f"{len(old_columns['time'])} rows up to t = {meta['t_end']:g} s{noted}")
    return _Comparison(summary, [c.text for c in changes], problems + [str(d) for d in found], found,
                       ref.scenario_diff(old_text, scenario.text))


def _write_report(outcome: Outcome, diff: list[str], scenario_path: Path) -> Path | None:
    """report.txt in the reference folder; None if it cannot be written (the message then holds
    the detail)."""
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M:%S UTC")
    lines = [f"lvca regress, {stamp}", f"scenario: {ref.readable(scenario_path)}",
             f"reference: {ref.readable(outcome.folder)}/", "", outcome.summary, ""]
    lines += [f"changed: {c}" for c in outcome.changes]
    lines += ["", "signals outside their tolerance, worst first:"] + [f"  {d}" for d in outcome.details]
    if diff:
        lines += ["", "the scenario, reference -> now:"] + [f"  {d}" for d in diff]
    path = outcome.folder / ref.REPORT
    try:
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError:
        return None
    return path


def _remove_report(folder: Path) -> None:
    """A stale report would describe another reference or another run."""
    with contextlib.suppress(OSError):
        (folder / ref.REPORT).unlink(missing_ok=True)


def check(scenario_path, reference=None, tolerances=None, *, name: str | None = None) -> Outcome:
    """Run a scenario and compare it with its reference.

    ``reference`` is the reference folder (default: :func:`reference.default_folder`);
    ``tolerances`` maps ``SIGNAL`` or ``ROBOT.SIGNAL`` to a tolerance (see
    :mod:`.tolerances`), or is a list of ``KEY=VALUE`` strings; ``name`` is the
    name shown (default: the scenario path). A scenario that does not load raises
    ScenarioError, bad tolerances RegressError, a run that stops its error.
    """
    scenario, folder, name, command, layers = _prepare(scenario_path, reference, tolerances, name)
    if not ref.exists(folder):
        return Outcome(name, folder, "missing", f"{name}: no reference in {ref.readable(folder)}/; "
                                                f"create it with `{command}`", hint=command)
    columns, meta = _run(scenario)
    try:
        c = _compare(folder, scenario, columns, meta, layers, "departed")
    except ref.Unreadable as exc:
        return Outcome(name, folder, "failed", f"{name}: FAILED, the reference in {ref.readable(folder)}/ cannot "
                                               f"be read ({exc}); remake it with `{command}`")
    failed = bool(c.details)
    outcome = Outcome(name, folder, "failed" if failed else "passed",
                      f"{name}: {'FAILED' if failed else 'OK'}, {c.summary}", c.changes, c.details, c.found)
    if failed:
        outcome.report = _write_report(outcome, c.diff, Path(scenario_path))
        outcome.hint = command
    else:
        _remove_report(folder)
    return outcome


def update(scenario_path, reference=None, tolerances=None, *, name: str | None = None) -> Outcome:
    """Run a scenario and (re)write its reference; the outcome says what changed against the old one
    (its ``report.txt`` the detail). Arguments as for :func:`check`."""
    scenario, folder, name, _, layers = _prepare(scenario_path, reference, tolerances, name)
    columns, meta = _run(scenario)
    where = ref.readable(folder) + "/"
    if not ref.exists(folder):
        ref.write(folder, columns, meta, scenario.text)
        return Outcome(name, folder, "created", f"{name}: created the reference {where}: {len(columns) - 1} "
                                                f"signals, {len(columns['time'])} rows every {meta['stored_every']:g} s")
    try:
        c = _compare(folder, scenario, columns, meta, layers, "changed")
    except ref.Unreadable as exc:
        ref.write(folder, columns, meta, scenario.text)
        _remove_report(folder)
        return Outcome(name, folder, "updated", f"{name}: replaced the unreadable reference {where} ({exc})")
    ref.write(folder, columns, meta, scenario.text)
    if not c.details:
        c.summary = "the results are unchanged within the tolerances"
    outcome = Outcome(name, folder, "updated", f"{name}: updated {where}: {c.summary}", c.changes, c.details, c.found)
    if c.details:
        outcome.report = _write_report(outcome, c.diff, Path(scenario_path))
    else:
        _remove_report(folder)
    return outcome
