"""Loading a fleet costs n times a robot: the project's FMU build checked once per FMU file (its
sources hashed once, not per robot, nor every model's), a port mapping checked once per FMU and
ports, the robots' tables found once; and the same problems as before, robot by robot."""
from __future__ import annotations

from pathlib import Path

import pytest

from models import build
from orchestrator.load import load_scenario
from orchestrator.errors import ScenarioError


def _fleet(path: Path, n: int, fmus=("{fmus}/2.0/Unicycle.fmu",), bad_ports=()) -> Path:
    lines = ['name = "fleet"', "t_end = 1.0", "[filter]", 'variant = "paper"']
    for i in range(n):
        lines += ["[[robots]]", f'name = "r{i}"', f'fmu = "{fmus[i % len(fmus)]}"']
        if i in bad_ports:
            lines += ["[robots.ports]", 'v_ref = "nope"']
        lines += ["[robots.parameters]", f"x0 = {2.0 * i}", "y0 = 0.0",
                  "[robots.operator]", 'type = "scripted"', "v_ref = 0.1", "omega_ref = 0.0"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.fixture
def staleness_calls(monkeypatch):
    build.ensure_built(quiet=True)
    calls = []
    real = build.staleness

    def staleness(target):
        calls.append((target.model, target.fmi_version))
        return real(target)

    monkeypatch.setattr(build, "staleness", staleness)
    return calls


def test_the_build_is_checked_once_per_fmu_file(tmp_path, staleness_calls):
    load_scenario(_fleet(tmp_path / "a.toml", 12))
    assert staleness_calls == [("Unicycle", 2)]  # one file, its target alone, once
    staleness_calls.clear()
    load_scenario(_fleet(tmp_path / "b.toml", 7, fmus=("{fmus}/2.0/Unicycle.fmu", "{fmus}/3.0/Unicycle.fmu")))
    assert sorted(staleness_calls) == [("Unicycle", 2), ("Unicycle", 3)]


def test_a_stale_fmu_builds_every_stale_one(tmp_path, monkeypatch):
    """As before: one of the scenario's FMUs missing or stale, every stale target is built."""
    build.ensure_built(quiet=True)
    stale = {("Unicycle", 2), ("KinematicLag", 3)}
    built = []
    monkeypatch.setattr(build, "staleness", lambda t: "sources changed" if (t.model, t.fmi_version) in stale else None)
    monkeypatch.setattr(build, "build_target", lambda t: built.append((t.model, t.fmi_version)))
    build.ensure_built(quiet=True, fmus=[build.fmu_path("Unicycle", 2)])
    assert sorted(built) == sorted(stale)
    built.clear()
    build.ensure_built(quiet=True, fmus=[build.fmu_path("Unicycle", 3)])  # current: nothing built
    assert built == []


def test_a_fleet_s_problems_are_each_robot_s(tmp_path):
    """A mapping checked once still reports each robot that has it, at its own key."""
    with pytest.raises(ScenarioError) as err:
        load_scenario(_fleet(tmp_path / "c.toml", 6, bad_ports=(2, 4)))
    problems = err.value.problems
    assert sorted({p.key.split(".")[0] for p in problems}) == ["robots[2]", "robots[4]"], problems
    for robot in ("r2", "r4"):
        assert any(f"'{robot}'" in p.message and "'nope'" in p.message for p in problems), (robot, problems)
    scenario = load_scenario(_fleet(tmp_path / "d.toml", 6))
    assert [r.name for r in scenario.robots] == [f"r{i}" for i in range(6)]
