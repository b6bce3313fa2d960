"""``lvca analyze``: black-box control analysis of any robot plant FMU, as a report folder.

Usage::

    lvca analyze [SCENARIO [--robot R]] [--out DIR] [--v-max V] [--omega-max W] [--step H]
    lvca analyze --fmu FMU [--ports TABLE] [--param NAME=VALUE ...] [--v-max V] [--omega-max W]
                 [--step H] [--safety-radius R] [--footprint-radius R] [--out DIR]
    lvca analyze SCENARIO --haptic [--robot R] [--arm default|literature|hands_off|M,B,K]
                 [--arm-range SPEC] [--out DIR]

Without arguments every robot of the paper's scenario is analysed. Each distinct
plant (FMU, parameters but the start pose, ports, h, v_max, omega limit) is driven
once through its ports (:mod:`analysis.safety`); ``DIR`` (default ``runs/analysis/``) receives
``report.md``, ``analysis.json`` and four figures per plant, and a summary is
printed. ``--white-box-report`` also writes the former white-box report
(:mod:`analysis.report`) of each plant that declares docs/plant.md's
parameters into ``DIR/white_box/<robot>/``. ``--haptic`` analyses the haptic force loop
instead (:mod:`analysis.haptic`, docs/haptics.md): ``DIR/haptic.json``, a section of
``report.md`` and a figure per robot.

Exit status: 0; 2 when the input cannot be analysed (a bad scenario, ports
table, option or FMU); 1 when the FMU failed while it was driven, or the
report could not be written.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from orchestrator.errors import LVCAError

from .defaults import DEFAULT_OUT, DEFAULT_SCENARIO
from .drive import FMUFailure
from .errors import AnalysisError
from .fleet import DEFAULTS, cases_from_fmu, cases_from_scenario

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lvca analyze",
        description="Black-box analysis of each robot's plant FMU, driven through its ports: steps up to "
                    "v_max and the omega limit, cuts to 0 and a sine sweep; low-order transfer functions of "
                    "the v and omega loops (python-control, scipy) with their fit error; saturation, rise and "
                    "settling time, overshoot, bandwidth, deceleration limit, lag distance; the braking model "
                    "(stopping path and time from each speed while turning, creep, the loop's delay from delay, "
                    "[robots.delays] and filter.site); the recommended "
                    "safety radius and the largest v_max for the robot's radius. The white-box PID + unicycle "
                    "models are compared where the FMU declares their parameters.",
        epilog="Exit status: 0; 2 for input that cannot be analysed; 1 when the FMU failed while driven.")
    parser.add_argument("scenario", nargs="?", type=Path,
                        help=f"scenario file (default: {DEFAULT_SCENARIO.name}, unless --fmu is given)")
    parser.add_argument("--robot", metavar="R", help="analyse only this robot of the scenario")
    parser.add_argument("--fmu", type=Path, help="analyse this plant FMU instead of a scenario (relative to the "
                                                 "current directory; {fmus}/2.0/Unicycle.fmu is the project's own)")
    parser.add_argument("--ports", metavar="TABLE",
                        help="with --fmu: the port mapping, as a scenario robot's [ports]: a TOML inline table "
                             "such as '{ v_ref = \"speed_cmd\", v = \"speed\", omega = false }' or a .toml file "
                             "with a [ports] table (default: the Unicycle's variable names)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="with --fmu: set an FMU parameter before initialisation (FMU units); repeatable")
    parser.add_argument("--v-max", type=float, metavar="V", help=f"largest v_ref of the experiments, m/s (default: each robot's "
                                                    f"v_max, {DEFAULTS['v_max']} with --fmu)")
    parser.add_argument("--omega-max", type=float, metavar="W",
                        help="largest omega_ref of the experiments, rad/s (default: the robot's operator omega_max, "
                             f"else the filter's; {DEFAULTS['omega_max']} with --fmu)")
    parser.add_argument("--step", type=float, metavar="H", help=f"communication step h, s (default: the scenario's; "
                                                   f"{DEFAULTS['h']} with --fmu)")
    parser.add_argument("--safety-radius", type=float, metavar="R",
                        help=f"with --fmu: the safety radius to judge, m (default {DEFAULTS['safety_radius']})")
    parser.add_argument("--footprint-radius", type=float, metavar="R",
                        help=f"with --fmu: the robot's footprint radius, m (default {DEFAULTS['footprint_radius']})")
    parser.add_argument("--white-box-report", action="store_true",
                        help="also write the white-box report of each plant with docs/plant.md's parameters")
    parser.add_argument("--haptic", action="store_true",
                        help="analyse the haptic force loop instead of the plant: largest stable k_v per delay "
                             "(exact at h and continuous), the delay limit at the scenario's k_v, the "
                             "delay-independent bound; writes haptic.json, a report.md section and a figure "
                             "(docs/haptics.md)")
    parser.add_argument("--arm", default="default", metavar="ARM",
                        help="with --haptic: the arm on the handle: default (the operator's own k_h, b_h), "
                             "literature, hands_off, or M,B,K in kg, N*s/m, N/m (M adds to the handle mass)")
    parser.add_argument("--arm-range", metavar="SPEC",
                        help="with --haptic: the worst case over a grid of arms, e.g. M=0.3:0.8,B=2:10,K=50:300 "
                             "(LO:HI gives 3 points, LO:HI:N gives N; an axis not given keeps --arm's value)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, metavar="DIR", help=f"report folder (default: {DEFAULT_OUT})")
    return parser


def _parameters(items: list[str]) -> dict[str, float]:
    values = {}
    for item in items:
        name, sep, text = item.partition("=")
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not sep or not name.strip() or not math.isfinite(value):
            raise AnalysisError(f"--param {item!r} must be NAME=VALUE with a finite number, e.g. --param a_max=100")
        values[name.strip()] = value
    return values


def _cases(args, parser):
    if args.fmu is not None:
        if args.scenario is not None:
            parser.error("give a SCENARIO or --fmu FMU, not both")
        if args.robot is not None:
            parser.error("--robot needs a scenario; a bare FMU has no robots")
        return cases_from_fmu(args.fmu, args.ports, _parameters(args.param), h=args.step, v_max=args.v_max,
                              omega_max=args.omega_max, safety_radius=args.safety_radius,
                              footprint_radius=args.footprint_radius), str(args.fmu)
    for option in ("ports", "safety_radius", "footprint_radius"):
        if getattr(args, option) is not None:
            parser.error(f"--{option.replace('_', '-')} goes with --fmu; a scenario sets it per robot")
    if args.param:
        parser.error("--param goes with --fmu; a scenario sets [robots.parameters]")
    scenario = args.scenario or DEFAULT_SCENARIO
    if args.scenario is None:
        from models import build  # the paper's scenario uses the project's FMUs: build them if missing
        build.ensure_built(quiet=True)
    cases = cases_from_scenario(scenario, args.robot, h=args.step, v_max=args.v_max, omega_max=args.omega_max)
    return cases, str(scenario) + (f", robot {args.robot}" if args.robot else "")


def _white_box_reports(analyses, out: Path) -> list[Path]:
    from .report import render as render_white, run_analysis
    from .target import from_fmu, ports_of

    written = []
    for a in analyses:
        if not a.agreements:
            continue
        robot = a.case.robots[0]
        # driven through the robot's port mapping, as the black box drove it
        plant = from_fmu(a.case.spec.fmu, a.case.spec.parameters, ports=ports_of(a.case.spec), v_max=robot.v_max,
                         h=a.case.h, safety_radius=robot.safety_radius, footprint_radius=robot.footprint_radius)
        written.append(render_white(run_analysis(plant), out / "white_box" / a.case.name))
    return written


def main(argv: list[str] | None = None) -> int:
    """Run ``lvca analyze`` with ``argv`` (without the program and sub-command names).

    Returns
    -------
    int
        0 on success, 2 for input that cannot be analysed, 1 when the FMU failed while driven
        or the report could not be written.
    """
    from .fleet_report import render, summary
    from .safety import analyse_case

    parser = _parser()
    args = parser.parse_args(argv)
    if args.haptic:
        from .haptic.cli import main as haptic

        return haptic(args)
    if args.arm != "default" or args.arm_range is not None:
        parser.error("--arm and --arm-range go with --haptic")
    try:
        cases, source = _cases(args, parser)
        analyses = [analyse_case(case) for case in cases]
    except FMUFailure as exc:
        print(f"lvca analyze: {exc}", file=sys.stderr)
        return 1
    except LVCAError as exc:  # AnalysisError, ScenarioError, FMUError: a message for the user
        print(f"lvca analyze: {exc}", file=sys.stderr)
        return 2
    try:
        report = render(analyses, args.out, source)
        extra = _white_box_reports(analyses, args.out) if args.white_box_report else []
    except OSError as exc:
        print(f"lvca analyze: cannot write the report into {str(args.out)!r}: {exc}", file=sys.stderr)
        return 1
    except FMUFailure as exc:
        print(f"lvca analyze: the white-box report: {exc}", file=sys.stderr)
        return 1
    except LVCAError as exc:  # a plant with docs/plant.md's parameters but not its torque outputs
        print(f"lvca analyze: the white-box report: {exc}", file=sys.stderr)
        return 2
    print(summary(analyses))
    print(f"report: {report}")
    for path in extra:
        print(f"white-box report: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
