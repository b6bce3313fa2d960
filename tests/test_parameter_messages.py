"""A wrong plant parameter is the parameter's problem, at its own key: it names the robot
(``robots[1].parameters.init_hedding``, or the robots that inherit a ``[defaults.parameters]``
value), the value, the FMU file and the closest parameter the FMU has, in ``lvca run`` and
``lvca validate`` alike (exit 2).

The plant is foreign: the FMI 3.0 KinematicLag with its start parameters renamed init_x,
init_y, init_heading (tests/_foreign_fmus.py), which the project does not ship.
"""
from __future__ import annotations

import difflib
import re
import subprocess
import sys
from pathlib import Path

import pytest

from _foreign_fmus import LAG_PORTS, renamed_lag_fmu
from models import build
from orchestrator.errors import ScenarioError
from orchestrator import load_scenario

PROJECT = Path(__file__).resolve().parent.parent
RENAMED = {"start_x": "init_x", "start_y": "init_y", "start_heading": "init_heading"}


@pytest.fixture(scope="module")
def foreign(tmp_path_factory) -> Path:
    return renamed_lag_fmu(tmp_path_factory.mktemp("foreign") / "InitBot.fmu", RENAMED)


def write(path: Path, fmu: Path, defaults: dict, robots: list[dict], second_fmu: Path | None = None) -> Path:
    """A scenario: [defaults] with the FMU, its ports and ``defaults`` as parameters; one robot
    per ``robots`` entry (its own parameters), the second on ``second_fmu`` if given."""
    lines = [f'name = "{path.stem}"', "t_end = 0.2", "[filter]", 'variant = "paper"',
             "[defaults]", f'fmu = "{fmu}"', "[defaults.ports]"]
    lines += [f'{role} = "{var}"' for role, var in LAG_PORTS.items()] + ["omega = false"]
    lines += ["[defaults.parameters]"] + [f"{k} = {v}" for k, v in defaults.items()]
    lines += ["[defaults.operator]", 'type = "scripted"', "v_ref = 0.1", "omega_ref = 0.0"]
    for i, params in enumerate(robots):
        lines += ["[[robots]]", f'name = "bot{i + 1}"']
        if i == 1 and second_fmu is not None:
            lines += [f'fmu = "{second_fmu}"']
        lines += ["[robots.parameters]"] + [f"{k} = {v}" for k, v in params.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def lvca(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], cwd=PROJECT,
                          capture_output=True, text=True, timeout=120)


def problem_lines(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if line.startswith("  ")]


@pytest.mark.parametrize("command", ["run", "validate"])
def test_a_wrong_name_names_the_robot_the_value_the_fmu_and_the_closest_name(command, foreign, tmp_path):
    sc = write(tmp_path / "typos.toml", foreign, {"init_yy": 0.5},
               [{"init_x": 0.0}, {"init_x": 2.0, "init_hedding": 90.0}])
    result = lvca(command, sc, *(["--out", tmp_path / "out"] if command == "run" else []))
    assert result.returncode == 2, result.stderr
    lines = problem_lines(result.stderr)
    assert len(lines) == 2, result.stderr
    assert f"lvca {command}: 2 problem(s) in the scenario" in result.stderr
    params = sorted(["T_v", "T_w", "a_max", "h_int", "v_limit", *RENAMED.values()])
    fmu = repr(str(foreign))
    # the robot's own typo: at its key, with the robot's name, the FMU and the guess
    own = next(line for line in lines if "init_hedding" in line)
    assert own.startswith(f"{sc}: robots[1].parameters.init_hedding = 90.0: robot 'bot2'")
    assert f"FMU {fmu}" in own and "did you mean 'init_heading'?" in own and str(params) in own
    # the default's: at its key, naming every robot that inherits it, once
    inherited = next(line for line in lines if "init_yy" in line)
    assert inherited.startswith(f"{sc}: defaults.parameters.init_yy = 0.5: inherited by "
                                "robots[0] ('bot1') and robots[1] ('bot2'): ")
    assert f"FMU {fmu}" in inherited and "did you mean 'init_y'?" in inherited
    # no parameter is blamed on the FMU any more
    assert not any(".fmu = " in line for line in lines)
    assert not (tmp_path / "out").exists()


