"""``lvca analyze`` round two (issue 23): one analysis per distinct plant of a foreign FMI 3.0
fleet, a report that names the plant and states the delays it assumed.

The plant is SkidBot (tests/_foreign_fmus.py): KinematicLag's binary under another model name,
with its own variable and start-parameter names (``init_x``, ``init_y``, ``init_heading``),
in km/h, deg/s and deg, written under a file name that is not its model name. The analyses
are counted by :data:`analysis.safety.analyses` (one per :func:`analysis.safety.analyse_case`)
and by what analysis.json and report.md say, not by timing.
"""
from __future__ import annotations

import json
import re
import shutil

import pytest

from analysis import safety
from analysis.fleet import cases_from_scenario, start_parameters
from models.build import ensure_built, fmu_path
from orchestrator.cli import main
from tests._foreign_fmus import SKID_PORTS, rewrite_fmu, skidbot

#: SkidBot's ports as ``--ports`` takes them
SKID_TABLE = "{ " + ", ".join(SKID_PORTS.splitlines()) + " }"
#: ``lvca analyze --step``: 5x the scenarios' h, for fewer FMU steps (these tests count analyses and
#: read names and delays, not the plant's numbers; 0.2 s is a whole number of such steps)
COARSE = ["--step", "0.05"]


def _fleet(path, fmus, params, delays=None, site="robot"):
    """A scenario of one robot per entry of ``fmus`` (its FMU file) and ``params`` (TOML lines
    of its [robots.parameters]); ``delays`` maps a robot's index to its inline delays table."""
    text = f'name = "{path.stem}"\nh = 0.01\nt_end = 1.0\n[filter]\nvariant = "paper"\nsite = "{site}"\n'
    for i, (fmu, p) in enumerate(zip(fmus, params)):
        text += f'[[robots]]\nname = "r{i + 1}"\nfmu = "{fmu}"\nv_max = 0.5\nsafety_radius = 0.6\n'
        if delays and i in delays:
            text += f"delays = {delays[i]}\n"
        text += f"[robots.ports]\n{SKID_PORTS}\n[robots.parameters]\n{p}\n"
        text += '[robots.operator]\ntype = "scripted"\nv_ref = 0.1\nomega_ref = 0.0\n'
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def plants(tmp_path_factory):
    """SkidBot as robot_a.fmu, and a byte copy of it as robot_b.fmu (same content, other file)."""
    folder = tmp_path_factory.mktemp("skid")
    a = skidbot(folder / "robot_a.fmu")
    b = shutil.copyfile(a, folder / "robot_b.fmu")
    return folder, a, b


@pytest.fixture(scope="module")
def fleet_run(plants):
    """Six SkidBots: r1..r5 the same plant (r5 through the copied file) at five starts, r2 with a
    0.2 s command delay; r6 with another acceleration limit. Run once through ``lvca analyze``."""
    folder, a, b = plants
    starts = [f"init_x = {2.0 * i}\ninit_y = {-1.0 * i}\ninit_heading = {30.0 * i}" for i in range(5)]
    params = starts + ["init_x = 12.0\na_max = 0.3"]
    scenario = _fleet(folder / "six.toml", [a, a, a, a, b, a], params,
                      delays={1: "{ command = { delay = 0.2 } }"})
    out = folder / "out"
    before = safety.analyses
    status = main(["analyze", str(scenario), *COARSE, "--out", str(out)])
    return {"status": status, "count": safety.analyses - before, "out": out,
            "json": json.loads((out / "analysis.json").read_text(encoding="utf-8")),
            "report": (out / "report.md").read_text(encoding="utf-8")}


