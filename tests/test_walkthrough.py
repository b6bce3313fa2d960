"""The walk-through "Your own system" (docs/walkthrough.md), run as it stands.

The files it shows are written from its code blocks (a block whose first line is
``# <file name>``), and the commands of its ``sh`` block are run one by one in that
folder, with ``lvca``, ``pytest`` and ``pythonfmu`` taken from this interpreter. A
command whose comment says ``exit N`` must exit N; every other must exit 0. Then the
figures the section states are checked against their own definitions.
"""
from __future__ import annotations

import json
import math
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from analysis.braking import BrakingModel
from lvca.safe_reference import HOLD_KD_MAX

ROOT = Path(__file__).resolve().parent.parent
WALKTHROUGH = ROOT / "docs" / "walkthrough.md"
COMMANDS = {"lvca": [sys.executable, "-m", "orchestrator.cli"], "pytest": [sys.executable, "-m", "pytest"],
            "pythonfmu": [sys.executable, "-m", "pythonfmu"]}


def walkthrough() -> tuple[dict[str, str], list[str]]:
    text = WALKTHROUGH.read_text(encoding="utf-8")
    section = re.search(r"<!-- walkthrough.*?-->(.*?)<!-- /walkthrough -->", text, re.S)
    assert section, "docs/walkthrough.md has no walk-through section"
    files, commands = {}, []
    for lang, body in re.findall(r"```(\w+)\n(.*?)```", section.group(1), re.S):
        first = body.splitlines()[0]
        if lang == "sh":
            commands += [line for line in body.splitlines() if line.strip()]
        elif m := re.fullmatch(r"# (\S+\.\w+)", first):
            files[m.group(1)] = body
    return files, commands


def run(line: str, cwd: Path) -> tuple[int, int, str]:
    """Run one line of the sh block: (exit status, the status the walk-through expects, output)."""
    command, _, comment = line.partition("  #")
    expected = int(m.group(1)) if (m := re.match(r"\s*exit (\d+)", comment)) else 0
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    output = ""
    for part in command.split("&&"):
        argv = shlex.split(part)
        argv = COMMANDS.get(argv[0], [argv[0]]) + argv[1:]
        result = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
        output += result.stdout + result.stderr
        if result.returncode != 0:
            break
    return result.returncode, expected, output


@pytest.fixture(scope="module")
def walked(tmp_path_factory):
    folder = tmp_path_factory.mktemp("walkthrough")
    files, commands = walkthrough()
    assert set(files) == {"speedlag.py", "fleet.toml", "test_fleet.py", "sweep.toml"}
    for name, body in files.items():
        (folder / name).write_text(body, encoding="utf-8")
    outputs = []
    for line in commands:
        status, expected, output = run(line, folder)
        assert status == expected, f"{line!r} exited {status}, the walk-through says {expected}\n{output[-5000:]}"
        outputs.append((line, output))
    return folder, outputs


def test_the_fleet_runs_with_the_foreign_plant(walked):
    folder, outputs = walked
    summary = json.loads((folder / "runs" / "my_fleet" / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["footprint_overlaps"]["count"] == 0
    assert summary["max_abs_omega_new_minus_omega_ref"] == 0.0
    for name in ("lag1", "lag2"):  # the SpeedLag robots cross the circle
        assert summary["robots"][name]["completion_time"] is not None
    assert (folder / "runs" / "my_fleet" / "fig11_trajectories.png").stat().st_size > 10_000
    run_output = next(out for line, out in outputs if line.startswith("lvca run"))
    assert "declare no unit, so SI is assumed" in run_output


def test_analyze_identifies_the_first_order_lag(walked):
    folder, _ = walked
    robot = json.loads((folder / "runs" / "analysis" / "analysis.json").read_text())["robots"]["lag1"]
    T = 0.4  # s, the plant's T_speed when it was analysed
    num, den = robot["loops"]["v"]["num"], robot["loops"]["v"]["den"]
    assert len(den) == 2 and math.isclose(den[1] / den[0], 1 / T, rel_tol=0.02)
    assert math.isclose(num[-1] / den[-1], 1.0, rel_tol=0.02)  # unit DC gain
    # a cut from 0.5 m/s: the lag travels 0.5*T*(1 - 0.01) until |v| < 1 % of v_max
    assert math.isclose(robot["lag_distance_m"], 0.5 * T * 0.99, rel_tol=0.03)
    # the recommended radius is the braking model's (the safe variant, the default, brakes under its
    # hold): footprint + B(v_max) + creep·T(v_max) + v_max·delay; for a lag T that is about
    # 0.3 + β·T·v_max, β = 0.379 for the hold's k_d = 2 (tests/test_analysis_blackbox.py)
    model = BrakingModel.from_json(robot["braking"])
    assert math.isclose(robot["recommended_safety_radius_m"], model.radius(0.3, 0.5), rel_tol=1e-9)
    kd = HOLD_KD_MAX  # the gain a lagging plant is measured (and held) with: hold_gain, T >> h
    beta = (1 - 1 / kd) - math.log(2 * kd / (kd + 1)) + 1 / (kd * (1 + kd))
    assert math.isclose(robot["recommended_safety_radius_m"], 0.3 + beta * T * 0.5, rel_tol=0.01)
    assert robot["verdict"] == "suffices"


def test_the_changed_plant_is_caught_by_the_users_pytest_file(walked):
    _, outputs = walked
    tests = [out for line, out in outputs if line.startswith("pytest")]
    assert len(tests) == 2 and "1 passed" in tests[0]
    failure = tests[1]
    assert "1 failed" in failure
    line = next(l for l in failure.splitlines() if "fleet.toml: FAILED" in l)
    assert "signals departed" in line and "SpeedLag.fmu" in line


def test_the_sweep_keeps_the_users_fleet(walked):
    folder, _ = walked
    lines = (folder / "runs" / "sweep" / "results.jsonl").read_text().splitlines()
    records = [r for r in map(json.loads, lines) if r["type"] == "record"]
    assert sorted((r["episode"], r["method"]) for r in records) == [(i, m) for i in range(2) for m in ("lvca", "none")]
    assert all(r.get("error") is None for r in records)
    assert not any(r["collided"] for r in records if r["method"] == "lvca")
    assert any(r["collided"] for r in records if r["method"] == "none")  # so the fleet does meet
    table = (folder / "runs" / "sweep" / "results.md").read_text()
    assert "| lvca" in table and "| none" in table
    assert (folder / "runs" / "sweep" / "results.csv").is_file()
