"""The operator station's files (``station/``: plain HTML, CSS and JS, shipped as package data)."""
from __future__ import annotations

from importlib import resources

#: the files a server may send, by URL path, with their content types
FILES = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/station.js": ("station.js", "text/javascript; charset=utf-8"),
    "/station.css": ("station.css", "text/css; charset=utf-8"),
}


def static_file(path: str) -> tuple[bytes, str] | None:
    """The body and content type of the station file at URL ``path`` (query ignored), or None."""
    entry = FILES.get(path.split("?", 1)[0])
    if entry is None:
        return None
    name, content_type = entry
    return resources.files(__package__).joinpath("station", name).read_bytes(), content_type
