"""The ``[randomize]`` table of a sweep config: what each episode of a scenario sweep draws anew.

Keys (lengths in m, angles in rad)::

    [randomize]
    start_jitter = 0.3          # each start moves uniformly within this distance (m)
    start_region = { x = [-3, 3], y = [-3, 3] }   # or: each start drawn uniformly here
    heading_jitter = 0.2        # each initial heading turns by up to this (rad)
    goal_jitter = 0.3           # each goal moves uniformly within this distance (m)
    goal_region = { x = [..], y = [..] }          # or: each goal drawn uniformly here
    operator_seed = true        # a new noise seed per human operator and episode
    operator_type = "adversarial"   # or: every robot an adversarial operator, seeded per episode
    [randomize.operator]        # human-operator parameter ranges (as [operator])
    veer_max = [0.4, 1.0]
    [randomize.filter]          # one draw per episode, for every robot
    tau = [2.0, 8.0]            # s
    k_v = [10.0, 40.0]          # N*s/m
    safety_radius = [0.4, 0.6]  # m
    [randomize.start_parameters]   # the FMU parameters that hold a start, if not known
    x = "x0"                    # or { variable = "x0", scale = 1.0 } (value_SI = scale * value_FMU)
    y = "y0"
    theta = "theta0"
    [randomize.start_parameters.robot2]   # the same for one robot
    theta = { variable = "start_heading", scale = 0.017453292519943295 }

Only ``filter`` and ``operator_type`` apply to the random arena too (its starts, goals, headings
and seeds are always drawn). ``operator_type = "adversarial"`` (``lvca sweep --operator
adversarial``) gives every robot of every episode an adversarial operator (docs/operators.md)
whose ``seed`` is drawn per episode and robot, in place of its own operator or the arena's
human model; it takes no operator ranges and no ``operator_seed``.

Checked here: the shapes and ranges; what needs the scenario's robots (their FMUs'
parameters, feasible starts) is checked by :mod:`.fleet`.
"""
from __future__ import annotations

import math

from ..errors import Problem
from ..scenario.keys import did_you_mean

#: Key -> (unit, what it is), as listed in docs/sweep.md.
RANDOMIZE_KEYS = {
    "start_jitter": ("m", "each start moves uniformly within this distance"),
    "start_region": ("m", "each start drawn uniformly in {x = [low, high], y = [low, high]}"),
    "heading_jitter": ("rad", "each initial heading turns uniformly by up to this"),
    "goal_jitter": ("m", "each goal moves uniformly within this distance"),
    "goal_region": ("m", "each goal drawn uniformly in {x = [low, high], y = [low, high]}"),
    "operator_seed": ("", "true: a new noise seed per human operator and episode"),
    "operator_type": ("", '"adversarial": every robot an adversarial operator with a seed drawn per episode '
                          "and robot (lvca sweep --operator adversarial)"),
    "operator": ("", "human-operator parameter ranges, name = [low, high]"),
    "filter": ("", "filter parameter ranges, one draw per episode: tau, k_v, safety_radius"),
    "start_parameters": ("", "the FMU parameters holding a robot's start x, y, theta"),
}
#: Keys that only a scenario sweep has: an arena draws every start, goal, heading and seed.
SCENARIO_ONLY = ("start_jitter", "start_region", "heading_jitter", "goal_jitter", "goal_region",
                 "operator_seed", "start_parameters")
#: Filter parameters a sweep can draw: name -> (unit, lowest value, whether the lowest is allowed).
FILTER_RANGES = {"tau": ("s", 0.0, False), "k_v": ("N*s/m", 0.0, True), "safety_radius": ("m", 0.0, False)}
#: The operator types a sweep can give every robot (``operator_type``), each seeded per episode.
DRAWN_OPERATOR_TYPES = ("adversarial",)
#: The pose roles a start has: x, y (m) and theta (rad).
START_ROLES = ("x", "y", "theta")
_KEY = "randomize"


def to_range(value):
    """``[low, high]`` as a tuple of floats, one number as ``(v, v)``; anything else as given."""
    if _number(value):
        return float(value), float(value)
    if isinstance(value, (list, tuple)):
        return tuple(float(v) if _number(v) else v for v in value)
    return value


