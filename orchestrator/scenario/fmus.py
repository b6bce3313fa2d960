"""Where a scenario's ``fmu`` points: ``{fmus}/...`` for the project's own FMUs, else a relative path.

The folder of ``{fmus}`` is decided by :mod:`models.paths`, which imports nothing of the project
(so the data model needs nothing above it), and which ``models.build.output_dir`` builds into:
``$LVCA_FMU_DIR`` when set, else ``<repo>/fmus`` in a source checkout, else the per-user cache.
"""
from __future__ import annotations

from pathlib import Path

from models import paths

#: a scenario's ``fmu`` may start with this, for the folder the project's own FMUs are built in
FMUS_PLACEHOLDER = "{fmus}"
#: the repository root in a source checkout, else the site-packages folder (models/ lies beside orchestrator/)
REPO_DIR = Path(__file__).resolve().parents[2]


def fmus_folder() -> Path:
    """The folder of the project's own FMUs (``{fmus}`` in a scenario): ``$LVCA_FMU_DIR``, else
    ``fmus/`` in a source checkout, else a per-user cache (the folder models.build.output_dir builds in)."""
    return paths.fmus_folder(REPO_DIR)


def resolve_fmu(fmu: str, base: Path) -> Path:
    """The FMU file a scenario names: ``{fmus}/...`` in :func:`fmus_folder`, else relative to ``base``."""
    if fmu == FMUS_PLACEHOLDER or fmu.startswith(FMUS_PLACEHOLDER + "/"):
        return (fmus_folder() / fmu[len(FMUS_PLACEHOLDER):].lstrip("/")).resolve()
    return (Path(base) / fmu).resolve()
