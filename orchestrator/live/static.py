"""The operator station's files (``station/``: plain HTML, CSS and JS, shipped as package data)."""
from __future__ import annotations

from importlib import resources

#: content types by file extension; no other file is ever sent
TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".png": "image/png",
    ".svg": "image/svg+xml",
}


def static_file(path: str) -> tuple[bytes, str] | None:
    """The body and content type of the station file at URL ``path`` (query ignored), or None.

    ``/`` is ``index.html``; only plain names directly in ``station/`` are served, so no URL
    reaches another file of the package.
    """
    name = path.split("?", 1)[0].lstrip("/") or "index.html"
    dot = name.rfind(".")
    if "/" in name or "\\" in name or name.startswith(".") or dot < 0 or name[dot:] not in TYPES:
        return None
    file = resources.files(__package__).joinpath("station", name)
    if not file.is_file():
        return None
    return file.read_bytes(), TYPES[name[dot:]]
