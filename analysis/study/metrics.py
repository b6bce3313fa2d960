"""A study's manifest, and each participant's metrics of its own robot in each analysed trial.

The definitions are docs/study.md's "Report". A participant's robot in a trial is its seat
in the trial's ``participants`` (robot -> participant). What summary.json holds per robot
is taken from it (arrival, contacts, per-pair separation: every step, also where the rows
are thinned); what it holds only for all robots together is computed from the trial's
recorded rows (:func:`orchestrator.output.read_signals`): the cut integral, the force's RMS
and peak, the steering reversals.

A trial that is not done (the manifest's status), or whose run did not finish (summary.json's
status other than completed or ended), or whose folder cannot be read, is *missing*: it
gives no row, and the report lists it with the reason.
"""
from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from orchestrator.output import read_signals, read_summary
from orchestrator.summary import robot_contact_events, robot_min_separation

from ..errors import AnalysisError

__all__ = ["StudyReportError", "Row", "Missing", "Collected", "METRICS", "DEAD_BAND", "load_manifest",
           "steering_reversals", "cut_integral", "robot_metrics", "answer_metrics", "collect"]

MANIFEST = "study.json"
FORMAT = "lvca-study/1"
#: summary.json statuses of a run that went to its end: t_end, or its operators ended it (live)
FINISHED = ("completed", "ended")
#: rad/s, the dead band of the steering reversals: omega_ref must pass beyond ±DEAD_BAND on the other side
DEAD_BAND = 0.05
#: The metrics of a robot in a trial, in the report's order: name -> what it is (the unit is in the name).
METRICS: dict[str, str] = {
    "completion_time_s": "time from t = 0 until the robot first came within goal_tolerance of its goal, "
                         "censored at t_end when it never did",
    "arrived": "1 when the robot reached its goal before t_end, else 0",
    "contacts_robot": "footprint-overlap events with other robots (contiguous stretches of overlap, each pair)",
    "contacts_obstacle": "footprint-contact events with the static obstacles",
    "min_separation_m": "smallest footprint gap to any other robot (centre distance minus both footprint radii; "
                        "negative: overlap)",
    "obstacle_clearance_m": "smallest footprint clearance to an obstacle (scenarios with obstacles)",
    "cut_integral_m": "∫|v_ref − v_new| dt, the distance the filter took off the operator's command",
    "force_rms_N": "RMS of the force column from start_delay on",
    "force_peak_N": "largest |force| from start_delay on",
    "steering_reversals": f"sign changes of omega_ref beyond a dead band of ±{DEAD_BAND} rad/s, with hysteresis",
    "tlx": "NASA-TLX score, 0-100 (raw or weighted, as the protocol asked)",
}


class StudyReportError(AnalysisError):
    """The study folder cannot be reported on: no or a bad manifest."""


@dataclass(frozen=True)
class Row:
    """One line of results.csv."""

    participant: str
    group: int
    condition: str
    position: int
    trial: str
    metric: str
    value: float


@dataclass(frozen=True)
class Missing:
    """An analysed trial that gave no row, and why."""

    trial: str
    group: int
    condition: str
    position: int
    participants: tuple[str, ...]
    status: str
    reason: str


@dataclass
class Collected:
    """Everything the report is made of: the manifest, the rows, the missing trials, the items' texts,
    how many answers there were (of those expected; of missing trials, left out), and the answer
    files that could not be read."""

    manifest: dict
    rows: list[Row] = field(default_factory=list)
    missing: list[Missing] = field(default_factory=list)
    items: dict[str, str] = field(default_factory=dict)
    answers: int = 0
    answers_expected: int = 0
    answers_left_out: int = 0
    problems: list[str] = field(default_factory=list)


def load_manifest(study_dir: Path) -> dict:
    """``study_dir/study.json``, checked for the keys the report reads.

    Raises
    ------
    StudyReportError
        It is missing, unreadable, of another format, or lacks a key; the message names it.
    """
    path = Path(study_dir) / MANIFEST
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise StudyReportError(f"{path} does not exist: give the folder `lvca study PROTOCOL --out DIR` "
                               "wrote") from None
    except (OSError, ValueError) as exc:
        raise StudyReportError(f"{path} cannot be read as JSON ({exc}); it is written by `lvca study`, "
                               "run it again into a new --out if the file was damaged") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        got = manifest.get("format") if isinstance(manifest, dict) else type(manifest).__name__
        raise StudyReportError(f"{path}: format = {got!r}, this report reads {FORMAT!r}")
    for key in ("conditions", "trials"):
        if not isinstance(manifest.get(key), list):
            raise StudyReportError(f"{path}: {key!r} = {manifest.get(key)!r}, expected a list")
    for i, trial in enumerate(manifest["trials"]):
        for key in ("id", "group", "position", "condition", "participants", "folder", "status"):
            if key not in trial:
                raise StudyReportError(f"{path}: trials[{i}] has no {key!r}; the manifest is written by "
                                       "`lvca study`, which gives each trial " + "id, group, position, condition, "
                                       "participants, folder and status")
    return manifest


