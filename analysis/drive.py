"""Driving any plant FMU through a robot's port mapping: the analysis' one FMI driver.

The driver is :mod:`orchestrator.avoidance.measure.drive` (its docstring says how it steps the
FMU, exactly as ``lvca run`` does): the braking measurement of ``filter.braking = "auto"`` needs
it at a run's start-up, so it lives below the analysis. The black-box experiments
(:mod:`analysis.blackbox`), the braking model (:mod:`analysis.braking`) and the white-box checks
(:mod:`analysis.plant_fmu`) all step through it; these are its names.
"""
from __future__ import annotations

from orchestrator.avoidance.measure.drive import Driver, FMUFailure, Policy, Record, ReplaySession, Session

__all__ = ["Driver", "FMUFailure", "Policy", "Record", "ReplaySession", "Session"]
