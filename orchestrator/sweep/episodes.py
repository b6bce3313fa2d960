"""Episodes: what each robot of one episode starts at, heads for, and who drives it.

Episode ``i`` draws from its own stream, child ``i`` of ``SeedSequence(seed)``
(``SeedSequence(seed, spawn_key=(i,))``), so it depends neither on how many episodes
the sweep has nor on the order they run in. Within it, each concern has its own
grandchild stream ``(i, k)``: the filter parameters (k = 0) and, for a scenario, the
starts (1), goals (2), headings (3) and operators (4), so that drawing one more thing
leaves what was drawn before unchanged. A random arena draws its starts, goals and
operators from the episode's stream itself, as it always has.

With ``[randomize] operator_type = "adversarial"`` (``lvca sweep --operator adversarial``)
every robot's operator is ``{"type": "adversarial", "seed": s}``: in an arena ``s`` is the
seed the human model would have had (drawn where it always is), in a scenario it is drawn
per robot from the operator stream (4); so the episode seed fixes every command.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import Problem
from .config import SweepConfig, SweepConfigError
from .randomize import shown

#: Placement attempts per robot, and whole-episode restarts, before giving up.
PLACEMENT_TRIES = 1000
EPISODE_RESTARTS = 100
#: The grandchild streams of an episode: (i, k).
FILTER_STREAM, START_STREAM, GOAL_STREAM, HEADING_STREAM, OPERATOR_STREAM = range(5)


@dataclass(frozen=True)
class Episode:
    """One episode: where each robot starts, where it goes, who drives it.

    Parameters
    ----------
    index : int
        Episode number in the sweep.
    starts : tuple of (float, float)
        Start per robot (m); for a scenario robot whose start is not drawn, None.
    goals : tuple of (float, float) or None
        Goal per robot (m), None for a robot without one.
    headings : tuple of float
        Initial heading per robot (rad); None as for ``starts``.
    operators : tuple of dict
        Human-operator parameters drawn per robot (and ``seed`` when drawn); with an
        ``operator_type``, the whole operator table of each robot (``type`` and ``seed``),
        which replaces the robot's own.
    filter : dict
        Filter parameters drawn for the episode (``tau`` s, ``k_v`` N·s/m, ``safety_radius`` m).
    robots : tuple of str
        Robot names of a scenario episode (empty for an arena).
    """

    index: int
    starts: tuple
    goals: tuple
    headings: tuple
    operators: tuple[dict, ...]
    filter: dict = field(default_factory=dict)
    robots: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        """JSON-ready parameters of the episode (as stored in each record)."""
        out = {
            "starts": [None if s is None else list(s) for s in self.starts],
            "goals": [None if g is None else list(g) for g in self.goals],
            "headings": list(self.headings),
            "operators": [dict(o) for o in self.operators],
        }
        if self.filter:
            out["filter"] = dict(self.filter)
        if self.robots:
            out["robots"] = list(self.robots)
        return out


def episode_rng(config: SweepConfig, index: int, stream: int | None = None) -> np.random.Generator:
    """The random stream of episode ``index`` (child ``index`` of ``SeedSequence(seed)``), or
    its grandchild ``stream`` (see the module's docstring)."""
    key = (index,) if stream is None else (index, stream)
    return np.random.default_rng(np.random.SeedSequence(config.seed, spawn_key=key))


def make_episode(config: SweepConfig, index: int) -> Episode:
    """Draw episode ``index`` of a sweep; the same config and index give the same episode.

    Raises
    ------
    SweepConfigError
        When the robots cannot be placed (too crowded, or jitter that keeps overlapping).
    """
    drawn_filter = _draw_ranges(episode_rng(config, index, FILTER_STREAM), config.randomize.get("filter", {}))
    if config.fleet is not None:
        return _scenario_episode(config, index, drawn_filter)
    return _arena_episode(config, index, drawn_filter)


def _draw_ranges(rng: np.random.Generator, ranges: dict) -> dict:
    return {k: float(rng.uniform(lo, hi)) if hi > lo else float(lo) for k, (lo, hi) in sorted(ranges.items())}


def _arena_episode(config: SweepConfig, index: int, drawn_filter: dict) -> Episode:
    """Starts and goals uniform in the arena shrunk by the safety radius (so every disc starts
    and ends inside the walls), one robot at a time: a start is redrawn while it is closer than
    the spacing to an earlier start; then its goal while it is closer than ``min_goal_distance``
    to the start or than the spacing to an earlier goal. If a robot cannot be placed the whole
    episode is redrawn from where the stream is. Headings point at the goals."""
    rng = episode_rng(config, index)
    radius = drawn_filter.get("safety_radius", config.safety_radius)
    half = config.arena / 2 - radius
    spacing = 2 * radius + config.spacing_margin
    for _ in range(EPISODE_RESTARTS):
        placed = _place(rng, config.robots, half, spacing, config.min_goal_distance)
        if placed is not None:
            break
    else:
        raise SweepConfigError([Problem("<sweep config>", "robots", config.robots,
                                        f"cannot place {config.robots} robots {spacing} m apart with goals "
                                        f">= {config.min_goal_distance} m away in a {config.arena} m arena")])
    starts, goals = placed
    headings = tuple(float(math.atan2(g[1] - s[1], g[0] - s[0])) for s, g in zip(starts, goals))
    # the noise seeds come before the parameters, so they do not depend on the ranges
    seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=config.robots)]
    if config.operator_type is not None:  # nothing is drawn after the seeds: the rest stays as it was
        operators = tuple({"type": config.operator_type, "seed": seed} for seed in seeds)
    else:
        operators = tuple(dict(_draw_ranges(rng, config.operator), seed=seed) for seed in seeds)
    return Episode(index, starts, goals, headings, operators, drawn_filter)


