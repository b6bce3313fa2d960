"""Scenario loading: dicts as files, the TOML writer, [defaults], regress, stall_time, robot labels,
and the generated key reference docs/scenario.md."""
from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.errors import ScenarioError
from orchestrator import load_scenario
from orchestrator.scenario import DICT_FILE, dumps, ordinal, robot_label, toml_value

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


def _robot(name, x, *, operator=None, **keys):
    table = {"name": name, "fmu": "{fmus}/2.0/Unicycle.fmu", "goal": [-x, 0.0],
             "parameters": {"x0": x, "y0": 0.0, "theta0": 0.0},
             "operator": operator or {"type": "scripted", "v_ref": 0.2}}
    table.update(keys)
    return table


def _problems(source, **kw):
    with pytest.raises(ScenarioError) as info:
        load_scenario(source, check_fmus=False, **kw)
    return {p.key: p for p in info.value.problems}


# --------------------------------------------------------------------------
# The TOML writer
# --------------------------------------------------------------------------

_keys = st.text(min_size=0, max_size=8)
_scalars = (st.integers(-2**63, 2**63 - 1) | st.floats(allow_nan=False) | st.booleans()
            | st.text(max_size=12))
_values = st.recursive(_scalars, lambda inner: st.lists(inner, max_size=4)
                       | st.dictionaries(_keys, inner, max_size=4), max_leaves=8)
_tables = st.dictionaries(_keys, _values, max_size=5)
#: scenario-shaped: top-level keys, tables, and arrays of tables holding tables and lists of tables
_documents = st.dictionaries(_keys, _values | _tables | st.lists(_tables, min_size=1, max_size=3), max_size=6)


@settings(max_examples=150, deadline=None)
@given(_documents)
def test_writer_round_trips_any_scenario_like_dict(document):
    assert tomllib.loads(dumps(document)) == document


@settings(max_examples=200, deadline=None)
@given(st.floats(allow_nan=False))
def test_floats_round_trip_bit_for_bit(x):
    back = tomllib.loads(f"x = {toml_value(x)}")["x"]
    assert back == x and math.copysign(1.0, back) == math.copysign(1.0, x)


def test_writer_round_trips_the_shipped_scenarios():
    for path in SCENARIOS.glob("*.toml"):
        document = tomllib.loads(path.read_text())
        assert tomllib.loads(dumps(document)) == document, path.name


def test_writer_uses_headers_near_the_top_and_inline_tables_below():
    text = dumps({"name": "x", "filter": {"tau": math.inf},
                  "robots": [{"name": "a", "parameters": {"x0": 1.0},
                              "operator": {"type": "scripted", "v_ref": [{"type": "step", "t": 1.0, "value": 0.1}]}}]})
    assert "tau = inf" in text and "[[robots]]" in text and "[robots.parameters]" in text
    assert 'v_ref = [{ type = "step", t = 1.0, value = 0.1 }]' in text


def test_writer_names_the_key_of_a_value_toml_cannot_hold():
    problems = _problems({"robots": [{"name": "a", "goal": [0.0, None]}]})
    assert list(problems) == ["robots[0].goal[1]"]
    assert problems["robots[0].goal[1]"].file == DICT_FILE


# --------------------------------------------------------------------------
# Dicts load as files do
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["paper_four_robots", "mixed_fleet", "scripted_head_on"])
def test_a_dict_loads_as_its_file(name):
    path = SCENARIOS / f"{name}.toml"
    from_file = load_scenario(path)
    from_dict = load_scenario(tomllib.loads(path.read_text()), base_dir=SCENARIOS)
    assert from_dict.path == SCENARIOS / DICT_FILE
    assert tomllib.loads(from_dict.text) == tomllib.loads(from_file.text)
    for field in ("name", "h", "t_end", "start_delay", "delay", "goal_tolerance", "filter", "output_format",
                  "isolation", "step_timeout", "stall_time", "regress", "robot_names"):
        assert getattr(from_dict, field) == getattr(from_file, field), field
    for a, b in zip(from_dict.robots, from_file.robots):
        assert (a.plant, a.safety_radius, a.footprint_radius, a.v_max, a.goal, a.operator) == \
               (b.plant, b.safety_radius, b.footprint_radius, b.v_max, b.goal, b.operator)


