"""``lvca view DIR``: the station page plays a run folder back (time slider, play/pause, speed)."""
from __future__ import annotations

import os
import sys
import threading
import time

from .live import access_token, add_access_options


def add_parser(sub) -> None:
    p = sub.add_parser("view", help="watch a run folder (live or simulated) in the browser: arena, bars, "
                                    "time slider, play/pause, speed")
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


def cmd_view(args) -> int:
    from ..live.view import NotARun, ViewServer

    token, status = access_token("lvca view", args)
    if status is not None:
        return status
    server = ViewServer(args.dir, args.host, args.port, token=token, allow_origins=args.allow_origin)
    try:
        host, port = server.start()
    except NotARun as exc:
        print(f"lvca view: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"lvca view: cannot listen on {args.host}:{args.port}: {exc.strerror or exc}; "
              "give another --port (0 picks a free one)", file=sys.stderr)
        return 2
    url = server.url
    print(f"lvca: viewer at {url}", flush=True)
    print("lvca view: Ctrl-C stops the viewer", file=sys.stderr, flush=True)
    if not args.no_browser:
        _open_browser(url)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0
