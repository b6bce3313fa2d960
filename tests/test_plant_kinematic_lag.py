"""The second plant, fmus/2.0/KinematicLag.fmu and fmus/3.0/KinematicLag.fmu: a
kinematic unicycle with first-order lags whose interface imitates a foreign
FMU (other names, speeds in km/h, angles in degrees, no yaw-rate output).

The independent solution below is written from the equations, not from
models/KinematicLag/model.c. Inside, SI (m, s, rad):

    v_c = sat(speed_cmd / 3.6, +-v_limit)        (m/s)
    omega_c = yaw_rate_cmd * pi / 180            (rad/s)
    dx/dt = v cos(theta), dy/dt = v sin(theta), dtheta/dt = omega
    dv/dt = clamp((v_c - v) / T_v, +-a_max),  domega/dt = (omega_c - omega) / T_w

Outputs: pos_x, pos_y (m), heading = theta * 180 / pi (deg), speed = 3.6 v
(km/h), accel = dv/dt (m/s2).

Tolerances, absolute, on the outputs in the FMU's own units (m, deg, km/h,
m/s2), so 1e-6 on heading is 1.7e-8 rad:
- runs where the acceleration limit never acts: INACTIVE_TOL = 1e-6 on every
  output; measured 1.1e-10 (heading, deg), below 1e-12 on the others.
- runs where it acts: ACTIVE_TOL = 1e-6 as well, but with less room. RK4 loses
  its order on the sub-step where dv/dt enters or leaves the clamp (a kink in
  the right-hand side); measured 7.8e-8 km/h on speed, 7.3e-8 m/s2 on accel
  (which has the kink itself, so it passes the speed error on times 1/T_v),
  4.3e-9 m on pos_x and pos_y, 4.2e-10 deg on heading. Dropping the
  acceleration limit moves the run by 0.64 m, dropping the speed saturation
  by 0.70 m.
"""
from __future__ import annotations

import math
import shutil
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract
from fmpy.build import build_platform_binary
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from models import reference as model_reference
from models.build import check_model, config_value_references, ensure_built, fmu_path
from orchestrator.regress import departures

from _plant_helpers import Plant, cleanup_unzipped, description

MODEL = "KinematicLag"
OUTPUTS = ("pos_x", "pos_y", "heading", "speed", "accel")
INACTIVE_TOL = 1e-6
ACTIVE_TOL = 1e-6
FMI_ERROR = 3

KMH_PER_MPS = 3.6             # (km/h) / (m/s)
DEG_PER_RAD = 180.0 / math.pi

#: the brief's parameters; units m, m, deg, s, s, m/s2, m/s, s
DEFAULTS = dict(start_x=0.0, start_y=0.0, start_heading=0.0, T_v=0.3, T_w=0.1,
                a_max=0.5, v_limit=1.0, h_int=0.001)

VARIABLES = {
    # name: (causality, unit)
    "speed_cmd": ("input", "km/h"), "yaw_rate_cmd": ("input", "deg/s"),
    "pos_x": ("output", "m"), "pos_y": ("output", "m"), "heading": ("output", "deg"),
    "speed": ("output", "km/h"), "accel": ("output", "m/s2"),
    "start_x": ("parameter", "m"), "start_y": ("parameter", "m"),
    "start_heading": ("parameter", "deg"), "T_v": ("parameter", "s"), "T_w": ("parameter", "s"),
    "a_max": ("parameter", "m/s2"), "v_limit": ("parameter", "m/s"), "h_int": ("parameter", "s"),
}

#: SI value = factor * value, and the SI base-unit exponents (m, s, rad)
UNITS = {
    "m": (1.0, (1, 0, 0)), "s": (1.0, (0, 1, 0)), "m/s": (1.0, (1, -1, 0)),
    "m/s2": (1.0, (1, -2, 0)), "km/h": (1 / 3.6, (1, -1, 0)),
    "deg": (math.pi / 180, (0, 0, 1)), "deg/s": (math.pi / 180, (0, -1, 1)),
}

VERSIONS = pytest.mark.parametrize("fmi_version", [2, 3])


@pytest.fixture(scope="module", autouse=True)
def built_fmus():
    ensure_built()
    yield
    cleanup_unzipped()


def new_plant(fmi_version: int, name: str = "plant") -> Plant:
    return Plant(fmi_version, name=name, model=MODEL)


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def plant(request):
    p = new_plant(request.param)
    p.initialize()
    yield p
    p.free()


