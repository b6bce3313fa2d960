"""Where a scenario's ``fmu`` points: ``{fmus}/...`` for the project's own FMUs, else a relative path.

The folder of ``{fmus}`` is decided here, by the standard library alone, so that the data model
needs nothing above it: ``$LVCA_FMU_DIR`` when set, else ``<repo>/fmus`` in a source checkout,
else the per-user cache. ``models.build.output_dir`` builds into the same folder by the same
rule (tests/test_floors.py checks that the two agree).
"""
from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

#: a scenario's ``fmu`` may start with this, for the folder the project's own FMUs are built in
FMUS_PLACEHOLDER = "{fmus}"
#: the repository root in a source checkout, else the site-packages folder (models/ lies beside orchestrator/)
REPO_DIR = Path(__file__).resolve().parents[2]
#: the name of the per-user cache folder
CACHE_NAME = "lvca-cosim"


@functools.lru_cache(maxsize=None)
def _is_checkout(folder: Path) -> bool:
    pyproject = folder / "pyproject.toml"
    # our own pyproject.toml: not a user's project that `pip install --target .` filled
    return pyproject.is_file() and 'name = "lvca-cosim"' in pyproject.read_text(encoding="utf-8")


def _user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/lvca-cosim`` (``~/.cache/lvca-cosim``) on Linux and other Unix,
    ``~/Library/Caches/lvca-cosim`` on macOS, ``%LOCALAPPDATA%\\lvca-cosim`` on Windows."""
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = str(Path.home() / "Library" / "Caches")
    else:
        xdg = os.environ.get("XDG_CACHE_HOME", "")
        # the XDG spec says to ignore a relative path
        base = xdg if os.path.isabs(xdg) else str(Path.home() / ".cache")
    return Path(base) / CACHE_NAME


def fmus_folder() -> Path:
    """The folder of the project's own FMUs (``{fmus}`` in a scenario): ``$LVCA_FMU_DIR``, else
    ``fmus/`` in a source checkout, else a per-user cache (the folder models.build.output_dir builds in)."""
    env = os.environ.get("LVCA_FMU_DIR")
    if env:
        return Path(env).expanduser().resolve()
    if _is_checkout(REPO_DIR):
        return REPO_DIR / "fmus"
    return _user_cache_dir() / "fmus"


def resolve_fmu(fmu: str, base: Path) -> Path:
    """The FMU file a scenario names: ``{fmus}/...`` in :func:`fmus_folder`, else relative to ``base``."""
    if fmu == FMUS_PLACEHOLDER or fmu.startswith(FMUS_PLACEHOLDER + "/"):
        return (fmus_folder() / fmu[len(FMUS_PLACEHOLDER):].lstrip("/")).resolve()
    return (Path(base) / fmu).resolve()
