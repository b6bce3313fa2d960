"""The wall case of issue 20, shared by the haptic tests: one Unicycle, the modelled operator
pushing straight at a wall segment (no veer, no unblocking), k_v = 25 N*s/m, the filter at site
"robot", the same constant delay on the command and the feedback channel."""
from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from orchestrator.run import read_signals, run_to_folder
from orchestrator import load_scenario

H = 0.01
LATE = 25.0  # s: the force std is taken over t >= 25 s


def wall(delay: float | None, haptic: dict | None = None, *, robot_haptic: dict | None = None,
         operator: dict | None = None, human: dict | None = None, t_end: float = 40.0, h: float = H) -> dict:
    """The wall case as a scenario dict; ``delay`` s each way (None: no link at all).
    ``operator`` replaces the human model; ``human`` adds to its parameters."""
    robot = {"name": "r", "fmu": "{fmus}/2.0/Unicycle.fmu", "goal": [4.0, 0.0], "parameters": {"x0": -2.0},
             "operator": operator or {"type": "human", "veer_max": 0.0, "patience": 1e9, **(human or {})}}
    if delay is not None:
        robot["delays"] = {"command": {"delay": delay}, "feedback": {"delay": delay}}
    if robot_haptic is not None:
        robot["haptic"] = robot_haptic
    d = {"name": "wall", "h": h, "t_end": t_end, "start_delay": 3.0, "filter": {"k_v": 25.0, "site": "robot"},
         "obstacles": [{"name": "wall", "a": [1.0, -3.0], "b": [1.0, 3.0]}], "robots": [robot]}
    if haptic is not None:
        d["haptic"] = haptic
    return d


def run(scenario: dict, folder: Path) -> tuple[dict, dict]:
    """Run ``scenario`` into ``folder``/run; its signals and summary (it must complete)."""
    folder.mkdir(parents=True, exist_ok=True)
    sc = load_scenario(scenario, base_dir=folder)
    with open(folder / "log.txt", "w") as log:
        _, summary = run_to_folder(sc, folder / "run", log=log)
    assert summary["status"] == "completed", summary.get("error")
    return read_signals(folder / "run"), summary


@pytest.fixture()
def folder():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)
