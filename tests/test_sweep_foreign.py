"""Sweeps, compare and study layouts on a plant the project does not ship (issue 23): SkidBot, an
FMI 3.0 FMU with other variable names, inputs in km/h and deg/s, heading in deg, and its start in
the parameters init_x, init_y, init_heading (deg), declared by ``start_parameters``.

- The filter's own ω change apart from the delay's, per method, in the sweep's three result
  files and its table, and in ``lvca compare``'s table, JSON and figure: with a command delay,
  LVCA's own figure is exactly 0 (it never touches ω), the applied-vs-commanded one is not,
  ORCA's own is not; records without the new fields still resume.
- The start pose written through the robot's own start parameters, in the FMU's units: an
  arena sweep on SkidBot (the config's ``fmu``, ``ports``, ``start_parameters``), a scenario
  sweep, and ``lvca study --pilot`` with a layout: the first row of signals.csv is where the
  episode or the layout puts each robot.
- sweep/config and sweep/fleet import one way.
"""
from __future__ import annotations

import ast
import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from _foreign_fmus import SKID_PORTS, skidbot
from _in_process import lvca_main
from orchestrator import sweep
from orchestrator.output import read_signals
from orchestrator import load_scenario

PROJECT = Path(__file__).resolve().parent.parent
H = 0.01  # s
DELAY = 0.1  # s, every robot's command link
#: the scripted steering: a sine, so that a delayed ω_ref differs from ω_ref (rad/s, Hz)
SINE = 'omega_ref = { type = "sine", amplitude = 0.3, frequency = 0.5 }'
START = 'start_parameters = { x = "init_x", y = "init_y", theta = "init_heading" }'


def lvca(*args, cwd=PROJECT):
    """``lvca ARGS`` in process (none of these cases is about the process): exit status, stdout, stderr."""
    return lvca_main(*args, cwd=cwd)


def csv_rows(path: Path) -> dict[str, dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return {r["method"]: r for r in csv.DictReader(f)}


def md_cells(path: Path) -> dict[str, dict[str, str]]:
    """results.md's table: method -> heading -> cell."""
    lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.startswith("|")]
    heads = [c.strip() for c in lines[0].strip("|").split("|")]
    return {cells[0]: dict(zip(heads, cells)) for cells in
            ([c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:])}


@pytest.fixture(scope="module")
def plant(tmp_path_factory) -> Path:
    return skidbot(tmp_path_factory.mktemp("skidbot") / "SkidBot.fmu")


def head_on(path: Path, fmu: Path, t_end: float, delays: bool = True) -> Path:
    """Two SkidBots head-on on the x axis, 4 m apart, scripted at 0.4 m/s with a sine on ω_ref;
    their start in init_x, init_heading (deg), declared in [defaults]."""
    lines = [f'name = "{path.stem}"', f"h = {H}", f"t_end = {t_end}", "start_delay = 0.0",
             "[filter]", 'variant = "paper"',  # no braking measured before the run
             "[defaults]", f'fmu = "{fmu}"', START, "[defaults.ports]", SKID_PORTS]
    lines += ["[defaults.delays]", f"command = {{ delay = {DELAY} }}"] if delays else []
    for name, x, heading, goal in (("r1", -2.0, 0.0, [3.0, 0.0]), ("r2", 2.0, 180.0, [-3.0, 0.0])):
        lines += ["[[robots]]", f'name = "{name}"', f"goal = {goal}", "[robots.parameters]", f"init_x = {x}",
                  f"init_heading = {heading}", "[robots.operator]", 'type = "scripted"', "v_ref = 0.4", SINE]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def first_rows(folder: Path, names) -> dict[str, tuple[float, float, float]]:
    """(x, y in m, theta in rad) of each robot in the first row of signals.csv."""
    sig = read_signals(folder)
    return {n: (float(sig[f"{n}.x"][0]), float(sig[f"{n}.y"][0]), float(sig[f"{n}.theta"][0])) for n in names}


def same_angle(a: float, b: float) -> bool:
    return abs(math.remainder(a - b, 2 * math.pi)) < 1e-9


# ------------------------------------------------------------------ an arena of SkidBots

