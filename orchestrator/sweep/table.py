"""The aggregate of a sweep's records: one row per method, as a Markdown table and a CSV file.

:func:`write_tables` writes both next to the results file (``results.md`` and
``results.csv`` beside ``results.jsonl``), after every sweep, an interrupted one too.
"""
from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Iterable

from ..scenario import FILTER_METHODS
from .tasks import status

#: Two-sided 95 % normal quantile, for the Wilson interval.
Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % for the default z).

    ``(centre ∓ half)`` with centre = (p + z²/2n)/(1 + z²/n) and
    half = z/(1 + z²/n)·√(p(1−p)/n + z²/4n²), p = successes/n. Unlike the
    normal interval it stays inside [0, 1] and is not empty at p = 0 or 1.
    ``(nan, nan)`` for n = 0.
    """
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z / d * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _mean(values: Iterable) -> float | None:
    v = [x for x in values if x is not None]
    return sum(v) / len(v) if v else None


def aggregate(records: Iterable[dict]) -> list[dict]:
    """One row per method over the records (duplicates of an (episode, method) count once).

    Runs that stopped on an error are counted in ``errors``, those stopped by a hung
    FMU in ``hung``, and both are left out of every other figure. Rows come in the
    order lvca, orca, none, then others.

    Returns
    -------
    list of dict
        ``method``; ``episodes`` (runs without error); ``errors`` (runs that failed,
        a hung FMU aside); ``hung`` (runs stopped because an FMU call did not return);
        ``collisions`` (runs with a footprint overlap), ``collision_rate`` and
        ``collision_ci`` (95 % Wilson interval); ``overlap_events`` (total);
        ``max_depth`` (m, deepest overlap); ``obstacle_runs`` (runs with a
        footprint at an obstacle), ``obstacle_contacts`` (contact events in
        all runs), ``obstacle_max_depth`` (m), ``obstacle_clearance_mean`` and
        ``obstacle_clearance_worst`` (m, per-run smallest footprint clearance
        to an obstacle), over the runs whose records say (None when none
        does: no obstacles, or records from before); ``min_separation_mean`` and
        ``min_separation_worst`` (m, per-run minimum gap between footprints,
        negative = overlap); ``omega_rms_mean``, ``omega_max_worst`` (rad/s)
        and ``v_rms_mean`` (m/s) of |applied − commanded| (end to end: with
        the delays' part); ``filter_omega_rms_mean``,
        ``filter_omega_max_worst`` (rad/s) and ``filter_v_rms_mean`` (m/s),
        the same of the filter's own change against the command it received
        (records' ``filter_transparency``; 0 for LVCA's ω, None when no
        record says); ``completion_rate``
        (fraction of all robots that reached their goal);
        ``completion_time_mean`` (s, over the robots that did);
        ``force_mean`` (N, mean over runs of the mean |force|); ``robot_runs``
        (robots times runs) and ``stalled`` (robot runs the run summary calls
        stalled, over the runs whose summary says; None when none does). A
        figure with no data is None.
    """
    by_method: dict[str, list[dict]] = {}
    seen: set = set()
    for r in records:
        key = (r["episode"], r["method"])
        if key in seen:
            continue
        seen.add(key)
        by_method.setdefault(r["method"], []).append(r)
    order = [m for m in FILTER_METHODS if m in by_method] + sorted(set(by_method) - set(FILTER_METHODS))
    rows = []
    for method in order:
        all_runs = by_method[method]
        runs = [r for r in all_runs if r.get("error") is None]
        n = len(runs)
        hits = sum(bool(r["collided"]) for r in runs)
        robot_times = [t for r in runs for t in r["completion_times"]]
        reached = [t for t in robot_times if t is not None]
        separations = [r["min_separation"] for r in runs if r["min_separation"] is not None]
        omega_max = [r["transparency"]["omega_max"] for r in runs if r["transparency"]["omega_max"] is not None]
        # records written before the filter's own figures have none: they count in none of them
        own = [r["filter_transparency"] for r in runs if isinstance(r.get("filter_transparency"), dict)]
        own_omega_max = [f["omega_max"] for f in own if f.get("omega_max") is not None]
        stalls = [len(r["stalled_robots"]) for r in runs if r.get("stalled_robots") is not None]
        contacts = [r["obstacle_contacts"] for r in runs if r.get("obstacle_contacts") is not None]
        clearances = [r["obstacle_clearance"]["min"] for r in runs
                      if (r.get("obstacle_clearance") or {}).get("min") is not None]
        rows.append({
            "method": method,
            "episodes": n,
            "errors": sum(status(r) == "error" for r in all_runs),
            "hung": sum(status(r) == "hung" for r in all_runs),
            "collisions": hits,
            "collision_rate": hits / n if n else None,
            "collision_ci": list(wilson_interval(hits, n)) if n else None,
            "overlap_events": sum(r["overlap_events"] or 0 for r in runs),
            "max_depth": max((r["max_depth"] or 0.0 for r in runs), default=None),
            "obstacle_runs": sum(c["events"] > 0 for c in contacts) if contacts else None,
            "obstacle_contacts": sum(c["events"] for c in contacts) if contacts else None,
            "obstacle_max_depth": max((c["max_depth"] or 0.0 for c in contacts), default=None),
            "obstacle_clearance_mean": _mean(clearances),
            "obstacle_clearance_worst": min(clearances, default=None),
            "min_separation_mean": _mean(separations),
            "min_separation_worst": min(separations, default=None),
            "omega_rms_mean": _mean(r["transparency"]["omega_rms"] for r in runs),
            "omega_max_worst": max(omega_max, default=None),
            "v_rms_mean": _mean(r["transparency"]["v_rms"] for r in runs),
            "filter_omega_rms_mean": _mean(f.get("omega_rms") for f in own),
            "filter_omega_max_worst": max(own_omega_max, default=None),
            "filter_v_rms_mean": _mean(f.get("v_rms") for f in own),
            "completion_rate": len(reached) / len(robot_times) if robot_times else None,
            "completion_time_mean": _mean(reached),
            "force_mean": _mean(r["force"]["mean_abs"] for r in runs),
            "robot_runs": len(robot_times),
            "stalled": sum(stalls) if stalls else None,
        })
    return rows


#: Columns of :func:`format_table`: heading, row key, format.
TABLE_COLUMNS = (
    ("method", "method", "{}"),
    ("episodes", "episodes", "{}"),
    ("collisions", "collisions", "{}"),
    ("collision rate [95 % CI]", None, None),
    ("min sep. mean (m)", "min_separation_mean", "{:.3f}"),
    ("min sep. worst (m)", "min_separation_worst", "{:.3f}"),
    ("obstacle contacts", "obstacle_contacts", "{}"),
    ("obstacle depth (m)", "obstacle_max_depth", "{:.3f}"),
    ("obstacle clearance worst (m)", "obstacle_clearance_worst", "{:.3f}"),
    ("filter ω RMS mean (rad/s)", "filter_omega_rms_mean", "{:.4f}"),
    ("filter ω max worst (rad/s)", "filter_omega_max_worst", "{:.3f}"),
    ("filter v RMS mean (m/s)", "filter_v_rms_mean", "{:.4f}"),
    ("end-to-end ω RMS mean (rad/s)", "omega_rms_mean", "{:.4f}"),
    ("end-to-end ω max worst (rad/s)", "omega_max_worst", "{:.3f}"),
    ("end-to-end v RMS mean (m/s)", "v_rms_mean", "{:.4f}"),
    ("completion", "completion_rate", "{:.1%}"),
    ("completion time (s)", "completion_time_mean", "{:.1f}"),
    ("force mean (N)", "force_mean", "{:.3f}"),
    ("stalled", "stalled", "{}"),
    ("errors", "errors", "{}"),
    ("hung", "hung", "{}"),
)


def format_table(rows: list[dict]) -> str:
    """The rows of :func:`aggregate` as a Markdown table (readable in a terminal too)."""
    cells = []
    for row in rows:
        line = []
        for _, key, fmt in TABLE_COLUMNS:
            if key is None:
                rate, ci = row["collision_rate"], row["collision_ci"]
                line.append("–" if rate is None else f"{rate:.1%} [{ci[0]:.1%}, {ci[1]:.1%}]")
            else:
                value = row[key]
                line.append("–" if value is None else fmt.format(value))
        cells.append(line)
    heads = [h for h, _, _ in TABLE_COLUMNS]
    widths = [max(len(h), *(len(c[j]) for c in cells)) if cells else len(h) for j, h in enumerate(heads)]

    def fmt_line(values):
        return "| " + " | ".join(v.ljust(w) if j == 0 else v.rjust(w)
                                 for j, (v, w) in enumerate(zip(values, widths))) + " |"

    sep = "|" + "|".join("-" * (w + 1) + ":" if j else ":" + "-" * (w + 1) for j, w in enumerate(widths)) + "|"
    return "\n".join([fmt_line(heads), sep, *(fmt_line(c) for c in cells)])


#: CSV columns: the keys of :func:`aggregate`'s rows, the interval split in two.
CSV_COLUMNS = ("method", "episodes", "errors", "hung", "collisions", "collision_rate", "collision_ci_low",
               "collision_ci_high", "overlap_events", "max_depth", "obstacle_runs", "obstacle_contacts",
               "obstacle_max_depth", "obstacle_clearance_mean", "obstacle_clearance_worst", "min_separation_mean",
               "min_separation_worst", "omega_rms_mean", "omega_max_worst", "v_rms_mean", "filter_omega_rms_mean",
               "filter_omega_max_worst", "filter_v_rms_mean", "completion_rate", "completion_time_mean",
               "force_mean", "robot_runs", "stalled")


def format_csv(rows: list[dict]) -> str:
    """The rows of :func:`aggregate` as CSV, full precision, an empty cell for no data.
    Units: m (max_depth, obstacle_max_depth, obstacle_clearance_*, min_separation_*), rad/s (omega_*,
    filter_omega_*), m/s (v_rms_mean, filter_v_rms_mean), s, N."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for row in rows:
        ci = row["collision_ci"] or (None, None)
        flat = dict(row, collision_ci_low=ci[0], collision_ci_high=ci[1])
        writer.writerow(["" if flat[k] is None else flat[k] for k in CSV_COLUMNS])
    return out.getvalue()


def hung_runs(records: Iterable[dict]) -> list[str]:
    """One line per hung run, by episode and method: who hung, in which call, when (s)."""
    out, seen = [], set()
    for r in sorted(records, key=lambda r: (r["episode"], r["method"])):
        key = (r["episode"], r["method"])
        if key in seen or status(r) != "hung":
            continue
        seen.add(key)
        out.append(f"episode {r['episode']} / {r['method']}: {describe_hang(r.get('hung'))}")
    return out


def describe_hang(hung: dict | None) -> str:
    """``robot 'r1' (FMU Plant.fmu) did not return from doStep at t = 0.5 s (step_timeout 10 s)``."""
    if not hung or hung.get("robot") is None:
        t = None if not hung else hung.get("t")
        who = f"unit {hung['unit']!r} did not return from {hung.get('call')}" if hung and hung.get("unit") \
            else "the run stopped answering"
        return who + ("" if t is None else f" at t = {t:.6g} s")
    return (f"robot {hung.get('robot')!r} (FMU {Path(str(hung.get('fmu'))).name}) did not return from "
            f"{hung.get('call')} at t = {hung.get('t'):.6g} s (step_timeout {hung.get('step_timeout'):g} s)")


def table_paths(results: str | Path) -> tuple[Path, Path]:
    """The Markdown and CSV tables of a results file: ``results.md``, ``results.csv`` beside it."""
    results = Path(results)
    return results.with_suffix(".md"), results.with_suffix(".csv")


def write_tables(results: str | Path, records: list[dict], total: int, note: str = "") -> tuple[Path, Path]:
    """Write the aggregate of ``records`` (``total`` tasks wanted) beside ``results``, each file
    replaced whole (a reader never sees half a table). Returns the two paths."""
    rows = aggregate(records)
    md, csv_path = table_paths(results)
    done = len({(r["episode"], r["method"]) for r in records})
    text = (f"# lvca sweep: {Path(results).name}\n\n{done} of {total} tasks"
            f"{f' ({note})' if note else ''}.\n\n{format_table(rows)}\n")
    hung = hung_runs(records)
    if hung:
        text += "\n## Hung runs\n\n" + "\n".join(f"- {line}" for line in hung) + "\n"
    _replace(md, text)
    _replace(csv_path, format_csv(rows))
    return md, csv_path


def _replace(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
