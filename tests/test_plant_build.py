"""models.build (the FMU folder, incremental hash-pinned builds), rebuilding an FMU
from its own sources with fmpy, and the reference result models/Unicycle/Unicycle_out.csv."""
from __future__ import annotations

import contextlib
import io
import shutil
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import extract
from fmpy.build import build_platform_binary

from models import build, reference
from orchestrator.regress import departures

from _plant_helpers import Plant, Run, cleanup_unzipped, simulate


@pytest.fixture(scope="module", autouse=True)
def built_fmus():
    build.ensure_built()
    yield
    cleanup_unzipped()


def test_fmu_paths():
    assert build.fmu_path() == build.output_dir() / "2.0" / "Unicycle.fmu"
    assert build.fmu_path("Unicycle", 3).parts[-2:] == ("3.0", "Unicycle.fmu")
    with pytest.raises(ValueError, match="fmi_version"):
        build.fmu_path("Unicycle", 1)
    with pytest.raises(ValueError, match="no folder models/Bicycle"):
        build.fmu_path("Bicycle")


def test_output_dir_is_lvca_fmu_dir_else_the_checkout_else_the_user_cache(tmp_path, monkeypatch):
    home, xdg = tmp_path / "home", tmp_path / "xdg"
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("XDG_CACHE_HOME", str(xdg))
    monkeypatch.delenv("LVCA_FMU_DIR", raising=False)
    assert build.is_source_checkout() and build.output_dir() == build.REPO_DIR / "fmus"
    monkeypatch.setenv("LVCA_FMU_DIR", "~/mine")
    assert build.output_dir() == home / "mine"
    monkeypatch.setenv("LVCA_FMU_DIR", "")  # empty counts as unset
    assert build.output_dir() == build.REPO_DIR / "fmus"

    # installed: models/ in a folder without pyproject.toml (site-packages)
    monkeypatch.setattr(build, "REPO_DIR", tmp_path / "site-packages")
    monkeypatch.setattr(sys, "platform", "linux")
    assert not build.is_source_checkout() and build.output_dir() == xdg / "lvca-cosim" / "fmus"
    assert build.fmu_path("LVCA", 3) == xdg / "lvca-cosim" / "fmus" / "3.0" / "LVCA.fmu"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")  # the XDG spec: ignore a relative path
    assert build.output_dir() == home / ".cache" / "lvca-cosim" / "fmus"
    monkeypatch.setattr(sys, "platform", "darwin")
    assert build.output_dir() == home / "Library" / "Caches" / "lvca-cosim" / "fmus"
    monkeypatch.setattr(sys, "platform", "win32")
    monkeypatch.setenv("LOCALAPPDATA", str(tmp_path / "local"))
    assert build.output_dir() == tmp_path / "local" / "lvca-cosim" / "fmus"
    monkeypatch.setenv("LVCA_FMU_DIR", str(tmp_path / "chosen"))
    assert build.output_dir() == tmp_path / "chosen"


def test_build_cli_out_where_and_bad_folder(tmp_path, capsys):
    # (building with --out is in test_build_is_incremental_and_pinned, which has the FMUs)
    assert build.main(["--out", str(tmp_path), "--check"]) == 1
    assert sorted(capsys.readouterr().out.splitlines()) == sorted(
        f"{tmp_path / f'{v}.0' / f'{m}.fmu'}: first use" for m in build.model_names() for v in build.FMI_VERSIONS)
    assert build.main(["--where"]) == 0 and capsys.readouterr().out.strip() == str(build.output_dir())
    assert build.main(["--where", "--out", str(tmp_path / "x")]) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "x")
    (tmp_path / "file").write_text("")
    with pytest.raises(SystemExit) as exit_:
        build.main(["--out", str(tmp_path / "file")])
    assert exit_.value.code == 2 and "is a file; give a folder with --out DIR or LVCA_FMU_DIR" in capsys.readouterr().err


def test_platform_names_agree_with_fmpy():
    plat = build.host_platform()
    assert plat.fmi2_dir == fmpy.platform
    assert plat.fmi3_dir == fmpy.platform_tuple
    assert plat.extension == fmpy.sharedLibraryExtension