# ---- runs --------------------------------------------------------------------------

@dataclass(frozen=True)
class Run:
    """Communication steps: step sizes (s) and the inputs held over each."""

    h: np.ndarray             # s, one per step
    speed_cmd: np.ndarray     # km/h, one per step
    yaw_rate_cmd: np.ndarray  # deg/s, one per step

    @property
    def times(self) -> np.ndarray:
        """Communication points, accumulated exactly as the FMU does (t + h)."""
        t = [0.0]
        for h in self.h:
            t.append(t[-1] + float(h))
        return np.array(t)

    @staticmethod
    def piecewise(h: float, segments: list[tuple[float, float, float]]) -> "Run":
        """Constant steps ``h``; ``segments`` = [(duration s, speed_cmd km/h, yaw_rate_cmd deg/s)]."""
        n = [int(round(duration / h)) for duration, _, _ in segments]
        return Run(np.full(sum(n), h), np.repeat([s[1] for s in segments], n),
                   np.repeat([s[2] for s in segments], n))


def simulate(plant: Plant, run: Run) -> np.ndarray:
    """Outputs at every communication point, shape (N + 1, 5), columns OUTPUTS.

    The inputs of step k are set before the outputs at t_k are read, so accel
    (direct feedthrough of speed_cmd) belongs to the coming step.
    """
    times = run.times
    rows = []
    for k in range(len(run.h)):
        assert plant.set(speed_cmd=run.speed_cmd[k], yaw_rate_cmd=run.yaw_rate_cmd[k]) == 0, plant.log
        rows.append(plant.get(*OUTPUTS))
        assert plant.do_step(times[k], run.h[k]) == 0, plant.log
    rows.append(plant.get(*OUTPUTS))
    return np.array(rows)


def run_fmu(fmi_version: int, run: Run, parameters: dict[str, float] | None = None) -> np.ndarray:
    plant = new_plant(fmi_version)
    try:
        plant.initialize(parameters)
        return simulate(plant, run)
    finally:
        plant.free()


# ---- independent solution ---------------------------------------------------------------

@dataclass(frozen=True)
class Physics:
    """Which limits the reference keeps; switching one off gives the
    'would fail without it' counterfactual."""

    acceleration_limit: bool = True
    speed_limit: bool = True


def _targets(p: dict, u: tuple[float, float], physics: Physics) -> tuple[float, float]:
    """(v_c m/s, omega_c rad/s) from (speed_cmd km/h, yaw_rate_cmd deg/s)."""
    v_c = u[0] / KMH_PER_MPS
    if physics.speed_limit:
        v_c = float(np.clip(v_c, -p["v_limit"], p["v_limit"]))
    return v_c, u[1] / DEG_PER_RAD


def _raw_acceleration(p, u, v, physics) -> float:
    """(v_c - v)/T_v in m/s2, before the acceleration limit."""
    return (_targets(p, u, physics)[0] - v) / p["T_v"]


def _acceleration(p, u, v, physics) -> float:
    a = _raw_acceleration(p, u, v, physics)
    return float(np.clip(a, -p["a_max"], p["a_max"])) if physics.acceleration_limit else a


def rhs(p: dict, u, s, physics: Physics) -> np.ndarray:
    _, _, theta, v, w = s
    _, w_c = _targets(p, u, physics)
    return np.array([v * np.cos(theta), v * np.sin(theta), w,
                     _acceleration(p, u, v, physics), (w_c - w) / p["T_w"]])


