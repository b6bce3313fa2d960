"""Swap-in plant FMUs: the checks before a run, the port mapping with scales, mixed fleets."""
from __future__ import annotations

import math
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

from _foreign_fmus import replace_co_simulation, rewrite_fmu
from models import build
from orchestrator.cli import main
from orchestrator.errors import ScenarioError
from orchestrator.fmu import DEFAULT_PORTS, PlantSpec, Port, check_plant_fmu, resolve_port, validate_plant_fmu
from orchestrator.run import simulate
from orchestrator import load_scenario

ROOT = Path(__file__).resolve().parent.parent
MIXED = ROOT / "scenarios" / "mixed_fleet.toml"


@pytest.fixture(scope="module", autouse=True)
def fmus():
    build.ensure_built(quiet=True)


def spec_for(path: Path, **ports) -> PlantSpec:
    mapping = {r: Port(r, v) for r, v in DEFAULT_PORTS.items()}
    mapping.update({r: Port(r, v) if isinstance(v, str) else v for r, v in ports.items()})
    return PlantSpec(robot="r1", fmu=path, ports=mapping)


UNICYCLE2 = lambda: build.fmu_path("Unicycle", 2)  # noqa: E731


def test_our_plants_pass_the_checks():
    for version in (2, 3):
        assert validate_plant_fmu(build.fmu_path("Unicycle", version)) == []


def test_not_a_zip_and_no_model_description(tmp_path):
    bad = tmp_path / "plant.fmu"
    bad.write_text("not an FMU")
    (p,) = check_plant_fmu(spec_for(bad))
    assert "'r1'" in p and "plant.fmu" in p and "not a zip" in p
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "x")
    (p,) = check_plant_fmu(spec_for(empty))
    assert "modelDescription.xml" in p
    (p,) = check_plant_fmu(spec_for(tmp_path / "missing.fmu"))
    assert "does not exist" in p


def test_model_exchange_only_is_refused(tmp_path):
    me = rewrite_fmu(UNICYCLE2(), tmp_path / "me.fmu",
                     lambda xml: replace_co_simulation(xml, '<ModelExchange modelIdentifier="Unicycle"/>'))
    (p,) = check_plant_fmu(spec_for(me))
    assert "only Model Exchange" in p and "Co-Simulation" in p


def test_missing_binary_without_sources_is_reported(tmp_path):
    bare = rewrite_fmu(UNICYCLE2(), tmp_path / "bare.fmu", drop=("binaries/", "sources/"))
    problems = check_plant_fmu(spec_for(bare))
    assert len(problems) == 1 and "no binary for this platform" in problems[0]


def test_sources_only_fmu_is_built_and_runs(tmp_path):
    """No binary, but C sources: the master builds it (as fmpy compile would) and runs it."""
    src_only = rewrite_fmu(UNICYCLE2(), tmp_path / "src_only.fmu", drop=("binaries/",))
    assert check_plant_fmu(spec_for(src_only)) == []
    text = MIXED.read_text().replace('fmu = "{fmus}/2.0/Unicycle.fmu"', f'fmu = "{src_only}"')
    sc_path = tmp_path / "s.toml"
    sc_path.write_text(text)
    res = simulate(load_scenario(sc_path, t_end=1.0))
    assert res.error is None and res.completed


def test_mapping_problems_name_variable_and_fix():
    path = UNICYCLE2()
    problems = check_plant_fmu(spec_for(path, v="speed", x="v_ref", omega_ref="tau_left"))
    text = "\n".join(problems)
    assert "'speed', which the FMU does not have" in text and "set ports.v to one of" in text
    assert "'v_ref' (role 'x') has causality 'input', expected 'output'" in text
    assert "'tau_left' (role 'omega_ref') has causality 'output', expected 'input'" in text
    assert len(problems) == 3  # every problem at once


