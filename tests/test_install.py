"""A non-editable install works like a library: from a clean copy of the repository (the
committed tree, HEAD), installed into a folder of its own, ``lvca run`` with no argument runs
the shipped default scenario from an empty folder, builds the FMUs into the per-user cache
(not into site-packages, not into the repository) and writes runs/ in the current folder; and
the package data is complete (scenarios, model sources, the C sources of the extensions).

The install is ``pip install --no-deps --no-build-isolation --no-index --target`` with this
interpreter when its setuptools can build a wheel (setuptools >= 70.1, or the ``wheel``
package). An older setuptools without ``wheel`` cannot, offline; then the same build commands
pip's wheel is made of (``setup.py build``: build_py with the package data, build_ext) write
the folder. Neither needs the network.
"""
from __future__ import annotations

import csv
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest
import setuptools

ROOT = Path(__file__).resolve().parent.parent
#: what the installed package must hold of the source tree: (folder, glob)
SHIPPED = [("scenarios", "**/*.toml"), ("scenarios", "**/*.csv"), ("models", "*/*.*"),
           ("lvca/csrc", "*.[ch]"), ("orchestrator/csrc", "*.[ch]")]
EXTENSIONS = ["lvca/_kernel", "lvca/_orca", "orchestrator/_operators", "orchestrator/_step"]


def _can_build_wheels() -> bool:
    version = tuple(int(p) for p in setuptools.__version__.split(".")[:2] if p.isdigit())
    return version >= (70, 1) or importlib.util.find_spec("wheel") is not None


