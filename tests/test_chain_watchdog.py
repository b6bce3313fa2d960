"""The hung-FMU watchdog (orchestrator.guard) times the FMU calls only: a zero-time block that
takes longer than step_timeout is not blamed on an FMU, with the C step and with the Python
master (a hanging FMU still is: tests/test_run_folder.py, test_hung_fmu_is_stopped_by_the_watchdog).

The block waits on an Event that the guard's own thread sets once it has polled long enough
for the old rule (no new row for step_timeout s) to have fired: it polls every 0.1 s, and asks
the run's hooks for their heartbeat at each poll."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from _fault_fmu import write_fault_scenario

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent("""
    import sys, threading
    from pathlib import Path
    from orchestrator import load_scenario
    from orchestrator.run import RunHooks, run_to_folder
    from orchestrator.units import Unit

    POLLS = 12  # the guard's polls (>= 0.1 s apart) before the block lets go: > 1 s, step_timeout 0.3 s

    class Hooks(RunHooks):
        def __init__(self):
            self.release, self.polls = threading.Event(), 0

        def units(self, units):
            return units[:1] + [Slow(self)] + units[1:]

        def heartbeat(self):  # called by the guard's thread at each poll; no progress of its own
            self.polls += 1
            if self.polls >= POLLS:
                self.release.set()
            return 0

    class Slow(Unit):
        name = "slow"

        def __init__(self, hooks):
            self.hooks = hooks

        def step(self, k, t):
            if k == 20:
                self.hooks.release.wait()

    sc = load_scenario(sys.argv[1])
    hooks = Hooks()
    result, summary = run_to_folder(sc, Path(sys.argv[2]), guard=True, hooks=hooks)
    print(summary["status"], hooks.polls >= POLLS, result.error)
""")


@pytest.mark.parametrize("step", ["c", "python"])
def test_a_slow_block_is_not_blamed_on_an_fmu(tmp_path, fault_fmu, step):
    path = write_fault_scenario(tmp_path / "s.toml", fault_fmu, t_end=0.5, extra={"step_timeout": 0.3})
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "tests")]), "LVCA_STEP": step}
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(path), str(tmp_path / "out")], env=env,
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["completed", "True", "None"], (proc.stdout, proc.stderr)
    assert "hangs" not in proc.stderr and "step_timeout" not in proc.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["rows_written"] == 51


def test_fmu_state_says_when_a_plant_is_being_called():
    """Master.fmu_state, the watchdog's view: a plant's start, step and stop are FMU calls; a
    block's, and the master's own work between them, are not."""
    from orchestrator.master import Master
    from orchestrator.units import Bus, Unit

    seen = []

    class Plant(Unit):
        name, advances_time = "plant", True

        def start(self, bus, h, t0):
            seen.append(("plant start", master.fmu_state()[0]))

        def step(self, k, t):
            seen.append(("plant step", master.fmu_state()[0]))

        def stop(self):
            seen.append(("plant stop", master.fmu_state()[0]))

    class Block(Unit):
        name = "block"

        def step(self, k, t):
            seen.append(("block step", master.fmu_state()[0]))

        def stop(self):
            seen.append(("block stop", master.fmu_state()[0]))

    master = Master([Block(), Plant()], Bus(["r"]), 0.1)
    result = master.run(1)
    assert result.completed and master.chain is None  # not an FMUFleet: the Python loop
    assert seen == [("plant start", True), ("block step", False), ("plant step", True), ("block step", False),
                    ("block stop", False), ("plant stop", True)]
    assert master.fmu_state() == (False, 0)
