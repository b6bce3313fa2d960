"""Running a study's trials into ``DIR`` (``lvca study``), and resuming one.

Order of work (:func:`run_study`):

1. open ``DIR``: a new manifest, or the one there when it holds the same study
   (:func:`orchestrator.study.manifest.open_study` refuses another);
2. build every trial's scenario (the condition's ``set``, the layout from the trial's seed,
   a pilot's operators) and load it, before any trial runs: a problem is the protocol's;
3. for each trial in run order (:func:`orchestrator.study.design.run_order`) that is not done:
   move an unfinished folder of an earlier attempt aside (``<folder>.attempt-N``, never
   overwritten), mark the trial running, run it into ``DIR/<folder>`` (a pilot through
   :func:`orchestrator.run.run_to_folder`, a live study through
   :func:`orchestrator.live.trial.run_trial_live`), and mark it done, failed or interrupted.

Nothing is written outside ``DIR``. A Ctrl-C ends the study with the manifest naming the
interrupted trial; the next ``lvca study`` runs that trial again.
"""
from __future__ import annotations

import datetime
import json
import os
import signal
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import OutputError, Problem, ScenarioError, Terminated
from ..master import Interrupted
from ..output.folder import write_atomic
from . import design, manifest as mf
from ..scenario.layouts import LayoutError
from .conditions import SetError, apply_set, label, load_applied
from .pilot import apply_pilot, participant_parameters
from .protocol import Protocol, ProtocolError

#: exit statuses: every trial done, a trial failed, invalid options (the server cannot listen), Ctrl-C
OK, FAILED, INVALID, INTERRUPTED = 0, 1, 2, 130
#: for tests only: "N:KILL" or "N:INT" sends the study itself SIGKILL or SIGINT during the N-th
#: trial it runs (1-based, in this invocation), once that trial has computed its first rows
TEST_SIGNAL_ENV = "LVCA_STUDY_TEST_SIGNAL"


@dataclass
class LiveOptions:
    """How a live study serves its stations (as ``lvca live``'s options)."""

    host: str = "127.0.0.1"
    port: int = 8765
    token: str | None = None
    allow_origins: list[str] = field(default_factory=list)
    state_rate: float = 50.0
    #: start each trial once every seat is taken, instead of on Enter
    auto_start: bool = False
    #: ``on_listen(host, port)`` each time a trial's server listens (a program driving the stations)
    on_listen: Callable[[str, int], None] | None = None


def trial_scenarios(protocol: Protocol, manifest: dict) -> dict:
    """Every trial's Scenario, by trial id; raises :class:`ProtocolError` naming every problem."""
    pilot = bool(manifest["pilot"])
    parameters = manifest.get("pilot_operators") or {}
    out, problems, seen = {}, [], set()
    for trial in design.run_order(manifest):
        c = protocol.condition(trial["condition"])
        where = label(c.index, c.name)
        try:
            raw = apply_set(protocol.scenario_raw, c.set, trial["seed"], protocol.scenario_path.parent)
        except (SetError, LayoutError) as exc:  # the dry load saw the study seed's draw only
            problems.append(_problem(protocol, f"{where} set", c.set, f"trial {trial['id']}: {exc}"))
            continue
        if pilot:
            raw = apply_pilot(raw, trial["participants"], parameters, protocol.participants, trial["seed"])
        scenario, found = load_applied(raw, c.set, protocol.scenario_path, str(protocol.path), where)
        for p in found:
            if str(p) not in seen:
                seen.add(str(p))
                problems.append(p)
        if scenario is not None:
            if pilot and (live := _live_others(scenario, protocol.seats)):
                problems.append(_problem(protocol, "study.seats", len(protocol.seats),
                                         f"robot(s) {', '.join(live)} of the scenario have a live operator and no "
                                         "seat: a pilot runs no server; give more seats, or those robots a "
                                         "modelled operator"))
                break
            out[trial["id"]] = scenario
    if problems:
        raise ProtocolError(problems)
    return out


def _problem(protocol, key, value, message):
    return Problem(str(protocol.path), key, value, message)


def _live_others(scenario, seats: list[str]) -> list[str]:
    from ..operators import live_robots

    return [n for n in live_robots(scenario) if n not in seats]


