"""Operator signal sources: recorded CSV, scripted signals, human-operator model, adversarial.

Every source implements :class:`OperatorSource`. The master calls ``see(world, row)``
on the sources that have it (:class:`WorldSource`: a read-only :class:`WorldView` of
every robot's measured state, the robots' names and footprint radii, the obstacles),
then ``reset(h)`` once before a run, then ``step(k, t, x, y, theta, v, omega, force)`` at every
communication point ``t = t0 + k*h`` from the first step after the start delay
(``k = k0``) on, and sends the returned ``(v_ref, omega_ref)`` to the LVCA
filter. ``force`` is the haptic force computed at the previous communication
point, so it is the force the device rendered during ``[t_{k-1}, t_k]``.

Sources (see ``docs/operators.md``), one module each:

- :class:`RecordedSource` (``recorded.py``) replays a CSV ``time,v_ref,omega_ref``
  with zero-order hold or linear interpolation. :func:`write_recorded_csv` writes
  a run's commands in the same format with round-trip float precision, so a
  replay at the same ``h`` reproduces them bit-identically.
- :class:`ScriptedSource` (``scripted.py``) sums constants, steps, ramps and sines
  in time.
- :class:`HumanOperator` (``human.py``) models an operator on a 1-DOF haptic
  handle: intent toward a goal or waypoints, the right-veer habit, the handle held
  through an arm impedance, a reaction delay on perception, and seeded noise. It
  is the readable reference; :func:`human_fleet` (``fleet.py``) steps many of them
  at once in C (``csrc/operators.c``), bit for bit the same.
- :class:`AdversarialSource` (``adversarial.py``) drives at full speed at the nearest robot or
  obstacle, turns toward it when held, spins and reverses at random (seeded) times: built to
  find contacts. It sees the other robots and the obstacles through a :class:`WorldView`
  (``world.py``), given to every source with a ``see(world, row)`` method before the run.
- :class:`LiveSource` (``live.py``) takes a person's commands from an operator
  station, through the board of ``lvca live`` (docs/live.md).

:func:`build_source` (``build.py``) builds any of them from a scenario's
``[robots.operator]`` table and reports every problem at once. :data:`PARAMETERS`
documents every scenario key with its default and unit. ``base.py`` holds the
protocol and what the sources share.
"""
from __future__ import annotations

from .adversarial import MODES, AdversarialParameters, AdversarialSource
from .base import (
    OperatorSource,
    WorldSource,
    _check_step,
    _is_real,
    _nonnegative,
    _param,
    _positive,
    _real,
    _unknown_keys,
    time_tolerance,
    wrap_angle,
)
from .build import LIVE_PARAMETERS, OPERATOR_TYPES, PARAMETERS, SHARED_PARAMETERS, build_source, operator_delayed
from .fleet import _operators, human_fleet, load_compiled
from .human import (
    HANDLE_SUBSTEP,
    HumanOperator,
    HumanParameters,
    _human_parameters_table,
    _is_point,
    _patience,
    _point,
    _points,
    _seed,
    _unblock_max,
)
from .live import LiveSource, live_robots
from .world import STATE_SIGNALS, WorldView
from .recorded import (
    _MAX_CSV_PROBLEMS,
    _RECORDED_PARAMETERS,
    RECORDED_HEADER,
    RecordedSource,
    _parse_recorded_csv,
    read_recorded_csv,
    write_recorded_csv,
)
from .scripted import (
    _SCRIPTED_PARAMETERS,
    COMPONENT_PARAMETERS,
    Component,
    Constant,
    Ramp,
    ScriptedSource,
    Sine,
    Step,
    _compile,
    _evaluate,
    _parse_components,
)

#: The TOML type of the operator (and component) keys whose default does not tell it (None, or a
#: list of points), by (operator type or "any" for the shared keys, key): the rest of the
#: operators' key table beside PARAMETERS, COMPONENT_PARAMETERS and SHARED_PARAMETERS.
PARAMETER_TYPES: dict[tuple[str, str], str] = {
    ("recorded", "file"): "string",
    ("scripted", "v_ref"): "float, component or list of components",
    ("scripted", "omega_ref"): "float, component or list of components",
    ("human", "goal"): "[x, y]",
    ("human", "waypoints"): "list of [x, y]",
    ("any", "delayed"): "bool",
}

__all__ = [
    "OperatorSource",
    "load_compiled",
    "WorldSource",
    "WorldView",
    "STATE_SIGNALS",
    "AdversarialSource",
    "AdversarialParameters",
    "MODES",
    "RecordedSource",
    "ScriptedSource",
    "Constant",
    "Step",
    "Ramp",
    "Sine",
    "HumanParameters",
    "HumanOperator",
    "LiveSource",
    "live_robots",
    "build_source",
    "operator_delayed",
    "read_recorded_csv",
    "write_recorded_csv",
    "wrap_angle",
    "time_tolerance",
    "PARAMETERS",
    "LIVE_PARAMETERS",
    "SHARED_PARAMETERS",
    "OPERATOR_TYPES",
    "COMPONENT_PARAMETERS",
    "PARAMETER_TYPES",
    "RECORDED_HEADER",
    "HANDLE_SUBSTEP",
    "human_fleet",
]
