"""``lvca analyze``: the control analysis of one robot's plant, as a report folder.

Usage::

    lvca analyze [SCENARIO | --fmu FMU] [--robot NAME] [--out DIR]

Without arguments the first robot of the paper's scenario is analysed. The
report (``report.md`` with ``bode.png``, ``step.png``, ``lag.png`` and
``numbers.json``) goes to ``DIR``, by default ``runs/analysis/``; a short
summary is printed. Exit status 0, or 2 when the input cannot be analysed.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from orchestrator.errors import LVCAError

from .report import render, run_analysis, summary
from .target import from_fmu, from_scenario

__all__ = ["main"]

#: The scenario analysed when neither a scenario nor an FMU is given.
DEFAULT_SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "paper_four_robots.toml"
DEFAULT_OUT = Path("runs") / "analysis"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lvca analyze",
        description="Linear models of the velocity loops (python-control), a small-signal check of the "
                    "plant FMU, the lag distance after a cut of v_new, and the safety-margin verdict.")
    parser.add_argument("scenario", nargs="?", type=Path,
                        help=f"scenario file (default: {DEFAULT_SCENARIO.name}, unless --fmu is given)")
    parser.add_argument("--fmu", type=Path, help="analyse this plant FMU with its start values instead")
    parser.add_argument("--robot", help="robot of the scenario (default: the first)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"report folder (default: {DEFAULT_OUT})")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run ``lvca analyze`` with ``argv`` (without the program and sub-command names).

    Returns
    -------
    int
        0 on success, 2 when the scenario, FMU or robot cannot be analysed.
    """
    parser = _parser()
    args = parser.parse_args(argv)
    if args.fmu is not None and args.scenario is not None:
        parser.error("give a SCENARIO or --fmu FMU, not both")
    if args.fmu is not None and args.robot is not None:
        parser.error("--robot needs a scenario; a bare FMU has no robots")
    try:
        if args.fmu is not None:
            plant = from_fmu(args.fmu)
        else:
            scenario = args.scenario or DEFAULT_SCENARIO
            if args.scenario is None:
                from models import build  # the paper's scenario uses the project's FMUs: build them if missing
                build.ensure_built(quiet=True)
            plant = from_scenario(scenario, args.robot)
        analysis = run_analysis(plant)
        report = render(analysis, args.out)
    except LVCAError as exc:  # AnalysisError, ScenarioError, FMUError: a message for the user
        print(f"lvca analyze: {exc}", file=sys.stderr)
        return 2
    print(summary(analysis))
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
