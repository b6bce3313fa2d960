"""Onboarding a foreign plant (issue 23): SkidBot, an FMI 3.0 FMU the project does not ship, with
inputs in km/h and deg/s, a heading in deg and start parameters init_x, init_y, init_heading (deg).

- ``start_parameters`` declares the start pose's parameters (per robot or in [defaults]); the
  FMU's units convert (a heading in deg), the loader's start checks, ``lvca sweep`` and
  :func:`orchestrator.fmu.start_names` use it; a wrong name is refused with the closest one;
- ``lvca new circle --fmu SkidBot.fmu`` writes a scenario that validates, starts each robot
  where the layout puts it (read back from the plant's own outputs at t = 0), or says in
  ``# FILL IN`` comments what the user must give;
- ``lvca fmu validate FMU --ports MAP`` checks a mapping without a scenario.
"""
from __future__ import annotations

import math
import re
import tomllib
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from _foreign_fmus import SKID_PORTS, rewrite_fmu, skidbot
from orchestrator.cli import main
from orchestrator.fmu import start_names, start_pose
from orchestrator.run import simulate
from orchestrator import load_scenario
from orchestrator.units import SIGNALS

COL = {name: k for k, (name, _) in enumerate(SIGNALS)}
START = '{ x = "init_x", y = "init_y", theta = "init_heading" }'
PORTS_MAP = "{ " + ", ".join(SKID_PORTS.splitlines()) + " }"


@pytest.fixture(scope="module")
def skid(tmp_path_factory) -> Path:
    return skidbot(tmp_path_factory.mktemp("skid") / "SkidBot.fmu")


def scenario(folder: Path, fmu: Path, robots: str, defaults: str = "", extra: str = "") -> Path:
    """A SkidBot scenario: [defaults] with its ports, then ``robots`` ([[robots]] tables)."""
    path = folder / "s.toml"
    path.write_text(f'name = "skid"\nt_end = 0.05\n[filter]\nvariant = "paper"\n{extra}\n'
                    f'[defaults]\nfmu = "{fmu}"\n{defaults}\n[defaults.ports]\n{SKID_PORTS}\n'
                    f'[defaults.operator]\ntype = "scripted"\nv_ref = 0.0\n{robots}', encoding="utf-8")
    return path


def robot(name: str, **parameters) -> str:
    lines = ["[[robots]]", f'name = "{name}"', "[robots.parameters]"]
    return "\n".join(lines + [f"{k} = {v!r}" for k, v in parameters.items()]) + "\n"


def first_pose(path: Path) -> np.ndarray:
    """(robot, [x, y, theta]) at t = 0 as the plant itself reports it (m, m, rad)."""
    result = simulate(load_scenario(path, t_end=0.02))
    assert result.error is None
    return result.signals[0][:, [COL["x"], COL["y"], COL["theta"]]]


# --------------------------------------------------------------------------
# start_parameters
# --------------------------------------------------------------------------

def test_start_parameters_in_defaults_name_the_start_in_the_fmus_units(skid, tmp_path, capsys):
    path = scenario(tmp_path, skid, robot("a", init_x=1.5, init_y=-0.5, init_heading=90.0) + robot("b", init_x=-2.0),
                    defaults=f"start_parameters = {START}")
    assert main(["validate", str(path), "--no-load"]) == 0
    sc = load_scenario(path)
    assert [start_names(r) for r in sc.robots] == [{"x": "init_x", "y": "init_y", "theta": "init_heading"}] * 2
    # the heading is in deg in the FMU: pi/2 rad; b keeps the FMU's own start values (0)
    assert start_pose(sc.robots[0]) == pytest.approx((1.5, -0.5, math.pi / 2), abs=1e-12)
    assert start_pose(sc.robots[1]) == (-2.0, 0.0, 0.0)
    # the plant agrees: its first outputs are the pose, converted by the port's deg factor
    np.testing.assert_allclose(first_pose(path), [[1.5, -0.5, math.pi / 2], [-2.0, 0.0, 0.0]], atol=1e-9)