@pytest.fixture(scope="module")
def arena(plant, tmp_path_factory):
    """Two episodes of two SkidBots in an arena, lvca and orca, every command link delayed."""
    folder = tmp_path_factory.mktemp("arena")
    config = folder / "arena.toml"
    ports = "\n".join(["[ports]", SKID_PORTS])
    config.write_text("\n".join([
        "episodes = 2", "robots = 2", "arena = 6.0", "t_end = 4.0", 'methods = ["lvca", "orca"]',
        f'fmu = "{plant.name}"', f"delays = {{ command = {{ delay = {DELAY} }} }}",
        "[start_parameters]", 'x = "init_x"', 'y = "init_y"', 'theta = "init_heading"', ports]) + "\n",
        encoding="utf-8")
    (folder / plant.name).write_bytes(plant.read_bytes())
    results = folder / "results.jsonl"
    proc = lvca("sweep", "--config", config, "--results", results, "--quiet", "--workers", 1)
    assert proc.returncode == 0, proc.stderr
    return results, config


def test_an_arena_of_a_foreign_plant_starts_where_the_episode_says(arena, tmp_path):
    results, config = arena
    _, records = sweep.read_results(results)
    assert len(records) == 4 and all(r["status"] == "ok" for r in records), [r["error"] for r in records]
    episode = next(r for r in records if r["episode"] == 1 and r["method"] == "lvca")["params"]
    printed = lvca("sweep", "--config", config, "--methods", "lvca", "--print-episode", 1)
    assert printed.returncode == 0, printed.stderr
    text = printed.stdout
    # the heading goes into init_heading in the FMU's deg, never into x0 / theta0
    assert "init_heading = " in text and "theta0" not in text and "x0 =" not in text
    path = tmp_path / "episode1.toml"
    path.write_text(text, encoding="utf-8")
    raw = load_scenario(path).robots[0].plant.parameters
    assert raw["init_heading"] == pytest.approx(math.degrees(episode["headings"][0]), rel=1e-12)
    run = lvca("run", path, "--out", tmp_path / "run", "--quiet")
    assert run.returncode == 0, run.stderr
    rows = first_rows(tmp_path / "run", ("robot1", "robot2"))
    for i, name in enumerate(("robot1", "robot2")):
        x, y, theta = rows[name]
        assert (x, y) == pytest.approx(tuple(episode["starts"][i]), abs=1e-9)
        assert same_angle(theta, episode["headings"][i])


def test_the_sweep_reports_the_filter_s_own_omega_change_apart_from_the_delay_s(arena):
    results, _ = arena
    _, records = sweep.read_results(results)
    for r in records:
        own, end = r["filter_transparency"], r["transparency"]
        if r["method"] == "lvca":
            assert own["omega_max"] == 0.0 and own["omega_rms"] == 0.0  # exactly: LVCA never touches ω
            assert end["omega_max"] > 0.05  # the delayed sine: 0.3 · 2π · 0.5 · 0.1 ≈ 0.09 rad/s
        else:
            assert own["omega_max"] > 0.1  # ORCA steers
    rows = csv_rows(results.with_suffix(".csv"))
    for method in ("lvca", "orca"):
        mine = [r for r in records if r["method"] == method]
        row = rows[method]
        assert float(row["filter_omega_max_worst"]) == max(r["filter_transparency"]["omega_max"] for r in mine)
        assert float(row["filter_omega_rms_mean"]) == pytest.approx(
            np.mean([r["filter_transparency"]["omega_rms"] for r in mine]), rel=1e-12)
        assert float(row["filter_v_rms_mean"]) == pytest.approx(
            np.mean([r["filter_transparency"]["v_rms"] for r in mine]), rel=1e-12)
        assert float(row["omega_max_worst"]) == max(r["transparency"]["omega_max"] for r in mine)  # kept
    assert float(rows["lvca"]["filter_omega_max_worst"]) == 0.0 < float(rows["lvca"]["omega_max_worst"])
    assert float(rows["orca"]["filter_omega_max_worst"]) > 0.1
    table = md_cells(results.with_suffix(".md"))
    assert table["lvca"]["filter ω max worst (rad/s)"] == "0.000"
    assert table["lvca"]["end-to-end ω max worst (rad/s)"] == f"{float(rows['lvca']['omega_max_worst']):.3f}"
    assert table["orca"]["filter ω RMS mean (rad/s)"] == f"{float(rows['orca']['filter_omega_rms_mean']):.4f}"