def test_a_dict_anchors_relative_paths_at_base_dir_and_is_named_dict(tmp_path):
    (tmp_path / "cmd.csv").write_text("time,v_ref,omega_ref\n0.0,0.1,0.0\n")
    doc = {"robots": [_robot("a", 1.0, fmu="plant.fmu", operator={"type": "recorded", "file": "cmd.csv"})]}
    sc = load_scenario(doc, base_dir=tmp_path, check_fmus=False)
    assert sc.name == "scenario" and sc.robots[0].plant.fmu == tmp_path / "plant.fmu"
    problems = _problems({"robots": [_robot("a", 1.0, operator={"type": "recorded", "file": "none.csv"}, v_mx=1)]},
                         base_dir=tmp_path)
    assert {p.file for p in problems.values()} >= {DICT_FILE}
    assert "robots[0].v_mx" in problems and problems["robots[0].v_mx"].file == DICT_FILE


def test_a_dict_with_tuples_is_read_as_toml_reads_its_text():
    sc = load_scenario({"robots": [_robot("a", 1.0, goal=(2.0, 3))]}, check_fmus=False)
    assert sc.robots[0].goal == (2.0, 3.0)
    assert tomllib.loads(sc.text)["robots"][0]["goal"] == [2.0, 3]


def test_the_caller_s_dict_is_not_changed():
    doc = {"robots": [_robot("a", 1.0)], "defaults": {"v_max": 0.4, "parameters": {"theta0": 1.0}}}
    before = tomllib.loads(dumps(doc))
    load_scenario(doc, check_fmus=False, t_end=2.0)
    assert doc == before


# --------------------------------------------------------------------------
# regress, stall_time
# --------------------------------------------------------------------------

def test_regress_is_kept_unvalidated_and_must_be_a_table():
    table = {"signals": ["x", "y"], "tolerance": {"x": 1e-6}, "anything": True}
    sc = load_scenario({"regress": table, "robots": [_robot("a", 1.0)]}, check_fmus=False)
    assert sc.regress == table and sc.regress is not table
    assert load_scenario({"robots": [_robot("a", 1.0)]}, check_fmus=False).regress == {}
    assert "must be a table" in _problems({"regress": 3, "robots": [_robot("a", 1.0)]})["regress"].message


@pytest.mark.parametrize("value, ok", [(2.0, True), (0.5, True), (math.inf, True), (3, True),
                                       (0.0, False), (-1.0, False), ("2", False), (True, False)])
def test_stall_time(value, ok):
    doc = {"stall_time": value, "robots": [_robot("a", 1.0)]}
    if ok:
        assert load_scenario(doc, check_fmus=False).stall_time == float(value)
    else:
        assert "stall_time" in _problems(doc)
    assert load_scenario({"robots": [_robot("a", 1.0)]}, check_fmus=False).stall_time == 2.0


# --------------------------------------------------------------------------
# [defaults]
# --------------------------------------------------------------------------

HUMAN = {"type": "human", "seed": 1, "k_h": 150.0}


def _fleet(defaults, *robots):
    return {"t_end": 2.0, "defaults": defaults, "robots": list(robots)}


def test_every_robot_inherits_the_defaults_and_its_own_keys_win():
    defaults = {"fmu": "{fmus}/2.0/Unicycle.fmu", "v_max": 0.4, "safety_radius": 0.6,
                "parameters": {"theta0": 1.0, "y0": 2.0}, "ports": {"v": "v", "omega": False},
                "operator": HUMAN}
    a = {"name": "a", "goal": [1.0, 1.0], "parameters": {"x0": 3.0}}
    b = {"name": "b", "goal": [2.0, 2.0], "v_max": 0.3, "parameters": {"x0": -3.0, "theta0": 0.0},
         "ports": {"omega": "omega"}, "operator": {"seed": 7}}
    sc = load_scenario(_fleet(defaults, a, b))
    ra, rb = sc.robots
    assert ra.plant.fmu == rb.plant.fmu and ra.plant.fmu.name == "Unicycle.fmu"
    assert (ra.v_max, rb.v_max) == (0.4, 0.3) and ra.safety_radius == rb.safety_radius == 0.6
    assert ra.plant.parameters == {"theta0": 1.0, "y0": 2.0, "x0": 3.0}
    assert rb.plant.parameters == {"theta0": 0.0, "y0": 2.0, "x0": -3.0}
    assert "omega" not in ra.plant.ports and rb.plant.ports["omega"].variable == "omega"
    assert ra.operator == HUMAN and rb.operator == {**HUMAN, "seed": 7}
    assert ra.source.params.goal == (1.0, 1.0) and rb.source.params.k_h == 150.0


