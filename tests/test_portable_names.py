"""One way to name a file so that it travels (orchestrator.fmu.paths.portable_path): a regression
reference's metadata.json and a run folder's replay.toml name the same FMUs by the same rule,
``{fmus}/...`` for the project's own and relative to their own folder for a foreign one, and
neither fails when no relative path exists (an FMU on another drive, on Windows)."""
from __future__ import annotations

import json
import os
import shutil
import tomllib
from pathlib import Path

from orchestrator.cli import main
from orchestrator.fmu.paths import portable_path
from tests.test_replay_portable import site


def test_regress_and_replay_name_the_foreign_fmu_by_the_one_rule(tmp_path, capfd):
    here = tmp_path / "here"
    here.mkdir()
    scenario = site(here)  # SkidBot.fmu (FMI 3.0, km/h and deg) beside it, and {fmus}/2.0/Unicycle.fmu
    assert main(["regress", str(scenario), "--update"]) == 0
    meta = json.loads((here / "references" / "portable" / "metadata.json").read_text())
    assert list(meta["fmus"]) == ["SkidBot.fmu", "{fmus}/2.0/Unicycle.fmu"]
    assert [e["robots"] for e in meta["fmus"].values()] == [["skid"], ["uni"]]
    assert main(["run", str(scenario), "--out", str(here / "runs" / "a"), "--quiet"]) == 0
    replay = tomllib.loads((here / "runs" / "a" / "replay.toml").read_text())
    assert [r["fmu"] for r in replay["robots"]] == ["../../SkidBot.fmu", "{fmus}/2.0/Unicycle.fmu"]
    # the same rule from each file's own folder
    for folder, names in ((here, list(meta["fmus"])), (here / "runs" / "a", [r["fmu"] for r in replay["robots"]])):
        assert [portable_path(here / "SkidBot.fmu", folder), names[1]] == names
        assert (folder / names[0]).resolve() == (here / "SkidBot.fmu").resolve()

    # the whole site moved: the reference still names the same FMUs, so nothing is reported changed
    there = tmp_path / "elsewhere" / "site"
    shutil.move(here, there)
    capfd.readouterr()
    assert main(["regress", str(there / "portable.toml")]) == 0
    out = capfd.readouterr().out
    assert ": OK, " in out and "changed:" not in out, out


def test_an_fmu_with_no_relative_path_is_named_absolute(tmp_path, capfd, monkeypatch):
    """Windows' os.path.relpath raises ValueError for two drives; the reference then names the
    FMU by its absolute path instead of failing (it failed with ValueError before)."""
    here = tmp_path / "here"
    here.mkdir()
    scenario = site(here)
    relpath = os.path.relpath

    def another_drive(path, start=os.curdir):
        if str(path).endswith("SkidBot.fmu"):
            raise ValueError(f"path is on mount 'D:', start on mount 'C:'")
        return relpath(path, start)

    monkeypatch.setattr(os.path, "relpath", another_drive)
    assert main(["regress", str(scenario), "--update"]) == 0, capfd.readouterr().err
    meta = json.loads((here / "references" / "portable" / "metadata.json").read_text())
    assert list(meta["fmus"]) == [str((here / "SkidBot.fmu").resolve()), "{fmus}/2.0/Unicycle.fmu"]
    assert main(["run", str(scenario), "--out", str(here / "run"), "--quiet"]) == 0
    replay = tomllib.loads((here / "run" / "replay.toml").read_text())
    assert replay["robots"][0]["fmu"] == list(meta["fmus"])[0]
    assert Path(replay["robots"][0]["fmu"]).is_absolute()
