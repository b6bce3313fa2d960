"""``lvca study --pilot`` end to end through the real CLI: the issue's protocol gives 9 trials (3 groups x
3 conditions, each condition once in each position), the conditions are really applied, the modelled
participants keep their drawn parameters, and a study killed or interrupted mid-trial resumes without
overwriting any folder; a folder holding another study is refused."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from collections import Counter
from pathlib import Path

import pytest

from orchestrator.study.pilot import PILOT_RANGES, apply_pilot, participant_parameters

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "study" / "paper_study.toml"
PAPER = ROOT / "scenarios" / "paper_four_robots.toml"
LIVE = ROOT / "scenarios" / "live_paper.toml"


def _lvca(*args, cwd=None, env=None, timeout=300):
    full = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=full, timeout=timeout)


def _manifest(out: Path) -> dict:
    return json.loads((out / "study.json").read_text())


@pytest.fixture(scope="module")
def pilot(tmp_path_factory):
    """The issue's protocol piloted once: (out folder, the process, the folder it ran in)."""
    base = tmp_path_factory.mktemp("pilot")
    cwd, out = base / "cwd", base / "study"
    cwd.mkdir()
    proc = _lvca("study", str(EXAMPLE), "--pilot", "--out", str(out), cwd=cwd)
    return out, proc, cwd


def test_a_pilot_of_the_issue_protocol_gives_nine_trials_each_condition_once_in_each_position(pilot):
    out, proc, cwd = pilot
    assert proc.returncode == 0, proc.stderr
    m = _manifest(out)
    assert m["format"] == "lvca-study/1" and m["pilot"] is True and m["status"] == "done"
    assert m["protocol"] == str(EXAMPLE) and m["protocol_text"] == EXAMPLE.read_text()
    assert m["scenario"] == str(PAPER) and m["seats"] == ["robot1", "robot2", "robot3", "robot4"]
    assert len(m["groups"]) == 3 and len(m["trials"]) == 9 and m["practice"] == []
    cells = Counter((t["condition"], t["position"]) for t in m["trials"])
    assert cells == Counter({(c, p): 1 for c in ("lvca", "no-force", "none") for p in (1, 2, 3)})
    for g in m["groups"]:
        mine = sorted((t for t in m["trials"] if t["group"] == g["group"]), key=lambda t: t["position"])
        assert [t["condition"] for t in mine] == g["order"]
        assert all(list(t["participants"].values()) == g["participants"] for t in mine)
    for t in m["trials"]:
        assert t["status"] == "done" and t["folder"] == f"trials/{t['id']}-{t['condition']}"
        summary = json.loads((out / t["folder"] / "summary.json").read_text())
        assert summary["status"] == "completed"
        for name in ("signals.csv", "scenario.toml", "replay.toml"):
            assert (out / t["folder"] / name).is_file()
    assert not (out / "questionnaires").exists()  # a pilot answers nothing
    assert list(cwd.iterdir()) == []  # nothing written outside DIR
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("trial ")]
    assert len(lines) == 9 and lines[2].startswith("trial 3/9: group 1, position 3, condition ")
    assert all(" ... done, " in ln and " arrived, " in ln and "contact" in ln for ln in lines)


def test_lvca_study_report_writes_the_results_of_the_pilot(pilot, tmp_path):
    out, _, _ = pilot
    proc = _lvca("study", "report", str(out))
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {out / 'results.csv'}" in proc.stdout and f"wrote {out / 'report.md'}" in proc.stdout
    rows = (out / "results.csv").read_text().splitlines()
    assert rows[0] == "participant,group,condition,position,trial,metric,value"
    assert {r.split(",")[4] for r in rows[1:]} == {t["id"] for t in _manifest(out)["trials"]}
    proc = _lvca("study", "report", str(tmp_path))
    assert proc.returncode == 2 and "holds no study.json" in proc.stderr


def _scenario(out: Path, trial: dict) -> dict:
    return tomllib.loads((out / trial["folder"] / "scenario.toml").read_text())


def test_the_conditions_are_really_applied(pilot):
    out, _, _ = pilot
    m = _manifest(out)
    for t in m["trials"]:
        sc = _scenario(out, t)
        summary = json.loads((out / t["folder"] / "summary.json").read_text())
        if t["condition"] == "no-force":
            assert sc["filter"]["k_v"] == 0.0 and sc["filter"]["method"] == "lvca"
            assert summary["force"]["peak_abs"] == 0.0  # k_v = 0: no force however hard the cut
        elif t["condition"] == "lvca":
            assert sc["filter"]["k_v"] == 25.0 and sc["filter"]["method"] == "lvca"
            assert summary["footprint_overlaps"]["count"] == 0 and summary["force"]["peak_abs"] > 0
        else:
            assert sc["filter"]["method"] == "none" and summary["method"] == "none"
            # no avoidance: the paper's crossing robots overlap
            assert summary["footprint_overlaps"]["count"] > 0


