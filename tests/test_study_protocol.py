"""orchestrator.study.protocol and .conditions: a protocol read and validated (every problem at once,
each naming the file, the key and the value), a condition's set applied to the scenario, and bad
protocols refused by the real CLI with exit status 2."""
from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from orchestrator.study.conditions import apply_set
from orchestrator.study.protocol import ProtocolError, participant_ids, read_protocol

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "study" / "paper_study.toml"
PAPER = ROOT / "scenarios" / "paper_four_robots.toml"


def _write(tmp_path: Path, study: str, conditions: str | None = None, rest: str = "") -> Path:
    """A protocol in tmp_path whose scenario is the paper's (by a relative path from tmp_path)."""
    conditions = conditions if conditions is not None else (
        '[[conditions]]\nname = "lvca"\nset = { "filter.method" = "lvca" }\n'
        '[[conditions]]\nname = "none"\nset = { "filter.method" = "none" }\n')
    rel = Path("..") / Path(*([".."] * (len(tmp_path.resolve().parts) - 2))) / PAPER.relative_to("/")
    text = f'[study]\nscenario = "{rel.as_posix()}"\n{study}\n{conditions}\n{rest}'
    path = tmp_path / "protocol.toml"
    path.write_text(text)
    return path


def _problems(path: Path) -> list:
    with pytest.raises(ProtocolError) as exc:
        read_protocol(path)
    return exc.value.problems


def test_the_example_protocol_reads_as_the_issue_gives_it():
    p = read_protocol(EXAMPLE)
    assert p.scenario_path == PAPER.resolve()
    assert p.participants == participant_ids(12) == [f"P{i:02d}" for i in range(1, 13)]
    assert p.seats == ["robot1", "robot2", "robot3", "robot4"] and p.groups == 3
    assert (p.order, p.repetitions, p.practice, p.seed) == ("latin", 1, 0, 3)
    assert [c.name for c in p.conditions] == ["lvca", "no-force", "none"]
    assert p.conditions[1].set == {"filter.method": "lvca", "filter.k_v": 0.0}
    assert p.tlx == "raw" and p.items == ["The force helped me avoid the others (1-7)"]
    assert p.questionnaire["items"][0]["max"] == 7


def test_participant_ids_take_as_many_digits_as_needed():
    assert participant_ids(3) == ["P01", "P02", "P03"]
    assert participant_ids(100)[0] == "P001" and participant_ids(100)[-1] == "P100"


def test_every_problem_at_once_each_naming_key_and_value(tmp_path):
    path = _write(tmp_path, 'participants = 10\nseats = 4\norder = "latn"\nrepetitions = 0\npractice = -1\n'
                            'seed = "x"\ncolour = 1',
                  '[[conditions]]\nname = "a b"\n[[conditions]]\nname = "x"\nset = 3\n',
                  '[questionnaire]\ntlx = "wieghted"\nitems = [1]\n')
    problems = _problems(path)
    keys = {p.key: p for p in problems}
    for key in ("study.participants", "study.order", "study.repetitions", "study.practice", "study.seed",
                "study.colour", "conditions[0].name", "conditions[1].set", "questionnaire.tlx",
                "questionnaire.items"):
        assert key in keys, (key, [str(p) for p in problems])
        assert keys[key].file == str(path)
    assert "give 8 or 12 participants" in keys["study.participants"].message
    assert keys["study.order"].value == "latn" and "'latin'" in keys["study.order"].message
    assert "did you mean" in keys["study.colour"].message or "known keys" in keys["study.colour"].message


def test_more_seats_than_robots_is_refused(tmp_path):
    (p,) = _problems(_write(tmp_path, "participants = 10\nseats = 5"))
    assert p.key == "study.seats" and p.value == 5 and "4 robot(s)" in p.message and "seats = 4" in p.message


def test_participants_as_a_list_must_be_unique_plain_ids(tmp_path):
    (p,) = _problems(_write(tmp_path, 'participants = ["A1", "B2", "A1", "C3"]\nseats = 2'))
    assert p.key == "study.participants" and p.value == "A1" and "more than once" in p.message
    (p,) = _problems(_write(tmp_path, 'participants = ["A1", "../x"]\nseats = 2'))
    assert p.value == "../x"
    ok = read_protocol(_write(tmp_path, 'participants = ["A1", "B2", "C3", "D4"]\nseats = 2'))
    assert ok.participants == ["A1", "B2", "C3", "D4"] and ok.seats == ["robot1", "robot2"] and ok.groups == 2


def test_seats_default_to_every_robot(tmp_path):
    assert read_protocol(_write(tmp_path, "participants = 8")).seats == ["robot1", "robot2", "robot3", "robot4"]


