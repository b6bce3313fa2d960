"""``lvca live``: people drive a scenario's robots from operator stations, against the wall clock."""
from __future__ import annotations

import faulthandler
import sys
from pathlib import Path

from ..errors import ScenarioError
from ..progress import LateProgress
from .common import PROJECT
from .run import _report, stopped
from .commands import HELP

#: the paper's four robots, all driven live
DEFAULT_LIVE_SCENARIO = PROJECT / "scenarios" / "live_paper.toml"


def add_parser(sub) -> None:
    p = sub.add_parser("live", help=HELP["live"],
                       description="Serves operator stations at http://HOST:PORT/ and runs the scenario "
                                   "against the wall clock once every live robot is taken (or on a station's "
                                   "Start). The run folder is that of lvca run plus live/commands.csv and the "
                                   "summary's \"live\" section; its replay.toml reruns it offline bit for bit. "
                                   "See docs/live.md.")
    p.add_argument("scenario", nargs="?", default=str(DEFAULT_LIVE_SCENARIO),
                   help="scenario TOML file (default: the paper's four robots, all live)")
    p.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 for the LAN)")
    p.add_argument("--port", type=int, default=8765, help="port (default 8765; 0 picks a free one)")
    add_access_options(p)
    p.add_argument("--out", help="output folder, refused if it holds an earlier run (default: runs/<scenario "
                                 "name>, or the next free runs/<scenario name>-2, -3 ...)")
    p.add_argument("--state-rate", type=float, default=50.0, metavar="HZ",
                   help="states sent to each station per second (default 50)")
    p.add_argument("--live", metavar="NAMES",
                   help="comma-separated robots to drive live whatever their operator, or all")
    p.add_argument("--step", type=float, help="communication step h in s (overrides the scenario)")
    p.add_argument("--t-end", type=float, help="end time in s (overrides the scenario)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_live)


def add_access_options(p) -> None:
    """--allow-origin and --no-token, shared by lvca live and lvca view (see docs/live.md)."""
    p.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                   help="also let pages of this origin (scheme://host[:port], e.g. a roslibjs page served "
                        "elsewhere) use the server; repeatable. Its own pages always may")
    p.add_argument("--no-token", action="store_true",
                   help="ask for no session token (only on a loopback --host: 127.0.0.1, ::1, localhost)")


def check_server_options(prog: str, args) -> int | None:
    """None if --state-rate and --port (shared by lvca live and lvca study) are usable, else exit
    status 2 after saying what to give."""
    if not (args.state_rate > 0 and args.state_rate < float("inf")):
        print(f"{prog}: --state-rate {args.state_rate!r}: give a positive number of states per second (Hz)",
              file=sys.stderr)
        return 2
    if not 0 <= args.port <= 65535:
        print(f"{prog}: --port {args.port}: give a TCP port from 1 to 65535, or 0 to pick a free one",
              file=sys.stderr)
        return 2
    return None


def access_token(prog: str, args) -> tuple[str | None, int | None]:
    """(token or None, None), or (None, exit status 2) after saying why the options do not go together."""
    from ..live.access import Access, is_loopback, new_token

    if args.no_token and not is_loopback(args.host):
        print(f"{prog}: --no-token with --host {args.host}: a server other machines can reach needs the session "
              "token; drop --no-token, or listen on 127.0.0.1", file=sys.stderr)
        return None, 2
    token = None if args.no_token else new_token()
    try:
        Access(args.host, token, args.allow_origin)
    except ValueError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return None, 2
    if not is_loopback(args.host):
        print(f"{prog}: warning: --host {args.host} listens beyond this machine: whoever has the printed URL "
              "(its ?token=) can use it, and nothing is encrypted; on an untrusted network keep 127.0.0.1 and "
              "use an SSH tunnel or a TLS reverse proxy (docs/live.md)", file=sys.stderr, flush=True)
    return token, None


def live_folder(given: str | None, name: str) -> Path | None:
    """The run folder of a live run: never one holding an earlier trial (docs/live.md, The run folder).

    The default, runs/<name>, moves on to the next free runs/<name>-2, -3 ... (said on stdout);
    an explicit ``--out`` holding a run is refused (None, after saying why on stderr).
    """
    from ..output.folder import free_folder, holds_run

    if given is not None:
        out = Path(given)
        if holds_run(out):
            print(f"lvca live: the folder {out} holds an earlier run, which a live trial never clears; "
                  "give another --out, or move it", file=sys.stderr)
            return None
        return out
    default = Path("runs") / name
    out = free_folder(default)
    if out != default:
        print(f"lvca: {default} holds an earlier run; this one goes to {out}", flush=True)
    return out


