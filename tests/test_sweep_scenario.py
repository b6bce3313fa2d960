"""lvca sweep --scenario: the user's fleet (scenarios/mixed_fleet.toml: Unicycle FMI 2 and
KinematicLag FMI 3 with km/h and deg ports) with [randomize] drawn per episode; the start
parameters of each plant; feasibility; the config's errors; the table files.

Tiny sweeps only (2 episodes, 4 s of which 3 s start_delay, one worker)."""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from _in_process import lvca_main
from orchestrator import sweep
from orchestrator import load_scenario
from orchestrator.sweep import (SweepConfigError, aggregate, episode_scenario, format_table, load_config,
                                make_episode, read_results, run_sweep)

PROJECT = Path(__file__).resolve().parent.parent
MIXED = PROJECT / "scenarios" / "mixed_fleet.toml"
JITTER = {"start_jitter": 0.3, "heading_jitter": 0.2, "goal_jitter": 0.25}
#: the start parameters of each plant of the mixed fleet and their factor to m, m, rad
STARTS = {"Unicycle.fmu": (("x0", 1.0), ("y0", 1.0), ("theta0", 1.0)),
          "KinematicLag.fmu": (("start_x", 1.0), ("start_y", 1.0), ("start_heading", math.pi / 180))}


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def config_file(tmp_path: Path, randomize: dict, top: str = "", extra: str = "") -> Path:
    lines = [top, "[randomize]"] + [f"{k} = {v}" for k, v in randomize.items()] + [extra]
    return write(tmp_path / "sweep.toml", "\n".join(lines) + "\n")


def lvca_sweep(*args):
    """``lvca sweep ARGS`` in process (the entry point as a process: ``python -m orchestrator.sweep``
    below): exit status, stdout, stderr."""
    return lvca_main("sweep", *args, cwd=PROJECT)


def episode_plants(config, index: int, method: str = "lvca"):
    anchor, text = episode_scenario(config, make_episode(config, index), method)
    return load_scenario(anchor, text=text)


# --------------------------------------------------------------------------
# Episodes of a scenario
# --------------------------------------------------------------------------

def test_episodes_keep_each_robots_plant_and_draw_the_starts(tmp_path):
    config = load_config(config_file(tmp_path, JITTER), scenario=MIXED, episodes=3)
    original = load_scenario(MIXED)
    assert (config.t_end, config.h) == (original.t_end, original.h)  # the scenario's, not the arena's
    starts = []
    for i in range(3):
        episode = make_episode(config, i)
        s = episode_plants(config, i, "orca")
        assert s.filter.method == "orca" and s.filter.tau == original.filter.tau
        assert [r.name for r in s.robots] == original.robot_names == list(episode.robots)
        for r, o, start, heading, goal in zip(s.robots, original.robots, episode.starts, episode.headings,
                                              episode.goals):
            # the same FMU, ports and other parameters, operator and radii
            assert r.plant.fmu == o.plant.fmu and r.plant.ports == o.plant.ports
            names = STARTS[o.plant.fmu.name]
            assert {k: v for k, v in r.plant.parameters.items() if k not in dict(names)} == \
                   {k: v for k, v in o.plant.parameters.items() if k not in dict(names)}
            assert r.operator["type"] == o.operator["type"] and r.operator["seed"] == o.operator["seed"]
            assert (r.safety_radius, r.footprint_radius, r.v_max) == (o.safety_radius, o.footprint_radius, o.v_max)
            # the start in the plant's own parameters and units (deg for KinematicLag's heading)
            pose = [r.plant.parameters[name] * scale for name, scale in names]
            base = [o.plant.parameters[name] * scale for name, scale in names]
            assert pose == pytest.approx([*start, heading], rel=1e-12, abs=1e-12)
            assert 0 < math.dist(pose[:2], base[:2]) <= JITTER["start_jitter"]
            assert 0 < abs(pose[2] - base[2]) <= JITTER["heading_jitter"]
            assert r.goal == goal and 0 < math.dist(goal, o.goal) <= JITTER["goal_jitter"]
        starts.append(episode.starts)
    assert len(set(starts)) == 3  # every episode its own starts
    assert make_episode(config, 1) == make_episode(load_config(config_file(tmp_path, JITTER), scenario=MIXED,
                                                               episodes=9), 1)
    other = load_config(config_file(tmp_path, JITTER), scenario=MIXED, episodes=3, seed=1)
    assert make_episode(other, 1).starts != make_episode(config, 1).starts