def normalize_randomize(table) -> tuple[object, dict | None]:
    """``table`` with ranges as tuples and numbers as floats, and its ``operator`` ranges apart
    (None when it has none). A malformed table is returned as it is, for the problems to name."""
    if not isinstance(table, dict):
        return table, None
    out = dict(table)
    operator = out.pop("operator", None)
    for key in ("start_jitter", "goal_jitter", "heading_jitter"):
        if _number(out.get(key)):
            out[key] = float(out[key])
    for key in ("start_region", "goal_region"):
        if isinstance(out.get(key), dict):
            out[key] = {k: to_range(v) for k, v in out[key].items()}
    if isinstance(out.get("filter"), dict):
        out["filter"] = {k: to_range(v) if k in FILTER_RANGES else v for k, v in out["filter"].items()}
    return out, operator


def range_problems(bounds, file: str, key: str, fixed_inf: bool = False) -> list[Problem]:
    """Problems of a ``[low, high]`` range of finite numbers; with ``fixed_inf`` one infinite
    number is allowed too, as a fixed value (an operator's ``patience = inf``)."""
    if (fixed_inf and isinstance(bounds, (tuple, list)) and len(bounds) == 2 and _number(bounds[0])
            and math.isinf(bounds[0]) and bounds[0] == bounds[1]):
        return []
    if (not isinstance(bounds, (tuple, list)) or len(bounds) != 2
            or not all(_number(b) and math.isfinite(b) for b in bounds)):
        return [Problem(file, key, shown(bounds), "must be [low, high] (finite numbers) or one number"
                        + (" (inf only alone, as a fixed value)" if fixed_inf else ""))]
    if bounds[0] > bounds[1]:
        return [Problem(file, key, list(bounds), "low is above high")]
    return []


def unknown(file: str, key: str, value, known, message: str, listing: str = "the keys") -> Problem:
    """A problem for ``key`` (dotted; its last part is looked up in ``known``), with the
    closest known name as a hint, else the list of them."""
    hint = did_you_mean(key.rsplit(".", 1)[-1], known, f"{listing} are {sorted(known)}")
    return Problem(file, key, shown(value), f"{message}; {hint}")


def randomize_problems(r, file: str, scenario: bool) -> list[Problem]:
    """Every problem of a normalised ``[randomize]`` table that needs no scenario to see."""
    if not isinstance(r, dict):
        return [Problem(file, _KEY, r, "must be a table: [randomize] start_jitter = 0.3 ...")]
    p: list[Problem] = []
    for key, value in r.items():
        if key not in RANDOMIZE_KEYS:
            p.append(unknown(file, f"{_KEY}.{key}", value, RANDOMIZE_KEYS, "unknown key"))
        elif key in SCENARIO_ONLY and not scenario:
            p.append(Problem(file, f"{_KEY}.{key}", shown(value),
                             "only with --scenario: a random arena draws every start, goal, heading and "
                             "noise seed itself"))
    for key in ("start_jitter", "goal_jitter", "heading_jitter"):
        if key in r and not (_number(r[key]) and 0 <= r[key] < math.inf):
            p.append(Problem(file, f"{_KEY}.{key}", r[key], f"must be a finite number >= 0 ({RANDOMIZE_KEYS[key][0]})"))
    if _number(r.get("heading_jitter")) and r["heading_jitter"] > math.pi:
        p.append(Problem(file, f"{_KEY}.heading_jitter", r["heading_jitter"], "must be <= pi (rad)"))
    for what in ("start", "goal"):
        region = f"{what}_region"
        if region in r:
            p += _region_problems(r[region], file, f"{_KEY}.{region}")
            if f"{what}_jitter" in r:
                p.append(Problem(file, f"{_KEY}.{region}", shown(r[region]),
                                 f"give {what}_region or {what}_jitter, not both"))
    if "operator_seed" in r and not isinstance(r["operator_seed"], bool):
        p.append(Problem(file, f"{_KEY}.operator_seed", r["operator_seed"], "must be true or false"))
    if "operator_type" in r:
        kind = r["operator_type"]
        if not isinstance(kind, str) or kind not in DRAWN_OPERATOR_TYPES:
            hint = did_you_mean(kind, DRAWN_OPERATOR_TYPES, "give " + " or ".join(
                f'"{t}"' for t in DRAWN_OPERATOR_TYPES))
            p.append(Problem(file, f"{_KEY}.operator_type", shown(kind),
                             f"not an operator type a sweep gives every robot; {hint}"))
        elif r.get("operator_seed"):
            p.append(Problem(file, f"{_KEY}.operator_seed", True,
                             f'an operator_type = "{kind}" sweep draws every robot\'s seed per episode anyway; '
                             "drop operator_seed"))
    if "filter" in r:
        p += ranges_problems(r["filter"], file, f"{_KEY}.filter", FILTER_RANGES,
                             "not a filter parameter a sweep draws", _filter_bound)
    if "start_parameters" in r:
        p += start_parameter_problems(r["start_parameters"], file)
    return p