def test_the_loader_checks_the_declared_start_against_the_obstacles(skid, tmp_path, capsys):
    """Declared in mm by an explicit scale: 2000 mm is on the pillar at x = 2 m, 2 mm is not."""
    pillar = '[[obstacles]]\nname = "pillar"\ncenter = [2.0, 0.0]\nradius = 0.2\n'
    mm = ('{ x = { variable = "init_x", scale = 0.001 }, y = { variable = "init_y", scale = 0.001 }, '
          'theta = "init_heading" }')
    mm = f"start_parameters = {mm}"
    path = scenario(tmp_path, skid, robot("a", init_x=2000.0), defaults=mm, extra=pillar)
    assert main(["validate", str(path), "--no-load"]) == 2
    err = capsys.readouterr().err
    assert "robots[0].parameters = {'init_x': 2000.0, 'init_y': 0.0}" in err  # as written, in mm
    assert "starts at [2.0, 0.0] m" in err and "overlaps obstacle 'pillar'" in err
    path = scenario(tmp_path, skid, robot("a", init_x=2.0), defaults=mm, extra=pillar)
    assert main(["validate", str(path), "--no-load"]) == 0


def test_a_wrong_start_parameter_names_the_robot_the_fmu_and_the_closest_name(skid, tmp_path, capsys):
    own = '[[robots]]\nname = "a"\nstart_parameters = { x = "init_x", y = "init_yy", theta = "init_heading" }\n'
    path = scenario(tmp_path, skid, own + robot("b"))
    assert main(["validate", str(path), "--no-load"]) == 2
    err = capsys.readouterr().err
    line = next(s for s in err.splitlines() if "init_yy" in s)
    assert "robots[0].start_parameters.y = 'init_yy'" in line and "robot 'a'" in line
    assert "SkidBot.fmu" in line and "did you mean 'init_y'?" in line
    # in [defaults]: reported once, naming every robot that inherits it
    path = scenario(tmp_path, skid, robot("a") + robot("b"),
                    defaults='start_parameters = { x = "init_x", y = "init_yy", theta = "init_heading" }')
    assert main(["validate", str(path), "--no-load"]) == 2
    lines = [s for s in capsys.readouterr().err.splitlines() if "init_yy" in s]
    assert len(lines) == 1 and "defaults.start_parameters.y = 'init_yy'" in lines[0]
    assert "inherited by robots[0] ('a') and robots[1] ('b')" in lines[0] and "did you mean 'init_y'?" in lines[0]
    # a start parameter of another dimension, and a role left out
    path = scenario(tmp_path, skid, robot("a"), defaults='start_parameters = { x = "init_x", y = "init_heading" }')
    assert main(["validate", str(path), "--no-load"]) == 2
    err = capsys.readouterr().err
    assert "robots[0].start_parameters.theta = <missing>" in err and "all of x, y and theta" in err
    path = scenario(tmp_path, skid, robot("a"),
                    defaults='start_parameters = { x = "init_x", y = "init_heading", theta = "init_x" }')
    assert main(["validate", str(path), "--no-load"]) == 2
    err = capsys.readouterr().err
    assert "start_parameters.y = 'init_heading'" in err and "'deg', which is an angle" in err
    assert "start_parameters.theta = 'init_x'" in err


def test_a_sweep_draws_the_starts_into_the_declared_parameters(skid, tmp_path, capsys):
    robots = robot("a", init_x=-1.0, init_heading=0.0) + robot("b", init_x=1.0, init_heading=180.0)
    path = scenario(tmp_path, skid, robots, defaults=f"start_parameters = {START}")
    config = tmp_path / "sweep.toml"
    config.write_text("[randomize]\nstart_jitter = 0.2\nheading_jitter = 0.3\n", encoding="utf-8")
    args = ["sweep", "--scenario", str(path), "--config", str(config), "--print-episode", "0"]
    assert main(args) == 0
    printed = tomllib.loads(capsys.readouterr().out)
    drawn = [r["parameters"] for r in printed["robots"]]
    # the drawn start stays within the jitter of the scenario's, the heading in deg within 0.3 rad
    for params, (x, theta_deg) in zip(drawn, [(-1.0, 0.0), (1.0, 180.0)]):
        assert set(params) >= {"init_x", "init_y", "init_heading"} and "x0" not in params
        assert math.hypot(params["init_x"] - x, params["init_y"]) <= 0.2 + 1e-12
        assert abs(params["init_heading"] - theta_deg) <= math.degrees(0.3) + 1e-9
        assert abs(params["init_heading"] - theta_deg) > 0.0  # drawn, and in deg: not the rad value


