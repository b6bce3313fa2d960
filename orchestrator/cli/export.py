"""``lvca export``: a scenario as an SSP 1.0 package."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ScenarioError
from .commands import HELP
from .common import live_refusal


def add_parser(sub) -> None:
    exp = sub.add_parser("export", help=HELP["export"])
    exp.add_argument("scenario", help="scenario TOML file")
    exp.add_argument("--ssp", required=True, metavar="OUT.ssp", help="the package to write")
    exp.add_argument("--commands", metavar="RUN_DIR",
                     help="run folder whose commands/<robot>.csv the package replays "
                          "(needed unless every operator is recorded)")
    exp.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                     help="FMI version of the LVCA and command FMUs (default 2; libcosim loads 2 only)")
    exp.add_argument("--step", type=float, help="communication step h in s (overrides the scenario)")
    exp.add_argument("--t-end", type=float, help="end time in s (overrides the scenario)")
    exp.add_argument("--without-obstacles", action="store_true",
                     help="leave the scenario's obstacles and arena walls out of the package (its robots then "
                          "do not avoid them); by default the LVCA FMU carries them as parameters")
    exp.set_defaults(func=cmd_export)


def cmd_export(args) -> int:
    """``lvca export SCENARIO --ssp OUT.ssp``: exit 2 when the scenario cannot be exported."""
    from models.build import BuildError

    from ..ssp import PARAMETER_SET, ExportError, export_ssp

    if refusal := live_refusal(args.scenario, "export"):
        print(refusal, file=sys.stderr)
        return 2
    try:
        export = export_ssp(Path(args.scenario), Path(args.ssp), commands=args.commands,
                            fmi_version=args.fmi_version, h=args.step, t_end=args.t_end,
                            without_obstacles=args.without_obstacles)
    except (ScenarioError, ExportError, BuildError) as exc:
        print(f"lvca export: {exc}", file=sys.stderr)
        return 2
    for warning in export.warnings:
        print(f"lvca export: warning: {warning}", file=sys.stderr)
    print(f"wrote {export.path}: {len(export.robots)} robots, resources {', '.join(export.resources)}, "
          f"h = {export.h:g} s, t_end = {export.t_end:g} s; open loop (recorded commands), "
          f"v_new one step late; parameter set {PARAMETER_SET!r}")
    return 0