def steering_reversals(omega_ref: np.ndarray, band: float = DEAD_BAND) -> int:
    """Sign changes of ``omega_ref`` (rad/s) beyond ±``band`` rad/s: a reversal is counted when the
    command passes beyond the band on the side opposite to the last side it passed beyond
    (hysteresis: a wobble inside the band, or back into it and out on the same side, is none)."""
    w = np.asarray(omega_ref, dtype=float)
    side = np.sign(w[np.abs(w) > band])
    return int(np.count_nonzero(side[1:] != side[:-1]))


def cut_integral(time: np.ndarray, v_ref: np.ndarray, v_new: np.ndarray) -> float:
    """∫|v_ref − v_new| dt (m) over the rows at ``time`` (s), each row's gap held until the next
    (the commands are held over the step: a rectangle rule on the recorded grid, h per row
    when every step is recorded); the last row's gap, after the run, counts for nothing."""
    t = np.asarray(time, dtype=float)
    gap = np.abs(np.asarray(v_ref, dtype=float) - np.asarray(v_new, dtype=float))
    return float(np.sum(gap[:-1] * np.diff(t))) if len(t) > 1 else 0.0


def _start_delay(folder: Path) -> float:
    """The trial's start_delay (s), from its scenario.toml (the scenario with the condition applied)."""
    from orchestrator.scenario.keys import TOP_KEYS

    try:
        doc = tomllib.loads((folder / "scenario.toml").read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError):
        # a scenario given as a dict has no file: the default, as the run took it
        return float(TOP_KEYS["start_delay"].default)
    return float(doc.get("start_delay", TOP_KEYS["start_delay"].default))


def robot_metrics(folder: Path, robot: str, summary: dict | None = None,
                  signals: dict[str, np.ndarray] | None = None) -> dict[str, float]:
    """The metrics of :data:`METRICS` (but tlx) of ``robot`` in the run folder ``folder``.

    A robot without a goal has no completion time and no ``arrived``; a robot alone no
    ``min_separation_m``; a scenario without obstacles no ``obstacle_clearance_m``.

    Raises
    ------
    KeyError
        The summary or the signals do not name ``robot``.
    """
    folder = Path(folder)
    s = read_summary(folder) if summary is None else summary
    sig = read_signals(folder) if signals is None else signals
    if robot not in s.get("robots", {}):
        raise KeyError(f"summary.json names no robot {robot!r} (robots: {', '.join(s.get('robots', {}))})")
    r = s["robots"][robot]
    out: dict[str, float] = {}
    if r.get("goal") is not None:
        reached = r.get("completion_time")
        out["completion_time_s"] = float(s["t_end"]) if reached is None else float(reached)
        out["arrived"] = 0 if reached is None else 1
    out["contacts_robot"] = robot_contact_events(s, robot)
    out["contacts_obstacle"] = int((r.get("obstacle_contacts") or {}).get("events", 0))
    sep = robot_min_separation(s, robot)  # a large fleet's summary lists 100 pairs: the robot's own figure
    if sep is not None:
        out["min_separation_m"] = float(sep)
    clearance = (r.get("obstacle_clearance") or {}).get("min")
    if clearance is not None:
        out["obstacle_clearance_m"] = float(clearance)
    cols = {name: f"{robot}.{name}" for name in ("v_ref", "v_new", "omega_ref", "force")}
    absent = [c for c in cols.values() if c not in sig]
    if absent:
        raise KeyError(f"the signals hold no column {', '.join(absent)}")
    t = sig["time"]
    out["cut_integral_m"] = cut_integral(t, sig[cols["v_ref"]], sig[cols["v_new"]])
    sd = _start_delay(folder)
    active = t >= sd - 1e-9 * max(1.0, sd)  # the summary's own test of a row from start_delay on
    force = sig[cols["force"]][active]
    if force.size:
        out["force_rms_N"] = float(np.sqrt(np.mean(force**2)))
        out["force_peak_N"] = float(np.max(np.abs(force)))
    out["steering_reversals"] = steering_reversals(sig[cols["omega_ref"]])
    return out


