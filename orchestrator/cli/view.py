"""``lvca view DIR``: the station page plays a run folder back (time slider, play/pause, speed).

It serves until Ctrl-C (SIGINT), which it takes itself (:func:`_ctrl_c`): a process started
in the background by a shell (a CI job, a test runner) inherits an ignored SIGINT, and a
SIGINT the kernel hands to a server thread would not wake a main thread asleep in a syscall.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager

from .live import access_token, add_access_options
from .commands import HELP


def add_parser(sub) -> None:
    p = sub.add_parser("view", help=HELP["view"])
    p.add_argument("dir", help="run folder written by `lvca run` or `lvca live` (one still going shows what is on disk)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1, this machine "
                                                       "only; 0.0.0.0 for the LAN)")
    p.add_argument("--port", type=int, default=8766, help="TCP port (default 8766; 0 picks a free one)")
    p.add_argument("--no-browser", action="store_true", help="do not open the default browser")
    add_access_options(p)
    p.set_defaults(func=cmd_view)


def _open_browser(url: str) -> None:
    """Open ``url`` in the default browser, in the background; never fails."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return  # a text-mode browser would take this terminal over

    def go():
        try:
            import webbrowser
            webbrowser.open(url)
        except Exception:  # noqa: BLE001 - the address is printed; a browser is a convenience
            pass

    threading.Thread(target=go, daemon=True).start()


@contextmanager
def _ctrl_c():
    """While active, SIGINT is this process's, inherited as ignored or not, and the yielded
    ``wait()`` blocks until one arrives (also one that came before the call).

    The C-level handler writes every signal to the wakeup pipe, whichever thread the kernel
    delivers it to, so ``wait()`` reads the pipe rather than sleeping until Python's handler
    gets to run in the main thread. A repeated Ctrl-C while the server stops is ignored.
    Main thread only (signal handlers are set there).
    """
    r, w = os.pipe()
    os.set_blocking(w, False)
    previous = signal.signal(signal.SIGINT, lambda *_: None)  # the pipe says it; no KeyboardInterrupt
    previous_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)

    def wait() -> None:
        while int(signal.SIGINT) not in os.read(r, 64):
            pass  # another handled signal's byte

    try:
        yield wait
    finally:
        signal.set_wakeup_fd(previous_fd)
        signal.signal(signal.SIGINT, previous)
        os.close(r)
        os.close(w)


def cmd_view(args) -> int:
    from ..live.view import NotARun, ViewServer

    token, status = access_token("lvca view", args)
    if status is not None:
        return status
    server = ViewServer(args.dir, args.host, args.port, token=token, allow_origins=args.allow_origin)
    with _ctrl_c() as wait_for_ctrl_c:  # from here: a Ctrl-C while the server starts stops it once started
        try:
            host, port = server.start()
        except NotARun as exc:
            print(f"lvca view: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:
            print(f"lvca view: cannot listen on {args.host}:{args.port}: {exc.strerror or exc}; "
                  "give another --port (0 picks a free one)", file=sys.stderr)
            return 2
        try:
            url = server.url
            print(f"lvca: viewer at {url}", flush=True)
            print("lvca view: Ctrl-C stops the viewer", file=sys.stderr, flush=True)
            if not args.no_browser:
                _open_browser(url)
            wait_for_ctrl_c()
        finally:
            server.stop()  # returns at once, whatever the clients do (ViewServer.stop)
    return 0
