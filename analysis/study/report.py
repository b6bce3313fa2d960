"""``DIR/results.csv`` and ``DIR/report.md`` with its box plots (``DIR/report_<metric>.png``).

:func:`write_report` is what ``lvca study report DIR`` calls. It reads only the study folder
(:func:`analysis.study.metrics.collect`); the definitions of the metrics and of the tests are
docs/study.md's "Report".
"""
from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from orchestrator.output.folder import write_atomic

from . import stats
from .figures import box_plot
from .metrics import METRICS, Collected, collect

__all__ = ["write_report", "results_csv", "markdown", "COLUMNS"]

#: results.csv's columns, in order
COLUMNS = ("participant", "group", "condition", "position", "trial", "metric", "value")
#: the figures' file names: report_<metric>.png (an earlier report's are replaced)
FIGURE = "report_{}.png"


def _num(v) -> str:
    """A value of results.csv: integers as such, floats to the last digit (repr)."""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    v = float(v)
    return str(int(v)) if v.is_integer() and abs(v) < 2**53 else repr(v)


def _g(x, digits: int = 3) -> str:
    """A figure of report.md: ``digits`` significant digits, a dash for none."""
    return "—" if x is None else f"{x:.{digits}g}"


def results_csv(col: Collected) -> str:
    """results.csv's text: one row per participant x analysed trial x metric."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in col.rows:
        w.writerow([r.participant, r.group, r.condition, r.position, r.trial, r.metric, _num(r.value)])
    return buf.getvalue()


class _Metric:
    """One metric's tables and tests: by condition and by position."""

    def __init__(self, col: Collected, metric: str, participants: list[str], conditions: list[str],
                 positions: list[int]):
        rows = [r for r in col.rows if r.metric == metric]
        self.name = metric
        by_cond: dict = {}
        by_pos: dict = {}
        for r in rows:
            by_cond.setdefault((r.participant, r.condition), []).append(r.value)
            by_pos.setdefault((r.participant, r.position), []).append(r.value)
        self.table = stats.wide(by_cond, participants, conditions)
        self.described = [stats.describe(self.table[~np.isnan(self.table[:, j]), j]) for j in range(len(conditions))]
        full, self.kept, self.dropped = stats.complete_cases(self.table, participants)
        self.friedman = stats.friedman(full)
        self.pairs = stats.wilcoxon_pairs(full, conditions)
        self.pos_table = stats.wide(by_pos, participants, positions)
        pos_full, _, self.pos_dropped = stats.complete_cases(self.pos_table, participants)
        self.order = stats.friedman(pos_full)
        self.pos_means = [stats.describe(self.pos_table[~np.isnan(self.pos_table[:, j]), j])
                          for j in range(len(positions))]
        # completion times: how many participant-trials were censored at t_end, per condition
        self.censored = {c: (sum(1 for r in col.rows if r.metric == "arrived" and r.condition == c and r.value == 0),
                             sum(1 for r in col.rows if r.metric == "arrived" and r.condition == c))
                         for c in conditions} if metric == "completion_time_s" else None


def _metrics_present(col: Collected) -> list[str]:
    have = {r.metric for r in col.rows}
    known = [m for m in METRICS if m in have]
    items = sorted((m for m in have if m not in METRICS), key=lambda m: (len(m), m))
    return known + items


def _participants(col: Collected) -> list[str]:
    seen: dict[str, None] = {}
    for g in col.manifest.get("groups") or []:
        for p in g.get("participants", []):
            seen[str(p)] = None
    for t in col.manifest["trials"]:
        for p in t["participants"].values():
            seen[str(p)] = None
    return list(seen)


def _names(names: list[str], at_most: int = 8) -> str:
    return ", ".join(names[:at_most]) + (f" and {len(names) - at_most} more" if len(names) > at_most else "")


def _balance(trials: list[dict], conditions: list[str], positions: list[int]) -> str:
    """Whether each condition is run equally often at each position, in words."""
    count = {(c, p): 0 for c in conditions for p in positions}
    for t in trials:
        key = (str(t["condition"]), int(t["position"]))
        if key in count:
            count[key] += 1
    if count and len(set(count.values())) == 1:
        return (f"Each condition is run {next(iter(count.values()))} time(s) at each position: the positions "
                "are balanced over the conditions.")
    return ("The positions are not balanced over the conditions (e.g. a single group, or a random order): "
            "a difference between positions here holds the conditions' effect too.")