def test_wrong_type_and_unknown_parameter(tmp_path):
    def omega_integer(xml):
        # the omega output declared as an Integer
        return re.sub(r'(name="omega".*?)<Real[^>]*/>', r'\1<Integer/>', xml, count=1, flags=re.S)

    odd = rewrite_fmu(UNICYCLE2(), tmp_path / "odd.fmu", omega_integer)
    spec = spec_for(odd)
    spec.parameters = {"mass": 30.0, "m": 30.0}
    text = "\n".join(check_plant_fmu(spec))
    assert "'omega' (role 'omega') is of type Integer" in text
    assert "parameter 'mass' = 30.0 does not exist" in text and "'m'" not in text.split("parameter 'mass'")[0]


def test_scales_come_from_declared_units_unless_given():
    import fmpy

    md = fmpy.read_model_description(str(build.fmu_path("KinematicLag", 3)))
    assert resolve_port(md, Port("v", "speed"))[0].scale == pytest.approx(1 / 3.6, rel=1e-15)
    assert resolve_port(md, Port("theta", "heading"))[0].scale == pytest.approx(math.pi / 180, rel=1e-15)
    assert resolve_port(md, Port("x", "pos_x"))[0].scale == 1.0
    assert resolve_port(md, Port("v", "speed", 2.0))[0].scale == 2.0
    # a length where a speed is expected cannot be fixed by a factor
    port, problem = resolve_port(md, Port("v", "pos_x"))
    assert problem is not None and "not convertible to m/s" in problem


def test_mixed_fleet_reaches_goals_without_overlap():
    sc = load_scenario(MIXED)
    res = simulate(sc)
    assert res.error is None
    x, y = res.signal("x"), res.signal("y")
    for i, r in enumerate(sc.robots):
        assert math.hypot(x[-1, i] - r.goal[0], y[-1, i] - r.goal[1]) < 0.2, r.name
    for i in range(4):
        for j in range(i + 1, 4):
            assert np.hypot(x[:, i] - x[:, j], y[:, i] - y[:, j]).min() > 0.6
    assert np.array_equal(res.signal("omega_new"), res.signal("omega_ref"))
    # robot2 is a KinematicLag: its pose arrives in m and rad after the scale, its
    # start heading was given as -45 deg
    assert res.signal("theta")[0, 1] == pytest.approx(-math.pi / 4, abs=1e-12)
    # omega was estimated from theta; it tracks the commanded yaw rate through T_w = 0.1 s
    w_est, w_ref = res.signal("omega")[:, 1], res.signal("omega_new")[:, 1]
    assert np.abs(w_est).max() > 0.1
    assert np.corrcoef(w_est[300:], w_ref[300:])[0, 1] > 0.8


def test_every_problem_of_a_fleet_at_once(tmp_path):
    text = MIXED.read_text()
    text = text.replace('v = "speed"', 'v = "velocity"', 1).replace('x = "pos_x"\ny = "pos_y"', 'x = "pos_x"\ny = "py"', 1)
    text = text.replace("x0 = 3.5", "x_start = 3.5", 1)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    msg = str(info.value)
    assert "'velocity'" in msg and "'py'" in msg and "'x_start'" in msg
    assert "robot2" in msg and "robot1" in msg and "KinematicLag.fmu" in msg


def test_fmu_cli(capsys):
    assert main(["fmu", "info", str(build.fmu_path("KinematicLag", 3)), "--scenario", str(MIXED),
                 "--robot", "robot2"]) == 0
    out = capsys.readouterr().out
    assert "speed_cmd" in out and "scale 0.2777777777777778 (from the FMU's unit 'km/h')" in out and "check: OK" in out
    assert main(["fmu", "validate", str(build.fmu_path("Unicycle", 3))]) == 0
    assert main(["fmu", "validate", str(build.fmu_path("KinematicLag", 2))]) == 1  # default names do not fit
    assert main(["fmu", "validate", str(build.fmu_path("KinematicLag", 2)), "--scenario", str(MIXED),
                 "--robot", "robot4"]) == 0