def test_a_missing_scenario_is_named(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text('[study]\nscenario = "nowhere.toml"\nparticipants = 4\n[[conditions]]\nname = "a"\n')
    problems = _problems(path)
    assert [p.key for p in problems] == ["study.scenario"] and "nowhere.toml" in problems[0].message


def test_a_bad_set_is_the_protocols_problem_naming_the_condition_and_the_scenarios_message(tmp_path):
    path = _write(tmp_path, "participants = 4", '[[conditions]]\nname = "lvca"\nset = {}\n'
                  '[[conditions]]\nname = "other"\nset = { "filter.k_v" = -1.0 }\n'
                  '[[conditions]]\nname = "none"\nset = { "filter.methd" = "none" }\n')
    problems = _problems(path)
    text = [str(p) for p in problems]
    assert any(t.startswith(f"{path}: conditions[2] (none) set.filter.methd = 'none': unknown key; did you "
                            "mean 'method'?") for t in text), text
    assert any(t.startswith(f"{path}: conditions[1] (other) set.filter.k_v = -1.0: ") for t in text), text
    assert len(problems) == 2


def test_a_robots_key_problem_names_the_set_key_and_the_robot(tmp_path):
    path = _write(tmp_path, "participants = 4",
                  '[[conditions]]\nname = "slow"\nset = { "robots.operator.reaction_delay" = -0.5 }\n')
    (p,) = _problems(path)  # said once for the four robots
    assert p.key == "conditions[0] (slow) set.robots.operator.reaction_delay" and p.value == -0.5
    assert "robots[0].operator.reaction_delay" in p.message and p.message.endswith("the same in 3 more robot(s)")


def test_a_layout_set_must_be_a_known_layout(tmp_path):
    path = _write(tmp_path, "participants = 4", '[[conditions]]\nname = "l"\nset = { layout = "spiral" }\n'
                  '[[conditions]]\nname = "m"\nset = { layout_size = 3.0 }\n')
    keys = sorted(p.key for p in _problems(path))
    assert keys == ["conditions[0] (l) set.layout", "conditions[1] (m) set.layout_size"]


def test_a_layout_too_small_for_the_robots_is_reported_at_read(tmp_path):
    path = _write(tmp_path, "participants = 4",
                  '[[conditions]]\nname = "tight"\nset = { layout = "circle", layout_size = 0.5 }\n')
    (p,) = _problems(path)
    assert p.key == "conditions[0] (tight) set.layout" and "--radius" in p.message


# ---------------------------------------------------------------- applying a set

def _paper() -> dict:
    return tomllib.loads(PAPER.read_text())


def test_dotted_keys_set_the_scenario_and_make_missing_tables():
    raw = _paper()
    out = apply_set(raw, {"filter.k_v": 0.0, "t_end": 5.0, "haptic.passivity": "tdpa"}, seed=1)
    assert out["filter"]["k_v"] == 0.0 and out["t_end"] == 5.0 and out["haptic"] == {"passivity": "tdpa"}
    assert raw["filter"]["k_v"] == 25.0 and "haptic" not in raw  # the scenario itself is left as it is


def test_a_robots_key_goes_into_every_robot():
    out = apply_set(_paper(), {"robots.operator.reaction_delay": 0.3, "robots.delays.command.delay": 0.1}, 1)
    assert [r["operator"]["reaction_delay"] for r in out["robots"]] == [0.3] * 4
    assert [r["operator"]["seed"] for r in out["robots"]] == [1, 2, 3, 4]  # the rest of the table stays
    assert all(r["delays"]["command"]["delay"] == 0.1 for r in out["robots"])
    short = apply_set(_paper(), {"delays.command.delay": 0.05}, 1)  # a robot key without a top-level table
    assert all(r["delays"] == {"command": {"delay": 0.05}} for r in short["robots"]) and "delays" not in short


def test_a_delays_key_problem_names_the_set_key(tmp_path):
    path = _write(tmp_path, "participants = 4",
                  '[[conditions]]\nname = "late"\nset = { "delays.command.delay" = -0.1 }\n')
    problems = _problems(path)
    assert problems and all(p.key == "conditions[0] (late) set.delays.command.delay" for p in problems)


def test_a_layout_places_the_robots_and_random_draws_from_the_trial_seed():
    import math

    out = apply_set(_paper(), {"layout": "circle", "layout_size": 4.0}, seed=1)
    for r in out["robots"]:
        x, y = r["parameters"]["x0"], r["parameters"]["y0"]
        assert math.hypot(x, y) == pytest.approx(4.0, abs=1e-6)
        assert r["goal"] == pytest.approx([-x, -y], abs=1e-6)
    a = apply_set(_paper(), {"layout": "random"}, seed=1)
    b = apply_set(_paper(), {"layout": "random"}, seed=2)
    again = apply_set(_paper(), {"layout": "random"}, seed=1)
    starts = [[(r["parameters"]["x0"], r["parameters"]["y0"]) for r in s["robots"]] for s in (a, b, again)]
    assert starts[0] == starts[2] and starts[0] != starts[1]


# ---------------------------------------------------------------- through the CLI

def _lvca(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


def test_the_cli_refuses_a_bad_protocol_with_exit_2_naming_key_and_value(tmp_path):
    path = _write(tmp_path, "participants = 7\nseats = 4", '[[conditions]]\nname = "none"\n'
                  'set = { "filter.methd" = "none" }\n')
    proc = _lvca("study", str(path), "--pilot", "--out", str(tmp_path / "out"))
    assert proc.returncode == 2, proc.stderr
    assert "study.participants = 7" in proc.stderr and "give 4 or 8 participants" in proc.stderr
    assert "conditions[0] (none) set.filter.methd = 'none'" in proc.stderr
    assert not (tmp_path / "out").exists()  # nothing written


def test_the_cli_refuses_a_protocol_that_is_not_toml(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[study\n")
    proc = _lvca("study", str(path), "--pilot", "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and "not valid TOML" in proc.stderr and str(path) in proc.stderr


def test_each_trial_draws_its_own_random_layout(tmp_path):
    from orchestrator.study import manifest as mf
    from orchestrator.study.run import trial_scenarios

    path = _write(tmp_path, "participants = 8", '[[conditions]]\nname = "a"\nset = { layout = "random" }\n'
                  '[[conditions]]\nname = "b"\nset = { layout = "corners", layout_size = 6.0 }\n')
    protocol = read_protocol(path)
    manifest = mf.new(protocol, pilot=False, parameters=None)
    scenarios = trial_scenarios(protocol, manifest)
    starts = {}
    for t in manifest["trials"]:
        sc = scenarios[t["id"]]
        starts.setdefault(t["condition"], []).append(
            tuple((r.plant.parameters["x0"], r.plant.parameters["y0"]) for r in sc.robots))
        assert [tuple(r.goal) for r in sc.robots] == [(-x, -y) for x, y in starts[t["condition"]][-1]]
    assert len(set(starts["a"])) == 2  # a random layout per trial
    assert set(starts["b"]) == {((3.0, 3.0), (-3.0, 3.0), (-3.0, -3.0), (3.0, -3.0))}


def test_docs_study_lists_every_protocol_key():
    from orchestrator.study.pilot import PILOT_RANGES
    from orchestrator.study.protocol import CONDITION_KEYS, QUESTIONNAIRE_KEYS, STUDY_KEYS

    text = (ROOT / "docs" / "study.md").read_text()
    for key in [*STUDY_KEYS, *CONDITION_KEYS, *QUESTIONNAIRE_KEYS, *PILOT_RANGES]:
        assert f"| `{key}` |" in text, key
    for lo, hi in PILOT_RANGES.values():
        assert f"{lo:g} – {hi:g}" in text


def test_a_set_with_an_infinite_value_is_written_to_the_manifest(tmp_path):
    import json

    from orchestrator.study import manifest as mf

    path = _write(tmp_path, "participants = 4",
                  '[[conditions]]\nname = "far"\nset = { "filter.tau" = inf }\n')
    protocol = read_protocol(path)
    m = mf.new(protocol, pilot=False, parameters=None)
    mf.save(tmp_path, m)
    back = json.loads((tmp_path / "study.json").read_text())
    assert back["conditions"] == [{"name": "far", "set": {"filter.tau": "inf"}}]
    assert back["trials"][0]["status"] == "pending" and back["pid"] > 0


_VALUES = [0, 1, 3, -2, 2.5, True, "x", "latin", "P01", ["A", "B"], [1, 2], {}, {"a": 1}, float("inf")]


def _toml(value) -> str:
    from orchestrator.scenario import toml_value

    return toml_value(value)


def test_any_value_of_any_key_gives_a_protocol_or_protocol_problems(tmp_path):
    """Fuzz: every study, condition and questionnaire key with values of every kind; nothing but
    ProtocolError may come out (a KeyError of an unknown layout once did)."""
    from hypothesis import HealthCheck, given, settings, strategies as st

    keys = ["participants", "seats", "order", "repetitions", "practice", "seed"]

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(study=st.dictionaries(st.sampled_from(keys), st.sampled_from(_VALUES), max_size=6),
           name=st.sampled_from(_VALUES), sets=st.dictionaries(
               st.sampled_from(["layout", "layout_size", "filter.k_v", "robots.v_max", "t_end", "filter"]),
               st.sampled_from(_VALUES + ["random", "circle", "spiral"]), max_size=3),
           tlx=st.sampled_from(_VALUES + ["weighted", "none"]), items=st.sampled_from(_VALUES))
    def check(study, name, sets, tlx, items):
        body = "\n".join(f"{k} = {_toml(v)}" for k, v in study.items())
        conditions = (f"[[conditions]]\nname = {_toml(name)}\nset = {_toml(sets)}\n")
        path = _write(tmp_path, body, conditions, f"[questionnaire]\ntlx = {_toml(tlx)}\nitems = {_toml(items)}\n")
        try:
            read_protocol(path)
        except ProtocolError as exc:
            assert exc.problems and all(p.file == str(path) for p in exc.problems)

    check()