def test_records_without_the_filter_s_own_figures_resume(arena, tmp_path):
    """A results file as the code before wrote it (no filter_transparency) resumes: the old
    record is kept and counted, the filter's own figures come from the new records alone."""
    results, config = arena
    lines = results.read_text(encoding="utf-8").splitlines()
    head = lines[0]
    first = json.loads(next(ln for ln in lines[1:] if json.loads(ln)["method"] == "orca"))
    first.pop("filter_transparency")
    old = tmp_path / "results.jsonl"
    old.write_text(head + "\n" + json.dumps(first) + "\n", encoding="utf-8")
    proc = lvca("sweep", "--config", config, "--results", old, "--quiet", "--methods", "orca", "--workers", 1)
    assert proc.returncode == 0, proc.stderr
    assert "moved to" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert f"2 of 2 tasks in {old} (1 run now, 1 from before)" in proc.stderr
    _, records = sweep.read_results(old)
    assert records[0] == first and "filter_transparency" in records[1]
    row = csv_rows(old.with_suffix(".csv"))["orca"]
    assert row["episodes"] == "2"
    assert float(row["filter_omega_max_worst"]) == records[1]["filter_transparency"]["omega_max"]
    assert float(row["omega_max_worst"]) == max(r["transparency"]["omega_max"] for r in records)


def test_an_arena_plant_s_start_parameters_are_checked_against_its_fmu(plant, tmp_path):
    (tmp_path / plant.name).write_bytes(plant.read_bytes())
    config = tmp_path / "bad.toml"
    config.write_text("\n".join([f'fmu = "{plant.name}"', "[ports]", SKID_PORTS, "[start_parameters]",
                                 'x = "init_x"', 'y = "init_y"', 'theta = "init_head"']) + "\n", encoding="utf-8")
    proc = lvca("sweep", "--config", config, "--print-episode", 0)
    assert proc.returncode == 2
    assert "start_parameters.theta = 'init_head'" in proc.stderr and "did you mean 'init_heading'?" in proc.stderr
    config.write_text("\n".join([f'fmu = "{plant.name}"', "[ports]", SKID_PORTS]) + "\n", encoding="utf-8")
    proc = lvca("sweep", "--config", config, "--print-episode", 0)
    assert proc.returncode == 2
    assert "has none of our plants' start parameters" in proc.stderr and "init_heading" in proc.stderr


# ------------------------------------------------------------------ a scenario of SkidBots

def test_a_scenario_sweep_starts_each_skidbot_where_the_episode_says(plant, tmp_path):
    scenario = head_on(tmp_path / "skid.toml", plant, t_end=1.0)
    config = tmp_path / "sweep.toml"
    config.write_text('methods = ["lvca"]\n[randomize]\nstart_jitter = 0.3\nheading_jitter = 0.5\n',
                      encoding="utf-8")
    printed = lvca("sweep", "--scenario", scenario, "--config", config, "--print-episode", 2)
    assert printed.returncode == 0, printed.stderr
    episode = sweep.make_episode(sweep.load_config(config, scenario=scenario), 2)
    path = tmp_path / "episode2.toml"
    path.write_text(printed.stdout, encoding="utf-8")
    run = lvca("run", path, "--out", tmp_path / "run", "--quiet")
    assert run.returncode == 0, run.stderr
    rows = first_rows(tmp_path / "run", ("r1", "r2"))
    for i, name in enumerate(("r1", "r2")):
        assert rows[name][:2] == pytest.approx(episode.starts[i], abs=1e-9)
        assert same_angle(rows[name][2], episode.headings[i])
        assert abs(math.remainder(episode.headings[i] - (0.0, math.pi)[i], 2 * math.pi)) > 1e-3  # it was drawn


# ------------------------------------------------------------------ lvca compare

@pytest.fixture(scope="module")
def compared(plant, tmp_path_factory):
    folder = tmp_path_factory.mktemp("compare")
    scenario = head_on(folder / "skid.toml", plant, t_end=6.0)
    out = folder / "out"
    proc = lvca("compare", scenario, "--methods", "lvca,orca", "--out", out, "--quiet")
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_compare_reports_the_filter_s_own_omega_change_apart_from_the_delay_s(compared):
    out, proc = compared
    table = json.loads((out / "comparison.json").read_text(encoding="utf-8"))
    summaries = {m: json.loads((out / m / "summary.json").read_text(encoding="utf-8")) for m in ("lvca", "orca")}
    for m, s in summaries.items():
        assert table[m]["filter's own ω dev. max"] == s["filter_transparency"]["omega_max"]
        assert table[m]["filter's own v dev. RMS"] == s["filter_transparency"]["v_rms"]
        assert table[m]["ω dev. max"] == s["transparency"]["omega_max"]  # the old key, end to end
    assert table["lvca"]["filter's own ω dev. max"] == 0.0 and table["lvca"]["filter's own ω dev. RMS"] == 0.0
    assert table["lvca"]["ω dev. max"] > 0.05
    assert table["orca"]["filter's own ω dev. max"] > 0.1
    md = (out / "comparison.md").read_text(encoding="utf-8")
    head = md.splitlines()[0]
    assert "filter's own ω dev. max [rad/s]" in head and "end-to-end ω dev. max [rad/s]" in head
    assert "| filter's own ω dev. RMS [rad/s] |" in proc.stdout
    assert (out / "comparison.png").stat().st_size > 20_000


