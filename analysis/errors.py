"""Exceptions of the analysis package.

Callers catch :class:`AnalysisError` (or the orchestrator's ``LVCAError``, which
it subclasses) without parsing messages. Each message says what failed, with
which value, and what to do.
"""
from __future__ import annotations

# the braking measurement below the analysis (orchestrator/avoidance/measure/) raises it too
from orchestrator.avoidance.measure.errors import AnalysisError

__all__ = ["AnalysisError", "MISSING_FMU_HINT"]


#: What to do about a missing FMU file, for every message that reports one.
MISSING_FMU_HINT = ("build it (python -m models.build; `python -m models.build --where` prints the folder of "
                    "the project's FMUs) or fix the path")