def test_five_identical_foreign_robots_share_one_analysis_a_sixth_plant_gets_its_own(fleet_run):
    assert fleet_run["status"] == 0
    assert fleet_run["count"] == 2  # not six: r1..r5 differ only in their start pose (init_*)
    data = fleet_run["json"]
    assert data["analyses"] == 2
    assert {name: p["robots"] for name, p in data["plants"].items()} == {"r1": ["r1", "r2", "r3", "r4", "r5"],
                                                                          "r6": ["r6"]}
    assert data["plants"]["r1"]["start_parameters"] == ["init_heading", "init_x", "init_y"]
    assert data["plants"]["r1"]["parameters"] == {"init_x": 0.0, "init_y": 0.0, "init_heading": 0.0}  # r1's start
    assert data["plants"]["r6"]["parameters"]["a_max"] == 0.3
    assert set(data["robots"]) == {f"r{i}" for i in range(1, 7)}
    assert {data["robots"][f"r{i}"]["plant"] for i in range(1, 6)} == {"r1"}
    # the plant's own dynamics, not the start, separate r6: its braking differs
    assert data["robots"]["r6"]["braking"]["model"] != data["robots"]["r1"]["braking"]["model"]
    report = fleet_run["report"]
    assert "6 robots, 2 analyses: SkidBot (`robot_a.fmu`) for r1, r2, r3, r4, r5; SkidBot (`robot_a.fmu`) for r6" \
        in report
    assert "One analysis for 5 robots (r1, r2, r3, r4, r5)" in report
    assert len(re.findall(r"^## Plant ", report, flags=re.M)) == 2


def test_the_report_names_the_plant_and_states_the_delays_and_site_it_assumed(fleet_run):
    report = fleet_run["report"]
    assert "## Plant SkidBot (`robot_a.fmu`) of r1, r2, r3, r4, r5" in report
    assert "## Plant SkidBot (`robot_a.fmu`) of r6" in report
    assert "Model `SkidBot`" in report
    assert report.count("**Delays assumed.**") == 2
    # site robot: r2's command delay is stated and said not to be part of the analysis
    assert ("r2: site robot, delay 0 s: 0 s counted; the scenario's command 0.2 s, feedback 0 s delays of "
            "[robots.delays] are not part of this analysis") in report
    assert "r1: site robot, delay 0 s: 0 s counted; r2: " in report
    robots = fleet_run["json"]["robots"]
    assert "not part of this analysis" in robots["r2"]["delays_assumed"]
    assert robots["r2"]["delays"]["command_s"] == pytest.approx(0.2) and robots["r2"]["delays"]["counted_s"] == 0.0


def test_analyze_fmu_titles_the_section_by_the_model_and_assumes_no_delays(plants, capsys):
    folder, a, _ = plants
    out = folder / "bare"
    before = safety.analyses
    assert main(["analyze", "--fmu", str(a), "--ports", SKID_TABLE, *COARSE, "--out", str(out)]) == 0
    assert safety.analyses == before + 1
    stdout = capsys.readouterr().out
    assert stdout.startswith("1 robot, 1 analysis: SkidBot (`robot_a.fmu`) (--fmu)")
    assert "delays assumed: none (--fmu analyses the plant alone" in stdout
    assert "\nplant (robot_a.fmu, model SkidBot): lag distance" in stdout
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "Plant of plant" not in report and "## Plant SkidBot (`robot_a.fmu`)\n" in report
    assert "Delays assumed: none (--fmu analyses the plant alone: no scenario, so no top-level delay, " \
           "[robots.delays] or filter.site" in report
    assert "| plant | SkidBot (`robot_a.fmu`) |" in report
    data = json.loads((out / "analysis.json").read_text(encoding="utf-8"))
    assert data["plants"]["plant"]["model_name"] == "SkidBot" and data["analyses"] == 1


def _deps(xml: str, edits: dict[int, str]) -> str:
    """The description with the InitialUnknown of each value reference given new dependencies."""
    for vr, deps in edits.items():
        xml, n = re.subn(rf'<InitialUnknown valueReference="{vr}" dependencies="[^"]*"/>',
                         f'<InitialUnknown valueReference="{vr}" {deps}/>', xml)
        assert n == 1, vr
    return xml


