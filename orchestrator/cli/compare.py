"""``lvca compare``: one run per avoidance method, a table and a figure."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ScenarioError
from ..master import Interrupted
from .commands import HELP
from .common import DEFAULT_SCENARIO, Progress, live_refusal


def add_parser(sub) -> None:
    cmp_ = sub.add_parser("compare", help=HELP["compare"])
    cmp_.add_argument("scenario", nargs="?", default=str(DEFAULT_SCENARIO), help="scenario (default: the paper's)")
    cmp_.add_argument("--methods", default="lvca,orca,none", help="comma-separated: lvca, orca, nh-orca, none")
    cmp_.add_argument("--out", default="runs/compare", help="output folder (default runs/compare)")
    cmp_.add_argument("--quiet", action="store_true", help="no progress bar")
    cmp_.set_defaults(func=cmd_compare)


def cmd_compare(args) -> int:
    """``lvca compare``: exit 2 for an invalid scenario, 1 when a run stopped (with the run's
    own message: robot, FMU, call, FMU log), 130 after Ctrl-C."""
    from ..compare import METHODS, MethodRunError, compare_methods, format_table

    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad or not methods:
        print(f"lvca compare: unknown method(s) {bad}; choose from {list(METHODS)}", file=sys.stderr)
        return 2
    if refusal := live_refusal(args.scenario, "compare"):
        print(refusal, file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        summaries = compare_methods(Path(args.scenario), out, methods,
                                    progress_factory=None if args.quiet else lambda m, sc: Progress(sc.h))
    except ScenarioError as exc:
        print(f"lvca compare: {exc}", file=sys.stderr)
        return 2
    except MethodRunError as exc:
        print(f"\nlvca compare: {exc}", file=sys.stderr)
        print(f"lvca compare: {exc.folder}/ holds what the {exc.method} run computed; "
              "no comparison was written", file=sys.stderr)
        return 130 if isinstance(exc.error, Interrupted) else 1
    except Exception as exc:  # anything else still gets a message, not a traceback
        print(f"lvca compare: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(format_table(summaries))
    print(f"wrote {out}/comparison.md, comparison.png and one run folder per method")
    return 0
