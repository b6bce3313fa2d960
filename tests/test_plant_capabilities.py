"""Capabilities of the plant FMUs: FMU state (rollback, serialisation), reset,
many independent instances, and the refusal of bad calls with an error status
and a log message, never a crash."""
from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

from models.build import ensure_built

from _plant_helpers import Plant, Run, cleanup_unzipped, run_fmu, simulate

FMI_ERROR = 3
VERSIONS = pytest.mark.parametrize("fmi_version", [2, 3])

FIRST = Run.piecewise(0.001, [(0.3, 1.0, 0.5)])
SECOND = Run.piecewise(0.001, [(0.2, 0.4, -0.8)], t0=FIRST.times[-1])
OTHER = Run.piecewise(0.001, [(0.2, -0.5, 0.2)], t0=FIRST.times[-1])


@pytest.fixture(scope="module", autouse=True)
def built_fmus():
    ensure_built()
    yield
    cleanup_unzipped()


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def plant(request):
    p = Plant(request.param)
    p.initialize()
    yield p
    p.free()


# ---- FMU state ------------------------------------------------------------------------

def test_rollback_continues_bit_identically(plant):
    simulate(plant, FIRST)
    state = plant.get_state()
    straight = simulate(plant, SECOND)
    plant.set_state(state)
    assert plant.get("time")[0] == FIRST.times[-1]
    again = simulate(plant, SECOND)
    assert np.array_equal(straight, again)
    # a rollback that tries other inputs, then the original ones once more
    plant.set_state(state)
    other = simulate(plant, OTHER)
    assert not np.array_equal(other, straight)
    plant.set_state(state)
    assert np.array_equal(simulate(plant, SECOND), straight)
    plant.free_state(state)


def test_get_state_overwrites_an_existing_state(plant):
    state = plant.get_state()  # a ctypes c_void_p
    simulate(plant, FIRST)
    name = "fmi2GetFMUstate" if plant.fmi_version == 2 else "fmi3GetFMUState"
    handle = ctypes.c_void_p(state.value)
    assert plant.f[name](plant.c, ctypes.byref(handle)) == 0
    assert handle.value == state.value, "the same memory, updated in place"
    after_first = plant.get()
    simulate(plant, SECOND)
    plant.set_state(state)
    assert np.array_equal(plant.get(), after_first)
    plant.free_state(state)


def test_serialised_state_restores_in_another_instance(plant):
    simulate(plant, FIRST)
    state = plant.get_state()
    data = plant.serialize(state)
    plant.free_state(state)
    straight = simulate(plant, SECOND)

    other = Plant(plant.fmi_version, name="restored")
    try:
        other.initialize()  # a different history: it is all overwritten
        simulate(other, Run.piecewise(0.01, [(0.5, -1.0, 1.0)]))
        restored = other.deserialize(data)
        other.set_state(restored)
        other.free_state(restored)
        assert np.array_equal(simulate(other, SECOND), straight)
    finally:
        other.free()


def test_deserialising_garbage_is_refused(plant):
    state = plant.get_state()
    data = bytearray(plant.serialize(state))
    plant.free_state(state)
    data[3] ^= 0xFF  # the header no longer says FMUSTATE
    with pytest.raises(Exception):
        plant.deserialize(bytes(data))
    assert "serialised state does not come from this model" in plant.log
    with pytest.raises(Exception):
        plant.deserialize(bytes(data[:-1]))
    assert "bytes, expected" in plant.log


def test_reset_gives_a_fresh_instance(plant):
    fresh = simulate(plant, FIRST)
    plant.reset()
    plant.initialize()
    assert np.array_equal(simulate(plant, FIRST), fresh)
    # parameters go back to their start values, too
    plant.reset()
    assert plant.set(m=10.0) == 0
    plant.reset()
    assert plant.get("m")[0] == 30.0


# ---- many instances ---------------------------------------------------------------------

@VERSIONS
def test_many_instances_are_independent(fmi_version):
    n = 100
    rng = np.random.default_rng(11)
    v_refs, omega_refs = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    masses = rng.uniform(20, 40, n)
    plants = [Plant(fmi_version, name=f"robot{i}") for i in range(n)]
    try:
        for p, m in zip(plants, masses):
            p.initialize({"m": m})
        h, steps = 0.01, 50
        for k in range(steps):  # interleaved, as the orchestrator steps them
            for p, v, w in zip(plants, v_refs, omega_refs):
                assert p.set(v_ref=v, omega_ref=w) == 0
                assert p.do_step(k * h, h) == 0
        together = np.array([p.get() for p in plants])
    finally:
        for p in plants:
            p.free()
    for i in (0, 37, 99):
        alone = run_fmu(fmi_version, Run.piecewise(h, [(steps * h, v_refs[i], omega_refs[i])]),
                        {"m": masses[i]})
        assert np.array_equal(alone[-1], together[i])


