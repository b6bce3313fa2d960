"""Port mapping and foreign FMUs: every silent mistake is a refusal (or a warning) that names
the robot, the FMU file, the role and the variable with its unit, and says what to do.

The foreign FMUs are copies of our FMUs with an edited modelDescription.xml or sources, and
pythonfmu plants (tests/_foreign_fmus.py)."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest

from _foreign_fmus import (LAG_PORTS, as_array, co_simulation_flag, prefixed_sources_fmu, pythonfmu_plant,
                           replace_co_simulation, rewrite_fmu, scenario)
from models import build
from orchestrator import isolation
from orchestrator.errors import FMUError
from orchestrator.fmu import (INPUT_ROLES, OUTPUT_ROLES, FMUCache, PlantSpec, Port, candidates, check_plant_fmu,
                              describe_fmu, mapping_warnings)
from orchestrator.isolation import IsolatedPlants
from orchestrator.run import build_units, simulate
from orchestrator import load_scenario

PROJECT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module", autouse=True)
def fmus():
    build.ensure_built(quiet=True)


def lag() -> Path:
    return build.fmu_path("KinematicLag", 3)


def lag_spec(fmu: Path | None = None, **ports) -> PlantSpec:
    mapping = {**LAG_PORTS, **ports}
    return PlantSpec("r1", fmu or lag(), {r: v if isinstance(v, Port) else Port(r, v) for r, v in mapping.items()})


def lvca(*args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], cwd=PROJECT,
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def py_plant(tmp_path_factory) -> Path:
    return pythonfmu_plant(tmp_path_factory.mktemp("py"), "PyPlant")


# ---- two roles on one variable ---------------------------------------------------------------

@pytest.mark.parametrize("roles, variable, unit", [(("v_ref", "omega_ref"), "speed_cmd", "km/h"),
                                                    (("x", "y"), "pos_x", "m")])
def test_two_roles_on_one_variable_are_refused(roles, variable, unit):
    problems = check_plant_fmu(lag_spec(**{r: variable for r in roles}))
    (dup,) = [p for p in problems if "both map to" in p]
    assert dup.startswith(f"robot 'r1', FMU '{lag()}': roles '{roles[0]}' and '{roles[1]}' both map to")
    assert f"{variable!r} (unit {unit!r})" in dup and f"set ports.{roles[0]} and ports.{roles[1]} to different" in dup
    # y = "pos_x" has the right dimension: the duplicate is its only problem
    if roles == ("x", "y"):
        assert problems == [dup]
        assert "could be mapped to y (a length in m) are ['pos_x', 'pos_y']" in dup


def test_a_role_of_the_wrong_causality_is_no_duplicate():
    # x -> speed_cmd (an input) is one problem (causality), not also a duplicate of v_ref
    (p,) = check_plant_fmu(lag_spec(x="speed_cmd"))
    assert "has causality 'input', expected 'output'" in p and "did you mean" not in p


# ---- units of the wrong dimension ----------------------------------------------------------------

@pytest.mark.parametrize("role, variable, unit, got, want, hint", [
    ("theta", "pos_x", "m", "a length (m)", "an angle in rad (or dimensionless)", "['heading']"),
    ("v", "heading", "deg", "an angle (rad)", "a speed in m/s", "['speed']"),
    ("omega_ref", "speed_cmd", "km/h", "a speed (m.s-1)", "an angular rate in rad/s (or 1/s)", "['yaw_rate_cmd']"),
])
def test_a_unit_of_the_wrong_dimension_is_refused(role, variable, unit, got, want, hint):
    problems = check_plant_fmu(lag_spec(**{role: variable}))
    (p,) = [p for p in problems if f"(role {role!r})" in p]
    assert p.startswith(f"robot 'r1', FMU '{lag()}': variable {variable!r} (role {role!r}) has unit {unit!r}, "
                        f"which is {got}, but {role} must be {want}")
    assert f"could be mapped to {role}" in p and p.split("could be mapped to")[1].split(" are ")[1].startswith(hint)
    assert f"give ports.{role} = {{ variable = {variable!r}, scale = <factor to" in p


def test_an_explicit_scale_overrides_a_wrong_dimension_with_a_warning():
    spec = lag_spec(v=Port("v", "accel", 1.0))
    assert check_plant_fmu(spec) == []
    (w,) = mapping_warnings(spec)
    assert "ports.v gives scale = 1.0 for 'accel', whose unit 'm/s2' is an acceleration (m.s-2)" in w
    assert "check that 'accel' is the variable you mean" in w
    assert check_plant_fmu(lag_spec(v="accel")) != []  # without the scale: refused


def test_a_known_unit_name_without_definition_is_checked_too(tmp_path):
    # 'm' and 'm/s' without UnitDefinitions: understood, and so is their dimension
    fmu = rewrite_fmu(lag(), tmp_path / "nodefs.fmu",
                      lambda xml: re.sub(r"<UnitDefinitions>.*?</UnitDefinitions>", "", xml, flags=re.S))
    md = fmpy.read_model_description(str(fmu), validate=False)
    assert check_plant_fmu(lag_spec(fmu, v_ref="speed_cmd", x="pos_x")) != []  # km/h, deg: factor unknown
    (p,) = [p for p in check_plant_fmu(lag_spec(fmu, theta="pos_x")) if "(role 'theta')" in p]
    assert "has unit 'm', which is a length (m), but theta must be an angle" in p
    assert "pos_x" in candidates(md, "x") and "pos_x" not in candidates(md, "theta")


# ---- no unit: SI assumed, a warning ----------------------------------------------------------------

def test_no_unit_is_a_warning_that_si_is_assumed(py_plant):
    spec = PlantSpec("r1", py_plant, {r: Port(r, r) for r in INPUT_ROLES + OUTPUT_ROLES})
    assert check_plant_fmu(spec) == []
    (w,) = mapping_warnings(spec)
    assert w.startswith(f"robot 'r1', FMU '{py_plant}': 7 mapped variable(s) declare no unit, so SI is assumed")
    for role, si in (("v_ref", "m/s"), ("omega_ref", "rad/s"), ("x", "m"), ("theta", "rad"), ("omega", "rad/s")):
        assert f"{role} = {role!r} in {si}" in w
    # an explicit scale says the unit is known
    spec.ports = {r: Port(r, r, 1.0) for r in spec.ports}
    assert mapping_warnings(spec) == []
    text = describe_fmu(py_plant)
    assert "scale 1.0 (no unit declared: SI (m) assumed)" in text and "warning: robot '(default mapping)'" in text


def test_run_prints_the_si_warning_once(py_plant, tmp_path):
    sc = scenario(tmp_path / "py.toml", py_plant, robots=3)
    result = lvca("run", sc, "--out", tmp_path / "run", "--quiet")
    assert result.returncode == 0, result.stderr
    assert result.stderr.count("declare no unit, so SI is assumed") == 1
    assert f"lvca: warning: robots 'r1', 'r2' and 'r3', FMU '{py_plant}': 7 mapped variable(s)" in result.stderr
    info = lvca("fmu", "info", py_plant)
    assert info.returncode == 0 and "declare no unit, so SI is assumed" in info.stdout


# ---- FMI 3 arrays -------------------------------------------------------------------------------

def test_an_array_variable_is_refused(tmp_path):
    fmu = rewrite_fmu(lag(), tmp_path / "array.fmu", as_array("pos_x"))
    (p,) = check_plant_fmu(lag_spec(fmu))
    assert p.startswith(f"robot 'r1', FMU '{fmu}': variable 'pos_x' (role 'x') is an array of shape (2,)")
    assert "only scalar Float64 variables can be mapped" in p
    assert "could be mapped to x (a length in m) are ['pos_y']" in p
    assert "Float64[2]" in describe_fmu(fmu)


def test_validate_refuses_the_array_through_the_cli(tmp_path):
    fmu = rewrite_fmu(lag(), tmp_path / "array.fmu", as_array("pos_x"))
    sc = scenario(tmp_path / "lag.toml", fmu, ports=LAG_PORTS, start_x="start_x")
    result = lvca("fmu", "validate", fmu, "--scenario", sc)
    assert result.returncode == 1
    assert "variable 'pos_x' (role 'x') is an array of shape (2,)" in result.stdout
    assert "not loaded; fix the problems above first" in result.stdout
    run = lvca("run", sc, "--out", tmp_path / "run")
    assert run.returncode == 2 and "is an array of shape (2,)" in run.stderr and "r1" in run.stderr


# ---- interfaces ---------------------------------------------------------------------------------

@pytest.mark.parametrize("element, says", [
    ('<ScheduledExecution modelIdentifier="KinematicLag"/>', "supports only Scheduled Execution"),
    ('<ModelExchange modelIdentifier="KinematicLag"/>\n<ScheduledExecution modelIdentifier="KinematicLag"/>',
     "supports only Model Exchange and Scheduled Execution"),
])
def test_scheduled_execution_is_named_as_such(tmp_path, element, says):
    fmu = rewrite_fmu(lag(), tmp_path / "se.fmu", lambda xml: replace_co_simulation(xml, element))
    (p,) = check_plant_fmu(lag_spec(fmu))
    assert p == (f"robot 'r1', FMU '{fmu}': the FMU {says}; lvca needs Co-Simulation (the master steps every "
                 "plant with a fixed communication step): export it as a Co-Simulation FMU")
    assert f"interfaces: {says.split('only ')[1].replace(' and ', ', ')}" in describe_fmu(fmu)


def test_run_refuses_a_scheduled_execution_fmu(tmp_path):
    fmu = rewrite_fmu(lag(), tmp_path / "se.fmu", lambda xml: replace_co_simulation(
        xml, '<ScheduledExecution modelIdentifier="KinematicLag"/>'))
    result = lvca("run", scenario(tmp_path / "se.toml", fmu, ports=LAG_PORTS, start_x="start_x"),
                  "--out", tmp_path / "run")
    assert result.returncode == 2
    assert "supports only Scheduled Execution; lvca needs Co-Simulation" in result.stderr


# ---- hints: only variables that could be mapped -------------------------------------------------------

def test_hints_list_only_mappable_variables(tmp_path):
    fmu = rewrite_fmu(lag(), tmp_path / "odd.fmu", as_array("pos_y"))
    md = fmpy.read_model_description(str(fmu))
    assert candidates(md, "x") == ["pos_x"]  # pos_y is an array; accel is m/s2
    assert candidates(md, "theta") == ["heading"] and candidates(md, "v") == ["speed"]
    assert candidates(md, "v_ref") == ["speed_cmd"] and candidates(md, "omega_ref") == ["yaw_rate_cmd"]
    assert candidates(md, "omega") == []  # KinematicLag has no yaw-rate output
    (p,) = check_plant_fmu(lag_spec(omega="yaw"))
    assert p.endswith("has no scalar Real/Float64 output that is an angular rate in rad/s (or 1/s): "
                      "omega = false to estimate it from theta")
    (p,) = check_plant_fmu(lag_spec(v="speeed"))
    assert "did you mean 'speed'? the outputs that could be mapped to v (a speed in m/s) are ['speed']: set ports.v to one of them" in p


@pytest.mark.parametrize("fmi_version, name", [(3, "KinematicLag"), (2, "Unicycle"), (3, "Unicycle")])
def test_candidates_are_exactly_the_variables_the_check_accepts(fmi_version, name):
    """Brute force: map each role to each variable in turn; the check accepts exactly the candidates
    (less the variables the other roles already use)."""
    fmu = build.fmu_path(name, fmi_version)
    md = fmpy.read_model_description(str(fmu))
    good = LAG_PORTS if name == "KinematicLag" else {r: r for r in INPUT_ROLES + OUTPUT_ROLES}
    for role in INPUT_ROLES + OUTPUT_ROLES:
        accepted = set()
        for var in md.modelVariables:
            spec = PlantSpec("r1", fmu, {r: Port(r, v) for r, v in {**good, role: var.name}.items()})
            if not check_plant_fmu(spec, md):
                accepted.add(var.name)
        others = {v for r, v in good.items() if r != role}
        assert accepted == set(candidates(md, role)) - others, role


# ---- canBeInstantiatedOnlyOncePerProcess ---------------------------------------------------------------

@pytest.fixture(scope="module")
def once_plants(tmp_path_factory):
    """A pythonfmu plant that refuses a second instance in one process, declared (once) or not (plain)."""
    folder = tmp_path_factory.mktemp("once")
    once = pythonfmu_plant(folder, "OnceOnly", once=True, refuse_second=True)
    # its own Python module: pythonfmu imports a slave's module once per process, and a
    # forked worker inherits it, so the parent must never instantiate OnceOnly itself
    plain = pythonfmu_plant(folder, "Undeclared", refuse_second=True)
    return once, plain


def test_the_once_only_plant_really_refuses_a_second_instance(once_plants, tmp_path):
    _, plain = once_plants
    res = simulate(load_scenario(scenario(tmp_path / "s.toml", plain, robots=2)))
    assert res.error is not None and "robot 'r2'" in str(res.error) and "could not be initialised" in str(res.error)


@pytest.mark.parametrize("isolate", [False, True])
def test_once_only_robots_get_a_worker_each(once_plants, py_plant, tmp_path, isolate):
    once, _ = once_plants
    sc = load_scenario(scenario(tmp_path / "s.toml", once, robots=3),
                       isolation="process" if isolate else None)
    cache, notes = FMUCache(), []
    try:
        units, _ = build_units(sc, cache, note=notes.append)
    finally:
        cache.close()
    workers = [u for u in units if isinstance(u, IsolatedPlants)]
    assert sorted(u.rows for u in workers) == [[0], [1], [2]]  # 3 robots > 2 cores: still one each
    assert notes[-1] == (f"FMU '{once}' may be instantiated only once per process "
                         "(canBeInstantiatedOnlyOncePerProcess), so robots 'r1', 'r2' and 'r3' run in "
                         "worker processes of their own, one each")
    res = simulate(sc)
    assert res.error is None and res.completed
    # the same model declared without the flag, all three robots in this process: the same numbers
    ref = simulate(load_scenario(scenario(tmp_path / "ref.toml", py_plant, robots=3)))
    assert ref.error is None and np.array_equal(res.signals, ref.signals)


def test_a_flagged_c_fmu_fleet_gives_the_same_numbers(tmp_path):
    """Our Unicycle declared once-only: each robot in a worker of its own, the same numbers
    as the fleet stepped in this process."""
    flagged = rewrite_fmu(build.fmu_path("Unicycle", 2), tmp_path / "Unicycle.fmu",
                          co_simulation_flag("canBeInstantiatedOnlyOncePerProcess", "true"))
    res = simulate(load_scenario(scenario(tmp_path / "f.toml", flagged, robots=3)))
    ref = simulate(load_scenario(scenario(tmp_path / "r.toml", build.fmu_path("Unicycle", 2), robots=3)))
    assert res.error is None and ref.error is None
    assert np.array_equal(res.signals, ref.signals) and np.abs(res.signal("x")[-1] - [0, 2, 4]).max() > 0.01


def test_once_only_robots_without_fork_are_refused(once_plants, tmp_path, monkeypatch):
    once, _ = once_plants
    monkeypatch.setattr(isolation, "can_fork", lambda: False)
    sc = load_scenario(scenario(tmp_path / "s.toml", once, robots=2))
    with pytest.raises(FMUError) as info:
        build_units(sc, FMUCache())
    msg = str(info.value)
    assert f"robots 'r1' and 'r2' use FMU '{once.resolve()}', which may be instantiated only once per process" in msg
    assert "cannot fork a worker process for each" in msg and "give each robot a copy" in msg
    # one such robot per FMU file can stay in this process
    assert isolation.plan(["a", "b"], [once, once.with_name("other.fmu")], [True, True], False) == ([0, 1], [])


def test_run_says_so_on_stderr(once_plants, tmp_path):
    once, _ = once_plants
    result = lvca("run", scenario(tmp_path / "s.toml", once, robots=2), "--out", tmp_path / "run", "--quiet")
    assert result.returncode == 0, result.stderr
    assert "so robots 'r1' and 'r2' run in worker processes of their own, one each" in result.stderr
    assert "only one instance per process: yes" in lvca("fmu", "info", once).stdout


# ---- source-only FMI 3 FMUs with prefixed function names ---------------------------------------------------

def test_prefixed_fmi3_sources_build_and_run(tmp_path):
    fmu = prefixed_sources_fmu(lag(), tmp_path / "prefixed.fmu")
    assert fmpy.supported_platforms(str(fmu)) == ["c-code"]
    sc_path = scenario(tmp_path / "s.toml", fmu, robots=1, ports=LAG_PORTS, start_x="start_x", t_end=2.0)
    res = simulate(load_scenario(sc_path))
    assert res.error is None and res.completed
    binary = simulate(load_scenario(scenario(tmp_path / "b.toml", lag(), robots=1, ports=LAG_PORTS,
                                             start_x="start_x", t_end=2.0)))
    assert np.allclose(res.signal("x"), binary.signal("x"), rtol=0, atol=1e-9)
    assert res.signal("x")[-1, 0] > 0.05  # it moved


def test_validate_and_run_load_the_prefixed_sources(tmp_path):
    fmu = prefixed_sources_fmu(lag(), tmp_path / "prefixed.fmu")
    sc = scenario(tmp_path / "s.toml", fmu, ports=LAG_PORTS, start_x="start_x")
    result = lvca("fmu", "validate", fmu, "--scenario", sc)
    assert result.returncode == 0, result.stdout
    assert result.stdout.strip().endswith(f"{fmu}: OK")
    run = lvca("run", sc, "--out", tmp_path / "run", "--quiet")
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith(f"wrote {tmp_path / 'run'}/signals.csv")  # no CMake chatter before it
    assert "-- " not in run.stderr


# ---- pythonfmu: no InitialUnknowns -----------------------------------------------------------------

def test_pythonfmu_plant_runs_and_validates_with_a_warning(py_plant, tmp_path):
    run = lvca("run", scenario(tmp_path / "py.toml", py_plant), "--out", tmp_path / "run", "--quiet")
    assert run.returncode == 0, run.stderr
    result = lvca("fmu", "validate", py_plant)
    assert result.returncode == 0, result.stdout
    lines = result.stdout.splitlines()
    assert lines[0].startswith("warning: fmpy validation: ModelStructure/InitialUnknowns does not contain")
    assert "lvca reads no ModelStructure, so a run is not affected" in lines[0]
    assert lines[-1] == f"{py_plant}: OK, 2 warning(s)"


def test_a_pythonfmu_plant_that_fails_to_initialise_still_fails_validate(tmp_path):
    bad = pythonfmu_plant(tmp_path, "NanPlant", start_offset="math.nan")
    result = lvca("fmu", "validate", bad)
    assert result.returncode == 1
    assert "returned non-finite outputs: x (x) = [nan]" in result.stdout
    assert "warning: fmpy validation: ModelStructure/InitialUnknowns" in result.stdout
