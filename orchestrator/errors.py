"""Exceptions of the co-simulation master.

Callers catch the class, not the message: ``ScenarioError`` for anything wrong
in a scenario file (raised before a run starts, listing every problem at once),
``FMUError`` for an FMU that cannot be used or fails, ``SourceError`` for an
operator source that produces unusable commands.
"""
from __future__ import annotations

from dataclasses import dataclass


class LVCAError(Exception):
    """Base class of every error raised by the orchestrator."""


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
    """A scenario is malformed. ``problems`` lists every problem found."""

    subject = "scenario"


class FMUError(LVCAError, RuntimeError):
    """An FMU cannot be loaded, lacks something, or failed during the run."""


class SourceError(LVCAError, RuntimeError):
    """An operator source returned a non-finite or otherwise unusable command."""


class OutputError(LVCAError, OSError):
    """Writing the run folder failed: a full disk, a file-size limit, permissions."""

    def __str__(self) -> str:
        return self.strerror or super().__str__()


class Terminated(LVCAError):
    """The run was stopped by a signal (SIGINT, SIGTERM, SIGHUP); ``signum`` says which."""

    def __init__(self, message: str, signum: int):
        super().__init__(message)
        self.signum = signum