def answer_metrics(path: Path) -> dict[str, float]:
    """``tlx`` and ``item1``.. of one stored answer (``questionnaires/<trial>/<participant>.json``).

    Raises
    ------
    ValueError
        The file is not an answer as ``lvca study`` stores it; the message says what is wrong.
    """
    try:
        answer = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise ValueError(f"{path} cannot be read ({exc})") from None
    if not isinstance(answer, dict):
        raise ValueError(f"{path} holds {type(answer).__name__}, not an answer object")
    out: dict[str, float] = {}
    score = answer.get("tlx_score")
    if score is not None:
        if isinstance(score, bool) or not isinstance(score, (int, float)) or not 0 <= score <= 100:
            raise ValueError(f"{path}: tlx_score = {score!r}, expected a number 0-100")
        out["tlx"] = float(score)
    for i, item in enumerate(answer.get("items") or [], start=1):
        value = item.get("value") if isinstance(item, dict) else None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{path}: items[{i - 1}] = {item!r}, expected {{\"text\", \"value\": number}}")
        out[f"item{i}"] = value
    return out


def _item_texts(manifest: dict) -> dict[str, str]:
    items = (manifest.get("questionnaire") or {}).get("items") or []
    return {f"item{i}": (it.get("text", "") if isinstance(it, dict) else str(it)) for i, it in enumerate(items, 1)}


def _asks(manifest: dict) -> bool:
    """Whether the study's trials end with a questionnaire (a pilot's never do)."""
    q = manifest.get("questionnaire") or {}
    return not manifest.get("pilot") and (q.get("tlx", "none") != "none" or bool(q.get("items")))


def _why_missing(study_dir: Path, trial: dict) -> tuple[str, str] | None:
    """(status, reason) of a trial that gives no row, None for one that does."""
    if trial["status"] != "done":
        return trial["status"], {"pending": "not run yet", "running": "still running, or its process died",
                                 "failed": "the run failed", "interrupted": "the run was interrupted"
                                 }.get(trial["status"], "not done")
    folder = study_dir / trial["folder"]
    summary = read_summary(folder)
    if summary is None:
        return "done", f"{folder} holds no readable summary.json"
    if summary.get("status") not in FINISHED:
        err = (summary.get("error") or {}).get("message")
        return "done", f"its run's status is {summary.get('status')!r}" + (f": {err}" if err else "")
    return None


def collect(study_dir: Path) -> Collected:
    """Every analysed trial's rows (practice trials are left out), and the missing trials."""
    study_dir = Path(study_dir)
    manifest = load_manifest(study_dir)
    out = Collected(manifest, items=_item_texts(manifest))
    asks = _asks(manifest)
    for trial in manifest["trials"]:
        seats = trial["participants"]
        base = dict(group=int(trial["group"]), condition=str(trial["condition"]), position=int(trial["position"]),
                    trial=str(trial["id"]))
        why = _why_missing(study_dir, trial)
        rows: list[Row] = []
        if why is None:
            folder = study_dir / trial["folder"]
            try:
                summary, signals = read_summary(folder), read_signals(folder)
                for robot, participant in seats.items():
                    for metric, value in robot_metrics(folder, robot, summary, signals).items():
                        rows.append(Row(str(participant), metric=metric, value=value, **base))
            except (OSError, ValueError, KeyError) as exc:
                why = ("done", f"{folder} cannot be read: {exc.args[0] if isinstance(exc, KeyError) else exc}")
        if why is not None:
            out.missing.append(Missing(base["trial"], base["group"], base["condition"], base["position"],
                                       tuple(map(str, seats.values())), *why))
            # a missing trial is missing whole: its answers, if any, give no row either
            out.answers_left_out += sum((study_dir / "questionnaires" / base["trial"] / f"{p}.json").exists()
                                        for p in seats.values())
            continue
        out.rows += rows
        for participant in seats.values():
            path = study_dir / "questionnaires" / base["trial"] / f"{participant}.json"
            out.answers_expected += asks
            if not path.exists():
                continue
            try:
                answers = answer_metrics(path)
            except ValueError as exc:
                out.problems.append(str(exc))
                continue
            out.answers += 1
            out.rows += [Row(str(participant), metric=m, value=v, **base) for m, v in answers.items()]
    return out
