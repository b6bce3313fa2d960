"""Who may use ``lvca live`` and ``lvca view``: the Host and Origin checks and the session token.

An :class:`Access` answers, for one HTTP request (a page, an ``/api`` call or a WebSocket
upgrade), whether it may go on, and if not the status and the text to send back:

- **Host** (DNS rebinding): the request's ``Host`` must name this server: on loopback,
  ``localhost`` or a loopback address; bound to one address, that address; on every interface
  (``0.0.0.0``, ``::``), an address of this machine (any IP literal it can bind) or its host
  name (``socket.gethostname()``, its FQDN, ``<name>.local``). The hosts of ``--allow-origin``
  origins count too (a reverse proxy forwarding its own name). The port is not compared: an
  SSH tunnel may land on another local port.
- **Origin** (pages of other sites in the user's browser): a request without ``Origin`` (a
  script, roslibpy, the Python station) passes; one with an ``Origin`` passes if it is an
  allowed origin (``--allow-origin``) or one of the server's own (http or https, a name that
  passes the Host check, the port bound or the port of the request's Host).
- **Token** (other users of the machine or the LAN): ``?token=`` in the URL, compared in
  constant time with :func:`hmac.compare_digest`. None means no token (loopback only).
"""
from __future__ import annotations

import hmac
import ipaddress
import secrets
import socket
import urllib.parse
from collections.abc import Iterable

#: bytes of randomness in a token (32 URL-safe characters)
TOKEN_BYTES = 24
#: the names every loopback server answers to
LOOPBACK_NAMES = frozenset({"localhost", "localhost.localdomain", "127.0.0.1", "::1"})
_ANY = ("0.0.0.0", "::", "")
_CACHE_MAX = 256  # IP literals remembered as local or not


def new_token() -> str:
    """A fresh session token (URL-safe, from :mod:`secrets`)."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def _bare(host: str) -> str:
    return host.strip().strip("[]").rstrip(".").lower()


def _ip(host: str):
    try:
        return ipaddress.ip_address(_bare(host).split("%", 1)[0])
    except ValueError:
        return None


def is_loopback(host: str) -> bool:
    """Whether ``host`` is this machine only: 127.0.0.0/8, ::1 or localhost."""
    if _bare(host) in ("localhost", "localhost.localdomain"):
        return True
    ip = _ip(host)
    return ip is not None and (ip.is_loopback or (ip.version == 6 and ip.ipv4_mapped is not None
                                                  and ip.ipv4_mapped.is_loopback))


def split_host(value: str) -> tuple[str, int | None] | None:
    """(name, port or None) of a ``Host`` header (``name``, ``name:port``, ``[v6]:port``), or None."""
    value = value.strip()
    if not value:
        return None
    try:
        parts = urllib.parse.urlsplit("//" + value)
        port = parts.port
    except ValueError:
        return None
    name = parts.hostname
    if not name or parts.path or parts.query or parts.username is not None:
        return None
    return _bare(name), port


def origin_key(origin: str) -> str | None:
    """``scheme://host[:port]`` of an origin, lower case and without its default port, or None."""
    try:
        parts = urllib.parse.urlsplit(origin.strip())
        port = parts.port
    except ValueError:
        return None
    if parts.scheme not in ("http", "https") or not parts.hostname or parts.path not in ("", "/"):
        return None
    if port == {"http": 80, "https": 443}[parts.scheme]:
        port = None
    host = parts.hostname.lower()
    host = f"[{host}]" if ":" in host else host
    return f"{parts.scheme}://{host}" + ("" if port is None else f":{port}")


