"""A signal never parts a block of rows from its summary (orchestrator.output.Recorder under
orchestrator.guard.RunGuard): whatever the moment Ctrl-C arrives inside a flush, the rows on
disk and the rows the summary covers are the same."""
from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest

from orchestrator.guard import RunGuard
from orchestrator.output import Recorder, read_signals
from orchestrator import load_scenario
from orchestrator.summary import SummaryBuilder
from orchestrator.units import SIGNALS

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "paper_four_robots.toml"


@pytest.mark.parametrize("moment", ["after the signals file", "inside the summary"])
def test_ctrl_c_inside_a_flush_takes_effect_after_it(tmp_path, moment):
    scenario = load_scenario(SCENARIO, check_fmus=False)
    builder = SummaryBuilder(scenario)
    recorder = Recorder(tmp_path, scenario.robot_names, scenario.h, builder)
    update, append = builder.update, recorder.signals.append

    def ctrl_c():
        os.kill(os.getpid(), signal.SIGINT)  # the handler runs at the next bytecode boundary

    def append_then_signal(*args):
        append(*args)
        ctrl_c()

    def update_with_signal(*args):
        ctrl_c()
        update(*args)

    if moment == "after the signals file":
        recorder.signals.append = append_then_signal
    else:
        builder.update = update_with_signal
    row = np.zeros((len(scenario.robots), len(SIGNALS)))
    row[:, 0] = np.arange(len(scenario.robots))  # distinct x: no overlap warnings
    with RunGuard(lambda: recorder.rows, lambda: "", lambda message, code: None) as guard:
        recorder.shield = guard.deferred
        with pytest.raises(KeyboardInterrupt):  # the first row is written at once
            for _ in range(10):
                recorder.row(row)
    recorder.close()
    assert guard.signum == signal.SIGINT
    on_disk = len(read_signals(tmp_path)["time"])
    assert on_disk == recorder.rows_written == builder.rows


def test_without_the_shield_the_same_signal_can_part_them(tmp_path):
    """The test above can fail: unshielded, Ctrl-C at the end of the summary's update leaves
    the summary out of step with the files (a signal inside the files' write is cut back with
    the block: the next test)."""
    scenario = load_scenario(SCENARIO, check_fmus=False)
    builder = SummaryBuilder(scenario)
    recorder = Recorder(tmp_path, scenario.robot_names, scenario.h, builder)
    update = builder.update

    def update_with_signal(*args):
        builder.update = update  # once
        update(*args)
        os.kill(os.getpid(), signal.SIGINT)  # before the recorder notes that the summary has the rows

    builder.update = update_with_signal
    row = np.zeros((len(scenario.robots), len(SIGNALS)))
    row[:, 0] = np.arange(len(scenario.robots))
    with RunGuard(lambda: recorder.rows, lambda: "", lambda message, code: None):
        with pytest.raises(KeyboardInterrupt):
            for _ in range(10):
                recorder.row(row)
    recorder.close()
    assert builder.rows > recorder.rows_written  # the block was summarised twice


def test_unshielded_signal_inside_the_files_write_cuts_every_file_back(tmp_path):
    """Without the shield, Ctrl-C after the signals file was appended: the block leaves every
    file again, so commands/, signals.csv and the summary still agree."""
    scenario = load_scenario(SCENARIO, check_fmus=False)
    builder = SummaryBuilder(scenario)
    recorder = Recorder(tmp_path, scenario.robot_names, scenario.h, builder)
    append = recorder.signals.append
    calls = []

    def append_then_signal(*args):
        append(*args)
        calls.append(1)
        if len(calls) == 2:  # the second write: the first (row 0, at once) stays
            os.kill(os.getpid(), signal.SIGINT)

    recorder.signals.append = append_then_signal
    row = np.zeros((len(scenario.robots), len(SIGNALS)))
    row[:, 0] = np.arange(len(scenario.robots))
    with RunGuard(lambda: recorder.rows, lambda: "", lambda message, code: None):
        with pytest.raises(KeyboardInterrupt):
            for _ in range(30):
                recorder.row(row)
    recorder.close()
    assert len(calls) == 2
    on_disk = len(read_signals(tmp_path)["time"])
    commands = [len((tmp_path / "commands" / f"{r}.csv").read_text().splitlines()) - 1 for r in scenario.robot_names]
    assert on_disk == recorder.rows_written == builder.rows == 1
    assert commands == [1] * len(scenario.robots)