def test_an_operator_of_another_type_replaces_the_default_operator_whole():
    scripted = {"type": "scripted", "v_ref": 0.1}
    sc = load_scenario(_fleet({"operator": HUMAN, "fmu": "plant.fmu"}, _robot("a", 1.0, operator=scripted)),
                       check_fmus=False)
    assert sc.robots[0].operator == scripted


def test_a_bad_default_is_reported_once_under_its_defaults_key():
    robots = [{"name": n, "fmu": "p.fmu", "operator": {"type": "scripted"}} for n in "abc"]
    problems = _problems(_fleet({"footprint_radius": -1.0, "operator": {"kind": 1}, "parameters": {"x0": "0"}},
                                *robots))
    assert set(problems) == {"defaults.footprint_radius", "defaults.operator.kind", "defaults.parameters.x0"}
    assert "known keys: omega_ref, v_ref" in problems["defaults.operator.kind"].message
    with pytest.raises(ScenarioError) as info:
        load_scenario(_fleet({"v_max": -1.0}, *robots), check_fmus=False)
    assert len(info.value.problems) == 1 and str(info.value.problems[0]).startswith("<dict>: defaults.v_max = -1.0")


def test_name_is_not_a_default_and_defaults_keys_are_checked():
    problems = _problems(_fleet({"name": "x", "v_mx": 1, "ports": "v", "operator": 3}, _robot("a", 1.0)))
    assert "cannot be a default" in problems["defaults.name"].message
    assert "did you mean 'v_max'" in problems["defaults.v_mx"].message
    assert "must be a table" in problems["defaults.ports"].message
    assert "must be a table" in problems["defaults.operator"].message
    assert "must be a table" in _problems(_fleet(3, _robot("a", 1.0)))["defaults"].message


def test_a_robot_s_own_error_is_its_own_even_with_defaults():
    problems = _problems(_fleet({"v_max": 0.4, "operator": {"type": "scripted"}},
                                _robot("a", 1.0, v_max=-2.0), {"fmu": "p.fmu"}))
    assert problems["robots[0].v_max"].message.startswith("robot 'a' (the 1st robot): ")
    assert problems["robots[1].name"].message.startswith("the 2nd robot: ")


# --------------------------------------------------------------------------
# How messages name a robot
# --------------------------------------------------------------------------