class Access:
    """The checks of one server bound to ``host``.

    Parameters
    ----------
    host : str
        The address the server listens on.
    token : str or None
        The session token; None (no token) is allowed on loopback only (ValueError else).
    allow_origins : iterable of str
        Origins besides the server's own whose pages may use it (``http://host:port``).
    """

    def __init__(self, host: str, token: str | None, allow_origins: Iterable[str] = ()):
        if token is None and not is_loopback(host):
            raise ValueError(f"host {host}: a server on a non-loopback address needs the session token; "
                             "drop --no-token (or listen on 127.0.0.1)")
        if token is not None and (not isinstance(token, str) or not token):
            raise ValueError("the session token must be a non-empty string")
        self.host, self.token = host, token
        self.origins: set[str] = set()
        for origin in allow_origins:
            key = origin_key(origin)
            if key is None:
                raise ValueError(f"--allow-origin {origin!r} is not an origin; give scheme://host[:port], "
                                 "e.g. http://192.168.1.20:8000")
            self.origins.add(key)
        self.port: int | None = None  # the bound port, once known
        self._any = _bare(host) in _ANY
        names = set()
        if is_loopback(host):
            names |= LOOPBACK_NAMES
        if self._any:
            names |= LOOPBACK_NAMES | _machine_names()
        if not self._any:
            names.add(_bare(host))
        names |= {urllib.parse.urlsplit(o).hostname for o in self.origins}
        self.names = frozenset(n for n in names if n)
        self._local: dict[str, bool] = {}

    # -- the checks ---------------------------------------------------------------------------

    def host_ok(self, name: str) -> bool:
        """Whether host ``name`` (no port) names this server."""
        name = _bare(name)
        if name in self.names:
            return True
        ip = _ip(name)
        if ip is None or ip.is_unspecified:
            return False
        if is_loopback(name):
            return is_loopback(self.host) or self._any
        return self._any and self._is_local(ip)

    def _is_local(self, ip) -> bool:
        key = str(ip)
        if key not in self._local:
            if len(self._local) >= _CACHE_MAX:
                self._local.clear()
            family = socket.AF_INET6 if ip.version == 6 else socket.AF_INET
            try:
                with socket.socket(family, socket.SOCK_DGRAM) as s:
                    s.bind((key, 0))  # only an address of this machine binds
                self._local[key] = True
            except OSError:
                self._local[key] = False
        return self._local[key]

    def check_host(self, header: str | None) -> str | None:
        """Why a request with this ``Host`` header is refused, or None if it may go on."""
        if header is None:
            return "the request has no Host header; lvca serves HTTP/1.1 clients that send one"
        parsed = split_host(header)
        if parsed is None or not self.host_ok(parsed[0]):
            return (f"Host {header!r} does not name this server (it answers to {', '.join(sorted(self.names))}"
                    + (" or any address of this machine" if self._any else "")
                    + "); a page of another site reached it through DNS rebinding, or the address is wrong")
        return None

    def check_origin(self, origin: str | None, host_header: str | None) -> str | None:
        """Why a request from a page of ``origin`` is refused, or None (no Origin: not a browser page)."""
        if origin is None:
            return None
        key = origin_key(origin)
        if key is not None and key in self.origins:
            return None
        if key is not None:
            parts = urllib.parse.urlsplit(key)
            port = parts.port or {"http": 80, "https": 443}[parts.scheme]
            own = {self.port}
            here = split_host(host_header or "")
            if here is not None:
                own.add(here[1] or 80)
            if self.host_ok(parts.hostname) and port in own:
                return None
        return (f"Origin {origin!r} may not use this server: only its own pages may, and those of "
                "--allow-origin ORIGIN; a page of another site tried to reach it")

    def token_ok(self, presented: str | None) -> bool:
        """Whether ``presented`` is the session token (always, without one)."""
        if self.token is None:
            return True
        if not isinstance(presented, str):
            return False
        return hmac.compare_digest(presented.encode("utf-8", "surrogateescape"), self.token.encode())

    @staticmethod
    def token_of(target: str) -> str | None:
        """The ``token`` query parameter of a request target (``/path?token=...``), or None."""
        query = target.split("?", 1)[1] if "?" in target else ""
        values = urllib.parse.parse_qs(query, keep_blank_values=True).get("token")
        return values[0] if values else None

    def refusal(self, target: str, headers, token: bool, origin: bool = True) -> tuple[int, str] | None:
        """(status, text) refusing the request for ``target`` with ``headers`` (websockets'
        Headers or http.server's, both with ``get_all``), or None if it may go on; ``token``:
        whether this route needs the token, ``origin`` whether it checks the Origin."""
        hosts, origins = headers.get_all("Host") or [], headers.get_all("Origin") or []
        if len(hosts) > 1 or len(origins) > 1:
            return 400, "more than one Host or Origin header; send one of each at most"
        host = hosts[0] if hosts else None
        why = self.check_host(host)
        if why is not None:
            return 421, why
        why = self.check_origin(origins[0] if origins and origin else None, host)
        if why is not None:
            return 403, why
        if token and not self.token_ok(self.token_of(target)):
            return 403, ("this needs the session token: open the URL the server printed, which ends in "
                         "?token=..., or add ?token=TOKEN to this one")
        return None

    def url(self, host: str, port: int, path: str = "/") -> str:
        """The URL of ``path`` at ``host:port`` with the token (what the server prints)."""
        host = f"[{host}]" if ":" in host else host
        query = "" if self.token is None else "?" + urllib.parse.urlencode({"token": self.token})
        return f"http://{host}:{port}{path}{query}"


def _machine_names() -> set[str]:
    """This machine's host names (what a LAN's DNS or mDNS may call it)."""
    names = set()
    try:
        name = socket.gethostname()
    except OSError:
        return names
    for n in (name, socket.getfqdn(name)):
        n = _bare(n)
        if n:
            names |= {n, n.split(".", 1)[0] + ".local"}
    return names
