"""The plant's braking model, measured as a black box: how far and how long it runs on after a cut.

The measurement lives below the analysis, in :mod:`orchestrator.avoidance.measure` (docs/analysis.md,
"Braking"; its docstring says what is measured and how the model is fitted), because the filter's
run set-up measures the plants itself for ``filter.braking = "auto"``; ``lvca analyze`` uses it
from here. The names and the modules (``analysis.braking.experiments``, ``.model``, ``.delay``,
``.startup``) are those of :mod:`orchestrator.avoidance.measure`, the same objects.

``load_braking(path, robot_names) -> dict[str, BrakingModel]``
    Each robot's ``braking`` entry of an ``analysis.json`` written by ``lvca analyze``.
``auto_braking(scenario, robots) -> dict[str, BrakingModel]``
    Measures each distinct plant of ``robots`` at start-up, cached by FMU hash and parameters.
"""
from __future__ import annotations

from orchestrator.avoidance.measure import (AUTO_SPEEDS, CONFIRM, CREEP_BAND, PATTERNS, PERIOD, REPLAY_SPEEDS, SPEEDS,
                                            STOP_FRACTION, BrakingModel, auto_braking, cache_dir, cache_key,
                                            delay, experiments, fit_quadratic, fit_time, fmu_sha256, load_braking,
                                            loop_delay, measure_braking, model, omega_pattern, startup, with_delay)

__all__ = ["AUTO_SPEEDS", "BrakingModel", "CONFIRM", "CREEP_BAND", "PATTERNS", "PERIOD", "REPLAY_SPEEDS", "SPEEDS",
           "STOP_FRACTION", "auto_braking", "cache_dir", "cache_key", "delay", "experiments", "fit_quadratic",
           "fit_time", "fmu_sha256", "load_braking", "loop_delay", "measure_braking", "model", "omega_pattern",
           "startup", "with_delay"]
