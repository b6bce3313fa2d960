"""One compile per distinct FMU and test session, for the tests whose subject is what an FMU
does rather than its build: :func:`memoize_build_target` replaces models.build.build_target by
one that keeps a copy of each FMU it compiles, keyed by models.build.source_hash (everything
the FMU is made from: description, sources, compiler and flags), and hands that copy out when
the same target comes again.

Why it changes nothing the tests see: the builds are reproducible, the same sources giving the
same bytes (tests/test_plant_build.py, test_build_is_incremental_and_pinned), so the copy is the
FMU a new compile would give. The first build of each distinct target is a real one, through
models.build's own build_target. `lvca export` (orchestrator/ssp.py) compiles its LVCA FMU into a
temporary folder each time, so without this the export tests compile the same LVCA FMU again and
again.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from models import build


def memoize_build_target(monkeypatch, folder: Path) -> dict[str, int]:
    """Patch models.build.build_target (through ``monkeypatch``) to reuse the builds kept in
    ``folder``. Returns counters ``{"built": ..., "reused": ...}`` that the patched function keeps."""
    real = build.build_target
    counts = {"built": 0, "reused": 0}

    def build_target(target: build.Target) -> Path:
        kept = Path(folder) / build.source_hash(target) / target.fmu.name
        kept_stamp = kept.with_name(kept.name + ".sha256")
        if kept.is_file() and kept_stamp.is_file():
            target.fmu.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(kept, target.fmu)
            shutil.copyfile(kept_stamp, target.stamp)  # the stamp names the bytes, not the path
            counts["reused"] += 1
            return target.fmu
        fmu = real(target)
        kept.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(fmu, kept)
        shutil.copyfile(target.stamp, kept_stamp)
        counts["built"] += 1
        return fmu

    monkeypatch.setattr(build, "build_target", build_target)
    return counts