def _move_aside(out: Path, trial: dict) -> str | None:
    """Move an earlier attempt's folder of ``trial`` to ``<folder>.attempt-N``; its relative path, or None."""
    folder = out / trial["folder"]
    if not os.path.lexists(folder):
        return None
    n = 1
    while os.path.lexists(f"{folder}.attempt-{n}"):
        n += 1
    aside = Path(f"{folder}.attempt-{n}")
    try:
        os.rename(folder, aside)
    except OSError as exc:
        raise OutputError(exc.errno, f"cannot move the unfinished trial folder {folder} aside to {aside}: "
                                     f"{exc.strerror}; make {out} writable") from exc
    return aside.relative_to(out).as_posix()


def _result_line(summary: dict) -> str:
    robots = summary.get("robots") or {}
    arrived = sum(1 for r in robots.values() if r.get("completion_time") is not None)
    contacts = (summary.get("footprint_overlaps") or {}).get("events", 0)
    contacts += ((summary.get("obstacles") or {}).get("contacts") or {}).get("events", 0)
    return f"{arrived} arrived, {contacts} contact{'s' if contacts != 1 else ''}"


class _TestSignal:
    """The progress callback of :data:`TEST_SIGNAL_ENV` (tests only): a signal at a known point."""

    def __init__(self, spec: str):
        number, _, name = spec.partition(":")
        self.number, self.signum = int(number), {"KILL": signal.SIGKILL, "INT": signal.SIGINT}[name]
        self.count, self.sent = 0, False

    def progress(self):
        self.count += 1
        if self.count != self.number:
            return None

        def fire(k: int, n: int) -> None:
            if k > 0 and not self.sent:
                self.sent = True
                os.kill(os.getpid(), self.signum)
        return fire