def test_start_parameters_come_from_the_known_names_or_the_fmus_initial_dependencies(plants, tmp_path):
    """KinematicLag's InitialUnknowns: pos_x (3) <- start_x (8), pos_y (4) <- start_y (9), heading (5)
    <- start_heading (10); accel (7) <- inputs and T_v (11), a_max (13), v_limit (14)."""
    ensure_built(quiet=True)
    _, a, _ = plants
    pose = ("px", "py", "yaw_deg")
    assert start_parameters(a.resolve(), pose) == {"init_x", "init_y", "init_heading"}
    assert start_parameters(fmu_path("Unicycle", 3).resolve()) == {"x0", "y0", "theta0"}
    # a parameter that x and y both depend on (an offset of the reference point) is dynamics, not start;
    # one that the acceleration output depends on too (T_v) as well
    shared = rewrite_fmu(a, tmp_path / "shared.fmu",
                         lambda x: _deps(x, {3: 'dependencies="8 12"', 4: 'dependencies="9 12"',
                                             5: 'dependencies="10 11"'}))
    assert start_parameters(shared.resolve(), pose) == {"init_x", "init_y", "init_heading"}  # no T_w, no T_v
    # an initial unknown without declared dependencies may depend on anything: nothing is known
    undeclared = rewrite_fmu(a, tmp_path / "undeclared.fmu", lambda x: _deps(x, {6: ""}))
    assert start_parameters(undeclared.resolve(), pose) == frozenset()


def test_robots_of_an_fmu_that_declares_no_start_are_analysed_apart(plants, tmp_path):
    """Without a declared start (no InitialUnknown dependencies), init_x is a parameter like any other:
    two robots differing in it are two plants (the analysis does not guess)."""
    _, a, _ = plants
    undeclared = rewrite_fmu(a, tmp_path / "undeclared.fmu",
                             lambda x: _deps(x, {3: "", 4: "", 5: ""}))
    scenario = _fleet(tmp_path / "two.toml", [undeclared] * 2, ["init_x = 0.0", "init_x = 2.0"])
    assert [[r.name for r in c.robots] for c in cases_from_scenario(scenario)] == [["r1"], ["r2"]]
    same = _fleet(tmp_path / "same.toml", [a] * 2, ["init_x = 0.0", "init_x = 2.0"])
    assert [[r.name for r in c.robots] for c in cases_from_scenario(same)] == [["r1", "r2"]]


def test_a_declared_start_lets_robots_of_an_fmu_that_declares_none_share_one_analysis(plants, tmp_path):
    """The scenario's start_parameters (orchestrator.fmu.start_names) come before what the FMU says:
    with them, the robots of the FMU without InitialUnknown dependencies differ only in their start."""
    _, a, _ = plants
    undeclared = rewrite_fmu(a, tmp_path / "undeclared.fmu", lambda x: _deps(x, {3: "", 4: "", 5: ""}))
    scenario = _fleet(tmp_path / "declared.toml", [undeclared] * 2, ["init_x = 0.0", "init_x = 2.0"])
    text = scenario.read_text(encoding="utf-8").replace(
        "[robots.ports]", 'start_parameters = { x = "init_x", y = "init_y", theta = "init_heading" }\n[robots.ports]')
    scenario.write_text(text, encoding="utf-8")
    assert [[r.name for r in c.robots] for c in cases_from_scenario(scenario)] == [["r1", "r2"]]


def test_the_braking_cache_at_start_up_shares_the_start_pose_rule(plants, tmp_path):
    """``lvca run``'s auto braking keys by the same start-pose names: SkidBots that differ only in
    init_x share one measurement, another a_max does not."""
    from analysis.braking import cache_key
    from orchestrator import load_scenario

    _, a, _ = plants
    sc = load_scenario(_fleet(tmp_path / "keys.toml", [a] * 3,
                              ["init_x = 0.0", "init_x = 4.0\ninit_heading = 45.0", "a_max = 0.3"]))
    r1, r2, r3 = sc.robots
    assert cache_key(sc, r1) == cache_key(sc, r2) != cache_key(sc, r3)