def test_the_compare_figure_s_curve_is_the_summary_s_figure(compared):
    """The figure's solid curve, max over robots of |ω_filter − ω_in| by row, peaks at the
    summary's max_abs_omega_filter_minus_omega_in (the channels replayed on the rows)."""
    from orchestrator.compare import filter_change

    out, _ = compared
    for m in ("lvca", "orca"):
        s = json.loads((out / m / "summary.json").read_text(encoding="utf-8"))
        scenario = load_scenario(out / m / "scenario.toml", check_fmus=False)
        curve = filter_change(read_signals(out / m), scenario, ["r1", "r2"])
        assert float(curve.max()) == s["max_abs_omega_filter_minus_omega_in"]
    assert float(curve.max()) > 0.1  # orca


# ------------------------------------------------------------------ lvca study --pilot

def test_a_study_layout_starts_each_skidbot_on_the_circle(plant, tmp_path):
    """A pilot of one group on SkidBots with a circle layout of radius 1.5 m: every robot starts on
    the circle, its goal antipodal, heading for it, and its heading in deg lands in init_heading."""
    radius = 1.5
    scenario = tmp_path / "skid.toml"
    lines = ['name = "skid"', f"h = {H}", "t_end = 0.5", "start_delay = 0.0", "[filter]", 'variant = "paper"',
             "[defaults]", f'fmu = "{plant.name}"', START, "[defaults.ports]", SKID_PORTS,
             "[defaults.operator]", 'type = "human"']
    for i in range(3):
        lines += ["[[robots]]", f'name = "r{i + 1}"', "goal = [0.0, 0.0]", "[robots.parameters]", f"init_x = {3.0 * i}"]
    scenario.write_text("\n".join(lines) + "\n", encoding="utf-8")
    (tmp_path / plant.name).write_bytes(plant.read_bytes())  # relative to the scenario
    protocol = tmp_path / "study.toml"
    protocol.write_text("\n".join([
        "[study]", 'scenario = "skid.toml"', "participants = 3", "seats = 3", 'order = "fixed"', "seed = 5",
        "[[conditions]]", 'name = "circle"', f'set = {{ layout = "circle", layout_size = {radius} }}',
        "[questionnaire]", 'tlx = "none"']) + "\n", encoding="utf-8")
    out = tmp_path / "out"
    elsewhere = tmp_path / "cwd"
    elsewhere.mkdir()
    proc = lvca("study", protocol, "--pilot", "--out", out, cwd=elsewhere)  # relative FMU paths from the scenario
    assert proc.returncode == 0, proc.stderr
    manifest = json.loads((out / "study.json").read_text(encoding="utf-8"))
    (trial,) = manifest["trials"]
    folder = out / trial["folder"]
    rows = first_rows(folder, ("r1", "r2", "r3"))
    ran = load_scenario(folder / "scenario.toml", check_fmus=False, text=(folder / "scenario.toml").read_text())
    for robot in ran.robots:
        x, y, theta = rows[robot.name]
        assert math.hypot(x, y) == pytest.approx(radius, abs=1e-6)  # the layout writes 6 digits
        assert robot.goal == pytest.approx((-x, -y), abs=1e-9)
        assert abs(math.remainder(theta - math.atan2(-y, -x), 2 * math.pi)) < 1e-6  # heading for the goal
        params = robot.plant.parameters
        assert params["init_x"] == pytest.approx(x, abs=1e-9) and params["init_y"] == pytest.approx(y, abs=1e-9)
        assert math.radians(params["init_heading"]) == pytest.approx(theta, abs=1e-9)  # written in deg
        assert not {"x0", "y0", "theta0"} & set(params)
    assert len({rows[n][:2] for n in rows}) == 3


# ------------------------------------------------------------------ the imports of the sweep package

