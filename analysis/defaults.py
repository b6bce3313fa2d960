"""What ``lvca analyze`` takes when the command line does not say: the scenario and the output folder.

Shared by the command's plant branch (:mod:`analysis.cli`) and its haptic branch
(:mod:`analysis.haptic.cli`), which :mod:`analysis.cli` dispatches to, so that neither imports
the other for them.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["DEFAULT_OUT", "DEFAULT_SCENARIO"]

#: The scenario analysed when neither a scenario nor an FMU is given: the paper's four robots.
DEFAULT_SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "paper_four_robots.toml"
#: The folder the analysis writes into without ``--out`` (relative to the working directory).
DEFAULT_OUT = Path("runs") / "analysis"
