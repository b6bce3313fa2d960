"""The plant's braking model, measured as a black box: how far and how long it runs on after a cut.

Modules: :mod:`.drive` (driving an FMU through a robot's ports, :mod:`.child` for FMUs allowed
once per process), :mod:`.model` (the model and its fits), :mod:`.experiments` (the
measurement), :mod:`.delay` (the loop's delay), :mod:`.start` (which parameters are the start
pose), :mod:`.startup` (reading and measuring for the filter), :mod:`.errors`.

The filter's run set-up needs it (``filter.braking = "auto"``, :mod:`orchestrator.avoidance.braking`),
so it lives in the orchestrator; ``lvca analyze`` takes it from here (``analysis.braking``,
``analysis.drive``).

LVCA's safe variant (docs/method.md) needs, for each robot, a bound on the path its plant
travels after the commanded speed drops to 0, whatever the operator turns meanwhile. This
package measures it through the robot's ports (:class:`.drive.Session`) and fits a
conservative model. See docs/analysis.md, "Braking".

The two entry points of the filter's run set-up:

``load_braking(path, robot_names) -> dict[str, BrakingModel]``
    Each robot's ``braking`` entry of an ``analysis.json`` written by ``lvca analyze``.
    A file that cannot be read, a robot missing from it (run ``lvca analyze SCENARIO``)
    or a missing key raises :class:`~.errors.AnalysisError` naming the file, the
    robot and the key.
``auto_braking(scenario, robots) -> dict[str, BrakingModel]``
    Measures each distinct plant of ``robots`` (RobotConfig of a loaded scenario) at
    start-up with a short grid (:data:`AUTO_SPEEDS` speeds), cached by (FMU sha256,
    parameters other than the start pose, ports, h, v_max, omega_max, delays, site): in
    memory per process and on disk, one JSON per key, under ``$LVCA_CACHE_DIR`` or else
    ``braking/`` in the per-user cache (``~/.cache/lvca-cosim/braking`` on Linux), written atomically.

What is measured, per plant case, forward and in reverse (:func:`measure_braking`):

* **stopping distance and time** from each speed of a grid 0 .. v_max: the commanded v
  becomes 0 at the cut, and the record runs until |v| has stayed below the stop threshold
  for :data:`CONFIRM` s; the distance is the path length ∫|v| dt (trapezoidal on t_k = k·h)
  up to the last sample at or above the threshold, the time that sample's time after the cut.
  After the cut omega_ref is each of :data:`PATTERNS` (0, +omega_max, -omega_max, a sine and
  a square wave of amplitude omega_max and period :data:`PERIOD`), and the table holds the
  worst. Each speed is reached realistically: held from rest until settled (straight), and,
  because the filter sees only the measured speed, also cut *while accelerating* on a step
  from rest to v_max (turning with the pattern from the start), at the step where the
  measured |v| passes the grid speed; these cuts are interpolated in the measured speed
  at the cut. The stop threshold is :data:`STOP_FRACTION` of v_max, or
  :data:`CREEP_BAND` times the pattern's creep where the plant creeps;
* **the creep**: the largest |v| with v_ref = 0 while turning (every pattern, 10 s from rest,
  and the tail of every braking run after its stop), and the path drifted in 10 s;
* **the delay in the loop** (:func:`loop_delay`): the top-level ``delay``, and at
  ``filter.site = "operator"`` the robot's feedback and command delays with their jitter
  (docs/delays.md; at site "robot" the filter cuts on the true state, so the channels do not
  postpone its cut).

The fit used by the filter is B(v) = lag_s·|v| + v²/(2·decel_m_s2) (m; decel may be inf, then
that term is 0), the tightest such curve (a linear programme) with B >= 1.02·d + 0.001 m for
every measured distance d of either direction at its measured speed. T(v) = t0 + |v|/a_t is
fitted the same way to the stopping times (reported only).
"""
from __future__ import annotations

from .delay import loop_delay
from .drive import Driver, FMUFailure, Policy, Record, ReplaySession, Session
from .errors import AnalysisError
from .experiments import (AUTO_SPEEDS, CONFIRM, CREEP_BAND, PATTERNS, PERIOD, REPLAY_SPEEDS, SPEEDS, STOP_FRACTION,
                          measure_braking, omega_pattern)
from .model import BrakingModel, fit_quadratic, fit_time, with_delay
from .start import robot_start_parameters, start_parameters
from .startup import auto_braking, cache_dir, cache_key, fmu_sha256, load_braking

__all__ = ["AUTO_SPEEDS", "AnalysisError", "BrakingModel", "CONFIRM", "CREEP_BAND", "Driver", "FMUFailure", "PATTERNS",
           "PERIOD", "Policy", "REPLAY_SPEEDS", "Record", "ReplaySession", "SPEEDS", "STOP_FRACTION", "Session",
           "auto_braking", "cache_dir", "cache_key", "fit_quadratic", "fit_time", "fmu_sha256", "load_braking",
           "loop_delay", "measure_braking", "omega_pattern", "robot_start_parameters", "start_parameters",
           "with_delay"]