def test_operator_and_filter_ranges_and_their_streams(tmp_path):
    base = load_config(config_file(tmp_path, {"start_jitter": 0.3}), scenario=MIXED)
    config = load_config(config_file(tmp_path, {"start_jitter": 0.3, "operator_seed": "true"},
                                     extra="[randomize.operator]\nveer_max = [0.4, 1.0]\n"
                                           "[randomize.filter]\ntau = [2, 8]\nsafety_radius = [0.4, 0.6]\n"),
                         scenario=MIXED)
    assert config.operator == {"veer_max": (0.4, 1.0)}  # a scenario keeps the parameters not listed
    e = make_episode(config, 0)
    assert 2 <= e.filter["tau"] <= 8 and 0.4 <= e.filter["safety_radius"] <= 0.6
    assert all(set(op) == {"veer_max", "seed"} and 0.4 <= op["veer_max"] <= 1.0 for op in e.operators)
    s = episode_plants(config, 0)
    assert s.filter.tau == e.filter["tau"] and {r.safety_radius for r in s.robots} == {e.filter["safety_radius"]}
    assert [r.operator["veer_max"] for r in s.robots] == [op["veer_max"] for op in e.operators]
    assert [r.operator["seed"] for r in s.robots] == [op["seed"] for op in e.operators]
    # each concern draws from its own stream: more ranges leave the starts as they were,
    # though the filter's safety radius is now drawn (these starts keep apart with either)
    assert e.starts == make_episode(base, 0).starts
    assert "randomize" in config.to_dict() and config.to_dict()["operator"] == {"veer_max": [0.4, 1.0]}


def crowded(tmp_path: Path, gap: float) -> Path:
    """Two Unicycles ``gap`` m apart (centres), safety radius 0.5 m."""
    robots = "".join(f'\n[[robots]]\nname = "r{i}"\nfmu = "{{fmus}}/2.0/Unicycle.fmu"\ngoal = [{x}, 5.0]\n'
                     f'[robots.parameters]\nx0 = {x}\ny0 = 0.0\ntheta0 = 1.5707963267948966\n'
                     f'[robots.operator]\ntype = "human"\n' for i, x in enumerate((0.0, gap)))
    return write(tmp_path / "crowded.toml", 'name = "crowded"\nt_end = 2.0\n' + robots)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), index=st.integers(0, 1000))
def test_jittered_starts_never_overlap(tmp_path_factory, seed, index):
    tmp = tmp_path_factory.mktemp("crowded")
    # 1.3 m apart with up to 1 m of jitter: many draws overlap and are drawn again
    config = load_config(config_file(tmp, {"start_jitter": 1.0}), scenario=crowded(tmp, 1.3), seed=seed)
    (a, b) = make_episode(config, index).starts
    assert math.dist(a, b) >= 0.5 + 0.5 + config.spacing_margin
    assert math.dist(a, (0.0, 0.0)) <= 1.0 and math.dist(b, (1.3, 0.0)) <= 1.0


