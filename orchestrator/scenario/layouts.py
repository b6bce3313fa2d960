"""Starting scenarios for ``lvca new``: robots on the corners of a square, a circle, a grid or at random,
each heading for the point opposite it, written as commented TOML with ``[defaults]``.

Every layout keeps the robots' starts (and so their goals, a point reflection or rotation of them)
at least ``2 * safety_radius + MARGIN`` apart, and refuses a request that cannot, saying what
to change. Lengths in m, times in s, angles in rad.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .fmus import FMUS_PLACEHOLDER
from .keys import FILTER_KEYS, NAME_PATTERN, ROBOT_KEYS, TOP_KEYS, Key
from .toml import toml_value

#: m of clearance between two safety discs at the start, beyond touching
MARGIN = 0.2
#: m by which a distance may fall short of the separation: a suggested size, rounded, must pass
TOL = 1e-9
LAYOUTS = ("corners", "circle", "grid", "random")
OPERATORS = ("human", "scripted")
DEFAULT_FMU = FMUS_PLACEHOLDER + "/2.0/Unicycle.fmu"
#: defaults of the layouts' sizes (m): the paper's 7 m square, and room for a few robots
DEFAULT_SIZE = {"corners": 7.0, "circle": 4.0, "grid": 5.0, "random": 8.0}
#: the option of each layout's size, for messages
SIZE_OPTION = {"corners": "--arena", "circle": "--radius", "grid": "--spacing", "random": "--arena"}
START_DELAY = 1.0
#: fraction of v_max a scripted operator commands
SCRIPTED_SPEED = 0.8


class LayoutError(ValueError):
    """A layout that cannot be built as asked; the message says what to change."""


@dataclass(frozen=True)
class Placement:
    """One robot's start (m) and heading (rad, toward its goal), and its goal (m)."""

    start: tuple[float, float]
    theta: float
    goal: tuple[float, float]

    @property
    def distance(self) -> float:
        """m from start to goal."""
        return math.dist(self.start, self.goal)


#: digits the coordinates are written with (1 µm): readable, and exact in the file
DIGITS = 6


def _round(v: float) -> float:
    return round(v, DIGITS) + 0.0  # + 0.0: no -0.0 in the file


def _place(starts, goals) -> list[Placement]:
    out = []
    for (x, y), (gx, gy) in zip(starts, goals):
        x, y, gx, gy = (_round(v) for v in (x, y, gx, gy))
        theta = math.atan2(gy - y, gx - x) if (gx, gy) != (x, y) else 0.0
        out.append(Placement((float(x), float(y)), theta, (float(gx), float(gy))))
    return out


def nearest(placements: list[Placement]) -> float:
    """m between the two nearest starts (inf for one robot)."""
    starts = [p.start for p in placements]
    return min((math.dist(a, b) for i, a in enumerate(starts) for b in starts[i + 1:]), default=math.inf)


def min_separation(safety_radius: float) -> float:
    """m between two robots' centres at the start: 2 safety radii and :data:`MARGIN`."""
    return 2.0 * safety_radius + MARGIN


def corners(n: int, arena: float, safety_radius: float) -> list[Placement]:
    """Up to 4 robots on the corners of a square of side ``arena`` (counter-clockwise from (+, +),
    as in the paper), each heading for the diagonally opposite corner."""
    if not 1 <= n <= 4:
        raise LayoutError(f"corners holds 1 to 4 robots, not {n}: use --robots 4 or fewer, "
                          "or the circle, grid or random layout")
    need = min_separation(safety_radius)
    if n > 1 and arena < need - TOL:
        raise LayoutError(f"--arena {arena:g} m puts the corners closer than 2 * safety_radius + {MARGIN:g} m "
                          f"= {need:g} m: give --arena {need:g} or more")
    a = arena / 2.0
    starts = [(a, a), (-a, a), (-a, -a), (a, -a)][:n]
    return _place(starts, [(-x, -y) for x, y in starts])


