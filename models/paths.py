"""The folder of the project's own FMUs (``{fmus}`` in a scenario), decided in one place.

It imports nothing of the project, so that both the build (:mod:`models.build`) and the
scenario data model (``orchestrator/scenario/fmus.py``, which may import nothing above it)
take the rule from here.
"""
from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

#: the application's folder name in the per-user cache
CACHE_NAME = "lvca-cosim"


@functools.lru_cache(maxsize=None)
def is_checkout(folder: Path) -> bool:
    """True when ``folder`` is this project's source tree (a clone, an editable install)."""
    pyproject = folder / "pyproject.toml"
    # our own pyproject.toml: not a user's project that `pip install --target .` filled
    return pyproject.is_file() and 'name = "lvca-cosim"' in pyproject.read_text(encoding="utf-8")


def user_cache_dir() -> Path:
    """The per-user cache of lvca-cosim: ``$XDG_CACHE_HOME/lvca-cosim`` (``~/.cache/lvca-cosim``)
    on Linux and other Unix, ``~/Library/Caches/lvca-cosim`` on macOS,
    ``%LOCALAPPDATA%\\lvca-cosim`` on Windows."""
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = str(Path.home() / "Library" / "Caches")
    else:
        xdg = os.environ.get("XDG_CACHE_HOME", "")
        # the XDG spec says to ignore a relative path
        base = xdg if os.path.isabs(xdg) else str(Path.home() / ".cache")
    return Path(base) / CACHE_NAME


def fmus_folder(repo_dir: Path) -> Path:
    """The folder of the project's FMUs when the packages lie in ``repo_dir``: ``$LVCA_FMU_DIR``
    when set, else ``<repo_dir>/fmus`` in a source checkout, else ``user_cache_dir()/fmus``
    (an installed package, whose folder may not be writable)."""
    env = os.environ.get("LVCA_FMU_DIR")
    if env:
        return Path(env).expanduser().resolve()
    if is_checkout(repo_dir):
        return repo_dir / "fmus"
    return user_cache_dir() / "fmus"