def test_each_participant_keeps_its_drawn_parameters_across_its_trials(pilot):
    out, _, _ = pilot
    m = _manifest(out)
    drawn = m["pilot_operators"]
    assert sorted(drawn) == m["participants"]
    assert drawn == participant_parameters(m["participants"], m["seed"])
    for pid, params in drawn.items():
        assert set(params) == set(PILOT_RANGES)
        assert all(PILOT_RANGES[k][0] <= v <= PILOT_RANGES[k][1] for k, v in params.items())
    assert len({json.dumps(p, sort_keys=True) for p in drawn.values()}) == 12
    seeds = set()
    for t in m["trials"]:
        robots = {r["name"]: r for r in _scenario(out, t)["robots"]}
        for robot, pid in t["participants"].items():
            op = robots[robot]["operator"]
            assert op["type"] == "human" and op["patience"] == float("inf")  # the scenario's patience kept
            assert {k: op[k] for k in PILOT_RANGES} == drawn[pid]
            seeds.add(op["seed"])
    assert len(seeds) == 9 * 4  # a noise seed per participant and trial


def test_apply_pilot_replaces_only_the_seats_and_keeps_what_the_human_model_takes():
    raw = tomllib.loads(LIVE.read_text())
    raw["defaults"] = {"operator": {"omega_max": 0.8}}
    params = participant_parameters(["A", "B"], seed=5)
    out = apply_pilot(raw, {"robot1": "A", "robot2": "B"}, params, ["A", "B"], trial_seed=11)
    r = {x["name"]: x["operator"] for x in out["robots"]}
    assert r["robot1"]["type"] == r["robot2"]["type"] == "human"
    assert "dead_man" not in r["robot1"] and r["robot1"]["omega_max"] == 1.0  # the robot's own omega_max
    assert {k: r["robot2"][k] for k in PILOT_RANGES} == params["B"]
    assert r["robot3"]["type"] == "live" and r["robot3"]["omega_max"] == 1.0
    assert "operator" not in out["defaults"] and raw["defaults"] == {"operator": {"omega_max": 0.8}}
    assert r["robot1"]["seed"] != r["robot2"]["seed"]


def test_a_pilot_refuses_live_robots_without_a_seat(tmp_path):
    proto = tmp_path / "p.toml"
    proto.write_text(f'[study]\nscenario = "{LIVE}"\nparticipants = 2\nseats = 2\n'
                     '[[conditions]]\nname = "a"\nset = { t_end = 1.0 }\n')
    proc = _lvca("study", str(proto), "--pilot", "--out", str(tmp_path / "out"))
    assert proc.returncode == 2 and "study.seats = 2" in proc.stderr and "robot3" in proc.stderr
    assert not (tmp_path / "out" / "trials").exists()


# ---------------------------------------------------------------- resuming

def _short_protocol(tmp_path: Path) -> Path:
    """2 groups of 4 participants, 2 conditions, 6 s trials: 4 short trials."""
    proto = tmp_path / "short.toml"
    proto.write_text(f'[study]\nscenario = "{PAPER}"\nparticipants = 8\nseats = 4\nseed = 9\n'
                     '[[conditions]]\nname = "lvca"\nset = { t_end = 6.0 }\n'
                     '[[conditions]]\nname = "none"\nset = { t_end = 6.0, "filter.method" = "none" }\n')
    return proto


def _snapshot(out: Path, trials: list[dict]) -> dict:
    return {t["id"]: {p.relative_to(out).as_posix(): p.read_bytes() for p in (out / t["folder"]).rglob("*")
                      if p.is_file()} for t in trials}