def test_every_model_folder_is_discovered():
    assert {"Unicycle", "KinematicLag"} <= set(build.model_names())
    assert {(t.model, t.fmi_version) for t in build.targets()} == {
        (m, v) for m in build.model_names() for v in build.FMI_VERSIONS}


@pytest.fixture(scope="module")
def first_build(tmp_path_factory):
    """``(folder, built, out)``: build_all into an empty folder, what it returned and printed; done
    once for the tests that start from a first build (each works on a copy of the folder)."""
    folder = tmp_path_factory.mktemp("first_build")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        built = build.build_all(out_dir=folder)
    return folder, built, out.getvalue()


def copy_of(folder: Path, dest: Path) -> Path:
    """A copy of a build folder (the FMUs, their stamps, the lock file)."""
    return Path(shutil.copytree(folder, dest))


def test_build_is_incremental_and_pinned(first_build, tmp_path, capsys, monkeypatch):
    folder, built, out = first_build
    every = [folder / f"{v}.0" / f"{m}.fmu" for m in build.model_names() for v in build.FMI_VERSIONS]
    assert built == every
    assert "built 2.0/Unicycle.fmu" in out.replace(str(folder) + "/", "")
    tmp_path = copy_of(folder, tmp_path / "out")  # the stamps name the bytes, not the folder
    every = [tmp_path / f"{v}.0" / f"{m}.fmu" for m in build.model_names() for v in build.FMI_VERSIONS]

    assert build.build_all(out_dir=tmp_path) == []
    assert capsys.readouterr().out.count("is up to date") == len(every)
    # python -m models.build --out DIR: the same folder, so nothing to build
    assert build.main(["--out", str(tmp_path), "--check"]) == 0
    assert build.main(["--out", str(tmp_path)]) == 0
    assert capsys.readouterr().out.count("is up to date") == len(every)

    # the builds are reproducible: same sources, same bytes (forced: the Unicycle's targets only,
    # the cheapest to compile; force applies to each target alike)
    first = (tmp_path / "2.0" / "Unicycle.fmu").read_bytes()
    all_targets = build.targets
    with monkeypatch.context() as patch:
        patch.setattr(build, "targets", lambda out_dir=None: [t for t in all_targets(out_dir) if t.model == "Unicycle"])
        unicycles = [p for p in every if p.stem == "Unicycle"]
        assert build.build_all(force=True, quiet=True, out_dir=tmp_path) == unicycles
    assert (tmp_path / "2.0" / "Unicycle.fmu").read_bytes() == first
    assert capsys.readouterr().out == ""

    # a tampered FMU is noticed and replaced
    with open(tmp_path / "3.0" / "Unicycle.fmu", "ab") as f:
        f.write(b"tampered")
    target3 = [t for t in build.targets(tmp_path) if t.fmi_version == 3 and t.model == "Unicycle"][0]
    assert build.staleness(target3) == "FMU modified since it was built"
    assert build.build_all(quiet=True, out_dir=tmp_path) == [tmp_path / "3.0" / "Unicycle.fmu"]

    # a change of the recipe (here the compiler flags) makes both stale
    monkeypatch.setattr(build, "CFLAGS", build.CFLAGS + ["-DSOMETHING_NEW"])
    assert {build.staleness(t) for t in build.targets(tmp_path)} == {"sources changed"}


def test_ensure_built_says_what_it_builds(first_build, tmp_path, capsys):
    """ensure_built on a folder where the Unicycle's FMUs are missing (the rest current: a copy
    of a first build) builds them and says so; then it is silent."""
    tmp_path = copy_of(first_build[0], tmp_path / "out")
    for version in build.FMI_VERSIONS:
        (tmp_path / f"{version}.0" / "Unicycle.fmu").unlink()
    build.ensure_built(out_dir=tmp_path)
    err = capsys.readouterr().err
    assert "building" in err and "2.0/Unicycle.fmu from models/Unicycle (first use) ..." in err
    assert "LVCA" not in err and "KinematicLag" not in err  # the current ones are left alone
    assert (tmp_path / "3.0" / "Unicycle.fmu").is_file()
    build.ensure_built(out_dir=tmp_path)
    assert capsys.readouterr().err == ""