def reference(run: Run, parameters: dict[str, float] | None = None,
              physics: Physics = Physics(), rtol: float = 1e-11, atol: float = 1e-12):
    """solve_ivp solution at the communication points, in the FMU's units.

    Returns (outputs (N + 1, 5), largest |(v_c - v)/T_v| over the run in m/s2,
    sampled between the communication points too). Each stretch of equal inputs
    is one solve_ivp call.
    """
    p = {**DEFAULTS, **(parameters or {})}
    times = run.times
    s = np.array([p["start_x"], p["start_y"], p["start_heading"] / DEG_PER_RAD, 0.0, 0.0])
    states, inputs = [s], []
    largest = 0.0
    k, n = 0, len(run.h)
    while k < n:
        j = k
        while j + 1 < n and run.speed_cmd[j + 1] == run.speed_cmd[k] \
                and run.yaw_rate_cmd[j + 1] == run.yaw_rate_cmd[k]:
            j += 1
        u = (float(run.speed_cmd[k]), float(run.yaw_rate_cmd[k]))
        t_eval = times[k:j + 2]
        sol = solve_ivp(lambda t, y: rhs(p, u, y, physics), (t_eval[0], t_eval[-1]), s,
                        method="DOP853", t_eval=t_eval, rtol=rtol, atol=atol, dense_output=True)
        assert sol.success, sol.message
        states += list(sol.y.T[1:])
        inputs += [u] * (j + 1 - k)
        v_dense = sol.sol(np.linspace(t_eval[0], t_eval[-1], 20 * len(t_eval)))[3]
        largest = max(largest, max(abs(_raw_acceleration(p, u, v, physics)) for v in v_dense))
        s = sol.y[:, -1]
        k = j + 1
    inputs.append(inputs[-1])  # the last row: outputs after the last step, read with its inputs
    outputs = [[st[0], st[1], st[2] * DEG_PER_RAD, st[3] * KMH_PER_MPS, _acceleration(p, u, st[3], physics)]
               for st, u in zip(states, inputs)]
    return np.array(outputs), largest


def assert_close(actual: np.ndarray, expected: np.ndarray, tol: float) -> None:
    error = np.abs(actual - expected)
    worst = dict(zip(OUTPUTS, error.max(axis=0)))
    assert error.max() <= tol, f"errors {worst} exceed {tol}"


# ---- model description ----------------------------------------------------------------

@VERSIONS
def test_validate_fmu_reports_nothing(fmi_version):
    assert validate_fmu(str(fmu_path(MODEL, fmi_version))) == []


def test_descriptions_match_config_h():
    assert check_model(MODEL) == []
    enum = config_value_references(MODEL)
    for version in (2, 3):
        assert {v.name: v.valueReference for v in description(version, MODEL).modelVariables} == enum


@VERSIONS
def test_variables_units_and_causalities(fmi_version):
    md = description(fmi_version, MODEL)
    variables = {v.name: v for v in md.modelVariables if v.causality != "independent"}
    assert set(variables) == set(VARIABLES)
    for name, (causality, unit) in VARIABLES.items():
        v = variables[name]
        assert (v.causality, v.unit) == (causality, unit), name
        assert v.description, f"{name} has no description"
        if causality == "parameter":
            assert v.variability == "fixed" and v.initial == "exact", name
            assert float(v.start) == DEFAULTS[name], name
        elif causality == "input":
            assert v.variability == "continuous" and float(v.start) == 0.0, name
        else:
            assert v.initial == "calculated", name
    # no yaw rate among the outputs: the orchestrator has to estimate omega
    assert not any(v.unit in ("deg/s", "rad/s") for v in variables.values() if v.causality == "output")
    assert {"x", "y", "theta", "v", "omega", "v_ref", "omega_ref"}.isdisjoint(variables)

    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert set(units) == set(UNITS)
    for name, (factor, (m, s, rad)) in UNITS.items():
        base = units[name]
        assert base.factor == pytest.approx(factor, rel=1e-15) and base.offset == 0.0, name
        assert (base.m, base.s, base.rad, base.kg) == (m, s, rad, 0), name

    outputs = {u.variable.name for u in md.outputs}
    assert outputs == {u.variable.name for u in md.initialUnknowns} == set(OUTPUTS)
    feedthrough = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert feedthrough == {"pos_x": set(), "pos_y": set(), "heading": set(), "speed": set(),
                           "accel": {"speed_cmd"}}
    initial = {u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns}
    assert initial["pos_x"] == {"start_x"} and initial["heading"] == {"start_heading"}
    assert initial["accel"] == {"speed_cmd", "T_v", "a_max", "v_limit"}

    cs = md.coSimulation
    assert cs.modelIdentifier == MODEL
    assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate
    assert cs.canSerializeFMUstate and not cs.canBeInstantiatedOnlyOncePerProcess
    names = zipfile.ZipFile(fmu_path(MODEL, fmi_version)).namelist()
    for source in md.buildConfigurations[0].sourceFileSets[0].sourceFiles:
        assert f"sources/{source}" in names
    assert ("binaries/linux64/KinematicLag.so" if fmi_version == 2
            else "binaries/x86_64-linux/KinematicLag.so") in names