def _write_answer(out: Path, trial: dict, participant: str, robot: str, answer: dict) -> None:
    folder = out / "questionnaires" / trial["id"]
    folder.mkdir(parents=True, exist_ok=True)
    body = {"participant": participant, "trial": trial["id"], "robot": robot, "condition": trial["condition"],
            "submitted": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"), **answer}
    write_atomic(folder / f"{participant}.json", json.dumps(body, indent=2))


def run_study(protocol: Protocol, out: Path, *, pilot: bool, live: LiveOptions | None = None,
              log=None, stdin=None, quiet: bool = False) -> int:
    """Run (or resume) the study of ``protocol`` into ``out``; return the exit status.

    Raises :class:`~orchestrator.study.manifest.StudyRefused` when ``out`` holds another study and
    :class:`ProtocolError` when a trial's scenario does not load (nothing has run then).
    """
    log = sys.stderr if log is None else log
    out = Path(out)
    parameters = participant_parameters(protocol.participants, protocol.seed) if pilot else None
    manifest, resumed = mf.open_study(out, protocol, pilot, parameters)
    scenarios = trial_scenarios(protocol, manifest)
    out.mkdir(parents=True, exist_ok=True)
    order = design.run_order(manifest)
    if resumed:
        done = sum(1 for t in order if t["status"] == "done")
        print(f"lvca study: resuming {out}: {done} of {len(order)} trials done", file=log, flush=True)
    manifest["status"], manifest["interrupted"] = "running", None
    mf.save(out, manifest)
    study = _Study(protocol, manifest, scenarios, out, pilot, live or LiveOptions(), log, stdin, quiet)
    try:
        for trial in order:
            if trial["status"] != "done":
                code = study.trial(trial)
                if code is not None:
                    return code
    except KeyboardInterrupt:  # between the steps of a trial's run: outside its guard
        return study.interrupted()
    manifest["status"] = "done"
    mf.save(out, manifest)
    n_trials, n_practice = len(manifest["trials"]), len(manifest["practice"])
    practice = f" and {plural(n_practice, 'practice trial')}" if n_practice else ""
    print(f"lvca study: {plural(n_trials, 'trial')}{practice} done in {out}; `lvca study report {out}` writes the "
          "results", file=log, flush=True)
    return OK


def plural(n: int, word: str) -> str:
    """``n`` and ``word``, with an s unless n is 1."""
    return f"{n} {word}{'' if n == 1 else 's'}"


class _Study:
    """One invocation's run through the trials: each trial's run and its record in the manifest."""

    def __init__(self, protocol, manifest, scenarios, out, pilot, live, log, stdin, quiet):
        self.protocol, self.manifest, self.scenarios, self.out = protocol, manifest, scenarios, out
        self.pilot, self.live, self.log, self.quiet = pilot, live, log, quiet
        self.notes = _Notes(log)
        self.keys = None if pilot else _Keys(stdin or sys.stdin, log)
        self.announce = _announcer(live, log)
        self.hook = _TestSignal(os.environ[TEST_SIGNAL_ENV]) if os.environ.get(TEST_SIGNAL_ENV) else None
        self.current: dict | None = None

    def _say(self, text: str, **kw) -> None:
        print(text, file=self.log, flush=True, **kw)

    def trial(self, trial: dict) -> int | None:
        """Run ``trial`` and record it; the study's exit status when it must stop, else None."""
        self.current = trial
        m, out = self.manifest, self.out
        practice = trial.get("practice", False)
        listed = m["practice"] if practice else m["trials"]
        kind, number, total = "practice" if practice else "trial", listed.index(trial) + 1, len(listed)
        head = (f"{kind} {number}/{total}: group {trial['group']}, "
                + ("" if practice else f"position {trial['position']}, ") + f"condition {trial['condition']}")
        aside = _move_aside(out, trial)
        if aside is not None:
            trial.setdefault("attempts", []).append(aside)
            self._say(f"lvca study: {trial['folder']} holds an unfinished attempt: moved to {aside}")
        trial["status"] = "running"
        mf.save(out, m)
        progress = self.hook.progress() if self.hook else None
        try:
            if self.pilot:
                from ..run import run_to_folder

                self._say(f"{head} ...", end=" ")
                result, summary = run_to_folder(self.scenarios[trial["id"]], out / trial["folder"],
                                                progress=progress, guard=True, log=self.notes)
            else:
                result, summary = _run_live(self.protocol, m, trial, self.scenarios[trial["id"]], out,
                                            f"{kind} {number} of {total}", self.live, self.log, self.keys,
                                            self.announce, self.quiet, progress)
        except (OutputError, ScenarioError) as exc:  # the folder or the server refused, before the run
            return self._failed(trial, exc)
        trial["run_status"] = summary.get("status")
        asked = (summary.get("study") or {}).get("questionnaire")
        if asked is not None:  # a live trial: "every seat answered" | "skipped" | "interrupted" | "none"
            trial["questionnaire"] = asked
        if result.error is None:
            return self._done(trial, head, summary, asked)
        if isinstance(result.error, (Interrupted, Terminated)):
            trial["status"], m["status"], m["interrupted"] = "interrupted", "interrupted", trial["id"]
            mf.save(out, m)
            self.notes.show()
            self._say(f"interrupted\nlvca study: {trial['id']} interrupted ({result.error}); `lvca study` with the "
                      f"same protocol and --out {out} runs it again")
            return INTERRUPTED if isinstance(result.error, Interrupted) else 128 + result.error.signum
        if not self.pilot:
            from ..live.session import ListenError

            if isinstance(result.error, ListenError):  # nothing ran: the address is the options' fault
                self._failed(trial, result.error)
                return INVALID
        return self._failed(trial, result.error)

    def _done(self, trial: dict, head: str, summary: dict, asked: str | None) -> int | None:
        m = self.manifest
        trial["status"] = "done"
        stop = asked == "interrupted"  # Ctrl-C while the answers came: the run is done, the study stops
        if stop:
            m["status"], m["interrupted"] = "interrupted", trial["id"]
        mf.save(self.out, m)
        self._say(f"{'' if self.pilot else head + ' ... '}done, {_result_line(summary)}"
                  + (f", questionnaires: {asked}" if asked not in (None, "none") else ""))
        self.notes.show()
        if stop:
            self._say(f"lvca study: interrupted (Ctrl-C) while {trial['id']}'s questionnaires were answered: the "
                      f"answers given are kept; `lvca study` with the same protocol and --out {self.out} goes on "
                      "with the next trial")
            return INTERRUPTED
        return None

    def _failed(self, trial: dict, error: BaseException) -> int:
        trial["status"], self.manifest["status"] = "failed", "failed"
        mf.save(self.out, self.manifest)
        self.notes.show()
        self._say(f"failed\nlvca study: {trial['id']} failed: {error}\nlvca study: its folder "
                  f"{self.out / trial['folder']} says more; run `lvca study` again to retry it")
        return FAILED

    def interrupted(self) -> int:
        """A Ctrl-C outside a run's guard: the trial under way is marked interrupted."""
        m, current = self.manifest, self.current
        if current is not None and current["status"] == "running":
            current["status"], m["interrupted"] = "interrupted", current["id"]
        m["status"] = "interrupted"
        mf.save(self.out, m)
        during = f" during {current['id']}" if current is not None else ""
        self._say(f"\nlvca study: interrupted (Ctrl-C){during}; `lvca study` with the same protocol and --out "
                  f"{self.out} resumes")
        return INTERRUPTED


class _Notes:
    """The log a pilot trial's run writes into: its notes (``lvca: note: ...``, the same in every trial of
    a study) are shown after the trial's line, each once per study; anything else (a warning, what the
    run's guard says on Ctrl-C) goes to the log at once."""

    NOTE = "lvca: note: "

    def __init__(self, log):
        self.log, self.partial, self.notes, self.seen = log, "", [], set()

    def write(self, text: str) -> int:
        self.partial += text
        *lines, self.partial = self.partial.split("\n")
        for line in lines:
            if line.startswith(self.NOTE):
                self.notes.append(line)
            else:
                print(line, file=self.log, flush=True)
        return len(text)

    def flush(self) -> None:
        pass

    def show(self) -> None:
        if self.partial:
            self.write("\n")
        for line in self.notes:
            if line not in self.seen:
                self.seen.add(line)
                print(line, file=self.log)
        self.notes = []
        self.log.flush()


def _run_live(protocol, manifest, trial, scenario, out, trial_label, live: LiveOptions, log, keys, announce,
              quiet, progress):
    """One live trial: announce it, wait for the experimenter (Enter) or the seats (--auto-start), run it,
    and store each participant's answers; Enter after the run skips the answers not given."""
    from ..live.trial import run_trial_live

    seats = dict(trial["participants"])
    print(f"\n{trial_label} ({trial['id']}): group {trial['group']}, condition {trial['condition']}", file=log)
    for robot, participant in seats.items():
        print(f"  {robot} — {participant}", file=log)
    asks = protocol.asks and not trial.get("practice", False)
    start = None if live.auto_start else threading.Event()
    skip = threading.Event()
    then = "; after the run, Enter skips the questionnaires not yet answered" if asks else ""
    print(("starting once every seat is taken" if start is None else "press Enter to start") + then,
          file=log, flush=True)
    keys.expect([e for e in (start, skip) if e is not None])

    def on_answer(participant: str, robot: str, answer: dict) -> None:
        _write_answer(out, trial, participant, robot, answer)

    if progress is None and not quiet:
        from ..progress import LateProgress

        progress = LateProgress(scenario.h)
    try:
        return run_trial_live(scenario, out / trial["folder"], seats=seats,
                              trial={"id": trial["id"], "label": trial_label, "group": trial["group"],
                                     "position": trial["position"], "practice": trial.get("practice", False)},
                              questionnaire=manifest["questionnaire"] if asks else None, on_answer=on_answer,
                              host=live.host, port=live.port, token=live.token, allow_origins=live.allow_origins,
                              state_rate=live.state_rate, progress=progress, announce=announce,
                              start=start, skip=skip, guard=True, log=log)
    finally:
        keys.expect([])
        if hasattr(progress, "close"):
            progress.close()


class _Keys:
    """The experimenter's Enter key: one thread reads stdin's lines for the whole study, and each line
    sets the next of the Events the current trial expects (start, then skip); lines typed while no
    trial expects one are dropped."""

    def __init__(self, stdin, log):
        self.stdin, self.log = stdin, log
        self._events: list[threading.Event] = []
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def expect(self, events: list[threading.Event]) -> None:
        with self._lock:
            self._events = list(events)
            closed = self.closed
        if events and closed:
            self._closed_note()
        if events and self._thread is None:
            self._thread = threading.Thread(target=self._read, name="lvca-study-keys", daemon=True)
            self._thread.start()

    closed = False

    def _closed_note(self) -> None:
        print("lvca study: stdin is closed: Enter can no longer start a trial nor skip its questionnaires; "
              "stop with Ctrl-C and use --auto-start", file=self.log, flush=True)

    def _read(self) -> None:
        while True:
            try:
                line = self.stdin.readline()
            except (OSError, ValueError):  # a closed or unreadable stdin: as at its end
                line = ""
            with self._lock:
                if not line:
                    self.closed = True
                    waiting = any(not e.is_set() for e in self._events)
                else:
                    pending = [e for e in self._events if not e.is_set()]
                    if pending:
                        pending[0].set()
            if not line:
                if waiting:
                    self._closed_note()
                return


def _announcer(live: LiveOptions, log):
    said: set[str] = set()

    def announce(host: str, port: int, names) -> None:
        from ..live.access import Access

        live.port = port  # --port 0: the next trials listen where the pages already look
        url = Access(host, live.token).url(host, port)
        if url not in said:  # the same server and URL for every trial: said once
            said.add(url)
            print(f"lvca study: stations at {url}", file=log, flush=True)
        if live.on_listen is not None:
            live.on_listen(host, port)
    return announce