# ---- bad calls: error status, a message, no crash -------------------------------------------

def assert_refused(plant, status, *fragments):
    assert status == FMI_ERROR, f"expected an error status, got {status}"
    for fragment in fragments:
        assert fragment in plant.log, f"{fragment!r} not in the log:\n{plant.log}"


@pytest.mark.parametrize("value, shown", [(math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf")])
def test_non_finite_input_is_refused(plant, value, shown):
    assert plant.set(v_ref=0.2) == 0
    assert_refused(plant, plant.set(v_ref=value), "v_ref", shown, "not a finite number")
    assert plant.get("v_ref")[0] == 0.2, "the refused value was not stored"
    assert_refused(plant, plant.set(omega_ref=value), "omega_ref", shown)
    assert plant.do_step(0.0, 0.01) == 0, "the instance goes on working"
    assert np.isfinite(plant.get()).all()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_non_finite_or_out_of_range_parameter_is_refused(fmi_version):
    plant = Plant(fmi_version)
    try:
        assert_refused(plant, plant.set(Kp_v=math.nan), "Kp_v = nan")
        assert_refused(plant, plant.set(m=-1.0), "m = -1", "must be > 0")
        assert_refused(plant, plant.set(h_int=0.0), "h_int = 0", "must be > 0")
        assert_refused(plant, plant.set(tau_max=-0.1), "tau_max = -0.1", "must be >= 0")
        assert plant.get("Kp_v", "m", "h_int")[0] == 60.0
        plant.initialize()
        assert plant.do_step(0.0, 0.01) == 0
    finally:
        plant.free()


def test_fixed_parameter_after_initialisation_is_refused(plant):
    assert_refused(plant, plant.set(m=40.0), "m is a fixed parameter", "after initialisation", "40")
    assert plant.get("m")[0] == 30.0
    assert plant.do_step(0.0, 0.01) == 0


def test_setting_an_output_or_unknown_variable_is_refused(plant):
    assert_refused(plant, plant.set(x=1.0), "x (value reference 3) is not an input or a parameter")
    plant.vr["bogus"] = 999
    assert_refused(plant, plant.set(bogus=1.0), "unknown value reference 999")


@pytest.mark.parametrize("t", [0.5, -0.001, 0.0 + 1e-6])
def test_wrong_communication_point_is_refused(plant, t):
    assert plant.do_step(0.0, 0.01) == 0
    before = plant.get()
    assert_refused(plant, plant.do_step(t, 0.01), "currentCommunicationPoint", "does not match the FMU's time")
    assert np.array_equal(plant.get(), before), "a refused step changes nothing"
    assert plant.do_step(0.01, 0.01) == 0


@pytest.mark.parametrize("h", [0.0, -0.01, math.nan, math.inf])
def test_bad_step_size_is_refused(plant, h):
    assert_refused(plant, plant.do_step(0.0, h), "communicationStepSize")
    assert plant.do_step(0.0, 0.01) == 0


@VERSIONS
def test_do_step_before_initialisation_is_refused(fmi_version):
    plant = Plant(fmi_version)
    try:
        assert_refused(plant, plant.do_step(0.0, 0.01), "must not be called in Instantiated")
    finally:
        plant.free()


def test_a_diverging_state_is_reported(plant):
    """h_int far too large for the derivative filter: RK4 blows up, and says so."""
    plant.reset()
    plant.initialize({"h_int": 0.5})
    plant.set(v_ref=1.0, omega_ref=1.0)
    statuses = [plant.do_step(k * 0.5, 0.5) for k in range(200)]
    assert FMI_ERROR in statuses
    assert "the state became non-finite" in plant.log


@VERSIONS
def test_wrong_guid_is_refused(fmi_version):
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    from _plant_helpers import unzipped
    cls = FMU2Slave if fmi_version == 2 else FMU3Slave
    slave = cls(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipped(fmi_version),
                modelIdentifier="Unicycle")
    messages = []
    if fmi_version == 2:
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(lambda e, n, s, c, m: messages.append(m.decode()))
        with pytest.raises(Exception):
            slave.instantiate(callbacks=callbacks)
    else:
        with pytest.raises(Exception):
            slave.instantiate(logMessage=lambda e, s, c, m: messages.append(m.decode()))
    assert any("does not match" in m for m in messages), messages