@VERSIONS
def test_fmpy_rebuilds_the_binary_from_the_fmu_sources(tmp_path, fmi_version):
    """What `fmpy compile` does (CMake over the listed sources); the rebuilt
    binary must simulate like the shipped one."""
    assert shutil.which("cmake"), "fmpy compile needs cmake (Debian: apt-get install cmake)"
    unzipdir = Path(extract(str(fmu_path(MODEL, fmi_version)), unzipdir=tmp_path / "fmu"))
    binary = next((unzipdir / "binaries").rglob("KinematicLag.so"))
    binary.unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(unzipdir, build_dir=tmp_path / "cmake")
    assert binary.is_file()
    run = Run.piecewise(0.01, [(1.0, 5.4, 30.0), (1.0, -1.8, -60.0)])
    plant = Plant(fmi_version, unzipdir=str(unzipdir), model=MODEL)
    try:
        plant.initialize()
        rebuilt = simulate(plant, run)
    finally:
        plant.free()
    # other flags (-O3, FMA contraction on some CPUs) may move the last bits only
    np.testing.assert_allclose(rebuilt, run_fmu(fmi_version, run), rtol=0, atol=1e-12)


@VERSIONS
def test_fmu_start_values_equal_the_description(fmi_version):
    plant = new_plant(fmi_version)
    try:
        for v in description(fmi_version, MODEL).modelVariables:
            if v.start is not None:
                assert plant.get(v.name)[0] == float(v.start), v.name
    finally:
        plant.free()


@VERSIONS
def test_outputs_are_valid_right_after_initialisation(fmi_version):
    plant = new_plant(fmi_version)
    try:
        plant.initialize({"start_x": 1.5, "start_y": -2.0, "start_heading": 30.0})
        assert list(plant.get(*OUTPUTS)) == [1.5, -2.0, 30.0, 0.0, 0.0]
        # accel follows speed_cmd at once (direct feedthrough): (v_c - 0)/T_v, clamped
        assert plant.set(speed_cmd=0.36) == 0
        assert plant.get("accel")[0] == pytest.approx(0.1 / 0.3, rel=1e-15)
        assert plant.set(speed_cmd=-7.2) == 0
        assert plant.get("accel")[0] == -0.5
    finally:
        plant.free()


# ---- units: the conversions, checked against closed forms ------------------------------

def straight_line(t: np.ndarray, v_c: float, a_max: float, T_v: float):
    """Closed form (x m, v m/s) from rest towards v_c > a_max*T_v: first a constant
    acceleration a_max, until (v_c - v)/T_v = a_max at t1; then the lag."""
    t1 = (v_c - a_max * T_v) / a_max
    late = np.maximum(t - t1, 0.0)
    ramp = np.minimum(t, t1)
    decay = np.exp(-late / T_v)
    v = np.where(t < t1, a_max * t, v_c - a_max * T_v * decay)
    x = 0.5 * a_max * ramp ** 2 + v_c * late - a_max * T_v ** 2 * (1 - decay)
    return x, v


@VERSIONS
def test_a_constant_3_6_km_per_h_command_moves_1_m_per_s(fmi_version):
    """speed_cmd is km/h: 3.6 km/h is 1 m/s. v_limit is raised to 5 m/s, so that
    reading the command as m/s (3.6 m/s) would not be hidden by the saturation."""
    run = Run.piecewise(0.01, [(10.0, 3.6, 0.0)])
    out = run_fmu(fmi_version, run, {"v_limit": 5.0})
    t = run.times
    x, v = straight_line(t, v_c=1.0, a_max=0.5, T_v=0.3)
    assert np.abs(out[:, 0] - x).max() < 1e-6
    assert np.abs(out[:, 3] - v * KMH_PER_MPS).max() < 1e-6
    late = t >= 8.0
    growth = np.polyfit(t[late], out[late, 0], 1)[0]
    assert growth == pytest.approx(1.0, abs=1e-9), "pos_x grows by 1 m per s"
    assert out[-1, 3] == pytest.approx(3.6, abs=1e-9), "speed is reported in km/h"
    assert np.all(out[:, 1] == 0.0) and np.all(out[:, 2] == 0.0)


