"""Operator sources built from a scenario's ``[robots.operator]`` table, every problem at once."""
from __future__ import annotations

import dataclasses
import difflib
import pathlib
from typing import Sequence

from orchestrator.errors import Problem

from .adversarial import _ADVERSARIAL_PARAMETERS, AdversarialParameters, AdversarialSource
from .base import OperatorSource, _unknown_keys
from .human import HumanOperator, HumanParameters, _human_parameters_table
from .live import _LIVE_PARAMETERS, LiveSource, _live_problems
from .recorded import _RECORDED_PARAMETERS, RecordedSource, _parse_recorded_csv
from .scripted import _SCRIPTED_PARAMETERS, ScriptedSource, _parse_components

#: Scenario keys of ``[robots.operator]`` per modelled ``type`` (besides ``type``):
#: key -> (default, unit, description). A default of None means required
#: (``goal`` defaults to the robot's goal given by the scenario).
PARAMETERS: dict[str, dict[str, tuple[object, str, str]]] = {
    "recorded": _RECORDED_PARAMETERS,
    "scripted": _SCRIPTED_PARAMETERS,
    "human": _human_parameters_table(),
    "adversarial": _ADVERSARIAL_PARAMETERS,
}
#: The keys of ``type = "live"``: a person at an operator station drives the robot (docs/live.md).
LIVE_PARAMETERS = _LIVE_PARAMETERS
#: Keys every type takes besides its own; a default of None depends on the type.
SHARED_PARAMETERS: dict[str, tuple[object, str, str]] = {
    "delayed": (None, "", "whether the scenario's start_delay holds this operator's commands at 0 "
                          '(false: it acts from t = 0); default true, false for type = "live", whose '
                          "person acts from the start"),
}
#: Every ``type``, in the order of the docs.
OPERATOR_TYPES = (*PARAMETERS, "live")
_TYPES = ", ".join(f'"{t}"' for t in OPERATOR_TYPES[:-1]) + f' or "{OPERATOR_TYPES[-1]}"'


def _own_keys(kind: str) -> dict[str, tuple[object, str, str]]:
    return LIVE_PARAMETERS if kind == "live" else PARAMETERS[kind]


def operator_delayed(spec: dict) -> bool:
    """Whether the start delay holds the commands of the operator of table ``spec`` (checked) at 0."""
    return bool(spec.get("delayed", spec.get("type") != "live"))


def build_source(spec: dict, *, scenario_file: pathlib.Path, key: str, v_max: float,
                 goal_default: Sequence[float] | None = None
                 ) -> tuple[OperatorSource | None, list[Problem]]:
    """Build an operator source from a scenario's ``[robots.operator]`` table.

    Parameters
    ----------
    spec : dict
        The TOML table; ``type`` is ``"recorded"``, ``"scripted"``,
        ``"human"``, ``"adversarial"`` or ``"live"``, the other keys are those of :data:`PARAMETERS`
        (:data:`LIVE_PARAMETERS` for live) and :data:`SHARED_PARAMETERS`.
    scenario_file : pathlib.Path
        The scenario file; relative paths are resolved against its folder.
    key : str
        Dotted key of the table, used in problems (``"robots[2].operator"``).
    v_max : float
        Largest admissible |v| of the robot (m/s).
    goal_default : (float, float), optional
        The robot's goal (m), the default of a human operator's ``goal``.

    Returns
    -------
    source : OperatorSource or None
        The source, or None when there are problems.
    problems : list of Problem
        Every problem found (empty on success).
    """
    scenario_file = pathlib.Path(scenario_file)
    file = str(scenario_file)
    if not isinstance(spec, dict):
        return None, [Problem(file, key, spec, f"must be a table with type = {_TYPES}")]
    kind = spec.get("type")
    rest = {k: v for k, v in spec.items() if k != "type"}
    if not isinstance(kind, str) or kind not in OPERATOR_TYPES:
        close = difflib.get_close_matches(str(kind), list(OPERATOR_TYPES), n=1, cutoff=0.6) if kind else []
        hint = f"; did you mean {close[0]!r}?" if close else ""
        message = ("missing; " if kind is None else "unknown source type; ") + \
            f"set type = {_TYPES}" + hint
        return None, [Problem(file, f"{key}.type", kind, message)]
    problems = _unknown_keys(rest, _own_keys(kind), file, key, SHARED_PARAMETERS)
    rest = {k: v for k, v in rest.items() if k in _own_keys(kind) or k in SHARED_PARAMETERS}
    if not isinstance(rest.pop("delayed", True), bool):
        problems.append(Problem(file, f"{key}.delayed", spec["delayed"], "must be true or false"))
    source: OperatorSource | None = None

    if kind == "recorded":
        interpolation = rest.get("interpolation", "zoh")
        if interpolation not in ("zoh", "linear"):
            problems.append(Problem(file, f"{key}.interpolation", interpolation, 'must be "zoh" or "linear"'))
        path_value = rest.get("file")
        if not isinstance(path_value, str) or not path_value:
            problems.append(Problem(file, f"{key}.file", path_value,
                                    "missing or not a string; give the CSV path relative to the scenario file"))
        elif "\0" in path_value:
            problems.append(Problem(file, f"{key}.file", path_value,
                                    "contains a NUL character, which no file name can hold; give the CSV's path"))
        else:
            csv_path = scenario_file.parent / path_value
            times, v_ref, omega_ref, csv_problems = _parse_recorded_csv(csv_path, f"{key}.file", path_value)
            problems.extend(csv_problems)
            if not problems:
                source = RecordedSource(times, v_ref, omega_ref, interpolation)

    elif kind == "scripted":
        v_parts, p1 = _parse_components(rest.get("v_ref", 0.0), file, f"{key}.v_ref", "m/s")
        w_parts, p2 = _parse_components(rest.get("omega_ref", 0.0), file, f"{key}.omega_ref", "rad/s")
        problems.extend(p1 + p2)
        if not problems:
            source = ScriptedSource(v_parts, w_parts, v_max=v_max)

    elif kind == "adversarial":
        checks = {f.name: f.metadata["check"] for f in dataclasses.fields(AdversarialParameters)}
        for name, value in rest.items():
            message = checks[name](value)
            if message:
                unit = PARAMETERS["adversarial"][name][1]
                problems.append(Problem(file, f"{key}.{name}", value, message + (f" ({unit})" if unit else "")))
        if not problems:
            source = AdversarialSource(AdversarialParameters(**rest), v_max=v_max)

    elif kind == "live":
        for name, message in _live_problems(rest).items():
            problems.append(Problem(file, f"{key}.{name}", rest[name], message))
        if not problems:
            source = LiveSource(v_max, **rest)

    else:
        values = dict(rest)
        if "goal" not in values:
            if goal_default is None:
                problems.append(Problem(file, f"{key}.goal", None,
                                        "missing; give goal = [x, y] (m) here or the robot's goal in the scenario"))
            else:
                values["goal"] = tuple(goal_default)
        checks = {f.name: f.metadata["check"] for f in dataclasses.fields(HumanParameters)}
        for name, value in values.items():
            message = checks[name](value)
            if message:
                unit = PARAMETERS["human"][name][1]
                problems.append(Problem(file, f"{key}.{name}", value,
                                        message + (f" ({unit})" if unit and "(m)" not in message else "")))
        if not problems:
            if "waypoints" in values:
                values["waypoints"] = tuple(tuple(p) for p in values["waypoints"])
            source = HumanOperator(HumanParameters(**values), v_max=v_max)

    return (None, problems) if problems else (source, [])