def test_a_study_killed_mid_trial_resumes_there_and_moves_the_unfinished_folder_aside(tmp_path):
    proto, out = _short_protocol(tmp_path), tmp_path / "study"
    proc = _lvca("study", str(proto), "--pilot", "--out", str(out), env={"LVCA_STUDY_TEST_SIGNAL": "3:KILL"})
    assert proc.returncode == -9, proc.stderr
    m = _manifest(out)
    order = [t["id"] for t in m["trials"]]
    assert [t["status"] for t in m["trials"]] == ["done", "done", "running", "pending"]
    killed = m["trials"][2]
    assert json.loads((out / killed["folder"] / "summary.json").read_text())["status"] == "running"
    before = _snapshot(out, m["trials"][:2])
    killed_files = _snapshot(out, [killed])[killed["id"]]

    proc = _lvca("study", str(proto), "--pilot", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "resuming" in proc.stderr and "2 of 4 trials done" in proc.stderr
    assert [ln.split(":")[0] for ln in proc.stderr.splitlines() if ln.startswith("trial ")] == ["trial 3/4",
                                                                                               "trial 4/4"]
    m = _manifest(out)
    assert [t["id"] for t in m["trials"]] == order and all(t["status"] == "done" for t in m["trials"])
    assert _snapshot(out, m["trials"][:2]) == before  # done trials kept as they were
    aside = out / f"{killed['folder']}.attempt-1"
    assert m["trials"][2]["attempts"] == [aside.relative_to(out).as_posix()]
    kept = {p.relative_to(aside).as_posix(): p.read_bytes() for p in aside.rglob("*") if p.is_file()}
    assert kept == {Path(k).relative_to(killed["folder"]).as_posix(): v for k, v in killed_files.items()}
    assert json.loads((out / killed["folder"] / "summary.json").read_text())["status"] == "completed"


def test_ctrl_c_mid_trial_exits_130_names_the_trial_and_the_next_study_reruns_it(tmp_path):
    proto, out = _short_protocol(tmp_path), tmp_path / "study"
    proc = _lvca("study", str(proto), "--pilot", "--out", str(out), env={"LVCA_STUDY_TEST_SIGNAL": "2:INT"})
    assert proc.returncode == 130, proc.stderr
    m = _manifest(out)
    assert m["status"] == "interrupted" and m["interrupted"] == m["trials"][1]["id"]
    assert [t["status"] for t in m["trials"]] == ["done", "interrupted", "pending", "pending"]
    folder = out / m["trials"][1]["folder"]
    assert json.loads((folder / "summary.json").read_text())["status"] == "interrupted"
    proc = _lvca("study", str(proto), "--pilot", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    m = _manifest(out)
    assert m["status"] == "done" and m["interrupted"] is None
    assert m["trials"][1]["attempts"] == [f"{m['trials'][1]['folder']}.attempt-1"]
    assert json.loads((out / m["trials"][1]["attempts"][0] / "summary.json").read_text())["status"] == "interrupted"


def test_a_folder_holding_another_study_is_refused_and_left_as_it_is(tmp_path):
    proto, out = _short_protocol(tmp_path), tmp_path / "study"
    proto.write_text(proto.read_text().replace("participants = 8", "participants = 4"))
    assert _lvca("study", str(proto), "--pilot", "--out", str(out)).returncode == 0
    manifest = (out / "study.json").read_bytes()
    other = tmp_path / "other.toml"
    other.write_text(proto.read_text().replace("seed = 9", "seed = 10"))
    proc = _lvca("study", str(other), "--pilot", "--out", str(out))
    assert proc.returncode == 2 and str(other) in proc.stderr and "another --out" in proc.stderr
    proc = _lvca("study", str(proto), "--out", str(out), "--no-token")  # the same protocol, but live
    assert proc.returncode == 2 and "pilot" in proc.stderr
    assert (out / "study.json").read_bytes() == manifest
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("mine")
    proc = _lvca("study", str(proto), "--pilot", "--out", str(junk))
    assert proc.returncode == 2 and "holds no study.json" in proc.stderr
    assert [p.name for p in junk.iterdir()] == ["notes.txt"]


def test_practice_trials_run_first_in_the_groups_first_condition_and_apart(tmp_path):
    proto, out = _short_protocol(tmp_path), tmp_path / "study"
    proto.write_text(proto.read_text().replace("participants = 8", "participants = 4\npractice = 1"))
    proc = _lvca("study", str(proto), "--pilot", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    m = _manifest(out)
    (p,) = m["practice"]
    assert (p["id"], p["position"], p["practice"], p["status"]) == ("g1-p1", 1, True, "done")
    assert p["condition"] == m["groups"][0]["order"][0] and p["folder"] == f"trials/g1-p1-{p['condition']}"
    assert [t["position"] for t in m["trials"]] == [1, 2] and not any(t["practice"] for t in m["trials"])
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith(("trial ", "practice "))]
    assert lines[0].startswith(f"practice 1/1: group 1, condition {p['condition']} ... done")
    assert [ln.split(":")[0] for ln in lines[1:]] == ["trial 1/2", "trial 2/2"]


def test_a_study_still_running_into_the_folder_is_not_disturbed(tmp_path):
    proto, out = _short_protocol(tmp_path), tmp_path / "study"
    proto.write_text(proto.read_text().replace("participants = 8", "participants = 4"))
    assert _lvca("study", str(proto), "--pilot", "--out", str(out)).returncode == 0
    m = _manifest(out)
    m.update(status="running", pid=os.getpid())  # this test's process: alive, and not the next study's
    m["trials"][1]["status"] = "running"
    (out / "study.json").write_text(json.dumps(m))
    proc = _lvca("study", str(proto), "--pilot", "--out", str(out))
    assert proc.returncode == 2 and f"another lvca study (pid {os.getpid()})" in proc.stderr
    assert not list(out.glob("trials/*.attempt-*"))  # its running trial's folder left where it is