def test_the_guess_is_difflibs_closest_parameter(foreign, tmp_path):
    """An independent guess for each of several typos, case included."""
    typos = {"init_xx": 1.0, "Init_Y": 2.0, "initheading": 3.0, "tv": 0.3, "zzz": 4.0}
    sc = write(tmp_path / "many.toml", foreign, {}, [typos])
    with pytest.raises(ScenarioError) as info:
        load_scenario(sc)
    params = ["T_v", "T_w", "a_max", "h_int", "v_limit", *RENAMED.values()]
    by_key = {p.key: p for p in info.value.problems}
    assert set(by_key) == {f"robots[0].parameters.{k}" for k in typos}
    for name, value in typos.items():
        p = by_key[f"robots[0].parameters.{name}"]
        assert p.value == value and p.message.startswith("robot 'bot1' (the 1st robot): FMU ")
        close = difflib.get_close_matches(name, params, n=1) or [
            n for n in params if n.lower() in difflib.get_close_matches(name.lower(), [q.lower() for q in params], n=1)]
        if close:
            assert f"did you mean {close[0]!r}?" in p.message, name
        else:
            assert "did you mean" not in p.message, name
    assert "did you mean 'init_y'?" in by_key["robots[0].parameters.Init_Y"].message


def test_a_default_that_only_one_fmu_lacks_names_only_its_robot(foreign, tmp_path):
    """init_x is the foreign FMU's; the project's KinematicLag calls it start_x."""
    lag = build.fmu_path("KinematicLag", 3)
    sc = write(tmp_path / "mixed.toml", foreign, {"init_x": 1.0}, [{}, {}, {}], second_fmu=lag)
    result = lvca("validate", sc)
    assert result.returncode == 2
    lines = problem_lines(result.stderr)
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{sc}: defaults.parameters.init_x = 1.0: inherited by robots[1] ('bot2'): "
                               f"FMU {str(lag)!r}: parameter 'init_x' = 1.0 does not exist in the FMU")


def test_thirty_robots_inheriting_a_typo_get_one_short_problem(foreign, tmp_path):
    sc = write(tmp_path / "fleet.toml", foreign, {"init_yy": 0.0}, [{"init_x": 2.0 * i} for i in range(30)])
    with pytest.raises(ScenarioError) as info:
        load_scenario(sc)
    (p,) = info.value.problems
    assert p.key == "defaults.parameters.init_yy"
    assert p.message.startswith("inherited by robots[0] ('bot1'), robots[1] ('bot2'), robots[2] ('bot3') "
                                "and 27 more robots: ")


def test_a_variable_that_cannot_be_set_is_named_with_the_robot(foreign, tmp_path):
    sc = write(tmp_path / "out.toml", foreign, {}, [{}, {"pos_x": 1.0}])
    result = lvca("validate", sc)
    assert result.returncode == 2
    (line,) = problem_lines(result.stderr)
    assert re.match(re.escape(str(sc)) + r": robots\[1\]\.parameters\.pos_x = 1\.0: robot 'bot2' "
                    r"\(the 2nd robot\): FMU '.*InitBot\.fmu': 'pos_x' = 1\.0 has causality 'output'", line), line


def test_a_good_scenario_on_the_foreign_fmu_still_loads(foreign, tmp_path):
    sc = write(tmp_path / "good.toml", foreign, {"init_y": 0.5}, [{"init_x": 0.0}, {"init_x": 2.0}])
    scenario = load_scenario(sc)
    assert [r.plant.parameters for r in scenario.robots] == [{"init_y": 0.5, "init_x": 0.0},
                                                            {"init_y": 0.5, "init_x": 2.0}]