def _imports(path: Path) -> set[str]:
    """The sweep modules ``path`` imports, at its top or inside a function."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                out.add(node.module.split(".")[0])
            else:
                out.update(a.name for a in node.names)
    return out


def test_the_sweep_package_imports_one_way():
    """No circle among the modules of orchestrator/sweep (config <-> fleet was one), lazy imports included."""
    folder = PROJECT / "orchestrator" / "sweep"
    graph = {p.stem: _imports(p) & {q.stem for q in folder.glob("*.py")} for p in folder.glob("*.py")
             if p.stem not in ("__init__", "__main__")}
    assert "fleet" in graph["config"] and "config" not in graph["fleet"]

    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for nxt in graph.get(todo.pop(), ()):
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    circles = sorted(m for m in graph if m in reach(m))
    assert circles == [], circles


# ------------------------------------------------------------------ without a declaration: our plants' names

KINEMATIC_LAG = "{fmus}/3.0/KinematicLag.fmu"
#: KinematicLag's ports (km/h, deg/s, deg; no yaw-rate output), as scenarios/mixed_fleet.toml maps them
LAG_PORTS = {"v_ref": "speed_cmd", "omega_ref": "yaw_rate_cmd", "x": "pos_x", "y": "pos_y", "theta": "heading",
             "v": "speed", "omega": False}


def test_a_layout_falls_back_to_the_names_the_fmu_has_in_its_units():
    """KinematicLag declares no start_parameters: a layout writes start_x, start_y and start_heading (deg),
    and a declared scale is taken as it is (value_FMU = value_SI / scale)."""
    from models import build
    from orchestrator.study.conditions import apply_set

    build.ensure_built(quiet=True)  # {fmus}: the description is read to know its start parameters
    robots = [{"name": f"r{i}", "operator": {"type": "human"}, "parameters": {"start_x": 3.0 * i}} for i in range(3)]
    raw = {"name": "lag", "defaults": {"fmu": KINEMATIC_LAG, "ports": LAG_PORTS}, "robots": robots}
    out = apply_set(raw, {"layout": "circle", "layout_size": 2.0}, seed=1)
    for r in out["robots"]:
        p = r["parameters"]
        x, y = p["start_x"], p["start_y"]
        assert math.hypot(x, y) == pytest.approx(2.0, abs=1e-6) and not {"x0", "y0", "theta0"} & set(p)
        assert abs(math.remainder(math.radians(p["start_heading"]) - math.atan2(-y, -x), 2 * math.pi)) < 1e-6
    assert {n for r in out["robots"] for n in r["parameters"]} == {"start_x", "start_y", "start_heading"}
    scaled = {**raw, "defaults": {**raw["defaults"], "start_parameters": {
        "x": "start_x", "y": "start_y", "theta": {"variable": "start_heading", "scale": 0.5}}}}
    again = apply_set(scaled, {"layout": "circle", "layout_size": 2.0}, seed=1)
    for a, b in zip(out["robots"], again["robots"]):
        theta = math.radians(a["parameters"]["start_heading"])
        assert b["parameters"]["start_heading"] == pytest.approx(theta / 0.5, rel=1e-12)
        assert b["parameters"]["start_x"] == a["parameters"]["start_x"]
    assert load_scenario(again).robots[0].plant.parameters["start_heading"] == again["robots"][0]["parameters"][
        "start_heading"]


def test_an_arena_of_kinematic_lags_writes_the_start_in_its_units(tmp_path):
    """No [start_parameters]: KinematicLag's own start_x, start_y, start_heading (deg)."""
    from models import build

    config = tmp_path / "lag.toml"
    ports = "\n".join(f"{k} = {'false' if v is False else repr(v)}" for k, v in LAG_PORTS.items())
    config.write_text(f'robots = 2\nfmu = "{build.fmu_path("KinematicLag", 3)}"\n[ports]\n{ports}\n', encoding="utf-8")
    c = sweep.load_config(config)
    episode = sweep.make_episode(c, 0)
    anchor, text = sweep.episode_scenario(c, episode, "lvca")
    scenario = load_scenario(anchor, text=text)
    for robot, start, heading in zip(scenario.robots, episode.starts, episode.headings):
        p = robot.plant.parameters
        assert (p["start_x"], p["start_y"]) == tuple(start)
        assert p["start_heading"] == pytest.approx(math.degrees(heading), rel=1e-12)
        assert not {"x0", "y0", "theta0"} & set(p)
