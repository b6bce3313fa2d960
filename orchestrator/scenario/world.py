"""The static world of a scenario: its ``[[obstacles]]`` and its ``arena``.

Each ``[[obstacles]]`` entry is one shape, in m: a circle (``center``, ``radius``), a line
segment (``a``, ``b``) or a closed polygon (``points``, filled: a robot inside it is inside the
obstacle). ``arena = { x = [x_min, x_max], y = [y_min, y_max], walls = true }`` is the
rectangle the robots move in; with ``walls`` its four edges are walls (segments named
``arena.left``, ``arena.right``, ``arena.bottom``, ``arena.top``).

:func:`parse_world` validates both (a degenerate segment, a polygon of fewer than 3 points or
crossing itself, a robot whose footprint overlaps an obstacle at its start or at its goal are
refused, naming the entry); :class:`World` holds the shapes, their ``lvca.Obstacles`` and the
footprint clearances (:meth:`World.distances`) the summary and the figures use.
:func:`read_world` reads the world of a run folder's ``scenario.toml`` without loading the rest.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import lvca
from lvca.obstacles import MIN_SEGMENT

from .keys import Key
from .plant import KNOWN_START_PARAMETERS

#: largest |coordinate| (m) of a start, a goal, an obstacle or the arena: far beyond any arena,
#: and small enough that squared distances cannot overflow (1e308 gave NaN distances, so no overlap)
COORDINATE_LIMIT = 1e6
POINT = f"must be [x, y] in m, each within ±{COORDINATE_LIMIT:g} m"

#: Keys of an ``[[obstacles]]`` entry; a circle, a segment and a polygon take different ones.
OBSTACLE_KEYS: dict[str, Key] = {
    "name": Key(None, "", "string", "how messages, the summary and the stall flag name it, unique; "
                                    "default: obstacles[i]"),
    "center": Key(None, "m", "[x, y]", "a circle's centre (with radius)"),
    "radius": Key(None, "m", "float", "a circle's radius, > 0 (with center)"),
    "a": Key(None, "m", "[x, y]", "a line segment's first end (with b)"),
    "b": Key(None, "m", "[x, y]", "a line segment's second end, != a (with a)"),
    "points": Key(None, "m", "list of [x, y]", "a closed polygon's corners in order, at least 3, edges not "
                                               "crossing; the last joins the first; filled"),
}
#: Which keys make each kind of obstacle.
SHAPE_KEYS = {"circle": ("center", "radius"), "segment": ("a", "b"), "polygon": ("points",)}

#: Keys of the ``arena`` table.
ARENA_KEYS: dict[str, Key] = {
    "x": Key(None, "m", "[min, max]", "the arena's extent in x, min < max; required"),
    "y": Key(None, "m", "[min, max]", "the arena's extent in y, min < max; required"),
    "walls": Key(False, "", "bool", "true: its four edges are walls (obstacles arena.left, arena.right, "
                                    "arena.bottom, arena.top) and every robot starts inside it"),
}
WALL_NAMES = ("arena.left", "arena.right", "arena.bottom", "arena.top")


@dataclass(frozen=True)
class Shape:
    """One obstacle: ``kind`` circle | segment | polygon | wall, its ``name``, and its
    geometry in m: ``points`` (a segment's or a wall's two ends, a polygon's corners, a
    circle's centre) and ``radius`` (circles only, else 0)."""

    name: str
    kind: str
    points: tuple[tuple[float, float], ...]
    radius: float = 0.0


@dataclass(frozen=True)
class Arena:
    """The rectangle ``x`` = (min, max), ``y`` = (min, max) in m; ``walls``: its edges are walls."""

    x: tuple[float, float]
    y: tuple[float, float]
    walls: bool = False

    def wall_shapes(self) -> tuple[Shape, ...]:
        (x0, x1), (y0, y1) = self.x, self.y
        ends = (((x0, y0), (x0, y1)), ((x1, y0), (x1, y1)), ((x0, y0), (x1, y0)), ((x0, y1), (x1, y1)))
        return tuple(Shape(n, "wall", e) for n, e in zip(WALL_NAMES, ends))

    def contains(self, p) -> bool:
        """Whether the point ``p`` (m) is inside (or on an edge)."""
        return self.x[0] <= p[0] <= self.x[1] and self.y[0] <= p[1] <= self.y[1]


@dataclass(frozen=True)
class World:
    """The obstacles (walls included, after the entries) and the arena (None without one)."""

    shapes: tuple[Shape, ...] = ()
    arena: Arena | None = None
    obstacles: lvca.Obstacles = field(init=False, repr=False)

    def __post_init__(self):
        circles = [s for s in self.shapes if s.kind == "circle"]
        segments = [s for s in self.shapes if s.kind in ("segment", "wall")]
        polygons = [s for s in self.shapes if s.kind == "polygon"]
        obstacles = lvca.Obstacles.from_shapes(
            [(s.points[0], s.radius) for s in circles], [s.points for s in segments], [s.points for s in polygons],
            [s.name for s in circles + segments + polygons])
        object.__setattr__(self, "obstacles", obstacles)

    @property
    def names(self) -> list[str]:
        return [s.name for s in self.shapes]

    def __len__(self) -> int:
        return len(self.shapes)

    def entry_name(self, label: str) -> str:
        """The obstacle an ``lvca.Obstacles`` label belongs to (a polygon's ``P.edge[i]`` is ``P``)."""
        head, dot, _ = label.rpartition(".edge[")
        return head if dot and head in self.names else label

    def distances(self, points) -> np.ndarray:
        """Signed distance (m) from each point (n, 2) to each shape, shape (n, len(self)):
        negative inside a circle or a polygon (by how deep), a segment or a wall is thin.
        A robot's footprint clearance is this minus its footprint radius."""
        P = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out = np.empty((len(P), len(self.shapes)))
        for k, s in enumerate(self.shapes):
            if s.kind == "circle":
                out[:, k] = np.hypot(P[:, 0] - s.points[0][0], P[:, 1] - s.points[0][1]) - s.radius
            else:
                d = _segment_distance(P, _edges(s)).min(axis=1)
                out[:, k] = np.where(_inside(P, np.array(s.points)), -d, d) if s.kind == "polygon" else d
        return out

    def nearest_points(self, point) -> np.ndarray:
        """The point (m) of each shape nearest to ``point`` (2,), shape (len(self), 2)."""
        p = np.asarray(point, dtype=np.float64)
        out = np.empty((len(self.shapes), 2))
        for k, s in enumerate(self.shapes):
            if s.kind == "circle":
                c = np.array(s.points[0])
                norm = math.hypot(*(p - c))
                out[k] = c + ((p - c) / norm * s.radius if norm > 0 else (s.radius, 0.0))
                continue
            q = _segment_nearest(p[None], _edges(s))[0]
            out[k] = q[np.argmin(np.hypot(*(q - p).T))]
        return out


def _edges(s: Shape) -> np.ndarray:
    """(m, 2, 2): a segment's or a wall's one edge, or a polygon's edges, the last closing it."""
    pts = np.array(s.points)
    return np.stack([pts, np.roll(pts, -1, axis=0)], axis=1) if s.kind == "polygon" else pts[None]


def _segment_nearest(P: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """(n, m, 2): the nearest point of each of m segments ``ends`` (m, 2, 2) to each point (n, 2)."""
    a, b = ends[:, 0], ends[:, 1]
    ab = b - a
    length2 = np.maximum((ab * ab).sum(-1), np.finfo(float).tiny)  # a segment shorter than 1e-154 m: its end
    t = np.clip(((P[:, None, :] - a[None]) * ab[None]).sum(-1) / length2[None], 0.0, 1.0)
    return a[None] + t[..., None] * ab[None]


def _segment_distance(P: np.ndarray, ends: np.ndarray) -> np.ndarray:
    q = _segment_nearest(P, ends)
    return np.hypot(P[:, None, 0] - q[..., 0], P[:, None, 1] - q[..., 1])


def _inside(P: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd rule: whether each point (n, 2) is inside the closed polygon (k, 2)."""
    x, y = P[:, 0:1], P[:, 1:2]
    xa, ya = poly[None, :, 0], poly[None, :, 1]
    xb, yb = np.roll(poly[:, 0], -1)[None], np.roll(poly[:, 1], -1)[None]
    crosses = (ya > y) != (yb > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = xa + (y - ya) * (xb - xa) / (yb - ya)
    return (crosses & (x < xc)).sum(axis=1) % 2 == 1


def _orient(p, q, r) -> float:
    return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])


def _on_segment(p, q, r) -> bool:
    """Whether r, collinear with p and q, lies on the segment pq."""
    return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(p[1], q[1])


def _segments_meet(p1, p2, p3, p4) -> bool:
    """Whether the closed segments p1p2 and p3p4 share a point."""
    d1, d2, d3, d4 = _orient(p3, p4, p1), _orient(p3, p4, p2), _orient(p1, p2, p3), _orient(p1, p2, p4)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and 0 not in (d1, d2, d3, d4):
        return True
    return ((d1 == 0 and _on_segment(p3, p4, p1)) or (d2 == 0 and _on_segment(p3, p4, p2))
            or (d3 == 0 and _on_segment(p1, p2, p3)) or (d4 == 0 and _on_segment(p1, p2, p4)))


def polygon_crossing(points) -> tuple[int, int] | None:
    """The first pair of edges (i, j) of the closed polygon that cross or touch other than at
    their shared corner (edge i joins corner i to corner i+1), or None for a simple polygon."""
    n = len(points)
    edges = [(points[i], points[(i + 1) % n]) for i in range(n)]
    for i, (a, b) in enumerate(edges):
        if a == b:  # a repeated corner: an edge of length 0 touches its neighbours
            return tuple(sorted((i, (i + 1) % n)))
    for i in range(n):
        for j in range(i + 1, n):
            adjacent = j == i + 1 or (i == 0 and j == n - 1)
            if not adjacent:
                if _segments_meet(*edges[i], *edges[j]):
                    return i, j
                continue
            # adjacent edges share one corner; they may not fold back over each other
            (a, b), (c, d) = edges[i], edges[j]
            shared, u, w = (b, a, d) if j == i + 1 else (a, b, c)
            if _orient(shared, u, w) == 0 and (u[0] - shared[0]) * (w[0] - shared[0]) + \
                    (u[1] - shared[1]) * (w[1] - shared[1]) > 0:
                return i, j
    return None


def in_range(value) -> bool:
    """Whether ``value`` is a coordinate (m) the geometry can square without overflow."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) <= COORDINATE_LIMIT


def _point(value) -> tuple[float, float] | None:
    if isinstance(value, list) and len(value) == 2 and all(in_range(v) for v in value):
        return float(value[0]), float(value[1])
    return None


def _interval(value) -> tuple[float, float] | None:
    p = _point(value)
    return p if p is not None and p[0] < p[1] else None


def parse_world(raw: dict, c) -> World:
    """The world of a scenario's top-level table ``raw``; problems go to ``c.add(key, value, message)``."""
    arena = _arena(raw.get("arena"), c) if "arena" in raw else None
    items = raw.get("obstacles", [])
    shapes: list[Shape] = []
    if not isinstance(items, list):
        c.add("obstacles", items, "must be an array of tables: [[obstacles]] with center and radius, a and b, "
                                  "or points")
        items = []
    seen = set(WALL_NAMES) if arena is not None and arena.walls else set()
    for i, entry in enumerate(items):
        shape = _shape(entry, i, seen, c)
        if shape is not None:
            shapes.append(shape)
    if arena is not None and arena.walls:
        shapes.extend(arena.wall_shapes())
    return World(tuple(shapes), arena)


def _arena(table, c) -> Arena | None:
    if not isinstance(table, dict):
        c.add("arena", table, "must be a table, e.g. arena = { x = [-4, 4], y = [-4, 4], walls = true } (m)")
        return None
    c.unknown(table, ARENA_KEYS, "arena.")
    x, y = _interval(table.get("x")), _interval(table.get("y"))
    for key, value in (("x", x), ("y", y)):
        if value is None:
            c.add(f"arena.{key}", table.get(key), f"must be [{key}_min, {key}_max] in m with {key}_min < {key}_max, "
                                               f"within ±{COORDINATE_LIMIT:g} m")
    walls = table.get("walls", ARENA_KEYS["walls"].default)
    if not isinstance(walls, bool):
        c.add("arena.walls", walls, "must be true or false")
        walls = False
    return None if x is None or y is None else Arena(x, y, walls)


def _shape(entry, i: int, seen: set[str], c) -> Shape | None:
    p = f"obstacles[{i}]"
    if not isinstance(entry, dict):
        c.add(p, entry, "must be a table: [[obstacles]] with center and radius, a and b, or points")
        return None
    c.unknown(entry, OBSTACLE_KEYS, p + ".")
    name = entry.get("name", p)
    if not isinstance(name, str) or not name:
        c.add(p + ".name", name, "must be a non-empty string")
        name = p
    elif name in seen:
        c.add(p + ".name", name, "is the name of another obstacle (or of an arena wall); give each its own")
    seen.add(name)
    kinds = [k for k, keys in SHAPE_KEYS.items() if any(key in entry for key in keys)]
    if len(kinds) != 1:
        c.add(p, entry, "give exactly one shape: center and radius (a circle), a and b (a segment), or "
                        f"points (a polygon); got {'keys of ' + ' and '.join(kinds) if kinds else 'none'}")
        return None
    kind = kinds[0]
    for key in SHAPE_KEYS[kind]:
        if key not in entry:
            c.add(f"{p}.{key}", None, f"missing: a {kind} needs {' and '.join(SHAPE_KEYS[kind])}")
    if any(key not in entry for key in SHAPE_KEYS[kind]):
        return None
    where = f"obstacle {name!r}: " if "name" in entry else ""
    if kind == "circle":
        center, radius = _point(entry["center"]), entry["radius"]
        ok = center is not None
        if not ok:
            c.add(p + ".center", entry["center"], where + POINT)
        if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not (0 < radius <= COORDINATE_LIMIT):
            c.add(p + ".radius", radius, where + f"must be a number > 0 in m, at most {COORDINATE_LIMIT:g}")
            ok = False
        return Shape(name, kind, (center,), float(radius)) if ok else None
    if kind == "segment":
        a, b = _point(entry["a"]), _point(entry["b"])
        for key, v in (("a", a), ("b", b)):
            if v is None:
                c.add(f"{p}.{key}", entry[key], where + POINT)
        if a is None or b is None:
            return None
        if math.dist(a, b) < MIN_SEGMENT:
            c.add(p + ".b", entry["b"], where + "equals a: a degenerate segment; move b, or give a circle "
                                                "(center, radius) instead")
            return None
        return Shape(name, kind, (a, b))
    raw_points = entry["points"]
    pts = [_point(q) for q in raw_points] if isinstance(raw_points, list) else [None]
    if None in pts:
        c.add(p + ".points", raw_points, where + "must be a list of [x, y] in m")
        return None
    if len(pts) < 3:
        c.add(p + ".points", raw_points, where + f"a polygon needs at least 3 points, got {len(pts)}")
        return None
    repeated = next((k for k in range(len(pts)) if math.dist(pts[k], pts[(k + 1) % len(pts)]) < MIN_SEGMENT), None)
    if repeated is not None:
        c.add(p + ".points", raw_points, where + f"point {(repeated + 1) % len(pts)} repeats point {repeated}; "
                                                "give each corner once")
        return None
    crossing = polygon_crossing(pts)
    if crossing is not None:
        i_e, j_e = crossing
        c.add(p + ".points", raw_points, where + f"the polygon crosses itself: edge {i_e} (points {i_e}, "
              f"{(i_e + 1) % len(pts)}) meets edge {j_e} (points {j_e}, {(j_e + 1) % len(pts)}); "
              "list the corners in order around it, without repeating one")
        return None
    return Shape(name, kind, tuple(pts))


def check_robots(world: World, robots, raw_robots, c, plants=None) -> None:
    """Refuse robots whose footprint overlaps an obstacle at the start or at the goal, that
    start or end outside an arena with walls, or beyond :data:`COORDINATE_LIMIT`.

    The start is read at load from the robot's start parameters (``start_parameters``, else
    those our plants use: x0, y0 or start_x, start_y), converted to m by their units: the
    robot's own value, else the FMU's default. A plant whose start parameters are unknown
    is checked at its first row instead (the summary's ``start_obstacle_overlaps``, with a
    warning). ``plants`` (a :class:`~.hooks.PlantChecks`) reads the FMUs; None reads none.
    """
    indices: dict = {}  # each name's first table, found once rather than per robot (a fleet's n^2)
    for k, t in enumerate(raw_robots if isinstance(raw_robots, (list, tuple)) else ()):
        if isinstance(t, dict) and isinstance(t.get("name"), str):
            indices.setdefault(t["name"], k)
    for i, robot in enumerate(robots):
        index = indices.get(robot.name, i)
        start, names = _start_position(robot, plants)
        places = [("start", start, f"robots[{index}].parameters"), ("goal", robot.goal, f"robots[{index}].goal")]
        for what, point, key in places:
            if point is None:
                continue
            shown = list(point)
            # the parameters as written (in the FMU's units), else the pose they give (m)
            value = ({n: robot.plant.parameters.get(n, v) for n, v in zip(names, shown)} if what == "start"
                     else shown)
            if not all(in_range(v) for v in point):  # the goal's range is checked with its type
                c.add(key, value, f"robot {robot.name!r} starts at {shown} m, beyond ±{COORDINATE_LIMIT:g} m; "
                                  "move the arena's origin closer")
                continue
            if not len(world):
                continue
            r = robot.footprint_radius
            d = world.distances([point])[0] - r
            k = int(np.argmin(d))
            if what == "start" and world.arena is not None and world.arena.walls and not world.arena.contains(point):
                c.add(key, value, f"robot {robot.name!r} starts at {shown} m, outside the arena with walls "
                                  f"(x in {list(world.arena.x)}, y in {list(world.arena.y)}); move it inside")
            elif d[k] < 0:
                c.add(key, value, f"robot {robot.name!r} {'starts' if what == 'start' else 'has its goal'} at "
                                  f"{shown} m, where its footprint (radius {r:g} m) overlaps obstacle "
                                  f"{world.shapes[k].name!r} by {-d[k]:.3g} m; move the "
                                  f"{what} or the obstacle")


def _start_position(robot, plants):
    """(x, y) in m of the robot's start and the names of its parameters, (None, ()) if unknown.

    With the FMU read (by ``plants``, the loader's :class:`~.hooks.PlantChecks`): the robot's
    start parameters (its ``start_parameters``, else our plants' names), the robot's values
    else the FMU's, times their factors to m. Without it (None: not read): the robot's own
    values of our plants' names, in m.
    """
    given = robot.plant.parameters
    defaults: dict = {}
    if plants is not None and robot.plant.fmu is not None:
        known = plants.start(robot.plant)
        if known is None:
            return None, ()
        found, defaults = known
        if found is not None:
            return found
    if robot.plant.start is not None:
        return None, ()  # declared but refuted by the FMU (reported), or its units unread
    for known in KNOWN_START_PARAMETERS:  # a plant with our x0, y0 but no theta0: its position
        names = (known["x"], known["y"])
        try:
            values = [float(given[n]) if n in given else float(defaults[n]) for n in names]
        except (KeyError, TypeError, ValueError):
            continue
        return (values[0], values[1]), names
    return None, ()


def world_toml(world: World) -> list[str]:
    """TOML lines that give ``world`` back (``[arena]``, then one ``[[obstacles]]`` table per
    entry; the walls come from the arena), to append after a scenario's top-level keys, e.g.
    to a run's replay.toml. Empty for an empty world."""
    from .toml import toml_value

    lines: list[str] = []
    a = world.arena
    if a is not None:
        lines += ["", "[arena]", f"x = {toml_value(list(a.x))}", f"y = {toml_value(list(a.y))}",
                  f"walls = {toml_value(a.walls)}"]
    for s in world.shapes:
        if s.kind == "wall":
            continue
        lines += ["", "[[obstacles]]", f"name = {toml_value(s.name)}"]
        if s.kind == "circle":
            lines += [f"center = {toml_value(list(s.points[0]))}", f"radius = {toml_value(s.radius)}"]
        elif s.kind == "segment":
            lines += [f"a = {toml_value(list(s.points[0]))}", f"b = {toml_value(list(s.points[1]))}"]
        else:
            lines.append(f"points = {toml_value([list(p) for p in s.points])}")
    return lines


def read_world(path) -> World:
    """The world of a scenario file (a run folder's ``scenario.toml``); an empty world if the
    file is missing. Raises ScenarioError for invalid obstacles or arena."""
    from ..errors import Problem, ScenarioError

    path = Path(path)
    if not path.exists():
        return World()
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    problems: list[Problem] = []

    class _C:
        def add(self, key, value, message):
            problems.append(Problem(str(path), key, value, message))

        def unknown(self, table, known, prefix):
            pass  # only the loader judges keys

    world = parse_world(raw, _C())
    if problems:
        raise ScenarioError(problems)
    return world