def _test_cells(f: stats.FriedmanResult) -> list[str]:
    if f.note:
        return [f.note, "", "", ""]
    return [_g(f.chi2, 4), str(f.df), _g(f.p), _g(f.w)]


def markdown(col: Collected, study_dir: Path, metrics: list[_Metric], conditions: list[str], positions: list[int],
             figures: dict[str, str]) -> str:
    """report.md's text."""
    m = col.manifest
    trials = m["trials"]
    participants = _participants(col)
    out = ["# Study report", ""]
    kind = "a pilot (modelled operators, no questionnaires)" if m.get("pilot") else "trials with people"
    out.append(f"Study folder `{study_dir}`: {kind}; protocol `{m.get('protocol', '?')}`, scenario "
               f"`{m.get('scenario', '?')}`, seed {m.get('seed', '?')}.")
    out.append("")
    out.append(f"{len(participants)} participants in {len(m.get('groups') or [])} group(s); {len(conditions)} "
               f"conditions ({', '.join(conditions)}); {len(trials)} analysed trials, {len(trials) - len(col.missing)} "
               f"reported, {len(col.missing)} missing; the {len(m.get('practice') or [])} practice trial(s) are not "
               "analysed. `results.csv` holds one row per participant, analysed trial and metric (long format: "
               + ", ".join(COLUMNS) + "). Each participant's metrics are those of its own robot (its seat in "
               "the trial). The metrics and the tests are defined in docs/study.md, \"Report\".")
    out.append("")
    out += ["## Missing trials", ""]
    if col.missing:
        out += ["A missing trial gives no row; its participants' values at its condition are missing, and the "
                "tests drop a participant with a missing value (complete cases).", "",
                "| trial | group | position | condition | participants | status | reason |", "|---|---|---|---|---|---|---|"]
        out += [f"| {x.trial} | {x.group} | {x.position} | {x.condition} | {', '.join(x.participants)} | {x.status} | "
                f"{x.reason} |" for x in col.missing]
    else:
        out.append("None: every analysed trial gave its rows.")
    out += ["", "## Answers", ""]
    if m.get("pilot"):
        out.append("A pilot writes no answers: there is no tlx and no item.")
    else:
        out.append(f"{col.answers} answer(s) found of {col.answers_expected} expected (each participant after each "
                   "reported trial).")
    if col.answers_left_out:
        out.append(f"{col.answers_left_out} answer(s) of missing trials left out (a missing trial gives no row).")
    if col.items:
        out += ["", "The study's items (rows `item1`.. of results.csv, where answered):", ""]
        out += [f"- `{key}`: {text}" for key, text in col.items.items()]
    out += [f"- could not be read: {p}" for p in col.problems]
    if not metrics:
        out += ["", "No metric: no trial gave a row."]
        return "\n".join(out) + "\n"

    out += ["", "## Per condition", "",
            "Over the participants' values, each the mean of its trials at the condition (its repetitions); "
            "95 % CI: the t interval for the mean (mean ± t₀.₉₇₅,ₙ₋₁ · s/√n). A completion time never reached is "
            "censored at t_end (`arrived` = 0); the censored column counts those participant-trials.", "",
            "| metric | condition | n | mean | median | 95 % CI | censored |", "|---|---|---|---|---|---|---|"]
    for mt in metrics:
        for c, d in zip(conditions, mt.described):
            ci = "—" if d.ci_low is None else f"[{_g(d.ci_low)}, {_g(d.ci_high)}]"
            cens = "" if mt.censored is None else f"{mt.censored[c][0]} of {mt.censored[c][1]}"
            out.append(f"| {mt.name} | {c} | {d.n} | {_g(d.mean)} | {_g(d.median)} | {ci} | {cens} |")

    out += ["", "## Conditions compared", "", "### Friedman across conditions", "",
            "Complete cases only (dropped: participants without a value at some condition). χ² tie-corrected, "
            "df = k − 1, Kendall's W = χ² / (n (k − 1)).", "",
            "| metric | n | dropped | χ² | df | p | Kendall's W |", "|---|---|---|---|---|---|---|"]
    for mt in metrics:
        dropped = f"{len(mt.dropped)}" + (f" ({_names(mt.dropped)})" if mt.dropped else "")
        out.append(f"| {mt.name} | {mt.friedman.n} | {dropped} | " + " | ".join(_test_cells(mt.friedman)) + " |")
    out += ["", "### Pairwise Wilcoxon signed-rank, Holm-corrected", "",
            "Two-sided, on the same complete cases; zero differences left out (Wilcoxon's method); W is scipy's "
            "statistic (the smaller of the two rank sums); p_holm is Holm's adjusted p over the metric's "
            f"{len(conditions) * (len(conditions) - 1) // 2} pairs; r is the matched-pairs rank-biserial "
            "correlation (R+ − R−)/(R+ + R−) of the differences a − b (positive: a higher than b).", "",
            "| metric | a | b | n | nonzero | W | p | p_holm | r | p method |", "|---|---|---|---|---|---|---|---|---|---|"]
    for mt in metrics:
        for pr in mt.pairs:
            if pr.note:
                out.append(f"| {mt.name} | {pr.a} | {pr.b} | {pr.n} | {pr.nonzero} | {pr.note} | | | | |")
            else:
                out.append(f"| {mt.name} | {pr.a} | {pr.b} | {pr.n} | {pr.nonzero} | {_g(pr.statistic, 4)} | "
                           f"{_g(pr.p)} | {_g(pr.p_holm)} | {_g(pr.r)} | {pr.method} |")

    out += ["", "## Order effect", "",
            "The same metric by the trial's position in its group's sequence (1-based, practice not counted): "
            "Friedman across positions (complete cases), and the mean over the participants at each position. "
            + _balance(trials, conditions, positions), "",
            "| metric | n | χ² | df | p | Kendall's W | " + " | ".join(f"mean at {p}" for p in positions) + " |",
            "|---|---|---|---|---|---|" + "---|" * len(positions)]
    for mt in metrics:
        out.append(f"| {mt.name} | {mt.order.n} | " + " | ".join(_test_cells(mt.order)) + " | "
                   + " | ".join(_g(d.mean) for d in mt.pos_means) + " |")

    out += ["", "## Figures", "",
            "A box per condition (quartiles, median, whiskers to 1.5 IQR) of the participants' values; each "
            "participant's values are joined by a grey line.", ""]
    for mt in metrics:
        out += [f"### {mt.name}", "", f"![{mt.name} per condition]({figures[mt.name]})", ""]
    return "\n".join(out) + "\n"