def test_starts_that_cannot_keep_apart_are_refused(tmp_path):
    config = load_config(config_file(tmp_path, {"start_jitter": 0.01}), scenario=crowded(tmp_path, 0.5))
    with pytest.raises(SweepConfigError, match="randomize.start_jitter = 0.01: episode 0: cannot draw starts"):
        make_episode(config, 0)
    # the scenario's own starts, 1.3 m apart, with safety radii up to 0.6 m
    radius = config_file(tmp_path, {}, extra="[randomize.filter]\nsafety_radius = [0.4, 0.6]\n")
    with pytest.raises(SweepConfigError, match=r"safety_radius = \[0.4, 0.6\]: the scenario's starts of robots "
                                               r"'r0' and 'r1' are 1.3 m apart, .* would overlap at t = 0"):
        load_config(radius, scenario=crowded(tmp_path, 1.3))
    assert load_config(radius, scenario=crowded(tmp_path, 1.45)).fleet is not None  # 2 * 0.6 + 0.2 < 1.45


# --------------------------------------------------------------------------
# Start parameters of a plant we do not know
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def foreign(tmp_path_factory) -> Path:
    """KinematicLag (FMI 3) with its start parameters renamed sx, sy, psi0 (still deg), and a
    scenario with one robot on it and one Unicycle."""
    from models import build

    folder = tmp_path_factory.mktemp("foreign")
    src = build.fmu_path("KinematicLag", 3)
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(folder / "Foreign.fmu", "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                for old, new in (("start_x", "sx"), ("start_y", "sy"), ("start_heading", "psi0")):
                    text = text.replace(f'name="{old}"', f'name="{new}"')
                data = text.encode()
            zout.writestr(item, data)
    text = MIXED.read_text(encoding="utf-8").split("[[robots]]")
    lag = text[2].replace('"{fmus}/3.0/KinematicLag.fmu"', '"Foreign.fmu"').replace("start_x", "sx") \
        .replace("start_y", "sy").replace("start_heading", "psi0")
    return write(folder / "foreign.toml", text[0] + "[[robots]]" + text[1] + "[[robots]]" + lag)


def test_a_plant_without_known_start_parameters(tmp_path, foreign):
    with pytest.raises(SweepConfigError) as info:
        load_config(config_file(tmp_path, {"start_jitter": 0.2}), scenario=foreign)
    text = str(info.value)
    assert "randomize.start_jitter = 0.2: robot 'robot2'" in text and "Foreign.fmu" in text
    assert "its start pose has no known parameters" in text and "'psi0'" in text
    assert '[randomize.start_parameters.robot2] x = "...", y = "...", theta = "..."' in text
    # jittering only the goals needs no start
    assert load_config(config_file(tmp_path, {"goal_jitter": 0.2}), scenario=foreign).fleet.robots[1].start is None
    # named in the config: the unit of psi0 (deg) gives its factor
    named = config_file(tmp_path, {"start_jitter": 0.2},
                        extra='[randomize.start_parameters.robot2]\nx = "sx"\ny = "sy"\ntheta = "psi0"\n')
    config = load_config(named, scenario=foreign)
    assert config.fleet.robots[1].start_parameters == (("sx", 1.0), ("sy", 1.0), ("psi0", math.pi / 180))
    assert config.fleet.robots[1].start == pytest.approx((-3.5, 3.5, math.radians(-45.0)))
    e = make_episode(config, 0)
    s = episode_plants(config, 0)
    assert s.robots[1].plant.parameters["psi0"] == pytest.approx(math.degrees(e.headings[1]))
    assert (s.robots[1].plant.parameters["sx"], s.robots[1].plant.parameters["sy"]) == e.starts[1]
    # a name the FMU does not have, and a scale that overrides the unit
    bad = config_file(tmp_path, {"start_jitter": 0.2},
                      extra='[randomize.start_parameters.robot2]\nx = "sx"\ny = "start_y"\n'
                            'theta = { variable = "psi0", scale = 1.0 }\n'
                            '[randomize.start_parameters.robot9]\nx = "a"\ny = "b"\ntheta = "c"\n')
    with pytest.raises(SweepConfigError) as info:
        load_config(bad, scenario=foreign)
    text = str(info.value)
    assert f"{bad}: randomize.start_parameters.robot2.y = 'start_y': robot 'robot2'" in text
    assert "has no parameter 'start_y'; its parameters are" in text and "'psi0'" in text
    assert "randomize.start_parameters.robot9 = <missing>: no robot of this name" in text


# --------------------------------------------------------------------------
# Config errors through the CLI
# --------------------------------------------------------------------------

def test_bad_randomize_keys_exit_2_naming_them(tmp_path):
    path = config_file(tmp_path, {"start_jiter": 0.3, "goal_jitter": -1, "start_region": "{x = [1, 0], y = [0, 1]}"},
                       top="robots = 3",
                       extra="[randomize.filter]\ntau = [8, 2]\nradius = 0.5\n[randomize.operator]\nveer = 0.5\n")
    result = lvca_sweep("--scenario", MIXED, "--config", path, "--results", tmp_path / "r.jsonl", "--quiet")
    assert result.returncode == 2, result.stderr
    err = result.stderr
    for needle in (f"{path}: randomize.start_jiter = 0.3: unknown key; did you mean 'start_jitter'?",
                   "randomize.goal_jitter = -1.0: must be a finite number >= 0 (m)",
                   "randomize.start_region.x = [1.0, 0.0]: low is above high",
                   "randomize.filter.tau = [8.0, 2.0]: low is above high",
                   "randomize.filter.radius = 0.5: not a filter parameter a sweep draws; did you mean",
                   "randomize.operator.veer = [0.5, 0.5]: not a numeric human-operator parameter; did you mean "
                   "'veer_max'?",
                   "robots = 3: is the scenario's with --scenario"):
        assert needle in err, needle
    assert "Traceback" not in err and not (tmp_path / "r.jsonl").exists()
    # the arena has no scenario starts to jitter
    result = lvca_sweep("--config", config_file(tmp_path, {"start_jitter": 0.3}), "--results", tmp_path / "r.jsonl")
    assert result.returncode == 2 and "randomize.start_jitter = 0.3: only with --scenario" in result.stderr


def test_print_episode_gives_the_scenario_lvca_run_runs(tmp_path):
    path = config_file(tmp_path, JITTER)
    result = lvca_sweep("--scenario", MIXED, "--config", path, "--print-episode", 1, "--methods", "orca,lvca",
                        "--results", tmp_path / "r.jsonl")
    assert result.returncode == 0, result.stderr
    config = load_config(path, scenario=MIXED, methods="orca,lvca")
    anchor, text = episode_scenario(config, make_episode(config, 1), "orca")
    assert result.stdout.endswith(text) and anchor == MIXED
    assert load_scenario(anchor, text=result.stdout).filter.method == "orca"
    assert not (tmp_path / "r.jsonl").exists()  # nothing ran
    result = lvca_sweep("--scenario", MIXED, "--config", path, "--print-episode", -1)
    assert result.returncode == 2 and "--print-episode = -1" in result.stderr
    # an arena episode, through python -m orchestrator.sweep
    result = subprocess.run([sys.executable, "-m", "orchestrator.sweep", "--print-episode", "2", "--robots", "3"],
                            cwd=PROJECT, capture_output=True, text=True, timeout=60)
    config = load_config(None, robots=3)
    assert result.returncode == 0 and result.stdout == episode_scenario(config, make_episode(config, 2), "lvca")[1]


def test_a_scenario_sweep_must_draw_something(tmp_path):
    with pytest.raises(SweepConfigError, match="draws nothing, so all 2 episodes would be the same run"):
        load_config(None, scenario=MIXED, episodes=2)
    assert load_config(None, scenario=MIXED, episodes=1).fleet.name == "mixed_fleet"  # one episode is one run


# --------------------------------------------------------------------------
# A tiny sweep through the CLI: records, tables, resume, a changed scenario
# --------------------------------------------------------------------------

def test_cli_sweep_of_the_mixed_fleet_writes_consistent_tables(tmp_path):
    scenario = write(tmp_path / "fleet.toml", MIXED.read_text(encoding="utf-8"))  # {fmus}: works anywhere
    path = tmp_path / "out" / "results.jsonl"
    args = ("--scenario", scenario, "--config", config_file(tmp_path, JITTER), "--episodes", 2, "--t-end", 4,
            "--methods", "lvca,none", "--workers", 1, "--results", path, "--quiet")
    result = lvca_sweep(*args)
    assert result.returncode == 0, result.stderr
    head, records = read_results(path)
    config = load_config(tmp_path / "sweep.toml", scenario=scenario, episodes=2, t_end=4.0, methods="lvca,none")
    assert head["config"] == config.to_dict() and head["config"]["scenario_sha256"] == config.fleet.sha256
    assert sorted((r["episode"], r["method"]) for r in records) == [(0, "lvca"), (0, "none"), (1, "lvca"),
                                                                      (1, "none")]
    for r in records:
        assert r["error"] is None and r["completed"], r["error"]
        assert r["params"] == json.loads(json.dumps(make_episode(config, r["episode"]).to_dict()))
        assert r["params"]["robots"] == ["robot1", "robot2", "robot3", "robot4"]
    assert records[0]["params"]["starts"] != next(r for r in records if r["episode"] != records[0]["episode"])[
        "params"]["starts"]
    # the tables beside the results: the Markdown one is the printed one, the CSV one the figures
    md, table = path.with_suffix(".md"), path.with_suffix(".csv")
    assert format_table(aggregate(records)) in md.read_text(encoding="utf-8") and "4 of 4 tasks" in md.read_text()
    assert format_table(aggregate(records)) in result.stdout
    rows = {row["method"]: row for row in csv.DictReader(table.open(encoding="utf-8"))}
    assert set(rows) == {"lvca", "none"}
    for method, row in rows.items():
        runs = [r for r in records if r["method"] == method]
        assert int(row["episodes"]) == len(runs) and int(row["errors"]) == 0
        assert int(row["collisions"]) == sum(r["collided"] for r in runs)
        assert float(row["min_separation_worst"]) == min(r["min_separation"] for r in runs)
        assert int(row["robot_runs"]) == 4 * len(runs)
        if all(r["stalled_robots"] is not None for r in runs):
            assert int(row["stalled"]) == sum(len(r["stalled_robots"]) for r in runs)
    # resumed: nothing to run; the scenario changed: refused, naming its hash
    again = lvca_sweep(*args)
    assert again.returncode == 0 and "(0 run now, 4 from before)" in again.stderr
    write(scenario, scenario.read_text(encoding="utf-8").replace("start_delay = 3.0", "start_delay = 2.0"))
    changed = lvca_sweep(*args)
    assert changed.returncode == 2 and f"{path} holds a sweep with a different config" in changed.stderr
    assert "scenario_sha256: file has" in changed.stderr


def test_an_interrupted_sweep_still_writes_its_tables(tmp_path):
    # plants in worker processes of their own, inside the sweep's worker process
    scenario = write(tmp_path / "isolated.toml", 'isolation = "process"\n' + MIXED.read_text(encoding="utf-8"))
    config = load_config(config_file(tmp_path, JITTER), scenario=scenario, episodes=2, t_end=3.5, methods="none")
    path = tmp_path / "results.jsonl"

    def ctrl_c_after_one(done, failed):
        if done == 1:
            raise KeyboardInterrupt

    out = run_sweep(config, path, workers=1, progress=ctrl_c_after_one)
    assert out.interrupted and len(out.records) == 1
    assert out.records[0]["error"] is None and out.records[0]["completed"], out.records[0]["error"]
    md, table = sweep.table_paths(path)
    assert out.tables == (md, table)
    assert "1 of 2 tasks (interrupted; rerun to resume)" in md.read_text(encoding="utf-8")
    assert [row["episodes"] for row in csv.DictReader(table.open(encoding="utf-8"))] == ["1"]
