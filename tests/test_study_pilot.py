"""``lvca study --pilot`` end to end through the real CLI: the issue's protocol gives 9 trials (3 groups x
3 conditions, each condition once in each position), the conditions are really applied, the modelled
participants keep their drawn parameters, ``lvca study report`` of that one pilot gives its Friedman and
Wilcoxon rows, and a study killed or interrupted mid-trial resumes without
overwriting any folder; a folder holding another study is refused."""
from __future__ import annotations

import itertools
import json
import math
import os
import subprocess
import sys
import tomllib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as sps

from test_study_report import _edges, _results, _signals_by_hand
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


@pytest.fixture(scope="module")
def report(pilot):
    """``lvca study report`` of the pilot, run once in a process of its own: (out folder, the process)."""
    out, _, _ = pilot
    return out, _lvca("study", "report", str(out))


def test_lvca_study_report_writes_the_results_of_the_pilot(report, tmp_path, capsys):
    from orchestrator.cli import main

    out, proc = report
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {out / 'results.csv'}" in proc.stdout and f"wrote {out / 'report.md'}" in proc.stdout
    rows = (out / "results.csv").read_text().splitlines()
    assert rows[0] == "participant,group,condition,position,trial,metric,value"
    assert {r.split(",")[4] for r in rows[1:]} == {t["id"] for t in _manifest(out)["trials"]}
    capsys.readouterr()
    assert main(["study", "report", str(tmp_path)]) == 2  # the exit status, in process
    assert "holds no study.json" in capsys.readouterr().err


def test_pilot_report_has_friedman_and_wilcoxon(report):
    out, proc = report
    assert proc.returncode == 0, proc.stderr
    assert f"wrote {out / 'report.md'}" in proc.stdout
    manifest = json.loads((out / "study.json").read_text())
    assert len(manifest["trials"]) == 9 and all(t["status"] == "done" for t in manifest["trials"])
    got = _results(out)
    participants = {k[0] for k in got}
    assert participants == {f"P{i:02d}" for i in range(1, 13)}
    # each participant has each metric once per trial, its own robot's; no tlx in a pilot
    metrics = {k[2] for k in got}
    assert "tlx" not in metrics and {"completion_time_s", "cut_integral_m", "force_rms_N"} <= metrics
    assert len(got) == 9 * 4 * len(metrics)
    # four robots: a robot's contacts and separation are over its own pairs only, checked on the rows
    trial = next(t for t in manifest["trials"] if t["condition"] == "none")
    sig = _signals_by_hand(out / trial["folder"])
    seats = list(trial["participants"])
    summary = json.loads((out / trial["folder"] / "summary.json").read_text())
    radius = {name: r["footprint_radius"] for name, r in summary["robots"].items()}
    for robot, participant in trial["participants"].items():
        gaps = {o: [math.hypot(sig[f"{robot}.x"][k] - sig[f"{o}.x"][k], sig[f"{robot}.y"][k] - sig[f"{o}.y"][k])
                    - radius[robot] - radius[o] for k in range(len(sig["time"]))] for o in seats if o != robot}
        assert got[(participant, trial["id"], "min_separation_m")] == pytest.approx(min(min(g) for g in gaps.values()))
        assert got[(participant, trial["id"], "contacts_robot")] == sum(_edges([x < 0 for x in g]) for g in gaps.values())
    assert max(got[(p, trial["id"], "contacts_robot")] for p in trial["participants"].values()) >= 1
    md = (out / "report.md").read_text()
    assert "None: every analysed trial gave its rows." in md and "nan" not in md.lower()
    assert "Each condition is run 1 time(s) at each position: the positions are balanced" in md  # done-when #1
    # the Friedman row of the force and the Wilcoxon rows of its pairs, with numbers, recomputed here
    conds = [c["name"] for c in manifest["conditions"]]
    table = np.array([[got[(p, t["id"], "force_rms_N")] for c in conds for t in manifest["trials"]
                       if t["condition"] == c and p in t["participants"].values()]
                      for p in sorted(participants)])
    f = sps.friedmanchisquare(*table.T)
    assert f"| force_rms_N | 12 | 0 | {f.statistic:.4g} | 2 | {f.pvalue:.3g} |" in md
    for (i, a), (j, b) in itertools.combinations(enumerate(conds), 2):
        d = table[:, i] - table[:, j]
        if np.any(d != 0):
            p = sps.wilcoxon(table[:, i], table[:, j]).pvalue
            assert f"| force_rms_N | {a} | {b} | 12 | {np.count_nonzero(d)} | " in md
            assert f" | {p:.3g} | " in md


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


@pytest.fixture(scope="module")
def done_study(tmp_path_factory):
    """A 2-trial study (4 participants) run to its end once: (its protocol, its folder). A test that
    uses the folder takes a copy of it (:func:`_copy`)."""
    base = tmp_path_factory.mktemp("done")
    proto, out = _short_protocol(base), base / "study"
    proto.write_text(proto.read_text().replace("participants = 8", "participants = 4"))
    proc = _lvca("study", str(proto), "--pilot", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    return proto, out


def _copy(study: Path, tmp_path: Path) -> Path:
    import shutil

    return Path(shutil.copytree(study, tmp_path / "study"))


def test_a_folder_holding_another_study_is_refused_and_left_as_it_is(done_study, tmp_path):
    proto, out = done_study[0], _copy(done_study[1], tmp_path)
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


def test_a_study_still_running_into_the_folder_is_not_disturbed(done_study, tmp_path):
    proto, out = done_study[0], _copy(done_study[1], tmp_path)
    m = _manifest(out)
    m.update(status="running", pid=os.getpid())  # this test's process: alive, and not the next study's
    m["trials"][1]["status"] = "running"
    (out / "study.json").write_text(json.dumps(m))
    proc = _lvca("study", str(proto), "--pilot", "--out", str(out))
    assert proc.returncode == 2 and f"another lvca study (pid {os.getpid()})" in proc.stderr
    assert not list(out.glob("trials/*.attempt-*"))  # its running trial's folder left where it is
