"""The plant FMUs (fmus/2.0/Unicycle.fmu, fmus/3.0/Unicycle.fmu) against
docs/plant.md: the model description, and the dynamics against an
independent scipy solve_ivp solution.

Tolerances (absolute, SI units: m, rad, m/s, rad/s, N.m):
- steps that never saturate a wheel: 1e-6 on every output;
- runs with saturated wheels: 1e-5 on x, y, theta, v, omega and 1e-4 on the
  torques. RK4 loses its order on the sub-step where a wheel enters or leaves
  saturation (a kink in the torque) or an integrator is switched by the
  anti-windup (a jump in its derivative); measured: 1.6e-6 on the states,
  1.6e-5 on the torques, which amplify the state error by the PID gains.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from models.build import check_model, config_value_references, ensure_built, fmu_path

from _plant_helpers import (DEFAULTS, OUTPUTS, Physics, Plant, Run, cleanup_unzipped, description,
                            reference, run_fmu)

UNSATURATED_TOL = 1e-6
SATURATED_STATE_TOL = 1e-5
SATURATED_TORQUE_TOL = 1e-4

VERSIONS = pytest.mark.parametrize("fmi_version", [2, 3])

PLANT_MD_VARIABLES = {
    # name: (causality, unit)
    "v_ref": ("input", "m/s"), "omega_ref": ("input", "rad/s"),
    "x": ("output", "m"), "y": ("output", "m"), "theta": ("output", "rad"),
    "v": ("output", "m/s"), "omega": ("output", "rad/s"),
    "tau_left": ("output", "N.m"), "tau_right": ("output", "N.m"),
    "m": ("parameter", "kg"), "I_c": ("parameter", "kg.m2"), "d": ("parameter", "m"),
    "L": ("parameter", "m"), "r_w": ("parameter", "m"), "tau_max": ("parameter", "N.m"),
    "Kp_v": ("parameter", "N.s/m"), "Ki_v": ("parameter", "N/m"), "Kd_v": ("parameter", "N.s2/m"),
    "Kp_w": ("parameter", "N.m.s/rad"), "Ki_w": ("parameter", "N.m/rad"),
    "Kd_w": ("parameter", "N.m.s2/rad"),
    "x0": ("parameter", "m"), "y0": ("parameter", "m"), "theta0": ("parameter", "rad"),
    "T_f": ("parameter", "s"), "h_int": ("parameter", "s"),
}


@pytest.fixture(scope="module", autouse=True)
def built_fmus():
    ensure_built()
    yield
    cleanup_unzipped()


def assert_close(actual: np.ndarray, expected: np.ndarray, state_tol: float, torque_tol: float):
    error = np.abs(actual - expected)
    worst = dict(zip(OUTPUTS, error.max(axis=0)))
    assert error[:, :5].max() <= state_tol, f"state errors {worst} exceed {state_tol}"
    assert error[:, 5:].max() <= torque_tol, f"torque errors {worst} exceed {torque_tol}"


# ---- model description -----------------------------------------------------------

@VERSIONS
def test_validate_fmu_reports_nothing(fmi_version):
    assert validate_fmu(str(fmu_path("Unicycle", fmi_version))) == []


def test_descriptions_match_config_h():
    assert check_model("Unicycle") == []
    enum = config_value_references("Unicycle")
    for version in (2, 3):
        listed = {v.name: v.valueReference for v in description(version).modelVariables}
        assert listed == enum


@VERSIONS
def test_variables_units_and_causalities_are_plant_md(fmi_version):
    md = description(fmi_version)
    variables = {v.name: v for v in md.modelVariables if v.causality != "independent"}
    assert set(variables) == set(PLANT_MD_VARIABLES)
    defined_units = {u.name for u in md.unitDefinitions}
    for name, (causality, unit) in PLANT_MD_VARIABLES.items():
        v = variables[name]
        assert v.causality == causality, name
        assert v.unit == unit and unit in defined_units, name
        assert v.description, f"{name} has no description"
        if causality == "parameter":
            assert v.variability == "fixed" and v.initial == "exact", name
            assert float(v.start) == DEFAULTS[name], name
        elif causality == "input":
            assert v.variability == "continuous" and float(v.start) == 0.0
        else:
            assert v.initial == "calculated", name
    outputs = {u.variable.name for u in md.outputs}
    initial = {u.variable.name for u in md.initialUnknowns}
    assert outputs == initial == {n for n, (c, _) in PLANT_MD_VARIABLES.items() if c == "output"}
    # only the torques feed the inputs straight through
    feedthrough = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert feedthrough["tau_left"] == feedthrough["tau_right"] == {"v_ref", "omega_ref"}
    assert all(not feedthrough[n] for n in ("x", "y", "theta", "v", "omega"))
    cs = md.coSimulation
    assert cs.modelIdentifier == "Unicycle"
    assert cs.canHandleVariableCommunicationStepSize and cs.canSerializeFMUstate
    assert cs.canGetAndSetFMUstate and not cs.canBeInstantiatedOnlyOncePerProcess


@VERSIONS
def test_sources_in_the_fmu_are_listed(fmi_version):
    fmu = fmu_path("Unicycle", fmi_version)
    names = zipfile.ZipFile(fmu).namelist()
    build = description(fmi_version).buildConfigurations[0].sourceFileSets[0]
    assert build.sourceFiles, "no source files listed"
    for source in build.sourceFiles:
        assert f"sources/{source}" in names
    binary = ("binaries/linux64/Unicycle.so" if fmi_version == 2
              else "binaries/x86_64-linux/Unicycle.so")
    assert binary in names
    if fmi_version == 3:
        root = ET.fromstring(zipfile.ZipFile(fmu).read("sources/buildDescription.xml"))
        assert root.find("BuildConfiguration").get("modelIdentifier") == "Unicycle"


@VERSIONS
def test_fmu_start_values_equal_the_description(fmi_version):
    plant = Plant(fmi_version)
    try:
        md = description(fmi_version)
        for v in md.modelVariables:
            if v.start is not None:
                assert plant.get(v.name)[0] == float(v.start), v.name
    finally:
        plant.free()


@VERSIONS
def test_outputs_are_valid_right_after_initialisation(fmi_version):
    plant = Plant(fmi_version)
    try:
        plant.initialize({"x0": 1.5, "y0": -2.0, "theta0": 0.75})
        assert plant.get("time")[0] == 0.0
        assert list(plant.get()) == [1.5, -2.0, 0.75, 0.0, 0.0, 0.0, 0.0]
        # torques follow the inputs at once (direct feedthrough): tau = r_w (F/2 -+ T/L)
        assert plant.set(v_ref=0.05, omega_ref=0.01) == 0
        tau_left, tau_right = plant.get("tau_left", "tau_right")
        assert tau_right == pytest.approx(0.1 * (60 * 0.05 / 2 + 10 * 0.01 / 0.2), abs=1e-15)
        assert tau_left == pytest.approx(0.1 * (60 * 0.05 / 2 - 10 * 0.01 / 0.2), abs=1e-15)
    finally:
        plant.free()


# ---- dynamics against solve_ivp -------------------------------------------------------

GENTLE = Run.piecewise(0.01, [(1.0, 0.1, 0.02), (1.0, 0.05, -0.03), (1.0, 0.0, 0.0)])
HARD = Run.piecewise(0.01, [(3.0, 1.0, 0.5), (3.0, 0.5, -1.0), (2.0, -0.3, 0.0), (2.0, 0.0, 0.0)])


@VERSIONS
def test_unsaturated_steps_match_solve_ivp_within_1e_6(fmi_version):
    expected, largest_command = reference(GENTLE)
    assert largest_command < DEFAULTS["tau_max"], "the premise: no wheel saturates"
    actual = run_fmu(fmi_version, GENTLE)
    assert_close(actual, expected, UNSATURATED_TOL, UNSATURATED_TOL)


@VERSIONS
def test_variable_step_sizes_match_solve_ivp(fmi_version):
    # sub-steps of 1, 2.5/3, 0.7 and 1 ms: every step size takes its own RK4 grid
    rng = np.random.default_rng(3)
    h = rng.choice([0.001, 0.0025, 0.0007, 0.01, 0.02], size=300)
    v_ref = np.repeat([0.1, 0.06, 0.0], 100)
    omega_ref = np.repeat([0.02, -0.03, 0.01], 100)
    run = Run(h, v_ref, omega_ref)
    expected, largest_command = reference(run)
    assert largest_command < DEFAULTS["tau_max"]
    actual = run_fmu(fmi_version, run)
    assert_close(actual, expected, UNSATURATED_TOL, UNSATURATED_TOL)


@VERSIONS
def test_saturated_steps_match_solve_ivp_within_stated_tolerance(fmi_version):
    expected, largest_command = reference(HARD)
    assert largest_command > 5 * DEFAULTS["tau_max"], "the premise: the wheels saturate hard"
    actual = run_fmu(fmi_version, HARD)
    assert_close(actual, expected, SATURATED_STATE_TOL, SATURATED_TORQUE_TOL)


def test_torque_limit_is_applied():
    actual = run_fmu(2, HARD)
    torques = actual[:, 5:]
    assert np.abs(torques).max() == DEFAULTS["tau_max"], "the clamp is reached, and never exceeded"
    # without the clamp the same inputs give a different robot
    unlimited, _ = reference(HARD, physics=Physics(torque_limit=False))
    assert np.abs(actual - unlimited)[:, :5].max() > 100 * SATURATED_STATE_TOL


def test_anti_windup_is_applied():
    expected, _ = reference(HARD)
    wound_up, _ = reference(HARD, physics=Physics(anti_windup=False))
    actual = run_fmu(2, HARD)
    assert_close(actual, expected, SATURATED_STATE_TOL, SATURATED_TORQUE_TOL)
    assert np.abs(actual - wound_up)[:, :5].max() > 100 * SATURATED_STATE_TOL


@pytest.fixture(scope="module")
def offset_run():
    """``(run, actual)``: a run that turns at speed, the FMU's outputs for it, checked against the
    full physics' reference (solve_ivp) once for the tests of both terms."""
    # ramps (0.2 s stairs) up to 0.3 m/s and 0.3 rad/s, then the turn reverses: the
    # wheels never saturate, so the 1e-6 tolerance applies at the paper's parameters
    a, n = 0.3, 20
    up = [(0.2, a * k / n, a * k / n) for k in range(1, n + 1)]
    reverse = [(0.2, a, a - 2 * a * k / n) for k in range(1, n + 1)]
    run = Run.piecewise(0.01, up + [(1.0, a, a)] + reverse + [(1.0, a, -a)])
    expected, largest_command = reference(run)
    assert largest_command < DEFAULTS["tau_max"]
    actual = run_fmu(2, run)
    assert_close(actual, expected, UNSATURATED_TOL, UNSATURATED_TOL)
    return run, actual


