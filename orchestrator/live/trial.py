"""One live trial of a study (``lvca study``, docs/study.md): the run, then the questionnaire.

:func:`run_trial_live` runs the trial's scenario live (:func:`orchestrator.live.session.run_live`)
with the seats' robots driven from the stations, started by the experimenter (the ``start``
Event), never on its own. The lobby shows the trial and each seat's participant; after the run
each station gets ``ended`` with its robot's result and, when the trial has a questionnaire,
shows it (orchestrator/live/station/questionnaire.js); the answers come over /answer, are checked
with :func:`orchestrator.questionnaire.check_answer` by the :class:`TrialDesk` and handed to
``on_answer``. The server serves one trial and closes; the next trial's listens on the same port
with the same token, and the pages, which poll ``/api/session``, rejoin their seat's robot.
"""
from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Callable

from ..errors import Problem, ScenarioError
from ..master import ProgressCallback, RunResult
from ..output.folder import FolderRefused, holds_run, read_summary, run_file, write_atomic
from ..scenario import Scenario
from .board import Refused
from .session import run_live

#: s between two looks at the start Event and at the answers (each also lets Ctrl-C in)
POLL = 0.1


class TrialDesk:
    """The study's side of one trial's server: the session's ``study`` part and the answers.

    ``trial`` holds ``id`` and ``label`` (e.g. "trial 3 of 9"), ``seats`` maps robot ->
    participant id, ``questionnaire`` is :func:`orchestrator.questionnaire.definition`'s
    dict or None, ``on_answer(participant, robot, answer)`` stores a checked answer. One answer
    per participant and trial: a second is refused (an answer is final).
    """

    def __init__(self, trial: dict, seats: dict[str, str], questionnaire: dict | None,
                 on_answer: Callable[[str, str, dict], None] | None):
        self.trial, self.seats, self.questionnaire, self.on_answer = dict(trial), dict(seats), questionnaire, on_answer
        self.answers: dict[str, dict] = {}  # robot -> the checked answer
        self.board = None  # the trial's Board, once served
        self.changed = threading.Event()  # an answer came
        self._storing: set[str] = set()
        self._lock = threading.Lock()

    def complete(self) -> bool:
        """Whether every seat has answered."""
        with self._lock:
            return set(self.seats) <= set(self.answers)

    def phase(self, status: str) -> str:
        """lobby | running | questionnaire | between, from the board's ``status``."""
        if status == "waiting":
            return "lobby"
        if status == "running":
            return "running"
        return "questionnaire" if self.questionnaire is not None and not self.complete() else "between"

    def session(self, status: str) -> dict:
        """/api/session's ``study`` (docs/live-protocol.md, A study's session)."""
        with self._lock:
            answered = sorted(self.answers)
        return {"id": str(self.trial["id"]), "trial": str(self.trial.get("label") or self.trial["id"]),
                "practice": bool(self.trial.get("practice", False)), "seats": dict(self.seats),
                "phase": self.phase(status), "answered": answered}

    def submit(self, trial: str, robot: str, raw: dict) -> str:
        """Check and store one station's answer; return the participant. :class:`Refused` names the field
        at fault (``answer.tlx.mental`` ...), or says why no answer is taken now."""
        from ..questionnaire import AnswerError, check_answer

        if trial != str(self.trial["id"]):
            raise Refused("trial", trial, f"this is trial {self.trial['id']!r}, not {trial!r}; reload the page")
        if robot not in self.seats:
            raise Refused("robot", robot, f"robot {robot!r} is no seat of this trial; seats: {sorted(self.seats)}")
        if self.questionnaire is None:
            raise Refused(None, None, "this trial has no questionnaire")
        if self.board is None or self.board.status != "ended":
            raise Refused("trial", trial, "the trial has not ended yet; answer once it has")
        try:
            answer = check_answer(self.questionnaire, raw)
        except AnswerError as e:
            raise Refused(f"answer.{e.field}", e.value, str(e)) from None
        participant = self.seats[robot]
        with self._lock:
            if robot in self.answers or robot in self._storing:
                raise Refused("answer", None, f"{participant} has answered this trial already; an answer is final")
            self._storing.add(robot)
        try:
            if self.on_answer is not None:
                self.on_answer(participant, robot, answer)
            with self._lock:
                self.answers[robot] = answer
        finally:
            with self._lock:
                self._storing.discard(robot)
        self.changed.set()
        return participant


def _starter(board, start: threading.Event) -> None:
    """Start the run once ``start`` is set (the experimenter), unless it has ended before."""
    while not board.ended.is_set():
        if start.wait(POLL):
            board.start_now("the experimenter")
            return