@VERSIONS
def test_angles_are_degrees(fmi_version):
    """yaw_rate_cmd in deg/s, heading and start_heading in deg."""
    run = Run.piecewise(0.01, [(2.0, 0.0, 45.0)])
    out = run_fmu(fmi_version, run, {"start_heading": 90.0})
    t = run.times
    # first-order lag on omega: heading = 90 + 45 (t - T_w (1 - exp(-t/T_w)))
    expected = 90.0 + 45.0 * (t - 0.1 * (1 - np.exp(-t / 0.1)))
    assert np.abs(out[:, 2] - expected).max() < 1e-6
    # heading 90 deg: driving goes along +y, not along +x
    out = run_fmu(fmi_version, Run.piecewise(0.01, [(5.0, 1.8, 0.0)]), {"start_heading": 90.0})
    x, _ = straight_line(np.array([5.0]), v_c=0.5, a_max=0.5, T_v=0.3)
    assert out[-1, 1] == pytest.approx(x[0], abs=1e-6) and abs(out[-1, 0]) < 1e-12


# ---- dynamics against solve_ivp ------------------------------------------------------------

# every change of speed_cmd stays within a_max*T_v = 0.15 m/s = 0.54 km/h
GENTLE = Run.piecewise(0.01, [(1.0, 0.36, 10.0), (1.0, 0.72, -20.0), (1.0, 0.36, 5.0),
                              (1.0, 0.0, 0.0)])
# above v_limit, braking while turning, reversing, stopping: the limit acts in each
HARD = Run.piecewise(0.01, [(3.0, 5.4, 30.0), (3.0, 1.8, -60.0), (2.0, -1.08, 0.0),
                            (2.0, 0.0, 0.0)])


@VERSIONS
def test_steps_below_the_acceleration_limit_match_solve_ivp_within_1e_6(fmi_version):
    expected, largest = reference(GENTLE)
    assert largest < DEFAULTS["a_max"], "the premise: the acceleration limit never acts"
    assert_close(run_fmu(fmi_version, GENTLE), expected, INACTIVE_TOL)


@VERSIONS
def test_variable_step_sizes_match_solve_ivp(fmi_version):
    # sub-steps of 1, 2.5/3, 0.7 and 1 ms: every step size takes its own RK4 grid
    rng = np.random.default_rng(5)
    h = rng.choice([0.001, 0.0025, 0.0007, 0.01, 0.02], size=300)
    run = Run(h, np.repeat([0.36, 0.72, 0.36], 100), np.repeat([10.0, -15.0, 3.0], 100))
    expected, largest = reference(run)
    assert largest < DEFAULTS["a_max"]
    assert_close(run_fmu(fmi_version, run), expected, INACTIVE_TOL)


@VERSIONS
def test_steps_at_the_acceleration_limit_match_solve_ivp_within_stated_tolerance(fmi_version):
    expected, largest = reference(HARD)
    assert largest > 5 * DEFAULTS["a_max"], "the premise: the acceleration limit acts hard"
    assert_close(run_fmu(fmi_version, HARD), expected, ACTIVE_TOL)


def test_acceleration_limit_is_applied():
    actual = run_fmu(2, HARD)
    assert np.abs(actual[:, 4]).max() == DEFAULTS["a_max"], "the clamp is reached, never exceeded"
    unlimited, _ = reference(HARD, physics=Physics(acceleration_limit=False))
    assert np.abs(actual - unlimited)[:, :4].max() > 100 * ACTIVE_TOL


def test_speed_limit_is_applied():
    actual = run_fmu(2, HARD)
    assert np.abs(actual[:, 3]).max() <= DEFAULTS["v_limit"] * KMH_PER_MPS
    unlimited, _ = reference(HARD, physics=Physics(speed_limit=False))
    assert np.abs(actual - unlimited)[:, :4].max() > 100 * ACTIVE_TOL


def test_one_long_step_takes_the_whole_number_of_sub_steps():
    """With h_int = 0.01 s, 0.07/0.01 = 7.000000000000001: one 0.07 s doStep must
    equal seven doSteps of 0.07/7 bit for bit (7 sub-steps, not 8)."""
    params = {"h_int": 0.01}
    one = run_fmu(2, Run(np.array([0.07]), np.array([0.36]), np.array([10.0])), params)
    seven = run_fmu(2, Run(np.full(7, 0.07 / 7), np.full(7, 0.36), np.full(7, 10.0)), params)
    assert np.array_equal(one[-1], seven[-1])