def _place(rng: np.random.Generator, n: int, half: float, spacing: float, min_goal: float):
    """Rejection sampling of n (start, goal) pairs in [-half, half]^2, or None."""
    starts: list[tuple[float, float]] = []
    goals: list[tuple[float, float]] = []
    for _ in range(n):
        start = _draw(lambda: rng.uniform(-half, half, 2), lambda p: all(math.dist(p, q) >= spacing for q in starts))
        if start is None:
            return None
        goal = _draw(lambda: rng.uniform(-half, half, 2), lambda p: math.dist(p, start) >= min_goal
                     and all(math.dist(p, q) >= spacing for q in goals))
        if goal is None:
            return None
        starts.append(start)
        goals.append(goal)
    return tuple(starts), tuple(goals)


def _draw(point: Callable[[], np.ndarray], ok: Callable[[tuple], bool]):
    for _ in range(PLACEMENT_TRIES):
        p = tuple(float(c) for c in point())
        if ok(p):
            return p
    return None


def _scenario_episode(config: SweepConfig, index: int, drawn_filter: dict) -> Episode:
    """The scenario's robots with what ``[randomize]`` declares drawn: a start in the jitter disc
    around the scenario's (or in the start region), redrawn while its safety disc comes closer
    than ``spacing_margin`` to an earlier robot's; the same for goals (robots with one); a
    heading toward the goal for a start drawn in a region (else the scenario's), turned by the
    heading jitter; then per human operator a noise seed (``operator_seed``) and the ranges, or
    per robot the seed of its ``operator_type`` operator."""
    fleet, r = config.fleet, config.randomize
    robots = fleet.robots
    radii = [drawn_filter.get("safety_radius", rb.safety_radius) for rb in robots]

    def apart(points: list, i: int, p) -> bool:
        return all(q is None or math.dist(p, q) >= radii[i] + radii[j] + config.spacing_margin
                   for j, q in enumerate(points))

    def placed(stream: int, region_key: str, jitter_key: str, base: list, what: str) -> list:
        region, jitter = r.get(region_key), r.get(jitter_key, 0.0)
        if region is None and not jitter:
            return base
        rng = episode_rng(config, index, stream)
        for _ in range(EPISODE_RESTARTS):
            points: list = []
            for i, centre in enumerate(base):
                if centre is None:
                    points.append(None)
                    continue
                p = _draw(_region_point(rng, region) if region else _disc_point(rng, centre, jitter),
                          lambda p, i=i: apart(points, i, p))
                if p is None:
                    break
                points.append(p)
            else:
                return points
        key = f"randomize.{region_key if region else jitter_key}"
        raise SweepConfigError([Problem("<sweep config>", key, shown(region or jitter),
                                        f"episode {index}: cannot draw {what} of {fleet.path} that keep "
                                        f"safety_radius + safety_radius + spacing_margin "
                                        f"({config.spacing_margin} m) apart; give a wider region or a "
                                        "smaller jitter, or check the scenario's own positions")])

    base_starts = [None if rb.start is None else rb.start[:2] for rb in robots]
    starts = placed(START_STREAM, "start_region", "start_jitter", base_starts, "starts")
    goals = placed(GOAL_STREAM, "goal_region", "goal_jitter", [rb.goal for rb in robots], "goals")
    headings = []
    turn = episode_rng(config, index, HEADING_STREAM)
    for rb, start, goal in zip(robots, starts, goals):
        if rb.start is None:
            headings.append(None)
            continue
        theta = rb.start[2]
        if "start_region" in r and goal is not None:
            theta = math.atan2(goal[1] - start[1], goal[0] - start[0])
        if r.get("heading_jitter"):
            theta += float(turn.uniform(-r["heading_jitter"], r["heading_jitter"]))
        headings.append(theta)
    rng = episode_rng(config, index, OPERATOR_STREAM)
    if config.operator_type is not None:  # no operator_seed nor ranges with it: the stream is its own
        operators = tuple({"type": config.operator_type, "seed": int(s)}
                          for s in rng.integers(0, 2**31 - 1, size=len(robots)))
        return Episode(index, tuple(None if s is None else tuple(s) for s in starts),
                       tuple(None if g is None else tuple(g) for g in goals), tuple(headings), operators,
                       drawn_filter, tuple(rb.name for rb in robots))
    humans = [rb.human for rb in robots]
    seeds = [int(s) for s in rng.integers(0, 2**31 - 1, size=len(robots))] if r.get("operator_seed") else None
    operators = []
    for i, human in enumerate(humans):
        drawn = _draw_ranges(rng, config.operator)  # drawn for every robot: the streams stay aligned
        if seeds is not None:
            drawn["seed"] = seeds[i]
        operators.append(drawn if human else {})
    return Episode(index, tuple(None if s is None else tuple(s) for s in starts),
                   tuple(None if g is None else tuple(g) for g in goals), tuple(headings), tuple(operators),
                   drawn_filter, tuple(rb.name for rb in robots))


def _region_point(rng: np.random.Generator, region: dict) -> Callable[[], np.ndarray]:
    (x0, x1), (y0, y1) = region["x"], region["y"]
    return lambda: np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])


def _disc_point(rng: np.random.Generator, centre, radius: float) -> Callable[[], np.ndarray]:
    """Uniform in the disc of ``radius`` (m) around ``centre``: radius ∝ √u."""
    def point():
        rho, phi = radius * math.sqrt(rng.uniform()), rng.uniform(0.0, 2 * math.pi)
        return np.array([centre[0] + rho * math.cos(phi), centre[1] + rho * math.sin(phi)])
    return point