def test_inconsistent_value_references_are_caught(tmp_path, monkeypatch):
    """check_model compares config.h with the descriptions; a wrong number is reported."""
    fake = tmp_path / "Unicycle"
    shutil.copytree(build.MODELS_DIR / "Unicycle", fake)
    text = (fake / "FMI3.xml").read_text().replace('name="theta" valueReference="5"',
                                                    'name="theta" valueReference="55"')
    (fake / "FMI3.xml").write_text(text)
    monkeypatch.setattr(build, "MODELS_DIR", tmp_path)
    problems = build.check_model("Unicycle")
    assert "FMI3.xml: value references differ" in problems[0] and "['theta']" in problems[0]
    assert "FMI3.xml: variables must be listed in value-reference order" in problems[1]
    with pytest.raises(build.BuildError, match="inconsistent"):
        build.build_target(build.targets(tmp_path / "out")[1])


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmpy_rebuilds_the_binary_from_the_fmu_sources(tmp_path, fmi_version):
    """What `fmpy compile` does: CMake over the sources the FMU lists. The
    rebuilt binary must then simulate like the original."""
    assert shutil.which("cmake"), "fmpy compile needs cmake (Debian: apt-get install cmake)"
    unzipdir = Path(extract(str(build.fmu_path("Unicycle", fmi_version)), unzipdir=tmp_path / "fmu"))
    binary = next((unzipdir / "binaries").rglob("Unicycle.so"))
    original = binary.read_bytes()
    binary.unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(unzipdir, build_dir=tmp_path / "cmake")
    assert binary.is_file() and binary.read_bytes() != original
    run = Run.piecewise(0.01, [(1.0, 1.0, 0.5), (1.0, -0.2, -1.0)])
    plant = Plant(fmi_version, unzipdir=str(unzipdir))
    try:
        plant.initialize()
        rebuilt = simulate(plant, run)
    finally:
        plant.free()
    plant = Plant(fmi_version)
    try:
        plant.initialize()
        shipped = simulate(plant, run)
    finally:
        plant.free()
    # other flags (-O3, FMA contraction on some CPUs) may move the last bits only
    np.testing.assert_allclose(rebuilt, shipped, rtol=0, atol=1e-12)


# ---- reference result ---------------------------------------------------------------------

def test_reference_file_matches_its_schedule():
    ref = reference.read_csv(reference.reference_path("Unicycle"))
    schedule = reference.UNICYCLE_SCHEDULE
    assert list(ref) == ["time", *reference.INPUTS, *reference.OUTPUTS]
    assert np.array_equal(ref["time"], schedule.times())
    for k in (0, 150, 450, 700, 999):
        inputs = schedule.inputs_at(ref["time"][k])
        assert ref["v_ref"][k] == inputs["v_ref"] and ref["omega_ref"][k] == inputs["omega_ref"]
    # the reference exercises both regimes: below the torque limit at first, then at it
    assert np.abs(ref["tau_right"][:100]).max() < 0.55
    assert np.abs(ref["tau_right"]).max() == 0.55


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_reference_regression(fmi_version):
    ref = reference.read_csv(reference.reference_path("Unicycle"))
    result = reference.simulate(build.fmu_path("Unicycle", fmi_version), reference.UNICYCLE_SCHEDULE)
    assert departures(result, ref, lambda column: (reference.ATOL, reference.RTOL)) == ([], [])


def test_compare_reports_a_difference():
    ref = reference.read_csv(reference.reference_path("Unicycle"))
    changed = {k: v.copy() for k, v in ref.items()}
    changed["v"][500] += 1e-6
    found, problems = departures(changed, ref, lambda column: (reference.ATOL, reference.RTOL))
    assert problems == [] and [(d.column, d.rows, d.first_time) for d in found] == [("v", 1, 5.0)]
    assert str(found[0]).startswith("v: 1 of 1001 rows") and "first departs at t = 5 s" in str(found[0])