def _clean_copy(dest: Path) -> Path:
    """The committed tree (HEAD) of the repository, without work in progress or built files;
    outside a git checkout (an unpacked sdist), the tree without what a build leaves."""
    if not (ROOT / ".git").exists():
        return Path(shutil.copytree(ROOT, dest, ignore=shutil.ignore_patterns(
            "build", "fmus", "runs", ".venv", "*.egg-info", "__pycache__", "*.so", ".*")))
    dest.mkdir()
    archive = dest.parent / "head.tar"
    with open(archive, "wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "HEAD"], stdout=f, check=True)
    with tarfile.open(archive) as tar:
        # the "data" filter exists from Python 3.11.4 on; the archive is our own either way
        tar.extractall(dest, **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
    return dest


def _install(src: Path, target: Path) -> None:
    if _can_build_wheels():
        command = [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                   "--no-index", "--target", str(target), str(src)]
    else:
        command = [sys.executable, "setup.py", "--quiet", "build", "--build-base", str(src / "build"),
                   "--build-lib", str(target)]
    proc = subprocess.run(command, cwd=src, capture_output=True, text=True)
    assert proc.returncode == 0, f"{' '.join(command)} failed:\n{proc.stdout}{proc.stderr}"


def _expected_cache(home: Path, xdg: Path) -> Path:
    if sys.platform == "darwin":
        return home / "Library" / "Caches" / "lvca-cosim" / "fmus"
    return xdg / "lvca-cosim" / "fmus"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """``(site, src, env)``: the installed folder, the clean copy it came from, and an
    environment that finds it first, with HOME and XDG_CACHE_HOME in the tmp folder."""
    base = tmp_path_factory.mktemp("install")
    src = _clean_copy(base / "src")
    site = base / "site"
    _install(src, site)
    env = {k: v for k, v in os.environ.items() if k != "LVCA_FMU_DIR"}
    env.update(PYTHONPATH=str(site), HOME=str(base / "home"), XDG_CACHE_HOME=str(base / "cache"))
    return site, src, env


def _python(env, cwd, *args):
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True)


def test_installed_package_holds_its_data(installed):
    site, src, _ = installed
    missing = [str(path.relative_to(src)) for folder, pattern in SHIPPED
               for path in (src / folder).glob(pattern)
               if path.is_file() and not (site / path.relative_to(src)).is_file()]
    assert missing == []
    assert (site / "scenarios" / "paper_four_robots.toml").is_file()
    assert (site / "models" / "Unicycle" / "model.c").is_file()
    for stem in EXTENSIONS:
        assert list(site.glob(f"{stem}.*")), f"the extension {stem} was not built into the install"
    assert not (site / "fmus").exists()  # no FMU is built into site-packages


def test_lvca_run_with_no_argument_works_installed(installed, tmp_path):
    site, _, env = installed
    cwd = tmp_path / "work"
    cwd.mkdir()
    where = _python(env, cwd, "-c", "import models.build as b; print(b.__file__); print(b.output_dir())")
    module, folder = where.stdout.split()
    cache = _expected_cache(Path(env["HOME"]), Path(env["XDG_CACHE_HOME"]))
    assert Path(module).is_relative_to(site) and Path(folder) == cache

    proc = _python(env, cwd, "-m", "orchestrator.cli", "run", "--t-end", "2", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert f"building {cache / '2.0' / 'Unicycle.fmu'}" in proc.stderr  # says where, on first use
    for model in ("Unicycle", "KinematicLag", "LVCA"):
        for version in ("2.0", "3.0"):
            assert (cache / version / f"{model}.fmu").is_file()
    signals = cwd / "runs" / "paper_four_robots" / "signals.csv"
    rows = list(csv.reader(signals.open()))
    assert rows[0][0] == "time" and float(rows[-1][0]) == pytest.approx(2.0)  # ran to --t-end
    assert not (site / "runs").exists() and not (site / "fmus").exists()

    # the FMUs are current now: a second run builds nothing
    again = _python(env, cwd, "-m", "orchestrator.cli", "run", "--t-end", "2", "--quiet", "--out", "again")
    assert again.returncode == 0 and "building" not in again.stderr


def test_fmu_folder_of_an_install_follows_lvca_fmu_dir_and_out(installed, tmp_path):
    _, _, env = installed
    chosen = tmp_path / "chosen"
    proc = _python({**env, "LVCA_FMU_DIR": str(chosen)}, tmp_path, "-m", "models.build", "--where")
    assert proc.returncode == 0 and Path(proc.stdout.strip()) == chosen
    proc = _python(env, tmp_path, "-m", "models.build", "--where", "--out", "elsewhere")
    assert proc.returncode == 0 and Path(proc.stdout.strip()) == tmp_path / "elsewhere"


def test_regress_of_the_users_scenario_works_installed(installed, tmp_path):
    """The built-in cases' references are not shipped: say so; a user's own scenario works."""
    _, _, env = installed
    proc = _python(env, tmp_path, "-m", "orchestrator.cli", "regress")
    assert proc.returncode == 2 and "tests/references/ of a source checkout" in proc.stderr
    assert _python(env, tmp_path, "-m", "orchestrator.cli", "new", "corners", "--robots", "2",
                   "-o", "mine.toml").returncode == 0
    mine = (tmp_path / "mine.toml").read_text()
    shorter, count = re.subn(r"^t_end = [0-9.]+", "t_end = 10.0", mine, flags=re.MULTILINE)
    assert count == 1, mine  # regress runs it twice: 10 s of it do (what is tested is regress, installed)
    (tmp_path / "mine.toml").write_text(shorter)
    made = _python(env, tmp_path, "-m", "orchestrator.cli", "regress", "mine.toml", "--update")
    assert made.returncode == 0, made.stdout + made.stderr
    assert (tmp_path / "references" / "mine" / "signals.csv").is_file()
    check = _python(env, tmp_path, "-m", "orchestrator.cli", "regress", "mine.toml")
    assert check.returncode == 0 and "OK" in check.stdout, check.stdout + check.stderr


def test_lvca_run_fmu_dir_builds_and_reads_the_fmus_there(installed, tmp_path):
    """--fmu-dir own: the FMUs missing there are built there. The folder starts with copies of the
    FMUs the install's cache holds (test_lvca_run_with_no_argument_works_installed built them),
    all but the Unicycle's, so that only those two are compiled again."""
    _, _, env = installed
    cache = _expected_cache(Path(env["HOME"]), Path(env["XDG_CACHE_HOME"]))
    if cache.is_dir():
        shutil.copytree(cache, tmp_path / "own", ignore=shutil.ignore_patterns("Unicycle.fmu*"))
    proc = _python(env, tmp_path, "-m", "orchestrator.cli", "run", "--t-end", "1", "--quiet", "--fmu-dir", "own")
    assert proc.returncode == 0, proc.stderr
    assert f"building {tmp_path / 'own' / '2.0' / 'Unicycle.fmu'}" in proc.stderr
    if cache.is_dir():  # the copies' stamps are read there: current, so not built again
        assert "LVCA.fmu" not in proc.stderr, proc.stderr
    assert (tmp_path / "runs" / "paper_four_robots" / "summary.json").is_file()
