"""Fixed-step regression references: the runs match, and a changed FMU is caught."""
from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from models import build
from models.reference import compare
from orchestrator import regress
from orchestrator.cli import main
from orchestrator.run import read_signals


@pytest.fixture(scope="module", autouse=True)
def fmus():
    build.ensure_built(quiet=True)


@pytest.mark.parametrize("case", list(regress.CASES))
def test_run_matches_its_reference(case):
    report = regress.check(case)
    assert report.ok, str(report)
    assert not [n for n in report.notes if "scenario" in n], report.notes


def test_a_departure_names_signal_first_time_and_size():
    ref = read_signals(regress.REFERENCES / "scripted_head_on" / "signals.csv")
    changed = {k: v.copy() for k, v in ref.items()}
    changed["left.x"][50:] += 2e-6  # t = 5 s on the 0.1 s grid
    changed["right.force"][100] += 1e-5  # inside its 2.5e-5 N tolerance
    (msg,) = compare(changed, ref, tolerances=regress.TOLERANCES)
    assert msg.startswith("left.x:") and "first departs at time 5 s by 2e-06" in msg


def _rebuilt_unicycle(tmp: Path, edit) -> Path:
    """Our Unicycle FMU rebuilt from edited sources, as a silent rebuild would produce."""
    src = build.fmu_path("Unicycle", 2)
    unzip = tmp / "unzip"
    with zipfile.ZipFile(src) as z:
        z.extractall(unzip)
    model = unzip / "sources" / "model.c"
    model.write_text(edit(model.read_text()))
    shutil.rmtree(unzip / "binaries")
    from fmpy.build import build_platform_binary

    build_platform_binary(str(unzip))
    out = tmp / "Unicycle.fmu"
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for f in sorted(unzip.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(unzip).as_posix())
    return out


def test_silently_rebuilt_fmu_with_changed_behaviour_is_caught(tmp_path):
    original = build.fmu_path("Unicycle", 2).resolve()
    text = (Path(build.__file__).parent / "Unicycle" / "model.c").read_text()
    assert "m->Kp_v = 60.0;" in text
    slower = _rebuilt_unicycle(tmp_path, lambda s: s.replace("m->Kp_v = 60.0;", "m->Kp_v = 50.0;"))
    report = regress.check("scripted_head_on", fmu_map={original: slower})
    assert not report.ok
    assert "rebuilt or replaced" in report.differences[0] and "behaves differently" in report.differences[0]
    assert any(d.startswith("left.v:") for d in report.differences)


def test_rebuild_with_the_same_behaviour_passes_but_is_noted(tmp_path):
    original = build.fmu_path("Unicycle", 2).resolve()
    same = _rebuilt_unicycle(tmp_path, lambda s: s + "\n/* rebuilt */\n")
    report = regress.check("scripted_head_on", fmu_map={original: same})
    assert report.ok, str(report)
    assert any("rebuilt or replaced" in n for n in report.notes)


def test_update_regenerates_and_reports_changes(tmp_path, monkeypatch, capsys):
    refs = tmp_path / "references"
    shutil.copytree(regress.REFERENCES / "scripted_head_on", refs / "scripted_head_on")
    monkeypatch.setattr(regress, "REFERENCES", refs)
    path = refs / "scripted_head_on" / "signals.csv"
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    col = header.index("right.v_ref")
    row = lines[30].split(",")
    row[col] = repr(float(row[col]) + 0.01)
    lines[30] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    assert main(["regress", "scripted_head_on"]) == 1
    assert "right.v_ref" in capsys.readouterr().out
    assert main(["regress", "scripted_head_on", "--update"]) == 0
    out = capsys.readouterr().out
    assert "changed: right.v_ref" in out and "first departs at time 2.9 s" in out
    assert main(["regress", "scripted_head_on"]) == 0
    ref = read_signals(path)
    # stored rows are every tenth point of the exact k*h grid
    assert np.array_equal(ref["time"], np.arange(0, 2001, 10) * 0.01)
