"""The robots of one plant FMU share fmpy's binding of its library (orchestrator/fmu/plant.py):
bound once per run and FMU, every instance its own, every dlopen reference given back."""
from __future__ import annotations

import ctypes
from dataclasses import replace

import fmpy.fmi1
import numpy as np

from orchestrator import load_scenario
from orchestrator.fmu import plant
from orchestrator.run import simulate
from pathlib import Path

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def scenario_path(name: str) -> Path:
    return SCENARIOS / f"{name}.toml"


def _count_bindings(monkeypatch) -> list:
    bound = []
    original = fmpy.fmi1._FMU._loadFunctions

    def counting(self):
        bound.append(type(self).__name__)
        original(self)

    monkeypatch.setattr(fmpy.fmi1._FMU, "_loadFunctions", counting)
    return bound


def _loaded(name: str, t_end: float):
    """The scenario, run once first so that its braking models (filter.braking = "auto") are measured."""
    sc = replace(load_scenario(scenario_path(name)), t_end=t_end)
    assert simulate(sc).completed
    return sc


def test_four_robots_of_one_fmu_bind_its_library_once_and_release_it(monkeypatch):
    sc = _loaded("paper_four_robots", 0.2)
    bound = _count_bindings(monkeypatch)
    first = simulate(sc)
    assert first.completed and bound == ["FMU2Slave"]
    assert plant._BOUND == {}  # the last robot's stop gave the bound slave back
    again = simulate(sc)  # the library closed and opened again: the same rows
    assert bound == ["FMU2Slave", "FMU2Slave"]
    assert np.array_equal(first.signals, again.signals, equal_nan=True)


def test_each_fmu_of_a_mixed_fleet_is_bound_once(monkeypatch):
    sc = _loaded("mixed_fleet", 0.1)
    bound = _count_bindings(monkeypatch)
    fmus = {str(r.plant.fmu) for r in sc.robots}
    result = simulate(sc)
    assert result.completed
    assert len(bound) == len(fmus) < len(sc.robots)
    assert plant._BOUND == {}


def test_every_robot_holds_its_own_dlopen_reference(monkeypatch):
    """dlclose per robot balances a dlopen per robot: after all stops the library is unloaded only if
    nothing else holds it, and while one robot lives the others' stops never unload it."""
    opened = []
    original = ctypes.CDLL.__init__

    def counting(self, name, *args, **kwargs):
        opened.append(str(name))
        original(self, name, *args, **kwargs)

    sc = _loaded("paper_four_robots", 0.05)
    monkeypatch.setattr(ctypes.CDLL, "__init__", counting)
    assert simulate(sc).completed
    libraries = [n for n in opened if n.endswith(".so") and "Unicycle" in n]
    assert len(libraries) == 1 + len(sc.robots)  # the bound slave's own and one a robot