@pytest.mark.parametrize("term", ["centripetal", "coriolis"])
def test_offset_centre_of_mass_terms(offset_run, term):
    """m.d.omega^2 (centripetal) and m.d.v.omega (coriolis): both change the run."""
    run, actual = offset_run
    without, _ = reference(run, physics=Physics(**{term: False}))
    assert np.abs(actual - without)[:, :5].max() > 100 * UNSATURATED_TOL


def test_one_long_step_takes_the_whole_number_of_sub_steps():
    """With h_int = 0.01 s, 0.07/0.01 = 7.000000000000001: a naive ceil would take 8
    sub-steps. One 0.07 s doStep must equal seven doSteps of 0.07/7 bit for bit."""
    assert math.ceil(0.07 / 0.01) == 8  # the floating-point trap this guards against
    params = {"h_int": 0.01}
    one = run_fmu(2, Run(np.array([0.07]), np.array([0.1]), np.array([0.02])), params)
    seven = run_fmu(2, Run(np.full(7, 0.07 / 7), np.full(7, 0.1), np.full(7, 0.02)), params)
    assert np.array_equal(one[-1], seven[-1])


def test_fmi2_and_fmi3_give_identical_outputs():
    rng = np.random.default_rng(7)
    n = 400
    run = Run(rng.choice([0.001, 0.004, 0.01, 0.0033], size=n),
              np.repeat(rng.uniform(-1, 1, size=8), n // 8),
              np.repeat(rng.uniform(-1.5, 1.5, size=8), n // 8))
    params = {"m": 25.0, "d": 0.08, "theta0": 0.3}
    assert np.array_equal(run_fmu(2, run, params), run_fmu(3, run, params))


@VERSIONS
def test_communication_grid_is_exact(fmi_version):
    """t_k = k*h from the master is accepted for a long run, and the FMU's time follows."""
    plant = Plant(fmi_version)
    try:
        plant.initialize()
        h = 0.001
        for k in range(20000):
            assert plant.do_step(k * h, h) == 0, plant.log
        assert plant.get("time")[0] == 19999 * h + h
    finally:
        plant.free()