# --------------------------------------------------------------------------
# lvca new --fmu
# --------------------------------------------------------------------------

def test_new_with_a_foreign_fmu_writes_a_scenario_that_validates(skid, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(skid.parent)
    out = tmp_path / "circle.toml"
    assert main(["new", "circle", "--robots", "3", "--fmu", "SkidBot.fmu", "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["validate", str(out)]) == 0, capsys.readouterr()
    raw = tomllib.loads(out.read_text())
    assert raw["defaults"]["start_parameters"] == {"x": "init_x", "y": "init_y", "theta": "init_heading"}
    assert raw["defaults"]["ports"] == {"v_ref": "u_speed", "omega_ref": "u_turn", "x": "px", "y": "py",
                                        "theta": "yaw_deg", "v": "fwd_speed", "omega": False}
    # three robots on the circle of 4 m, facing their antipodal goals, as the plant itself reports
    pose = first_pose(out)
    goals = np.array([r["goal"] for r in raw["robots"]])
    np.testing.assert_allclose(np.hypot(pose[:, 0], pose[:, 1]), 4.0, atol=1e-6)
    np.testing.assert_allclose(goals, -pose[:, :2], atol=1e-6)
    heading = np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])])
    np.testing.assert_allclose(heading, -pose[:, :2] / 4.0, atol=1e-6)


def _anonymous(src: Path, dst: Path) -> Path:
    """SkidBot with names that say nothing: two length outputs 'a', 'b', start parameters p1..p3."""
    names = {"px": "a", "py": "b", "init_x": "p1", "init_y": "p2", "init_heading": "p3"}

    def rename(xml: str) -> str:
        for old, new in names.items():
            xml = xml.replace(f'name="{old}"', f'name="{new}"')
        return xml
    return rewrite_fmu(src, dst, rename)