def run_trial_live(scenario: Scenario, out_dir: Path, *, seats: dict[str, str], trial: dict,
                   questionnaire: dict | None = None,
                   on_answer: Callable[[str, str, dict], None] | None = None,
                   host: str = "127.0.0.1", port: int = 8765, token: str | None = None, allow_origins=(),
                   state_rate: float = 50.0, progress: ProgressCallback | None = None,
                   announce: Callable[[str, int, list[str]], None] | None = None,
                   start: threading.Event | None = None, skip: threading.Event | None = None,
                   guard: bool = False, log=None) -> tuple[RunResult, dict]:
    """Run one live trial into ``out_dir`` and take its questionnaire; return the result and the summary.

    Parameters
    ----------
    scenario : Scenario
        The trial's scenario (the condition applied); the robots of ``seats`` are driven live.
    out_dir : Path
        The trial's run folder: refused (:class:`FolderRefused`) if it holds an earlier run.
    seats : dict
        robot -> participant id, shown in the lobby ("robot1 — P05").
    trial : dict
        ``id``, ``label`` ("trial 3 of 9"), and ``group``, ``position``, ``practice``.
    questionnaire : dict, optional
        :func:`orchestrator.questionnaire.definition`; None: none after this trial.
    on_answer : callable, optional
        ``on_answer(participant, robot, answer)`` with :func:`check_answer`'s dict, once per
        participant, from the server's thread pool; an exception refuses the answer (the page says so).
    host, port, token, allow_origins, state_rate
        As for ``lvca live``; port 0 picks a free one: give the next trial the port the first got
        (``summary["live"]["port"]``, or announce's) so that the pages find it.
    progress, log, guard
        As for :func:`orchestrator.live.session.run_live`.
    announce : callable, optional
        ``announce(host, port, robots)`` once the server listens.
    start : threading.Event, optional
        The experimenter's start; the run starts when it is set (never on its own when every robot
        is taken). None: it starts once every seat's robot is taken (``--auto-start``).
    skip : threading.Event, optional
        Set: stop waiting for the answers (those given are kept).

    Returns once every seat has answered (at once without a questionnaire, or when the run did not
    end normally), ``skip`` is set, or on Ctrl-C. The summary (and summary.json) gets ``"study"``:
    {"trial", "seats", "answered": {robot: participant}, "missing": [robots], "questionnaire":
    "every seat answered" | "skipped" | "interrupted" | "none"}.
    """
    out_dir = Path(out_dir)
    if holds_run(out_dir):
        raise FolderRefused(0, f"the trial folder {out_dir} holds an earlier run, which a trial never clears; "
                               "give another folder, or move it")
    unknown = sorted(set(seats) - set(scenario.robot_names))
    if unknown or not seats:
        raise ScenarioError([Problem(str(scenario.path), "seats", ",".join(unknown),
                                     f"no robot of this name; the seats are robots among {scenario.robot_names}")])
    desk = TrialDesk(trial, seats, questionnaire, on_answer)
    outcome = {"questionnaire": "none"}

    def serve(board, info, host_, port_, rate):
        from .server import LiveServer

        desk.board = board
        server = LiveServer(board, info, host_, port_, rate, token=token, allow_origins=allow_origins, study=desk)
        if start is not None:
            threading.Thread(target=_starter, args=(board, start), name="lvca-trial-start", daemon=True).start()
        return server

    def after(summary: dict) -> None:
        if questionnaire is None or summary.get("status") not in ("completed", "ended"):
            return
        try:
            while not desk.complete():
                if skip is not None and skip.is_set():
                    outcome["questionnaire"] = "skipped"
                    return
                desk.changed.wait(POLL)
                desk.changed.clear()  # complete() is asked again: a set lost here costs nothing
            outcome["questionnaire"] = "every seat answered"
        except KeyboardInterrupt:
            outcome["questionnaire"] = "interrupted"

    result, summary = run_live(scenario, out_dir, host, port, state_rate, live_names=sorted(seats),
                               progress=progress, log=log, guard=guard, announce=announce, serve=serve,
                               board_options={"auto_start": start is None, "station_start": False}, after=after)
    answered = {robot: seats[robot] for robot in sorted(desk.answers)}
    study = {"trial": str(trial["id"]), "seats": dict(seats), "answered": answered,
             "missing": sorted(set(seats) - set(answered)) if questionnaire is not None else [],
             "questionnaire": outcome["questionnaire"]}
    summary["study"] = study
    on_disk = read_summary(out_dir)
    if on_disk is not None:
        on_disk["study"] = study
        write_atomic(run_file(out_dir, "summary.json"), json.dumps(on_disk, indent=2))
    return result, summary