def circle(n: int, radius: float, safety_radius: float) -> list[Placement]:
    """``n`` robots evenly on a circle of ``radius``, each heading for its antipodal point."""
    need = min_separation(safety_radius)
    if n > 1:
        chord = 2.0 * radius * math.sin(math.pi / n)
        if chord < need - TOL:
            fit = _fit_on_circle(radius, need)
            raise LayoutError(f"{n} robots on a circle of --radius {radius:g} m are {chord:.3g} m apart, less than "
                              f"2 * safety_radius + {MARGIN:g} m = {need:g} m: give --radius "
                              f"{_ceil(need / (2.0 * math.sin(math.pi / n)))} or more, or at most {fit} robots")
    angles = [2.0 * math.pi * i / n for i in range(n)]
    starts = [(radius * math.cos(a), radius * math.sin(a)) for a in angles]
    return _place(starts, [(-x, -y) for x, y in starts])


def _fit_on_circle(radius: float, need: float) -> int:
    """The most robots a circle of ``radius`` (m) holds ``need`` (m) apart, at least 1."""
    if need - TOL > 2.0 * radius:
        return 1
    fit = max(2, int(math.pi / math.asin(min(1.0, need / (2.0 * radius)))))
    while fit > 2 and 2.0 * radius * math.sin(math.pi / fit) < need - TOL:  # the quotient's rounding
        fit -= 1
    while 2.0 * radius * math.sin(math.pi / (fit + 1)) >= need - TOL:
        fit += 1
    return fit


def grid_shape(n: int) -> tuple[int, int]:
    """(rows, columns) of the grid of ``n`` robots: as square as can be, filled row by row."""
    cols = math.ceil(math.sqrt(n))
    return math.ceil(n / cols), cols


def grid(n: int, spacing: float, safety_radius: float) -> list[Placement]:
    """``n`` robots on a grid of ``spacing`` centred on the origin, filled row by row; each heads for
    its start's reflection through the centre (the centre robot of an odd grid stays put)."""
    need = min_separation(safety_radius)
    if n > 1 and spacing < need - TOL:
        raise LayoutError(f"--spacing {spacing:g} m is less than 2 * safety_radius + {MARGIN:g} m = {need:g} m: "
                          f"give --spacing {need:g} or more")
    rows, cols = grid_shape(n)
    starts = [((c - (cols - 1) / 2.0) * spacing, ((rows - 1) / 2.0 - r) * spacing)
              for r in range(rows) for c in range(cols)][:n]
    return _place(starts, [(-x, -y) for x, y in starts])


def random_layout(n: int, arena: float, safety_radius: float, seed: int) -> list[Placement]:
    """``n`` robots at seeded random points of the square of side ``arena`` centred on the origin,
    each heading for its start's reflection through the centre (also in the square)."""
    import numpy as np

    need = min_separation(safety_radius)
    rng = np.random.default_rng(seed)
    half = arena / 2.0
    starts: list[tuple[float, float]] = []
    for x, y in rng.uniform(-half, half, (500 * n, 2)).tolist():
        x, y = _round(x), _round(y)  # checked as written
        if all(math.dist((x, y), s) >= need - TOL for s in starts):
            starts.append((x, y))
            if len(starts) == n:
                break
    if len(starts) < n:
        rows, cols = grid_shape(n)
        raise LayoutError(f"could not place {n} robots {need:g} m apart (2 * safety_radius + {MARGIN:g} m) "
                          f"in an --arena of {arena:g} m (seed {seed}): give a larger --arena "
                          f"({_ceil(1.5 * max(rows, cols) * need)} m leaves room), fewer robots, or another --seed")
    return _place(starts, [(-x, -y) for x, y in starts])


def _ceil(x: float) -> str:
    """``x`` rounded up to 0.1, for a message."""
    return f"{math.ceil(x * 10 - 1e-9) / 10:g}"


def place(layout: str, n: int, size: float | None = None, *, safety_radius: float = ROBOT_KEYS["safety_radius"].default,
          seed: int = 1) -> list[Placement]:
    """The placements of ``layout`` (one of :data:`LAYOUTS`) for ``n`` robots; ``size`` (m) is the
    square's side (corners, random), the radius (circle) or the spacing (grid)."""
    if n < 1:
        raise LayoutError(f"--robots must be at least 1, not {n}")
    size = DEFAULT_SIZE[layout] if size is None else float(size)
    if not (math.isfinite(size) and size > 0):
        raise LayoutError(f"{SIZE_OPTION[layout]} must be a positive number of m, not {size:g}")
    if not (math.isfinite(safety_radius) and safety_radius > 0):
        raise LayoutError(f"--safety-radius must be a positive number of m, not {safety_radius:g}")
    if layout == "corners":
        return corners(n, size, safety_radius)
    if layout == "circle":
        return circle(n, size, safety_radius)
    if layout == "grid":
        return grid(n, size, safety_radius)
    if layout == "random":
        return random_layout(n, size, safety_radius, seed)
    raise LayoutError(f"unknown layout {layout!r}; choose one of {', '.join(LAYOUTS)}")