def cmd_live(args) -> int:
    from ..errors import OutputError
    from ..live.session import ListenError, run_live
    from ..output.folder import FolderRefused
    from ..load import load_scenario

    try:
        scenario = load_scenario(Path(args.scenario), h=args.step, t_end=args.t_end)
    except ScenarioError as exc:
        print(f"lvca live: {exc}", file=sys.stderr)
        return 2
    status = check_server_options("lvca live", args)
    if status is not None:
        return status
    names = None
    if args.live is not None:
        names = "all" if args.live.strip() == "all" else [n.strip() for n in args.live.split(",") if n.strip()]
    out = live_folder(args.out, scenario.name)
    if out is None:
        return 2
    token, status = access_token("lvca live", args)
    if status is not None:
        return status

    def serve(board, info, host, port, state_rate):
        from ..live.server import LiveServer

        return LiveServer(board, info, host, port, state_rate, token=token, allow_origins=args.allow_origin)

    def announce(host: str, port: int, live: list[str]) -> None:
        from ..live.access import Access

        access = Access(host, token)
        print(f"lvca: stations at {access.url(host, port)}", flush=True)
        if host in ("0.0.0.0", "::"):
            lan = lan_address()
            print(f"lvca: from the LAN: {access.url(lan, port)}" if lan else
                  "lvca: this machine has no network address besides loopback", flush=True)
        print(f"lvca: waiting for a station on each of {', '.join(live)}; a station's Start button "
              "starts the run at once", flush=True)

    try:
        faulthandler.enable()  # an in-process FMU that crashes at least leaves a stack on stderr
    except (ValueError, OSError):
        pass  # a stderr without a file descriptor (captured by a caller)
    progress = None if args.quiet else LateProgress(scenario.h)
    try:
        result, summary = run_live(scenario, out, args.host, args.port, args.state_rate, live_names=names,
                                   progress=progress, guard=True, announce=announce, serve=serve)
    except (ScenarioError, FolderRefused) as exc:
        print(f"lvca live: {exc}", file=sys.stderr)
        return 2
    except OutputError as exc:
        print(f"lvca live: {exc}", file=sys.stderr)
        return 1
    finally:
        if progress is not None:
            progress.close()
    if isinstance(result.error, ListenError):
        print(f"lvca live: {result.error}\nlvca live: nothing ran: the folder {out} holds no rows "
              "(its summary.json says why)", file=sys.stderr)
        return 2
    if result.error is not None:
        return stopped("lvca live", result.error, summary, out)
    print(_report(summary, out))
    print(_live_report(summary["live"]))
    return 0


def _live_report(live: dict) -> str:
    pacing = live["pacing"]
    late = pacing["lateness_ms"]
    lines = [f"live: started by {live['started_by']}, ended by {live['ended_by']}; wrote live/commands.csv",
             f"pacing: {pacing['steps']} steps of h = {pacing['h'] * 1e3:g} ms, lateness "
             + ("–" if late is None else f"median {late['median']:.3f} ms, p99 {late['p99']:.3f} ms, "
                                         f"max {late['max']:.3f} ms")
             + f"; deadline misses: {pacing['deadline_misses']}"]
    for name, s in live["stations"].items():
        c2s = s["command_to_step_ms"]
        lines.append(f"  {name}: {s['commands']} commands, {s['applied']} applied, {s['superseded']} superseded, "
                     f"{s['clamped']} clamped, {s['errors']} errors"
                     + (f", {s['dropped']} frames dropped (sent too fast)" if s["dropped"] else "")
                     + ("" if not c2s["n"] else f"; command to step median {c2s['median']:.2f} ms")
                     + (f"; {s['events']['events']} log events in live/events/{name}.csv"
                        if s.get("events", {}).get("events") else ""))
    return "\n".join(lines)


def lan_address() -> str | None:
    """This machine's IPv4 address on its default route (what another machine on the LAN
    connects to), or None with loopback only."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("10.255.255.255", 1))  # UDP: picks the route, sends nothing
            address = s.getsockname()[0]
        except OSError:
            return None
    return None if address.startswith("127.") or address == "0.0.0.0" else address
