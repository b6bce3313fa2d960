"""Fixed-step co-simulation master: operators -> LVCA -> haptic -> plant FMUs.

The Python API (the guide: docs/api.md; the reference, generated from the docstrings:
docs/reference/orchestrator.md)::

    import orchestrator as oc

    scenario = oc.load_scenario("scenarios/paper_four_robots.toml", t_end=10.0)
    result = oc.simulate(scenario)
    v = result["robot1", "v"]            # numpy array, m/s, one value per result.time (s)
    print(result.summary()["min_separation"])

The names are imported on first use (PEP 562), so ``import orchestrator`` and the
``lvca`` command start without numpy, fmpy or the C extensions.

Units throughout: times in s, positions and distances in m, angles in rad, speeds in m/s,
angular rates in rad/s, forces in N. A time is always an integer step count times ``h``,
never accumulated.
"""
from __future__ import annotations

import importlib

TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing (type checkers read it the same)

#: public name -> the submodule that defines it (and the name there, when it differs)
_EXPORTS = {
    "load_scenario": "load",
    "scenario_to_toml": ("scenario", "dumps"),
    "Scenario": "scenario",
    "simulate": "api",
    "run_to_folder": "api",
    "open_run": "api",
    "Result": "api",
    "summarize": "api",
    "SIGNAL_UNITS": "api",
    "read_signals": "output",
    "LVCAError": "errors",
    "ScenarioError": "errors",
    "Problem": "errors",
    "FMUError": "errors",
    "SourceError": "errors",
    "OutputError": "errors",
}

__all__ = list(_EXPORTS)

if TYPE_CHECKING:  # for type checkers and IDEs; at run time __getattr__ imports on demand
    from .api import SIGNAL_UNITS, Result, open_run, run_to_folder, simulate, summarize
    from .errors import FMUError, LVCAError, OutputError, Problem, ScenarioError, SourceError
    from .output import read_signals
    from .load import load_scenario
    from .scenario import Scenario
    from .scenario import dumps as scenario_to_toml


def __getattr__(name: str):
    try:
        where = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    module, attr = where if isinstance(where, tuple) else (where, name)
    value = getattr(importlib.import_module(f".{module}", __name__), attr)
    globals()[name] = value  # later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
