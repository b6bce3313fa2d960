"""``lvca run``'s report sums a fleet up: one line a robot up to ROBOT_LINES robots, then the count
of goals reached and a sample, so that a 1000-robot run does not print 1000 lines."""
from __future__ import annotations

import json

from _in_process import lvca_main

from orchestrator.cli.run import ROBOT_LINES


def _run(tmp_path, robots: int):
    scenario = tmp_path / f"circle{robots}.toml"
    made = lvca_main("new", "circle", "--robots", str(robots), "--radius", str(robots * 0.3), "-o", str(scenario))
    assert made.returncode == 0, made.stderr
    out = tmp_path / f"run{robots}"
    done = lvca_main("run", str(scenario), "--t-end", "0.2", "--quiet", "--out", str(out))
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines(), json.loads((out / "summary.json").read_text())


def test_a_fleet_is_summed_up_and_a_small_run_lists_every_robot(tmp_path):
    lines, summary = _run(tmp_path, ROBOT_LINES + 3)
    robot_lines = [line for line in lines if line.startswith("  robot")]
    assert len(robot_lines) == ROBOT_LINES
    reached = sum(r["completion_time"] is not None for r in summary["robots"].values())
    assert f"goals reached by t_end: {reached} of {ROBOT_LINES + 3} robots" in lines
    assert "  ... and 3 more robots (summary.json has every robot)" in lines

    lines, summary = _run(tmp_path, 3)
    assert [line.split(":")[0].strip() for line in lines if line.startswith("  robot")] == list(summary["robots"])
    assert not any(line.startswith("goals reached") for line in lines)