def test_new_says_in_comments_what_to_fill_in(skid, tmp_path, capsys):
    fmu = _anonymous(skid, tmp_path / "Anon.fmu")
    out = tmp_path / "s.toml"
    assert main(["new", "grid", "--robots", "2", "--fmu", str(fmu), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "fill in ports.x, ports.y, start_parameters" in err
    text = out.read_text()
    fill = [line for line in text.splitlines() if "FILL IN" in line]
    for role in ("x", "y"):
        assert any(f'{role} = "<variable>"' in s and f"could be {role} (a length in m) are ['a', 'b']" in s
                   for s in fill), fill
    assert any("start_parameters" in s for s in fill)
    # what it could tell it wrote: the speed input in km/h, the heading in deg
    raw = tomllib.loads(text)
    assert raw["defaults"]["ports"]["v_ref"] == "u_speed" and raw["defaults"]["ports"]["theta"] == "yaw_deg"
    assert main(["validate", str(out), "--no-load"]) == 2
    assert "could be mapped to x (a length in m) are ['a', 'b']" in capsys.readouterr().err
    # filled in as the comments say, it loads
    filled = text.replace("[defaults.ports]", f"start_parameters = {{ x = \"p1\", y = \"p2\", theta = \"p3\" }}\n"
                                              "[defaults.ports]\nx = \"a\"\ny = \"b\"")
    out.write_text(filled)
    assert main(["validate", str(out), "--no-load"]) == 0
    assert [start_names(r) for r in load_scenario(out).robots][0] == {"x": "p1", "y": "p2", "theta": "p3"}


# --------------------------------------------------------------------------
# lvca fmu validate --ports
# --------------------------------------------------------------------------

def test_fmu_validate_checks_a_port_map_without_a_scenario(skid, tmp_path, capsys):
    assert main(["fmu", "validate", str(skid)]) == 1  # our names: no such variables
    capsys.readouterr()
    assert main(["fmu", "validate", str(skid), "--ports", PORTS_MAP]) == 0
    assert capsys.readouterr().out.strip().endswith(": OK")
    bad = (PORTS_MAP.replace('"px"', '"pxx"')[:-1]
           + ', start_parameters = { x = "init_x", y = "Init_Y", theta = "init_heading" } }')
    assert main(["fmu", "validate", str(skid), "--ports", bad]) == 1
    out = capsys.readouterr().out
    assert "role 'x' maps to 'pxx'" in out and "did you mean 'px'?" in out
    assert "start_parameters.y = 'Init_Y'" in out and "did you mean 'init_y'?" in out
    # lvca fmu info shows the mapping and its scales (km/h to m/s)
    assert main(["fmu", "info", str(skid), "--ports", PORTS_MAP]) == 0
    info = capsys.readouterr().out
    assert re.search(r"v_ref +-> u_speed +scale 0\.2777", info) and "check: OK" in info
    # a file of role = "variable" lines
    lines = tmp_path / "ports.toml"
    lines.write_text(SKID_PORTS + "\n", encoding="utf-8")
    assert main(["fmu", "validate", str(skid), "--ports", str(lines)]) == 0
    capsys.readouterr()
    # what is no mapping is refused before the FMU is looked at, with exit 2
    assert main(["fmu", "validate", str(skid), "--ports", '{ v_reff = "u_speed" }']) == 2
    assert "v_reff" in capsys.readouterr().err


def test_an_unknown_start_is_warned_at_the_first_row_and_a_declared_one_refused_at_load(skid, tmp_path, capfd):
    """The anonymous plant starts at its parameters' defaults, (0, 0), inside the pillar."""
    fmu = _anonymous(skid, tmp_path / "Anon.fmu")
    pillar = '[[obstacles]]\nname = "pillar"\ncenter = [0.0, 0.0]\nradius = 0.2\n'
    ports = SKID_PORTS.replace('"px"', '"a"').replace('"py"', '"b"')
    text = scenario(tmp_path, fmu, robot("r"), extra=pillar).read_text().replace(SKID_PORTS, ports)
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    err = capfd.readouterr().err
    assert "robot 'r' starts with its footprint overlapping obstacle 'pillar'" in err
    assert "declare them with start_parameters" in err
    path.write_text(text.replace("[defaults.ports]", 'start_parameters = { x = "p1", y = "p2", theta = "p3" }\n'
                                                     "[defaults.ports]"))
    assert main(["validate", str(path), "--no-load"]) == 2
    err = capfd.readouterr().err
    assert "robots[0].parameters = {'p1': 0.0, 'p2': 0.0}" in err and "overlaps obstacle 'pillar'" in err


#: SkidBot's variable of each role, and names a plant might give it instead (some say nothing)
RENAMES = {"u_speed": ("u_speed", "v_cmd", "speedCommand", "in1", "throttle"),
           "u_turn": ("u_turn", "w_cmd", "yawRateCmd", "in2", "steer"),
           "px": ("px", "pos_x", "x", "xPos", "a", "out1"),
           "py": ("py", "pos_y", "y", "yPos", "b", "out2"),
           "yaw_deg": ("yaw_deg", "heading", "psi", "c", "phi"),
           "fwd_speed": ("fwd_speed", "v", "velocity", "d", "speed_out")}
TRUE_ROLE = {"u_speed": "v_ref", "u_turn": "omega_ref", "px": "x", "py": "y", "yaw_deg": "theta", "fwd_speed": "v"}


@settings(max_examples=40, deadline=None)
@given(st.fixed_dictionaries({old: st.sampled_from(names) for old, names in RENAMES.items()}))
def test_new_never_maps_a_role_to_the_wrong_variable(skid, tmp_path_factory, names):
    """Whatever the names, a role lvca new maps is mapped to the variable that plays it; the
    others are listed to fill in, with the right variable among the candidates."""
    from orchestrator.fmu.onboard import propose
    assume(len(set(names.values())) == len(names))
    xml = zipfile.ZipFile(skid).read("modelDescription.xml").decode()
    for old, new in names.items():
        xml = xml.replace(f'name="{old}"', f'name="{new}"')
    path = tmp_path_factory.mktemp("md") / "modelDescription.xml"
    path.write_text(xml, encoding="utf-8")
    proposal = propose(fmpy.read_model_description(str(path), validate=False))
    for old, new in names.items():
        role = TRUE_ROLE[old]
        if proposal.ports.get(role):
            assert proposal.ports[role] == new, (role, proposal)
        else:
            assert repr(new) in proposal.missing[role], (role, proposal)
    assert proposal.ports["omega"] is False  # SkidBot has no angular-rate output