def _region_problems(region, file: str, key: str) -> list[Problem]:
    if not isinstance(region, dict) or set(region) != {"x", "y"}:
        return [Problem(file, key, shown(region), "must be { x = [low, high], y = [low, high] } (m)")]
    return [q for axis in ("x", "y") for q in range_problems(region[axis], file, f"{key}.{axis}")]


def ranges_problems(table, file: str, key: str, known, what: str, check) -> list[Problem]:
    """Problems of a table of ``name = [low, high]``: a name not in ``known`` (``what`` it is not),
    a malformed range, and each bound for which ``check(name, bound)`` gives a message."""
    if not isinstance(table, dict):
        return [Problem(file, key, shown(table), f"must be a table: [{key}] name = [low, high]")]
    p: list[Problem] = []
    for name, bounds in table.items():
        if name not in known:
            p.append(unknown(file, f"{key}.{name}", bounds, known, what, "the parameters"))
            continue
        found = range_problems(bounds, file, f"{key}.{name}", fixed_inf=True)
        if found:
            p += found
            continue
        for b in dict.fromkeys(bounds):
            message = check(name, float(b))
            if message:
                p.append(Problem(file, f"{key}.{name}", b, message))
    return p


def _filter_bound(name: str, value: float) -> str | None:
    unit, lowest, inclusive = FILTER_RANGES[name]
    if value < lowest or (value == lowest and not inclusive):
        return f"must be {'>=' if inclusive else '>'} {lowest:g} {unit}"
    return None


def start_parameter_problems(table, file: str) -> list[Problem]:
    """Problems of the shape of ``[randomize.start_parameters]`` (robot names are checked with the fleet)."""
    key = f"{_KEY}.start_parameters"
    if not isinstance(table, dict):
        return [Problem(file, key, table, 'must be a table: [randomize.start_parameters] x = "x0" ...')]
    p: list[Problem] = []
    for name, value in table.items():
        if name in START_ROLES:
            p += _spec_problems(value, file, f"{key}.{name}")
        elif isinstance(value, dict):
            for role, spec in value.items():
                if role in START_ROLES:
                    p += _spec_problems(spec, file, f"{key}.{name}.{role}")
                else:
                    p.append(Problem(file, f"{key}.{name}.{role}", shown(spec),
                                     f"unknown role; the roles of a start are {list(START_ROLES)}"))
        else:
            p.append(Problem(file, f"{key}.{name}", shown(value),
                             f"not a role of a start ({list(START_ROLES)}) nor a robot's table of them"))
    return p


def _spec_problems(spec, file: str, key: str) -> list[Problem]:
    if isinstance(spec, str) and spec:
        return []
    if isinstance(spec, dict) and isinstance(spec.get("variable"), str) and set(spec) <= {"variable", "scale"}:
        scale = spec.get("scale", 1.0)
        if _number(scale) and math.isfinite(scale) and scale != 0:
            return []
        return [Problem(file, f"{key}.scale", scale, "must be a finite non-zero number (value_SI = scale * value_FMU)")]
    return [Problem(file, key, shown(spec), 'must be "parameter" or { variable = "parameter", scale = 1.0 }')]


def start_spec(spec) -> tuple[str, float | None]:
    """A checked start-parameter spec as (parameter name, scale or None for the FMU's unit)."""
    if isinstance(spec, str):
        return spec, None
    return spec["variable"], (float(spec["scale"]) if "scale" in spec else None)


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)


def shown(value):
    """A value for a message: tuples as the lists the file had."""
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, dict):
        return {k: shown(v) for k, v in value.items()}
    return value
