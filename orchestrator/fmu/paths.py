"""How a file the project writes names an FMU (or any file a run read) so that it travels."""
from __future__ import annotations

import os
from pathlib import Path

from ..scenario.fmus import FMUS_PLACEHOLDER, fmus_folder


def portable_path(path: Path, folder: Path | None) -> str:
    """How a file in ``folder`` names the file ``path``, the same on every machine.

    ``{fmus}/...`` when it is one of the project's own FMUs (so it is found wherever they are
    built), else relative to ``folder`` (so a folder moved with the files beside it still finds
    them; docs/export.md). Absolute when ``folder`` is None or no relative path exists (another
    drive on Windows). A replay.toml names its FMUs so (``folder``: the run folder), and a
    regression reference's metadata.json names the scenario's (``folder``: the scenario's).
    """
    path = Path(path).resolve()
    try:
        return FMUS_PLACEHOLDER + "/" + path.relative_to(fmus_folder().resolve()).as_posix()
    except ValueError:
        pass
    if folder is None:
        return str(path)
    try:
        return Path(os.path.relpath(path, Path(folder).resolve())).as_posix()
    except ValueError:  # Windows: no relative path between two drives
        return str(path)
