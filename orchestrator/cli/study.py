"""``lvca study``: a user study's trials from its protocol (docs/study.md), and its report.

``lvca study PROTOCOL.toml [--out DIR] [--pilot]`` runs (or resumes) the study into DIR;
``lvca study report DIR`` writes its results. Parsed here (``lvca`` hands the arguments over,
as it does for ``lvca analyze``), listed by ``add_parser`` for ``lvca -h``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .commands import HELP



def add_parser(sub) -> None:
    sub.add_parser("study", help=HELP["study"])


def build_parser() -> argparse.ArgumentParser:
    from .live import add_access_options

    p = argparse.ArgumentParser(
        prog="lvca study",
        description="Runs a study's trials into DIR: DIR/study.json (the manifest: groups, order, each trial's "
                    "status), DIR/trials/<id>-<condition>/ (a run folder each) and DIR/questionnaires/. Run it "
                    "again with the same protocol and --out to resume after a crash or Ctrl-C. "
                    "`lvca study report DIR` writes DIR/results.csv and DIR/report.md. See docs/study.md.",
        epilog="Exit status: 0 when every trial is done, 1 if a trial failed (run again to retry it), 2 for an "
               "invalid protocol, an --out that holds another study or a port in use, 130 after Ctrl-C.")
    p.add_argument("protocol", help="the study's protocol TOML file")
    p.add_argument("--out", help="the study's folder (default: runs/study-<protocol file stem>)")
    p.add_argument("--pilot", action="store_true",
                   help="modelled participants (the human-operator model, parameters drawn per participant), "
                        "no server, no questionnaires")
    p.add_argument("--host", default="127.0.0.1",
                   help="live: address to listen on (default 127.0.0.1; 0.0.0.0 for the LAN)")
    p.add_argument("--port", type=int, default=8765, help="live: port (default 8765; 0 picks a free one)")
    add_access_options(p)
    p.add_argument("--state-rate", type=float, default=50.0, metavar="HZ",
                   help="live: states sent to each station per second (default 50)")
    p.add_argument("--auto-start", action="store_true",
                   help="live: start each trial once every seat is taken, instead of on Enter")
    p.add_argument("--quiet", action="store_true", help="no progress bar during a live trial")
    return p


def main(argv: list[str]) -> int:
    """``lvca study ...`` with ``argv`` (after "study"); the exit status. A Ctrl-C gives 130."""
    try:
        if argv[:1] == ["report"]:
            return report(argv[1:])
        return cmd_study(build_parser().parse_args(argv))
    except KeyboardInterrupt:  # one that no trial turned into a stop (reading the protocol, a report)
        print("lvca study: interrupted (Ctrl-C)", file=sys.stderr)
        return 130


def report(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="lvca study report",
                                description="Writes DIR/results.csv (long format) and DIR/report.md with its "
                                            "figures from a study's folder (docs/study.md, Report).")
    p.add_argument("dir", help="the study's folder (holding study.json)")
    args = p.parse_args(argv)
    folder = Path(args.dir)
    if not (folder / "study.json").is_file():
        print(f"lvca study report: {folder} holds no study.json: give the --out folder of an `lvca study`",
              file=sys.stderr)
        return 2
    from analysis.study.report import write_report

    try:
        written = write_report(folder)
    except (OSError, ValueError) as exc:
        print(f"lvca study report: {exc}", file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {path}")
    return 0


def cmd_study(args) -> int:
    from ..errors import OutputError
    from ..study.manifest import StudyRefused
    from ..study.protocol import ProtocolError, read_protocol
    from ..study.run import LiveOptions, plural, run_study

    try:
        protocol = read_protocol(Path(args.protocol))
    except ProtocolError as exc:
        print(f"lvca study: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else Path("runs") / f"study-{Path(args.protocol).stem}"
    live = None
    if not args.pilot:
        from .live import access_token, check_server_options

        status = check_server_options("lvca study", args)
        if status is not None:
            return status
        token, status = access_token("lvca study", args)
        if status is not None:
            return status
        live = LiveOptions(args.host, args.port, token, list(args.allow_origin), args.state_rate, args.auto_start)
    print(f"lvca study: {protocol.path.name}: {plural(len(protocol.participants), 'participant')} in "
          f"{plural(protocol.groups, 'group')} of {len(protocol.seats)}, "
          f"{plural(len(protocol.conditions), 'condition')} ({protocol.order} order), "
          f"{'pilot (modelled participants)' if args.pilot else 'live'}, into {out}", file=sys.stderr, flush=True)
    try:
        return run_study(protocol, out, pilot=args.pilot, live=live, quiet=args.quiet)
    except (ProtocolError, StudyRefused) as exc:
        print(f"lvca study: {exc}", file=sys.stderr)
        return 2
    except OutputError as exc:
        print(f"lvca study: {exc}", file=sys.stderr)
        return 1
