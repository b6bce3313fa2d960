"""The fault-injection plant FMU (tests/fault_fmu/FaultPlant), driven alone with fmpy.

Each fault happens at the time its parameter gives (h = 0.01 s, so the doStep
that starts at that time) and not one step before. The crashes and the hang
run in a child process, with a timeout for the hang.
"""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from _fault_fmu import drive

H = 0.01  # s
TESTS = Path(__file__).resolve().parent


def test_without_faults_it_is_a_lagged_unicycle(fault_fmu):
    times, rows, status, log = drive(fault_fmu, {"x0": 1.0, "y0": -2.0, "theta0": 0.5}, t_end=1.0)
    assert status == 0 and log == [] and len(times) == 101
    assert rows[0] == [1.0, -2.0, 0.5, 0.0, 0.0]
    x, y, theta, v, omega = rows[-1]
    # v = 0.3 (1 - exp(-t/T_v)), T_v = 0.1 s; the distance is its integral
    assert v == pytest.approx(0.3 * (1 - math.exp(-10.0)), abs=1e-9)
    distance = 0.3 * (1.0 - 0.1 * (1 - math.exp(-10.0)))
    assert math.hypot(x - 1.0, y + 2.0) == pytest.approx(distance, abs=1e-9)
    assert math.atan2(y + 2.0, x - 1.0) == pytest.approx(0.5) and theta == 0.5 and omega == 0.0


def test_nan_from_nan_at_on(fault_fmu):
    times, rows, status, _ = drive(fault_fmu, {"nan_at": 0.3}, t_end=0.5)
    assert status == 0
    first_nan = next(k for k, row in enumerate(rows) if any(math.isnan(v) for v in row))
    assert first_nan == 30 and all(math.isnan(v) for row in rows[30:] for v in row)
    assert not any(math.isnan(v) for row in rows[:30] for v in row)


def test_nan_at_zero_poisons_the_initial_outputs(fault_fmu):
    _, rows, _, _ = drive(fault_fmu, {"nan_at": 0.0}, t_end=0.02)
    assert all(math.isnan(v) for v in rows[0])


def test_error_from_error_at_on_with_a_log_message(fault_fmu):
    times, _, status, log = drive(fault_fmu, {"error_at": 0.25}, t_end=1.0)
    assert status == 3  # fmi2Error
    assert times[-1] == pytest.approx(0.25)  # 25 steps done, the 26th refused
    # the model's clock is a sum of 25 steps of 0.01 s: 0.25 within the 1e-9 s tolerance
    assert len(log) == 1 and log[0].startswith("fmi2DoStep: at t = 0.2")
    assert log[0].endswith("s: injected error: error_at = 0.25 s reached (fault-injection FMU)")


@pytest.mark.parametrize("parameters, message", [
    ({"refuse": 1.0}, "refuse = 1 is out of range: it must be 0"),
    ({"m": -30.0}, "m = -30 is out of range: it must be > 0"),
])
def test_refused_parameters_are_logged(fault_fmu, parameters, message):
    with pytest.raises(RuntimeError, match="fmi2SetReal: " + message):
        drive(fault_fmu, parameters, t_end=0.1)


def test_faults_are_armed_by_x0(fault_fmu):
    """arm_x0_above disarms every time fault when x0 <= arm_x0_above."""
    disarmed = {"x0": 0.0, "arm_x0_above": 0.0, "error_at": 0.0, "nan_at": 0.0, "segfault_at": 0.0}
    _, rows, status, log = drive(fault_fmu, disarmed, t_end=0.1)
    assert status == 0 and log == [] and not math.isnan(rows[-1][0])
    _, _, status, _ = drive(fault_fmu, {**disarmed, "x0": 0.5, "segfault_at": -1.0}, t_end=0.1)
    assert status == 3


def run_child(fmu: Path, parameters: dict, timeout: float) -> tuple[int | None, list[str], str]:
    """Drive the FMU in a child process; its return code (None if it was killed by the
    timeout), its stdout lines and stderr."""
    code = (f"import sys, json; sys.path.insert(0, {str(TESTS)!r}); from _fault_fmu import drive; "
            f"drive({str(fmu)!r}, json.loads({json.dumps(parameters)!r}), t_end=2.0)")
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    try:
        out, err = child.communicate(timeout=timeout)
        return child.returncode, out.splitlines(), err
    except subprocess.TimeoutExpired:
        child.kill()
        out, err = child.communicate()
        return None, out.splitlines(), err


@pytest.mark.parametrize("fault, signal_number", [("segfault_at", signal.SIGSEGV), ("abort_at", signal.SIGABRT)])
def test_crashes_at_their_time(fault_fmu, fault, signal_number):
    code, out, err = run_child(fault_fmu, {fault: 0.2}, timeout=30)
    assert code == -signal_number, err
    assert out[-1] == "step 19 ok" and len(out) == 20  # the steps from 0 to 0.19 s, then the crash
    assert f"FaultPlant: {fault} = 0.2 s reached at t = 0.2 s" in err


def test_hangs_at_its_time(fault_fmu):
    code, out, err = run_child(fault_fmu, {"hang_at": 0.1}, timeout=3)
    assert code is None, "the child should still be sleeping"
    assert out[-1] == "step 9 ok" and len(out) == 10
    assert "FaultPlant: hang_at = 0.1 s reached at t = 0.1 s" in err


# -- through lvca compare: a failed run gives its own message, not a traceback ------------

@pytest.mark.parametrize("faults, line", [
    ({"error_at": 0.3}, "fmi2DoStep: at t = 0.2"),  # the model's clock: 0.3 within 1e-9 s
    ({"m": -30.0}, "fmi2SetReal: m = -30 is out of range: it must be > 0"),  # before the first row
])
def test_lvca_compare_passes_on_the_run_message(fault_fmu, tmp_path, faults, line):
    from _fault_fmu import write_fault_scenario

    scenario = write_fault_scenario(tmp_path / "s.toml", fault_fmu, faults)
    result = subprocess.run([sys.executable, "-m", "orchestrator.cli", "compare", str(scenario), "--methods",
                             "none,lvca", "--out", str(tmp_path / "out"), "--quiet"],
                            cwd=TESTS.parent, capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert f"lvca compare: the none run stopped: robot 'robot1' (FMU '{fault_fmu}')" in result.stderr
    assert line in result.stderr and "Traceback" not in result.stderr
    assert f"{tmp_path / 'out' / 'none'}/ holds what the none run computed" in result.stderr
