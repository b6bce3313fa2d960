"""`lvca validate SCENARIO`: every load-time check of a run and each plant FMU loaded, without
running or writing anything. Exit 0 with one summary line, 2 for a scenario problem (the key
named), 1 for an FMU that fails to load; an FMU that crashes or hangs while loaded is reported
for its robot and the robots after it are still checked. Through the CLI, in process."""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from _foreign_fmus import rewrite_fmu
from models import build
from orchestrator.cli import main
from orchestrator.fmu.validate import load_check_isolated_many
from orchestrator import load_scenario
from orchestrator.scenario import toml_value

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="module")
def unicycle() -> Path:
    build.ensure_built(quiet=True)
    return build.fmu_path("Unicycle", 2)


def validate(capsys, *args) -> tuple[int, str, str]:
    code = main(["validate", *map(str, args)])
    out = capsys.readouterr()
    return code, out.out, out.err


def write_scenario(path: Path, robots: list[tuple[str, str, dict]], t_end: float = 2.0) -> Path:
    """``robots``: (name, fmu, parameters) each, 2 m apart on a line, scripted."""
    lines = ['name = "validate_test"', f"t_end = {t_end!r}", "h = 0.02"]
    for i, (name, fmu, parameters) in enumerate(robots):
        lines += ["", "[[robots]]", f"name = {toml_value(name)}", f"fmu = {toml_value(str(fmu))}",
                  f"goal = [{2.0 * i!r}, 5.0]", "[robots.parameters]", f"x0 = {2.0 * i!r}",
                  *(f"{k} = {toml_value(v)}" for k, v in parameters.items()),
                  "[robots.operator]", 'type = "scripted"', "v_ref = 0.1"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def shared_library(tmp_path: Path, name: str, body: str) -> Path:
    """A shared library whose constructor runs ``body`` (C) when it is loaded."""
    source = tmp_path / f"{name}.c"
    source.write_text("#include <signal.h>\n#include <stdio.h>\n#include <unistd.h>\n"
                      f"__attribute__((constructor)) static void on_load(void) {{ {body} }}\n")
    library = tmp_path / f"{name}.so"
    subprocess.run([shutil.which("cc") or "cc", "-shared", "-fPIC", str(source), "-o", str(library)], check=True)
    return library


def with_binary(unicycle: Path, library: Path, out: Path) -> Path:
    return rewrite_fmu(unicycle, out, members=lambda name, data: library.read_bytes() if name.endswith(".so") else data)


@pytest.mark.parametrize("name, line", [
    ("paper_four_robots", "OK: 4 robots (robot1, robot2, robot3, robot4), 1 FMU loaded (2.0/Unicycle.fmu), "
                          "h = 0.01 s, t_end = 40.0 s (4000 steps), filter lvca"),
    ("scripted_head_on", "OK: 2 robots (left, right), 2 FMUs loaded (2.0/Unicycle.fmu, 3.0/Unicycle.fmu), "
                         "h = 0.01 s, t_end = 20.0 s (2000 steps), filter lvca"),
    ("corridor_pillar", "OK: 1 robot (robot1), 1 FMU loaded (2.0/Unicycle.fmu), h = 0.01 s, t_end = 30.0 s "
                        "(3000 steps), filter lvca, 3 obstacles"),
])
def test_a_shipped_scenario_is_ok_in_one_line_and_nothing_is_written(tmp_path, capsys, monkeypatch, unicycle,
                                                                     name, line):
    monkeypatch.chdir(tmp_path)
    fmus = [r.plant.fmu for r in load_scenario(SCENARIOS / f"{name}.toml").robots]
    before = [os.stat(f).st_mtime_ns for f in fmus]
    code, out, err = validate(capsys, SCENARIOS / f"{name}.toml")
    assert code == 0, err
    assert out == f"{SCENARIOS / name}.toml: {line}\n" and err == ""
    assert list(tmp_path.iterdir()) == []  # no runs/, nothing
    assert [os.stat(f).st_mtime_ns for f in fmus] == before


def test_a_scenario_problem_exits_2_naming_the_key(tmp_path, capsys, unicycle):
    path = write_scenario(tmp_path / "s.toml", [("a", unicycle, {}), ("b", unicycle, {})])
    path.write_text(path.read_text().replace('name = "b"', 'name = "b"\nv_max = -1.0'))
    code, out, err = validate(capsys, path)
    assert code == 2 and out == ""
    assert f"{path}: robots[1].v_max = -1.0: robot 'b' (the 2nd robot): must be >= 0.0 m/s" in err


def test_an_fmu_that_refuses_a_parameter_exits_1_and_no_load_skips_it(tmp_path, capsys, unicycle):
    path = write_scenario(tmp_path / "s.toml", [("good", unicycle, {}), ("heavy", unicycle, {"m": -30.0})])
    code, out, err = validate(capsys, path)
    assert code == 1 and out == ""
    assert f"FMU '{unicycle}' (robot 'heavy'): fmi2SetReal returned Error" in err
    assert "m = -30 is out of range: it must be > 0" in err and "robot 'good'" not in err
    assert err.endswith(f"lvca validate: {path}: 1 FMU problem(s); a run would stop before its first step\n")
    # --no-load reads the model descriptions and the ports, not the binaries
    code, out, err = validate(capsys, path, "--no-load")
    assert code == 0 and "2 robots (good, heavy), 1 FMU described, not loaded (2.0/Unicycle.fmu)" in out


def test_a_crash_is_the_robots_and_the_robots_after_it_are_still_loaded(tmp_path, capsys, unicycle):
    """One child loads every robot; robot 'crash' kills it (SIGSEGV when its binary is loaded),
    and robot 'heavy' after it is loaded in a new child and its own problem found."""
    library = shared_library(tmp_path, "boom", 'fputs("boom: crashing on load\\n", stderr); raise(SIGSEGV);')
    crash = with_binary(unicycle, library, tmp_path / "crash.fmu")
    path = write_scenario(tmp_path / "s.toml", [("good", unicycle, {}), ("crash", crash, {}),
                                                 ("heavy", unicycle, {"m": -30.0})])
    code, out, err = validate(capsys, path)
    assert code == 1, err
    assert f"FMU '{crash}' (robot 'crash'): the FMU crashed the process (SIGSEGV)" in err
    assert "boom: crashing on load" in err
    assert f"FMU '{unicycle}' (robot 'heavy'): fmi2SetReal returned Error" in err
    assert "robot 'good'" not in err and "2 FMU problem(s)" in err


def test_a_hang_is_the_robots_and_the_robots_after_it_are_still_loaded(tmp_path, unicycle):
    library = shared_library(tmp_path, "stuck", 'fputs("stuck: sleeping\\n", stderr); for (;;) sleep(1);')
    stuck = with_binary(unicycle, library, tmp_path / "stuck.fmu")
    sc = load_scenario(write_scenario(tmp_path / "s.toml", [("stuck", stuck, {}), ("good", unicycle, {})]))
    results = load_check_isolated_many([r.plant for r in sc.robots], h=sc.h, timeout=8.0)
    assert len(results) == 2 and results[1] == []
    assert results[0] == [f"FMU '{stuck}' (robot 'stuck'): loading, instantiating and initialising it did not "
                          "finish within 8 s; the FMU hangs there. What to do: report it to the FMU's exporter"]


def test_the_projects_fmus_are_not_built(tmp_path, capsys, monkeypatch):
    """An empty {fmus} folder stays empty: validate builds nothing (a run would build them)."""
    empty = tmp_path / "fmus"
    empty.mkdir()
    monkeypatch.setenv("LVCA_FMU_DIR", os.environ.get("LVCA_FMU_DIR", ""))  # --fmu-dir sets it; put it back after
    code, out, err = validate(capsys, SCENARIOS / "scripted_head_on.toml", "--fmu-dir", empty)
    assert code == 2 and out == ""
    assert "robots[0].fmu = '{fmus}/2.0/Unicycle.fmu'" in err and "does not exist" in err
    assert list(empty.iterdir()) == []


def test_a_once_per_process_fmu_is_loaded_alone_and_the_warnings_are_the_runs(tmp_path, capsys):
    """An FMU that allows one instance per process (and refuses a second, as such an FMU may)
    gets a child of its own per robot, as a run gives it a worker of its own; the SI warning
    is printed once for the robots sharing FMU and mapping."""
    from _foreign_fmus import pythonfmu_plant, scenario

    fmu = pythonfmu_plant(tmp_path / "py", "OncePlant", once=True, refuse_second=True)
    path = scenario(tmp_path / "once.toml", fmu, robots=2)
    code, out, err = validate(capsys, path)
    assert code == 0, err
    assert out.startswith(f"{path}: OK: 2 robots (r1, r2), 1 FMU loaded (py/OncePlant.fmu)")
    assert err.count("declare no unit, so SI is assumed") == 1
    assert f"lvca validate: warning: robots 'r1' and 'r2', FMU '{fmu}': " in err


@pytest.mark.parametrize("where, text", [
    ("start", "x0 = 1e308"), ("goal", None), ("obstacle", "center = [1e308, 0.0]"), ("arena", None)])
def test_coordinates_beyond_the_limit_are_refused_by_key(tmp_path, capsys, unicycle, where, text):
    # 1e308 squared overflows: distances came out NaN, so an overlapping start passed unseen
    path = write_scenario(tmp_path / "far.toml", [("a", unicycle, {}), ("b", unicycle, {})])
    raw = path.read_text()
    key = {"start": "robots[0].parameters", "goal": "robots[1].goal", "obstacle": "obstacles[0].center",
           "arena": "arena.x"}[where]
    if where == "start":
        raw = raw.replace("x0 = 0.0", "x0 = 1e308", 1)
    elif where == "goal":
        raw = raw.replace("goal = [2.0, 5.0]", "goal = [2.0, -1e300]")
    elif where == "obstacle":
        raw = raw.replace('h = 0.02', 'h = 0.02\n[[obstacles]]\ncenter = [1e308, 0.0]\nradius = 1.0', 1)
    else:
        raw = raw.replace('h = 0.02', 'h = 0.02\narena = { x = [-1e7, 10.0], y = [-10.0, 10.0] }', 1)
    path.write_text(raw)
    code, out, err = validate(capsys, path)
    assert code == 2 and "Traceback" not in err and "RuntimeWarning" not in err
    line = next(line for line in err.splitlines() if key in line)
    assert "1e+06 m" in line, err
