"""Exceptions of the co-simulation master.

Callers catch the class, not the message: ``ScenarioError`` for anything wrong
in a scenario file (raised before a run starts, listing every problem at once),
``FMUError`` for an FMU that cannot be used or fails, ``SourceError`` for an
operator source that produces unusable commands.
"""
from __future__ import annotations

from dataclasses import dataclass


class LVCAError(Exception):
    """Base class of every error raised by the orchestrator.

    ScenarioError, FMUError, SourceError and OutputError are LVCAErrors, and so is every error a
    run stores in ``result.error``: an unexpected exception inside a unit is wrapped in an
    LVCAError naming the unit, the time and the step (Ctrl-C in one whose message says so).
    """


@dataclass(frozen=True)
class Problem:
    """One problem found while validating a scenario.

    ``file`` is the scenario (or referenced) file, ``key`` the dotted TOML key
    (``robots[2].operator.k_h``), ``value`` the offending value (``None`` when the
    key is missing) and ``message`` says what is wrong and what to do.
    """

    file: str
    key: str
    value: object
    message: str

    def __str__(self) -> str:
        shown = "<missing>" if self.value is None else repr(self.value)
        if len(shown) > 120:  # a 5000-character path would bury the message
            size = len(self.value) if isinstance(self.value, str) else len(shown)
            shown = f"{shown[:100]}... ({size} characters)"
        return f"{self.file}: {self.key} = {shown}: {self.message}"


class ProblemsError(LVCAError, ValueError):
    """An input file is malformed. ``problems`` lists every problem found."""

    #: What was read, for the message ("scenario", "sweep config").
    subject = "input"

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        lines = "\n  ".join(str(p) for p in self.problems)
        super().__init__(f"{len(self.problems)} problem(s) in the {self.subject}:\n  {lines}")


class ScenarioError(ProblemsError):
    """A scenario (file or dict) is invalid; a ValueError and an LVCAError.

    ``problems`` is the list of every :class:`Problem` found; ``str(error)`` lists them one per line.
    """

    subject = "scenario"


class FMUError(LVCAError, RuntimeError):
    """An FMU cannot be loaded, lacks something, or failed during the run (then ``result.error``).

    Its message names the robot, the FMU file, the FMI call and the FMU's log line."""


class SourceError(LVCAError, RuntimeError):
    """An operator source returned a non-finite or otherwise unusable command during a run
    (``result.error``); its message names the robot and the time (s)."""


class OutputError(LVCAError, OSError):
    """A run folder cannot be used or written: a full disk, a file-size limit, permissions;
    an OSError and an LVCAError.

    ``run_to_folder`` raises it before a run (the folder not creatable or writable, too little
    free space, in use); a write that fails during a run stores it in ``result.error``."""

    def __str__(self) -> str:
        return self.strerror or super().__str__()


class Terminated(LVCAError):
    """The run was stopped by a signal (SIGINT, SIGTERM, SIGHUP); ``signum`` says which."""

    def __init__(self, message: str, signum: int):
        super().__init__(message)
        self.signum = signum