def test_fmi2_and_fmi3_give_identical_outputs():
    rng = np.random.default_rng(9)
    n = 400
    run = Run(rng.choice([0.001, 0.004, 0.01, 0.0033], size=n),
              np.repeat(rng.uniform(-5, 5, size=8), n // 8),
              np.repeat(rng.uniform(-90, 90, size=8), n // 8))
    params = {"T_v": 0.2, "a_max": 0.8, "start_heading": 20.0}
    assert np.array_equal(run_fmu(2, run, params), run_fmu(3, run, params))


# ---- reference result ------------------------------------------------------------------------

def test_reference_file_matches_its_schedule():
    ref = model_reference.read_csv(model_reference.reference_path(MODEL))
    schedule = model_reference.KINEMATIC_LAG_SCHEDULE
    assert list(ref) == ["time", "speed_cmd", "yaw_rate_cmd", *OUTPUTS]
    assert np.array_equal(ref["time"], schedule.times())
    for k in (0, 150, 450, 700, 999):
        inputs = schedule.inputs_at(ref["time"][k])
        assert ref["speed_cmd"][k] == inputs["speed_cmd"]
        assert ref["yaw_rate_cmd"][k] == inputs["yaw_rate_cmd"]
    # both regimes: below the acceleration limit at first, then at it
    assert np.abs(ref["accel"][:100]).max() < 0.5
    assert np.abs(ref["accel"]).max() == 0.5


@VERSIONS
def test_reference_regression(fmi_version):
    ref = model_reference.read_csv(model_reference.reference_path(MODEL))
    result = model_reference.simulate(fmu_path(MODEL, fmi_version), model_reference.KINEMATIC_LAG_SCHEDULE)
    assert departures(result, ref, lambda column: (model_reference.ATOL, model_reference.RTOL)) == ([], [])


def test_a_schedule_for_other_inputs_is_refused():
    with pytest.raises(ValueError, match="speed_cmd"):
        model_reference.simulate(fmu_path(MODEL, 2), model_reference.UNICYCLE_SCHEDULE)


# ---- capabilities the shared adapter gives -----------------------------------------------------

FIRST = Run.piecewise(0.001, [(0.3, 3.6, 30.0)])
SECOND = Run(np.full(200, 0.001), np.full(200, 1.44), np.full(200, -45.0))


def _simulate_from(plant: Plant, run: Run, t0: float) -> np.ndarray:
    """Like simulate, from t0 on; the outputs after each step, shape (N, 5)."""
    rows, t = [], t0
    for h, s, w in zip(run.h, run.speed_cmd, run.yaw_rate_cmd):
        assert plant.set(speed_cmd=s, yaw_rate_cmd=w) == 0, plant.log
        assert plant.do_step(t, h) == 0, plant.log
        t += float(h)
        rows.append(plant.get(*OUTPUTS))
    return np.array(rows)


def test_rollback_and_serialised_state_continue_bit_identically(plant):
    simulate(plant, FIRST)
    t1 = FIRST.times[-1]
    state = plant.get_state()
    data = plant.serialize(state)
    straight = _simulate_from(plant, SECOND, t1)
    plant.set_state(state)
    assert plant.get("time")[0] == t1
    assert np.array_equal(_simulate_from(plant, SECOND, t1), straight)
    plant.free_state(state)

    other = new_plant(plant.fmi_version, name="restored")
    try:
        other.initialize({"T_v": 1.0})  # a different history and parameters: all overwritten
        restored = other.deserialize(data)
        other.set_state(restored)
        other.free_state(restored)
        assert other.get("T_v")[0] == 0.3
        assert np.array_equal(_simulate_from(other, SECOND, t1), straight)
    finally:
        other.free()


def test_a_unicycle_state_is_refused(plant):
    unicycle = Plant(plant.fmi_version, name="unicycle")
    try:
        unicycle.initialize()
        state = unicycle.get_state()
        data = unicycle.serialize(state)
        unicycle.free_state(state)
    finally:
        unicycle.free()
    with pytest.raises(Exception):
        plant.deserialize(data)
    assert "serialised state" in plant.log


def test_reset_gives_a_fresh_instance(plant):
    fresh = simulate(plant, FIRST)
    plant.reset()
    assert plant.set(a_max=2.0) == 0
    plant.reset()
    assert plant.get("a_max")[0] == 0.5
    plant.initialize()
    assert np.array_equal(simulate(plant, FIRST), fresh)


@VERSIONS
def test_many_instances_are_independent(fmi_version):
    n, h, steps = 30, 0.01, 50
    rng = np.random.default_rng(13)
    speeds, yaw_rates, lags = rng.uniform(-5, 5, n), rng.uniform(-90, 90, n), rng.uniform(0.1, 1, n)
    plants = [new_plant(fmi_version, name=f"robot{i}") for i in range(n)]
    try:
        for p, T_v in zip(plants, lags):
            p.initialize({"T_v": T_v})
        for k in range(steps):  # interleaved, as the orchestrator steps them
            for p, s, w in zip(plants, speeds, yaw_rates):
                assert p.set(speed_cmd=s, yaw_rate_cmd=w) == 0
                assert p.do_step(k * h, h) == 0
        together = np.array([p.get(*OUTPUTS) for p in plants])
    finally:
        for p in plants:
            p.free()
    for i in (0, 17, n - 1):
        alone = run_fmu(fmi_version, Run.piecewise(h, [(steps * h, speeds[i], yaw_rates[i])]),
                        {"T_v": lags[i]})
        assert np.array_equal(alone[-1], together[i])


def assert_refused(plant, status, *fragments):
    assert status == FMI_ERROR, f"expected an error status, got {status}"
    for fragment in fragments:
        assert fragment in plant.log, f"{fragment!r} not in the log:\n{plant.log}"


@pytest.mark.parametrize("value, shown", [(math.nan, "nan"), (math.inf, "inf")])
def test_non_finite_input_is_refused(plant, value, shown):
    assert plant.set(speed_cmd=1.8) == 0
    assert_refused(plant, plant.set(speed_cmd=value), "speed_cmd", shown, "not a finite number")
    assert plant.get("speed_cmd")[0] == 1.8, "the refused value was not stored"
    assert_refused(plant, plant.set(yaw_rate_cmd=value), "yaw_rate_cmd", shown)
    assert plant.do_step(0.0, 0.01) == 0, "the instance goes on working"
    assert np.isfinite(plant.get(*OUTPUTS)).all()


@VERSIONS
def test_bad_parameters_are_refused(fmi_version):
    plant = new_plant(fmi_version)
    try:
        assert_refused(plant, plant.set(start_heading=math.nan), "start_heading = nan")
        assert_refused(plant, plant.set(T_v=0.0), "T_v = 0", "must be > 0")
        assert_refused(plant, plant.set(T_w=-0.1), "T_w = -0.1", "must be > 0")
        assert_refused(plant, plant.set(a_max=0.0), "a_max = 0", "must be > 0")
        assert_refused(plant, plant.set(v_limit=-1.0), "v_limit = -1", "must be >= 0")
        assert_refused(plant, plant.set(h_int=0.0), "h_int = 0", "must be > 0")
        assert list(plant.get("T_v", "a_max", "v_limit")) == [0.3, 0.5, 1.0]
        plant.initialize()
        assert_refused(plant, plant.set(T_v=1.0), "T_v is a fixed parameter", "after initialisation")
        assert_refused(plant, plant.set(speed=1.0), "speed (value reference 6) is not an input")
    finally:
        plant.free()


@pytest.mark.parametrize("t", [0.5, -0.001, 1e-6])
def test_wrong_communication_point_is_refused(plant, t):
    assert plant.do_step(0.0, 0.01) == 0
    before = plant.get(*OUTPUTS)
    assert_refused(plant, plant.do_step(t, 0.01), "currentCommunicationPoint",
                   "does not match the FMU's time")
    assert np.array_equal(plant.get(*OUTPUTS), before), "a refused step changes nothing"
    assert plant.do_step(0.01, 0.01) == 0


def test_a_diverging_state_is_reported(plant):
    """h_int = 0.5 s against T_w = 0.1 s: RK4 is unstable (h/T_w = 5 > 2.79) and says so."""
    plant.reset()
    plant.initialize({"h_int": 0.5})
    plant.set(speed_cmd=1.8, yaw_rate_cmd=45.0)
    statuses = [plant.do_step(k * 0.5, 0.5) for k in range(400)]
    assert FMI_ERROR in statuses
    assert "the state became non-finite" in plant.log and "T_w = 0.1 s" in plant.log