def _censored_at(col: Collected) -> float | None:
    """The completion time the censored trials sit at, when they share one t_end (s)."""
    never = {(r.participant, r.trial) for r in col.rows if r.metric == "arrived" and r.value == 0}
    at = {r.value for r in col.rows if r.metric == "completion_time_s" and (r.participant, r.trial) in never}
    return at.pop() if len(at) == 1 else None


def write_report(study_dir: Path) -> list[Path]:
    """Write ``results.csv``, ``report.md`` and the box plots into ``study_dir``; return their paths.

    Raises
    ------
    analysis.study.metrics.StudyReportError
        ``study_dir`` holds no readable ``study.json`` of the format ``lvca study`` writes.
    """
    study_dir = Path(study_dir)
    col = collect(study_dir)
    conditions = [str(c["name"]) for c in col.manifest["conditions"]]
    positions = sorted({int(t["position"]) for t in col.manifest["trials"]})
    participants = _participants(col)
    metrics = [_Metric(col, name, participants, conditions, positions) for name in _metrics_present(col)]
    written = []
    csv_path = study_dir / "results.csv"
    write_atomic(csv_path, results_csv(col))
    written.append(csv_path)
    for old in study_dir.glob(FIGURE.format("*")):  # an earlier report's, maybe of a metric gone since
        old.unlink()
    figures = {}
    for mt in metrics:
        name = FIGURE.format(mt.name)
        title = mt.name + (f": {col.items[mt.name]}" if mt.name in col.items else "")
        written.append(box_plot(study_dir / name, mt.name, conditions, mt.table, title, "condition",
                                _censored_at(col) if mt.name == "completion_time_s" else None))
        figures[mt.name] = name
    md = study_dir / "report.md"
    write_atomic(md, markdown(col, study_dir, metrics, conditions, positions, figures))
    written.append(md)
    return written
