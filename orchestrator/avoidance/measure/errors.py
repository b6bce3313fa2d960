"""The error of a plant that cannot be measured or analysed.

Raised by the braking measurement of ``filter.braking = "auto"`` (this package) and by
``lvca analyze``, which takes it from here (``analysis.errors.AnalysisError`` is this class).
"""
from __future__ import annotations

from ...errors import LVCAError

__all__ = ["AnalysisError"]


class AnalysisError(LVCAError, ValueError):
    """The analysis cannot be done: an unsuitable FMU, parameter, robot or run."""