def test_ordinals():
    assert [ordinal(n) for n in (1, 2, 3, 4, 11, 12, 13, 21, 22, 101, 111, 112)] == \
        ["1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "22nd", "101st", "111th", "112th"]
    assert robot_label(0, "r") == "robot 'r' (the 1st robot)" and robot_label(4) == "the 5th robot"


def test_cli_messages_name_the_robot_by_name_and_position(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(dumps({"robots": [_robot("a", 1.0), _robot("b", -1.0, v_mx=1, fmu="missing.fmu",
                                                               operator={"type": "human", "k_h": -1})]}))
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(bad), "--quiet"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2
    lines = [line.strip() for line in proc.stderr.splitlines() if "robots[" in line]
    assert len(lines) == 3 and all("robots[1]." in line and "robot 'b' (the 2nd robot): " in line for line in lines)
    assert any("FMU" in line and "missing.fmu" in line and "robot 'b', FMU" not in line for line in lines)


# --------------------------------------------------------------------------
# The key tables and docs/scenario.md
# --------------------------------------------------------------------------

def test_every_key_has_a_type_and_a_meaning():
    from orchestrator.operators import COMPONENT_PARAMETERS, PARAMETERS
    from orchestrator.scenario_doc import operator_type
    from orchestrator.scenario.keys import FILTER_KEYS, PORT_KEYS, ROBOT_KEYS, TOP_KEYS, port_keys

    for table in (TOP_KEYS, FILTER_KEYS, ROBOT_KEYS, PORT_KEYS, port_keys()):
        for name, key in table.items():
            assert key.type and key.doc.strip(), name
    for tables in (PARAMETERS, COMPONENT_PARAMETERS):
        for kind, table in tables.items():
            for name, (default, _unit, doc) in table.items():
                assert operator_type(kind, name, default) and doc.strip(), (kind, name)


def test_the_tables_defaults_are_what_the_loader_gives():
    from orchestrator.scenario.keys import FILTER_KEYS, ROBOT_KEYS, TOP_KEYS

    sc = load_scenario({"robots": [{"name": "a", "fmu": "p.fmu", "operator": {"type": "scripted"}}]},
                       check_fmus=False)
    for name in ("description", "h", "t_end", "start_delay", "delay", "goal_tolerance", "output_format",
                 "isolation", "step_timeout", "stall_time", "regress"):
        assert getattr(sc, name) == TOP_KEYS[name].default, name
    for name in ("method", "tau", "k_v", "k_theta", "omega_max"):
        assert getattr(sc.filter, name) == FILTER_KEYS[name].default, name
    robot = sc.robots[0]
    for name in ("safety_radius", "footprint_radius", "v_max"):
        assert getattr(robot, name) == ROBOT_KEYS[name].default, name
    assert sc.output_interval is None and robot.goal is None and robot.plant.parameters == {}


def test_docs_scenario_md_is_up_to_date():
    from orchestrator import scenario_doc as doc

    assert (ROOT / "docs" / "scenario.md").read_text(encoding="utf-8") == doc.render(), \
        "docs/scenario.md is stale: run python -m orchestrator.scenario_doc --write"
    text = doc.render()
    from orchestrator.operators import PARAMETERS
    for key in PARAMETERS["human"]:
        assert f"`operator.{key}`" in text
    assert "`stall_time`" in text and "`regress`" in text and "`defaults`" in text


def test_doc_check_fails_on_a_stale_page(tmp_path, monkeypatch):
    from orchestrator import scenario_doc as doc

    stale = tmp_path / "scenario.md"
    stale.write_text(doc.render().replace("stall_time", "stall"))
    monkeypatch.setattr(doc, "TARGET", stale)
    assert doc.main(["--check"]) == 1
    assert doc.main(["--write"]) == 0 and doc.main(["--check"]) == 0


def test_a_dict_s_run_folder_is_read_back(tmp_path):
    """lvca summarize re-reads scenario.toml at the dict's place (<base_dir>/<dict>), name or not."""
    from orchestrator.output.summarize import rebuild_summary
    from orchestrator.run import run_to_folder

    doc = {"t_end": 1.0, "robots": [_robot("a", 1.0), _robot("b", -1.0)]}
    sc = load_scenario(doc, base_dir=tmp_path)
    result, summary = run_to_folder(sc, tmp_path / "run")
    assert result.error is None and tomllib.loads((tmp_path / "run" / "scenario.toml").read_text()) == doc
    rebuilt, _ = rebuild_summary(tmp_path / "run")
    assert rebuilt["robots"] == summary["robots"]


def test_the_dict_example_of_the_docs_runs(tmp_path, monkeypatch):
    from orchestrator import scenario_doc as doc

    code = doc.render().split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    space: dict = {}
    exec(compile(code, "docs/scenario.md", "exec"), space)
    result = space["result"]
    assert result.error is None and result.robot_names == ["a", "b"] and result.rows == 1001
    assert space["scenario"].path.resolve() == tmp_path.resolve() / "my_project" / "<dict>"


def test_a_key_that_is_not_a_string_is_named():
    problems = _problems({"robots": [{"name": "a", "parameters": {1: 2.0}}]})
    assert list(problems) == ["robots[0].parameters.1"] and "must be a string" in problems["robots[0].parameters.1"].message


# --------------------------------------------------------------------------
# Robot names and values that are no usable string (issue 18)
# --------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["robot1", "r0", "left", "A", "a_b_1", "x" * 64])
def test_a_robot_name_may_be_a_ros_name(name):
    sc = load_scenario({"robots": [_robot(name, 1.0)]}, check_fmus=False)
    assert sc.robot_names == [name]


@pytest.mark.parametrize("name", ["/home/me/victim", "/dev/null", "../up", "a/b", "a\0b", "x" * 65, "x" * 300,
                                  "robot-1", "robot.1", "robot 1", "1robot", "_r", "a__b", "röbot", "", 3, None,
                                  {"x": 1}])
def test_a_robot_name_that_is_no_ros_name_is_refused_with_the_rule(name):
    table = _robot(name, 1.0)
    if name is None:
        del table["name"]
    problems = _problems({"robots": [_robot("first", -1.0), table]})
    problem = problems["robots[1].name"]
    assert problem.value == name and "a letter, then letters, digits and '_' (no '__'), at most 64" in problem.message
    assert "e.g. '" in problem.message and len(str(problem)) < 500  # a huge value is shown cut


def test_robot_names_are_unique():
    problems = _problems({"robots": [_robot("a", -1.0), _robot("a", 1.0)]})
    assert "robot names must be unique" in problems["robots[1].name"].message


def _scenario_file(tmp_path: Path, robot_name: str = "left", fmu: str = "{fmus}/2.0/Unicycle.fmu",
                   v_ref: str = "0.2") -> Path:
    path = tmp_path / "s.toml"
    path.write_text(f"t_end = 0.05\n\n[[robots]]\nname = {toml_value(robot_name)}\nfmu = {toml_value(fmu)}\n"
                    f"goal = [1.0, 0.0]\n[robots.operator]\ntype = \"scripted\"\nv_ref = {v_ref}\n", encoding="utf-8")
    return path


def _lvca(capsys, *args) -> tuple[int, str]:
    from orchestrator.cli import main

    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out + out.err


@pytest.mark.parametrize("command", ["run", "validate"])
@pytest.mark.parametrize("case, key", [
    ("absolute path", "robots[0].name"), ("slash", "robots[0].name"), ("nul name", "robots[0].name"),
    ("long name", "robots[0].name"), ("nul fmu", "robots[0].fmu"), ("long fmu", "robots[0].fmu"),
    ("table type", "robots[0].operator.v_ref[0].type"), ("non-utf-8", "<file>"),
])
def test_the_inputs_that_gave_tracebacks_exit_2_naming_the_key(tmp_path, capsys, monkeypatch, command, case, key):
    """Through `lvca run` and `lvca validate`: exit 2, the key named, no traceback, and nothing
    written: not the victim's .csv a path-like robot name pointed at, not the run folder."""
    monkeypatch.chdir(tmp_path)
    victim = tmp_path / "home" / "me" / "victim"
    victim.parent.mkdir(parents=True)
    path = {"absolute path": lambda: _scenario_file(tmp_path, str(victim)),
            "slash": lambda: _scenario_file(tmp_path, "home/me/victim"),
            "nul name": lambda: _scenario_file(tmp_path, "a\0b"),
            "long name": lambda: _scenario_file(tmp_path, "a" * 300),
            "nul fmu": lambda: _scenario_file(tmp_path, fmu="plant\0.fmu"),
            "long fmu": lambda: _scenario_file(tmp_path, fmu="p" * 5000),
            "table type": lambda: _scenario_file(tmp_path, v_ref="[{ type = { x = 1 }, value = 0.1 }]"),
            "non-utf-8": lambda: _scenario_file(tmp_path)}[case]()
    if case == "non-utf-8":
        path.write_bytes(path.read_bytes().replace(b"t_end", b"\xfft_end"))
    out = tmp_path / "out"
    code, said = _lvca(capsys, command, path, *(["--out", out, "--quiet"] if command == "run" else []))
    assert code == 2, said
    assert f"{path}: {key} = " in said and "Traceback" not in said
    if case == "non-utf-8":
        assert "not UTF-8: byte offset 0 (line 1, column 1)" in said
    assert not out.exists() and not victim.with_suffix(".csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["home", "s.toml"]


def test_a_step_count_that_overflows_is_a_problem():
    problems = _problems({"h": 1e-300, "t_end": 1e308, "robots": [_robot("a", 1.0)]})
    assert "is not a finite number of steps" in problems["t_end"].message


def test_a_recorded_file_with_a_nul_is_a_problem():
    problems = _problems({"robots": [_robot("a", 1.0, operator={"type": "recorded", "file": "c\0.csv"})]})
    assert "contains a NUL character" in problems["robots[0].operator.file"].message


def test_a_byte_order_mark_is_no_part_of_the_toml(tmp_path):
    path = _scenario_file(tmp_path)
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    assert load_scenario(path, check_fmus=False).robot_names == ["left"]
