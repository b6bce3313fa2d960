"""``lvca regress``: a scenario's run against its fixed-step reference, or (re)making the reference."""
from __future__ import annotations

import sys
from pathlib import Path

from ..errors import ProblemsError
from .commands import HELP
from .common import live_refusal


def add_parser(sub) -> None:
    reg = sub.add_parser(
        "regress", help=HELP["regress"],
        description="Reruns each scenario and compares every signal with its reference, by default in "
                    "<scenario folder>/references/<scenario file name without .toml>/ (tests/references/<case>/ for the "
                    "built-in cases). Exit status: 0 when every signal matches, 1 when one departs or a "
                    "reference is missing, 2 for invalid input. See docs/regress.md.")
    reg.add_argument("targets", nargs="*", metavar="SCENARIO",
                     help="scenario files, or built-in case names (default: every built-in case)")
    reg.add_argument("--reference", metavar="DIR", type=Path,
                     help="the reference folder (one scenario only)")
    reg.add_argument("--update", action="store_true", help="deliberately (re)make the references")
    reg.add_argument("--tolerance", action="append", default=[], metavar="SIGNAL=TOL",
                     help="a signal's tolerance, for every robot (v=1e-6) or one (left.v=1e-6): ABS in the "
                          "signal's SI unit, REL%% or ABS+REL%% (force=1e-4+0.1%%); repeatable; wins over "
                          "the scenario's [regress] tolerances")
    reg.add_argument("--verbose", "-v", action="store_true", help="print every departed signal, not only the summary")
    reg.set_defaults(func=cmd_regress)


def _targets(args) -> list[tuple[str | None, Path]] | str:
    """(case name or None, scenario file) per target, or an error message."""
    from ..regress import CASES, REFERENCES

    targets = [] if args.targets else list(CASES.items())
    for t in args.targets:
        path = Path(t)
        if t in CASES and not path.exists():
            targets.append((t, CASES[t]))
        elif path.suffix == ".toml" or path.exists():
            targets.append((None, path))
        else:
            toml = path.with_name(path.name + ".toml")
            hint = f"did you mean {str(toml)!r}? " if toml.exists() else ""
            return (f"{t!r} is neither a scenario file (SCENARIO.toml) nor a built-in case; {hint}"
                    f"the cases are {', '.join(CASES)}")
    if args.reference is not None and len(targets) > 1:
        return "--reference names the folder of one scenario; give one scenario with it"
    if args.reference is None and any(case for case, _ in targets) and not REFERENCES.is_dir():
        # an installed package ships the scenarios but not the tests
        return (f"the built-in cases' references are in tests/references/ of a source checkout, not in "
                f"this installation ({REFERENCES} does not exist); check a scenario of your own with "
                "`lvca regress my_fleet.toml --update`, then `lvca regress my_fleet.toml`")
    return targets


def cmd_regress(args) -> int:
    from .. import regress

    targets = _targets(args)
    if isinstance(targets, str):
        print(f"lvca regress: {targets}", file=sys.stderr)
        return 2
    for _, path in targets:
        if refusal := live_refusal(path, "regress"):
            print(refusal, file=sys.stderr)
            return 2
    failed = 0
    for case, path in targets:
        action = regress.update if args.update else regress.check
        try:
            outcome = action(path, args.reference, args.tolerance, name=case)
        except ProblemsError as exc:
            print(f"lvca regress: {exc}", file=sys.stderr)
            return 2
        except Exception as exc:  # a run that stops: its error, not a traceback
            print(f"{case or path}: FAILED, the run stopped: {type(exc).__name__}: {exc}")
            failed += 1
            continue
        print(outcome.message(args.verbose))
        failed += not outcome.ok
    return 1 if failed else 0