# --------------------------------------------------------------------------
# The scenario text
# --------------------------------------------------------------------------

def _comment(key: Key) -> str:
    """A key's unit and the first clause of its meaning, as a TOML comment."""
    meaning = key.doc.split(";")[0]
    return f"  # {key.unit}, {meaning}" if key.unit else f"  # {meaning}"


def _line(name: str, value, key: Key | None = None) -> str:
    return f"{name} = {toml_value(value)}" + (_comment(key) if key else "")


def scenario_text(layout: str, placements: list[Placement], *, name: str, command: str,
                  fmu: str = DEFAULT_FMU, operator: str = "human",
                  safety_radius: float = ROBOT_KEYS["safety_radius"].default, plant=None) -> str:
    """A commented scenario TOML for ``placements``: shared robot keys in ``[defaults]``, each
    robot's name, goal, initial pose and operator in its ``[[robots]]`` table.

    ``plant`` is what was read from the FMU (an ``orchestrator.fmu.onboard.Proposal``: its
    ``ports``, ``missing``, ``start``, ``start_missing``, ``known_start``), None for the
    project's Unicycle: its port mapping goes into ``[defaults.ports]``, its start parameters
    into ``start_parameters`` and each robot's pose into them, in the FMU's units; what it
    could not tell is a ``# FILL IN`` comment saying what to give."""
    if operator not in OPERATORS:
        raise LayoutError(f"--operator must be one of {', '.join(OPERATORS)}, not {operator!r}")
    if not NAME_PATTERN.fullmatch(name):
        raise LayoutError(f"--name {name!r} must be a plain folder name (letters, digits, _ - . +; "
                          "not starting with . or -)")
    v_max = ROBOT_KEYS["v_max"].default
    footprint = min(ROBOT_KEYS["footprint_radius"].default, safety_radius)
    speed = SCRIPTED_SPEED * v_max
    longest = max(p.distance for p in placements)
    t_end = float(math.ceil(START_DELAY + 1.5 * longest / speed + 10.0))
    n = len(placements)
    goals = "the diagonally opposite corner" if layout == "corners" else \
        "the antipodal point" if layout == "circle" else "its start's reflection through the centre"
    lines = [
        f"# Written by `{command}`:",
        f"# {n} robot{'s' if n != 1 else ''}, {layout} layout, each heading for {goals}.",
        "# Every key, its unit and default: docs/scenario.md. Run it with `lvca run FILE`.",
        _line("name", name, TOP_KEYS["name"]),
        _line("description", f"{n} robot{'s' if n != 1 else ''}, {layout} layout, {operator} operator"
                             f"{'s' if n != 1 else ''}"),
        _line("h", TOP_KEYS["h"].default, TOP_KEYS["h"]),
        _line("t_end", t_end, TOP_KEYS["t_end"]),
        _line("start_delay", START_DELAY, TOP_KEYS["start_delay"]),
        _line("goal_tolerance", TOP_KEYS["goal_tolerance"].default, TOP_KEYS["goal_tolerance"]),
        "",
        "[filter]",
        *(_line(k, FILTER_KEYS[k].default, FILTER_KEYS[k]) for k in ("method", "tau", "k_v")),
        "",
        "# Every robot takes these keys unless it gives its own; parameters, ports and operator",
        "# merge key by key (a robot's [robots.parameters] adds to [defaults.parameters]).",
        "[defaults]",
        _line("fmu", fmu, ROBOT_KEYS["fmu"]),
        _line("safety_radius", float(safety_radius), ROBOT_KEYS["safety_radius"]),
        _line("footprint_radius", float(footprint), ROBOT_KEYS["footprint_radius"]),
        _line("v_max", v_max, ROBOT_KEYS["v_max"]),
        *_plant_lines(plant),
        "[defaults.operator]",
        _line("type", operator),
    ]
    if operator == "human":
        lines.append("# the human-operator model heads for the robot's goal; its keys: docs/scenario.md")
    else:
        lines += [f"# each robot ramps up to {speed:g} m/s, drives straight at its goal and ramps down there;",
                  "# it does not steer, so where paths cross LVCA slows robots that may then block each other"]
    start = plant.start if plant is not None else None
    for i, p in enumerate(placements):
        first = i == 0  # the comments once, for the first robot
        lines += ["", "[[robots]]", _line("name", f"robot{i + 1}"),
                  _line("goal", list(p.goal), ROBOT_KEYS["goal"] if first else None),
                  *_pose_lines(p, start, first, plant is not None),
                  "[robots.operator]"]
        if operator == "human":
            lines.append(_line("seed", i + 1))
        else:
            lines.append(_line("v_ref", _scripted_v_ref(p.distance, speed)))
    return "\n".join(lines) + "\n"


def _plant_lines(plant) -> list[str]:
    """``[defaults]``'s start_parameters and ``[defaults.ports]`` for a plant read from its FMU."""
    if plant is None:
        return ["# [defaults.ports]  # role = \"FMU variable\" when your plant names them otherwise"]
    lines = []
    if plant.start is not None and not plant.known_start:
        table = ", ".join(f"{role} = {toml_value(port.variable)}" for role, port in plant.start.items())
        units = ", ".join(f"{port.variable} x {port.scale:.10g} = {role} in {'rad' if role == 'theta' else 'm'}"
                          for role, port in plant.start.items() if port.scale != 1.0)
        lines += ["# the FMU parameters of the start pose; each robot's values are in the FMU's units"
                  + (f" ({units})" if units else ""),
                  f"start_parameters = {{ {table} }}"]
    elif plant.start is None:
        lines += ["# FILL IN: start_parameters = { x = \"...\", y = \"...\", theta = \"...\" }, the FMU parameters",
                  "# of the start pose, and each robot's values of them in [robots.parameters] (the FMU's units):"]
        lines += [f"#   {m}" for m in plant.start_missing]
    lines += ["# the FMU's variable of each role, found by name and unit (`lvca fmu info FMU` lists them)",
              "[defaults.ports]"]
    for role, variable in plant.ports.items():
        if variable is False:
            lines.append(f"{role} = false  # the FMU has no {role} output: estimated from theta")
        elif variable:
            lines.append(_line(role, variable))
    for role, why in plant.missing.items():
        lines.append(f"# FILL IN: {role} = \"<variable>\"  # {why}")
    return lines


def _fmu_value(value: float, scale: float) -> float:
    """A value in SI as the FMU's unit gives it (value_FMU = value_SI / scale), to 12 digits."""
    return value if scale == 1.0 else float(f"{value / scale:.12g}")


def _pose_lines(p: Placement, start, first: bool, read: bool) -> list[str]:
    """A robot's ``[robots.parameters]``: its start pose in the start parameters."""
    if start is None and read:
        return ["[robots.parameters]" + ("  # FILL IN the start pose's parameters (see [defaults])" if first else ""),
                f"# x = {toml_value(p.start[0])} m, y = {toml_value(p.start[1])} m, "
                f"theta = {toml_value(p.theta)} rad (facing the goal)"]
    if start is None or (read and [q.variable for q in start.values()] == ["x0", "y0", "theta0"]):
        return ["[robots.parameters]" + ("  # the initial pose, facing the goal: x0, y0 in m, theta0 in rad "
                                         "(the names of the project's plants)" if first else ""),
                _line("x0", p.start[0]), _line("y0", p.start[1]), _line("theta0", p.theta)]
    names = ", ".join(q.variable for q in start.values())
    return ["[robots.parameters]" + (f"  # the initial pose, facing the goal: {names} in the FMU's units"
                                     if first else ""),
            *(_line(q.variable, _fmu_value(v, q.scale)) for q, v in zip(start.values(), (*p.start, p.theta)))]


def _scripted_v_ref(distance: float, speed: float) -> list[dict] | float:
    """A ramp up to ``speed`` (m/s) over 1 s from the start delay, and one down over 1 s that ends the
    open-loop travel at ``distance`` (m): the two ramps' difference integrates to it."""
    if distance == 0.0:
        return 0.0
    stop = _round(START_DELAY + distance / speed)
    return [{"type": "ramp", "t_start": START_DELAY, "t_end": START_DELAY + 1.0, "value": speed},
            {"type": "ramp", "t_start": stop, "t_end": stop + 1.0, "value": -speed}]
