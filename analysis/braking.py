"""The plant's braking model, measured as a black box: how far and how long it runs on after a cut.

LVCA's safe variant (docs/method.md) needs, for each robot, a bound on the path its plant
travels after the commanded speed drops to 0, whatever the operator turns meanwhile. This
module measures it through the robot's ports (:class:`analysis.drive.Session`) and fits a
conservative model. See docs/analysis.md, "Braking".

The two entry points of the filter's run set-up:

``load_braking(path, robot_names) -> dict[str, BrakingModel]``
    Each robot's ``braking`` entry of an ``analysis.json`` written by ``lvca analyze``.
    A file that cannot be read, a robot missing from it (run ``lvca analyze SCENARIO``)
    or a missing key raises :class:`~analysis.errors.AnalysisError` naming the file, the
    robot and the key.
``auto_braking(scenario, robots) -> dict[str, BrakingModel]``
    Measures each distinct plant of ``robots`` (RobotConfig of a loaded scenario) at
    start-up with a short grid (:data:`AUTO_SPEEDS` speeds), cached by (FMU sha256,
    parameters other than the start pose, ports, h, v_max, omega_max, delays, site): in
    memory per process and on disk, one JSON per key, under ``$LVCA_CACHE_DIR`` or else
    ``$XDG_CACHE_HOME/lvca/braking`` (default ``~/.cache/lvca/braking``), written atomically.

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

import hashlib
import json
import math
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from orchestrator.units import COLUMN

from .drive import Driver, FMUFailure, Session
from .errors import AnalysisError

__all__ = ["AUTO_SPEEDS", "BrakingModel", "CONFIRM", "CREEP_BAND", "PATTERNS", "PERIOD", "SPEEDS",
           "STOP_FRACTION", "auto_braking", "cache_dir", "cache_key", "fit_quadratic", "load_braking",
           "loop_delay", "measure_braking", "measurements", "omega_pattern"]

#: omega_ref after the cut: 0, +omega_max, -omega_max, a sine and a square wave (amplitude omega_max).
PATTERNS = ("zero", "plus", "minus", "sine", "square")
#: Period of the sine and square patterns, s (1 rad/s at period 2 s: the issue's turning operator).
PERIOD = 2.0
#: Grid speeds of ``lvca analyze`` (0 .. v_max) and of ``auto_braking``.
SPEEDS = 11
AUTO_SPEEDS = 5
#: Grid speeds of an FMU allowed once per process without FMU state (each piece a forked replay).
REPLAY_SPEEDS = 3
#: Stop threshold of a plant that does not creep, as a fraction of v_max (as the lag distance's).
STOP_FRACTION = 0.01
#: Stop threshold of a creeping pattern: this many times its creep from rest.
CREEP_BAND = 1.5
#: |v| must stay below the threshold this long (s) for the robot to count as stopped.
CONFIRM = 1.0
#: A braking run longer than this (s) means the plant does not stop.
BRAKE_LIMIT = 60.0
#: A braking run is advanced in chunks of this many s.
BRAKE_CHUNK = 0.5
#: The creep experiment from rest, s.
CREEP_WINDOW = 10.0
#: Settling: chunks of SETTLE_CHUNK s until a chunk's |v - v_ref| <= SETTLE_BAND·v_ref and its
#: mean moved less than SETTLE_DRIFT·v_max from the previous chunk's; at most SETTLE_LIMIT s.
SETTLE_CHUNK, SETTLE_BAND, SETTLE_DRIFT, SETTLE_LIMIT = 1.0, 0.01, 0.001, 60.0
#: Margins of the fit: B >= (1 + MARGIN_REL)·d + MARGIN_ABS (m).
MARGIN_REL, MARGIN_ABS = 0.02, 0.001
#: Margin of the time fit, s.
TIME_MARGIN_ABS = 0.01

#: Braking measurements made by this process (each is one plant case measured), for tests.
measurements = 0


def omega_pattern(pattern: str, omega_max: float, k0: int, n: int, h: float) -> np.ndarray:
    """omega_ref (rad/s) of ``pattern`` over steps k0..k0+n-1, its time t = k·h counted from its start."""
    t = (k0 + np.arange(n)) * h
    if pattern == "zero":
        return np.zeros(n)
    if pattern == "plus":
        return np.full(n, omega_max)
    if pattern == "minus":
        return np.full(n, -omega_max)
    phase = np.sin(2 * math.pi * t / PERIOD)
    if pattern == "sine":
        return omega_max * phase
    if pattern == "square":
        return np.where(phase >= 0, omega_max, -omega_max)
    raise AnalysisError(f"unknown omega pattern {pattern!r}; one of {PATTERNS}")


def _path(v: np.ndarray, h: float) -> float:
    """∫|v| dt over the samples ``v`` (m/s) spaced h (s), trapezoidal (m)."""
    a = np.abs(v)
    return float(h * (a.sum() - 0.5 * (a[0] + a[-1]))) if len(a) > 1 else 0.0


# -- the model ---------------------------------------------------------------------------

@dataclass(frozen=True)
class BrakingModel:
    """A plant's measured braking and the conservative fit the filter uses.

    Attributes
    ----------
    lag_s : float
        Linear term of B(v) = lag_s·|v| + v²/(2·decel_m_s2), s.
    decel_m_s2 : float
        Quadratic term's deceleration, m/s² (inf: no quadratic term).
    creep_m_s : float
        Largest |v| the plant keeps with v_ref = 0 while turning, m/s.
    delay_s : float
        Delay in the loop between the state the filter sees and the command reaching the plant, s.
    time_lag_s, time_decel_m_s2 : float
        The time fit T(v) = time_lag_s + |v|/time_decel_m_s2 (s; m/s², may be inf), report only.
    speeds_m_s : tuple of float
        The grid, m/s.
    forward_distance_m, reverse_distance_m : tuple of float
        Worst stopping path per grid speed, m: the worst of every pattern and both ways of
        reaching the speed, and of every lower grid speed (so it grows with the speed).
    forward_time_s, reverse_time_s : tuple of float
        Worst stopping time per grid speed, s (the same way).
    omega_max_rad_s : float
        The turning of the experiments, rad/s.
    creep_drift_10s_m : float
        Largest path drifted in 10 s from rest with v_ref = 0 while turning, m.
    v_max_m_s, h_s : float
        Largest speed of the grid (m/s) and the communication step (s).
    delays : dict
        How ``delay_s`` was made up: ``site``, ``delay_s`` (top level), ``command_s``,
        ``feedback_s`` (each with its jitter's worst, s), ``counted_s``, ``loss`` (largest packet loss).
    by_pattern : dict
        Per omega pattern of :data:`PATTERNS`: ``forward_distance_m``, ``reverse_distance_m``
        (m, per grid speed, without the envelope), ``creep_m_s`` and ``creep_drift_10s_m``
        from rest (m/s, m): which turning costs what.
    """

    lag_s: float
    decel_m_s2: float
    creep_m_s: float
    delay_s: float = 0.0
    time_lag_s: float = 0.0
    time_decel_m_s2: float = math.inf
    speeds_m_s: tuple = ()
    forward_distance_m: tuple = ()
    reverse_distance_m: tuple = ()
    forward_time_s: tuple = ()
    reverse_time_s: tuple = ()
    omega_max_rad_s: float = 0.0
    creep_drift_10s_m: float = 0.0
    v_max_m_s: float = 0.0
    h_s: float = 0.0
    delays: dict = field(default_factory=dict)
    by_pattern: dict = field(default_factory=dict)

    def stopping_distance(self, v: float) -> float:
        """B(v) (m) from the speed v (m/s), either sign."""
        quad = 0.0 if math.isinf(self.decel_m_s2) else v * v / (2 * self.decel_m_s2)
        return self.lag_s * abs(v) + quad

    def stopping_time(self, v: float) -> float:
        """T(v) (s) from the speed v (m/s), either sign; 0 at rest."""
        if v == 0:
            return 0.0
        return self.time_lag_s + (0.0 if math.isinf(self.time_decel_m_s2) else abs(v) / self.time_decel_m_s2)

    def radius(self, footprint_radius: float, v_max: float | None = None) -> float:
        """The safety radius (m) that covers a cut from v_max (m/s; default the grid's): footprint +
        B(v_max) + creep·T(v_max) + v_max·delay. Two robots cut at once: each disc covers its own run."""
        v = self.v_max_m_s if v_max is None else v_max
        return footprint_radius + self.stopping_distance(v) + self.creep_m_s * self.stopping_time(v) + v * self.delay_s

    def to_json(self) -> dict:
        """The ``braking`` entry of analysis.json (inf written as null)."""
        def num(x):
            return None if isinstance(x, float) and not math.isfinite(x) else x

        return {"speeds_m_s": list(self.speeds_m_s), "forward_distance_m": list(self.forward_distance_m),
                "reverse_distance_m": list(self.reverse_distance_m), "forward_time_s": list(self.forward_time_s),
                "reverse_time_s": list(self.reverse_time_s), "omega_max_rad_s": self.omega_max_rad_s,
                "creep_m_s": self.creep_m_s, "creep_drift_10s_m": self.creep_drift_10s_m,
                "delay_s": self.delay_s, "v_max_m_s": self.v_max_m_s, "h_s": self.h_s,
                "delays": dict(self.delays), "by_pattern": self.by_pattern,
                "model": {"lag_s": self.lag_s, "decel_m_s2": num(self.decel_m_s2), "creep_m_s": self.creep_m_s,
                          "delay_s": self.delay_s},
                "time_model": {"lag_s": self.time_lag_s, "decel_m_s2": num(self.time_decel_m_s2)}}

    @classmethod
    def from_json(cls, data: dict, where: str = "braking") -> "BrakingModel":
        """The model of a ``braking`` entry (:meth:`to_json`); a missing or wrong key raises
        AnalysisError naming ``where`` and the key."""
        def need(table, key, prefix, allow_null=False):
            if not isinstance(table, dict) or key not in table:
                raise AnalysisError(f"{where}: the key {prefix}{key} is missing; rerun `lvca analyze` to write it")
            value = table[key]
            if value is None and allow_null:
                return math.inf
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise AnalysisError(f"{where}: {prefix}{key} = {value!r} must be a finite number"
                                    + (" or null" if allow_null else "") + "; rerun `lvca analyze`")
            return float(value)

        def seq(key):
            value = data.get(key, [])
            if not isinstance(value, list) or not all(isinstance(x, int | float) for x in value):
                raise AnalysisError(f"{where}: {key} = {value!r:.60} must be a list of numbers; rerun `lvca analyze`")
            return tuple(float(x) for x in value)

        if not isinstance(data, dict):
            raise AnalysisError(f"{where}: expected a table, got {data!r:.60}; rerun `lvca analyze`")
        model = data.get("model")
        if not isinstance(model, dict):
            raise AnalysisError(f"{where}: the key model is missing; rerun `lvca analyze` to write it")
        time_model = data.get("time_model") or {}
        return cls(lag_s=need(model, "lag_s", "model."), decel_m_s2=need(model, "decel_m_s2", "model.", True),
                   creep_m_s=need(model, "creep_m_s", "model."), delay_s=need(model, "delay_s", "model."),
                   time_lag_s=float(time_model.get("lag_s") or 0.0),
                   time_decel_m_s2=math.inf if time_model.get("decel_m_s2") is None else float(time_model["decel_m_s2"]),
                   speeds_m_s=seq("speeds_m_s"), forward_distance_m=seq("forward_distance_m"),
                   reverse_distance_m=seq("reverse_distance_m"), forward_time_s=seq("forward_time_s"),
                   reverse_time_s=seq("reverse_time_s"), omega_max_rad_s=float(data.get("omega_max_rad_s", 0.0)),
                   creep_drift_10s_m=float(data.get("creep_drift_10s_m", 0.0)),
                   v_max_m_s=float(data.get("v_max_m_s", max(seq("speeds_m_s"), default=0.0))),
                   h_s=float(data.get("h_s", 0.0)), delays=dict(data.get("delays") or {}),
                   by_pattern=dict(data.get("by_pattern") or {}))


def fit_quadratic(points, margin_rel: float = MARGIN_REL, margin_abs: float = MARGIN_ABS) -> tuple[float, float]:
    """The tightest (a, b) >= 0 with a·v + b·v² >= (1 + margin_rel)·d + margin_abs for every (v, d)
    of ``points`` with v > 0 (minimising the curve's sum over the points' speeds): a linear programme."""
    from scipy.optimize import linprog

    pts = [(abs(v), (1 + margin_rel) * d + margin_abs) for v, d in points if abs(v) > 0 and d > 0]
    if not pts:
        return 0.0, 0.0
    v = np.array([p[0] for p in pts])
    d = np.array([p[1] for p in pts])
    res = linprog(c=[v.sum(), (v * v).sum()], A_ub=-np.column_stack((v, v * v)), b_ub=-d,
                  bounds=[(0, None), (0, None)], method="highs")
    if res.status != 0:  # cannot happen (a alone always fits); stay conservative anyway
        return float(np.max(d / v)), 0.0
    a, b = (float(x) for x in res.x)
    # the solver's tolerance: scale up until every point is covered exactly
    worst = float(np.max(d / (a * v + b * v * v)))
    if worst > 1:
        a, b = a * worst * (1 + 1e-12), b * worst * (1 + 1e-12)
    return a, b


# -- the delay ---------------------------------------------------------------------------

def _channel_worst(channel, h: float) -> float:
    """The channel's longest delay (s): delay + jitter rounded to the step as it travels (docs/delays.md)."""
    if channel is None:
        return 0.0
    return math.floor((channel.delay + channel.jitter) / h + 0.5) * h


def loop_delay(scenario, robot) -> dict:
    """The delay in ``robot``'s loop (s), and what it is made of.

    At ``filter.site = "robot"`` the filter cuts on the true state and its output reaches the
    plant after the top-level ``delay``; the command channel only delays what the operator
    asks, which the filter then judges on fresh state. At site "operator" the filter sees the
    state the feedback channel delivered and its output travels the command channel: both
    channels' delays (with their jitter's worst) add to the top-level ``delay``.
    """
    h = scenario.h
    site = getattr(scenario.filter, "site", "robot")
    links = getattr(robot, "delays", None)
    command = _channel_worst(links.command if links else None, h)
    feedback = _channel_worst(links.feedback if links else None, h)
    loss = max(links.command.loss, links.feedback.loss) if links else 0.0
    top = float(scenario.delay)
    counted = top + (command + feedback if site == "operator" else 0.0)
    return {"site": site, "delay_s": top, "command_s": command, "feedback_s": feedback, "loss": loss,
            "counted_s": counted}


# -- the experiments ---------------------------------------------------------------------

def _steps(seconds: float, h: float) -> int:
    return max(1, round(seconds / h))


def _v(session: Session) -> float:
    return session.v


@dataclass
class _Cut:
    v_at_cut: float
    distance: float
    time: float
    tail: float


def _brake(session: Session, pattern: str, w: float, k_pattern: int, threshold: float, creep: float) -> _Cut:
    """From the current point: v_ref = 0, omega_ref ``pattern`` (its time counted from step
    ``k_pattern``), until |v| has stayed below ``threshold`` for CONFIRM s. The distance is the
    path up to the stop, plus what the CONFIRM s after it travel beyond the pattern's ``creep``
    (m/s): the rest of a slow decay counts, the creep itself is the model's creep term."""
    h = session.h
    speeds = []
    chunk, confirm, limit = _steps(BRAKE_CHUNK, h), _steps(CONFIRM, h), _steps(BRAKE_LIMIT, h)
    while True:
        rec = session.advance(np.zeros(chunk), omega_pattern(pattern, w, session.k - k_pattern, chunk, h))
        speeds.extend(rec.v[(1 if speeds else 0):].tolist())
        v0 = speeds[0]
        if getattr(session, "replays", False):
            chunk *= 2  # each piece replays from rest: fewer, longer pieces
        a = np.abs(np.asarray(speeds))
        above = np.nonzero(a >= threshold)[0]
        stop = int(above[-1]) + 1 if above.size else 0
        if len(a) - 1 - stop >= confirm:
            stop = min(stop, len(a) - 1)
            residual = _path(np.maximum(a[stop:] - creep, 0.0), h)
            return _Cut(v0, _path(a[:stop + 1], h) + residual, stop * h, float(a[stop:].max()))
        if len(a) > limit:
            raise FMUFailure(
                f"robot {session.driver.spec.robot!r} (FMU {str(session.driver.spec.fmu)!r}): |v| is still "
                f"{a[-1]:.4g} m/s {BRAKE_LIMIT:g} s after v_ref was cut from {v0:.4g} m/s to 0 with omega_ref "
                f"{pattern} (stop threshold {threshold:.3g} m/s); the plant does not stop. What to do: check its "
                "speed loop and the v port, or lower --omega-max")


def _settle(session: Session, v_ref: float, v_max: float) -> None:
    """Hold v_ref (m/s) straight until settled (see SETTLE_*)."""
    h = session.h
    n = _steps(SETTLE_CHUNK, h)
    previous = None
    for _ in range(int(SETTLE_LIMIT / SETTLE_CHUNK)):
        rec = session.advance(np.full(n, v_ref), np.zeros(n))
        v = rec.v[1:]
        mean = float(v.mean())
        if (np.all(np.abs(v - v_ref) <= SETTLE_BAND * abs(v_ref) + 1e-12) and previous is not None
                and abs(mean - previous) <= SETTLE_DRIFT * v_max):
            return
        previous = mean
    raise AnalysisError(f"robot {session.driver.spec.robot!r} (FMU {str(session.driver.spec.fmu)!r}): v has not "
                        f"settled within {100 * SETTLE_BAND:g} % of v_ref = {v_ref:.4g} m/s in {SETTLE_LIMIT:g} s "
                        f"(v = {_v(session):.4g} m/s). What to do: check the port mapping (lvca fmu info)")


def _creep(session: Session, rest, w: float) -> dict:
    """Per turning pattern: the largest |v| (m/s) and the path (m) in CREEP_WINDOW s from rest with v_ref = 0."""
    n = _steps(CREEP_WINDOW, session.h)
    out = {}
    for pattern in PATTERNS:
        session.restore(rest)
        rec = session.advance(np.zeros(n), omega_pattern(pattern, w, 0, n, session.h))
        out[pattern] = (float(np.max(np.abs(rec.v))), _path(rec.v, session.h))
    return out


def _step_up(session, v_ref: float, pattern: str, w: float, top: float) -> tuple[np.ndarray, np.ndarray]:
    """From rest: v_ref (m/s) with omega_ref ``pattern`` from step 0, in SETTLE_CHUNK s pieces until
    |v| reaches ``top`` (m/s) or gains less than SETTLE_DRIFT·|v_ref| over a piece; its omega_ref
    (rad/s) per step and v (m/s) at each t_k."""
    h = session.h
    n = _steps(SETTLE_CHUNK, h)
    omegas, speeds = [], [None]
    for _ in range(int(SETTLE_LIMIT / SETTLE_CHUNK)):
        w_ref = omega_pattern(pattern, w, session.k, n, h)
        rec = session.advance(np.full(n, v_ref), w_ref)
        speeds[-1:] = rec.v.tolist()
        omegas.extend(w_ref.tolist())
        if abs(rec.v[-1]) >= top or abs(rec.v[-1]) - abs(rec.v[0]) < SETTLE_DRIFT * abs(v_ref):
            break
    return np.array(omegas), np.array(speeds)


def _measure(driver: Driver, v_max: float, omega_max: float, n_speeds: int, live: bool = False) -> dict:
    """Every experiment of one plant (see the module docstring): raw figures by direction.
    ``live``: a :class:`Session` even for an FMU allowed once per process (inside its child)."""
    h = driver.h
    speeds = np.linspace(0.0, v_max, n_speeds)
    floor = STOP_FRACTION * v_max
    with (Session(driver) if live else driver.session()) as session:
        rest = session.save()
        creep = _creep(session, rest, omega_max)
        threshold = {p: max(floor, CREEP_BAND * creep[p][0]) for p in PATTERNS}
        result = {"speeds": speeds.tolist(), "creep": creep, "threshold": threshold}
        for sign, direction in ((1.0, "forward"), (-1.0, "reverse")):
            settled = []  # per speed: the cuts of every pattern
            for v_g in speeds:
                cuts = {}
                if v_g == 0:
                    session.restore(rest)
                    for p in PATTERNS:
                        session.restore(rest)
                        cuts[p] = _brake(session, p, omega_max, session.k, threshold[p], creep[p][0])
                else:
                    session.restore(rest)
                    _settle(session, sign * v_g, v_max)
                    point = session.save()
                    for p in PATTERNS:
                        session.restore(point)
                        cuts[p] = _brake(session, p, omega_max, session.k, threshold[p], creep[p][0])
                settled.append(cuts)
            accelerating = {}  # per pattern: the cuts as the measured speed passes each grid speed
            for p in PATTERNS:
                session.restore(rest)
                refs, measured = _step_up(session, sign * v_max, p, omega_max, speeds[-1])
                session.restore(rest)
                cuts = []
                done = 0
                for v_g in speeds:
                    reached = np.nonzero(np.abs(measured) >= v_g)[0]
                    if not reached.size:
                        break  # never reached on this step (a first-order lag only tends to v_max)
                    k = int(reached[0])
                    if k > done:
                        session.advance(np.full(k - done, sign * v_max), refs[done:k], record=False)
                        done = k
                    point = session.save()
                    cuts.append(_brake(session, p, omega_max, 0, threshold[p], creep[p][0]))
                    session.restore(point)
                accelerating[p] = cuts
            result[direction] = {"settled": settled, "accelerating": accelerating}
    return result


def _pattern_table(raw: dict, direction: str, pattern: str) -> tuple[list, list, list]:
    """One pattern's worst distance and time per grid speed (settled, or cut while accelerating,
    interpolated at the grid speed in the measured speed at the cut), and its (|v|, d, t) points."""
    speeds = raw["speeds"]
    part = raw[direction]
    cuts = [c[pattern] for c in part["settled"]]
    distance = [c.distance for c in cuts]
    time = [c.time for c in cuts]
    points = [(abs(c.v_at_cut), c.distance, c.time) for c in cuts]
    accelerating = part["accelerating"][pattern]
    if accelerating:
        v = np.array([abs(c.v_at_cut) for c in accelerating])
        d = np.array([c.distance for c in accelerating])
        t = np.array([c.time for c in accelerating])
        order = np.argsort(v, kind="stable")
        v, d, t = v[order], d[order], t[order]
        points.extend(zip(v.tolist(), d.tolist(), t.tolist()))
        for i, v_g in enumerate(speeds):
            if v_g <= v[-1]:  # the cut between the two steps that bracket v_g, interpolated
                distance[i] = max(distance[i], float(np.interp(v_g, v, d)))
                time[i] = max(time[i], float(np.interp(v_g, v, t)))
    return distance, time, points


def _table(raw: dict, direction: str) -> tuple[list, list, list, dict]:
    """The worst over the patterns per grid speed (distance, time), every (|v at cut|, distance,
    time) point, and each pattern's distances."""
    tables = {p: _pattern_table(raw, direction, p) for p in PATTERNS}
    distance = np.max([t[0] for t in tables.values()], axis=0)
    time = np.max([t[1] for t in tables.values()], axis=0)
    points = [pt for t in tables.values() for pt in t[2]]
    # the worst from any speed up to v: a bound that grows with the speed, as the fit does
    return (np.maximum.accumulate(distance).tolist(), np.maximum.accumulate(time).tolist(), points,
            {p: t[0] for p, t in tables.items()})


def measure_braking(driver: Driver, v_max: float, omega_max: float, n_speeds: int = SPEEDS) -> BrakingModel:
    """Measure the plant of ``driver`` (see the module docstring); the model without a delay
    (``delay_s`` 0: see :func:`loop_delay`, and ``dataclasses.replace``).

    ``v_max`` (m/s) tops the grid of ``n_speeds`` speeds; ``omega_max`` (rad/s) is the turning.
    An FMU allowed once per process is measured in one forked child when it can save its state;
    without, every piece is replayed from rest in a forked child of its own
    (:class:`analysis.drive.ReplaySession`) on a grid of at most :data:`REPLAY_SPEEDS` speeds.
    """
    global measurements
    if not (math.isfinite(v_max) and v_max > 0 and math.isfinite(omega_max) and omega_max >= 0 and n_speeds >= 2):
        raise AnalysisError(f"braking: v_max = {v_max!r} m/s must be > 0, omega_max = {omega_max!r} rad/s >= 0 "
                            f"and the grid at least 2 speeds (got {n_speeds!r})")
    measurements += 1
    if driver.once and driver.can_save:  # one child holds one instance and branches by its state
        from .child import in_child

        raw = in_child(driver.spec.fmu, _measure, driver, v_max, omega_max, n_speeds, True)
    elif driver.once:  # every piece replayed from rest in a child of its own: a short grid
        raw = _measure(driver, v_max, omega_max, min(n_speeds, REPLAY_SPEEDS))
    else:
        raw = _measure(driver, v_max, omega_max, n_speeds)
    fd, ft, fp, fpat = _table(raw, "forward")
    rd, rt, rp, rpat = _table(raw, "reverse")
    tails = [c.tail for part in ("forward", "reverse") for cuts in raw[part]["settled"] for c in cuts.values()]
    tails += [c.tail for part in ("forward", "reverse") for cuts in raw[part]["accelerating"].values() for c in cuts]
    creep = max([m for m, _ in raw["creep"].values()] + [t for t in tails if t > STOP_FRACTION * v_max] + [0.0])
    table_points = list(zip(raw["speeds"], fd)) + list(zip(raw["speeds"], rd))
    lag, quad = fit_quadratic([(v, d) for v, d, _ in fp + rp] + table_points)
    t_points = list(zip(raw["speeds"], ft)) + list(zip(raw["speeds"], rt)) + [(v, t) for v, _, t in fp + rp]
    t_lag, t_slope = _fit_time(t_points)
    return BrakingModel(
        lag_s=lag, decel_m_s2=math.inf if quad <= 0 else 1.0 / (2.0 * quad), creep_m_s=creep, delay_s=0.0,
        time_lag_s=t_lag, time_decel_m_s2=math.inf if t_slope <= 0 else 1.0 / t_slope,
        speeds_m_s=tuple(raw["speeds"]), forward_distance_m=tuple(fd), reverse_distance_m=tuple(rd),
        forward_time_s=tuple(ft), reverse_time_s=tuple(rt), omega_max_rad_s=float(omega_max),
        creep_drift_10s_m=max(p for _, p in raw["creep"].values()), v_max_m_s=float(v_max), h_s=driver.h,
        by_pattern={p: {"forward_distance_m": fpat[p], "reverse_distance_m": rpat[p],
                        "creep_m_s": raw["creep"][p][0], "creep_drift_10s_m": raw["creep"][p][1]} for p in PATTERNS})


def _fit_time(points) -> tuple[float, float]:
    """The tightest (t0, s) >= 0 with t0 + s·|v| >= t + TIME_MARGIN_ABS for every (v, t), v > 0."""
    from scipy.optimize import linprog

    pts = [(abs(v), t + TIME_MARGIN_ABS) for v, t in points if abs(v) > 0 and t > 0]
    if not pts:
        return 0.0, 0.0
    v = np.array([p[0] for p in pts])
    t = np.array([p[1] for p in pts])
    res = linprog(c=[len(v), v.sum()], A_ub=-np.column_stack((np.ones_like(v), v)), b_ub=-t,
                  bounds=[(0, None), (0, None)], method="highs")
    if res.status != 0:
        return float(t.max()), 0.0
    t0, s = (float(x) for x in res.x)
    worst = float(np.max(t / (t0 + s * v)))
    return (t0 * worst * (1 + 1e-12), s * worst * (1 + 1e-12)) if worst > 1 else (t0, s)


# -- loading for the filter --------------------------------------------------------------

def load_braking(path, robot_names) -> dict[str, BrakingModel]:
    """Each robot's :class:`BrakingModel` from the ``analysis.json`` at ``path`` (``robots.<name>.braking``).

    Raises
    ------
    AnalysisError
        If the file cannot be read or is not an analysis.json, if a robot is missing (run
        ``lvca analyze SCENARIO``), or if a key of its entry is missing, naming the file, the robot
        and the key.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise AnalysisError(f"{str(path)!r}: cannot read the braking models ({exc}); give the analysis.json "
                            "that `lvca analyze SCENARIO --out DIR` wrote") from None
    robots = data.get("robots") if isinstance(data, dict) else None
    if not isinstance(robots, dict):
        raise AnalysisError(f"{str(path)!r}: no \"robots\" table, so not an analysis.json of `lvca analyze`; "
                            "run `lvca analyze SCENARIO --out DIR` and give DIR/analysis.json")
    out = {}
    for name in robot_names:
        if name not in robots:
            raise AnalysisError(f"{str(path)!r}: robot {name!r} is missing (the file has {sorted(robots)[:8]}); "
                                f"run `lvca analyze SCENARIO` on the scenario of robot {name!r} and give its "
                                "analysis.json")
        entry = robots[name]
        if not isinstance(entry, dict) or "braking" not in entry:
            raise AnalysisError(f"{str(path)!r}: robot {name!r}: the key robots.{name}.braking is missing (written by "
                                "an older lvca analyze); run `lvca analyze SCENARIO` again")
        out[name] = BrakingModel.from_json(entry["braking"], f"{str(path)!r}: robot {name!r}: robots.{name}.braking")
    return out


_MEMORY: dict[str, BrakingModel] = {}
#: Measurements of this process by the key without the delays (robots that differ only there share one).
_MEASURED: dict[str, BrakingModel] = {}
_HASHES: dict[tuple, str] = {}


def _sha256(fmu: Path) -> str:
    stat = fmu.stat()
    key = (str(fmu.resolve()), stat.st_size, stat.st_mtime_ns)
    if key not in _HASHES:
        digest = hashlib.sha256()
        with open(fmu, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        _HASHES[key] = digest.hexdigest()
    return _HASHES[key]


def fmu_sha256(fmu) -> str:
    """The sha256 of the FMU file (hex), cached per path, size and modification time."""
    return _sha256(Path(fmu))


def cache_dir() -> Path:
    """``$LVCA_CACHE_DIR``, else ``$XDG_CACHE_HOME/lvca/braking``, else ``~/.cache/lvca/braking``."""
    if os.environ.get("LVCA_CACHE_DIR"):
        return Path(os.environ["LVCA_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "lvca" / "braking"


def _omega_limit(scenario, robot) -> float:
    operator = getattr(robot, "operator", None) or {}
    w = operator.get("omega_max", scenario.filter.omega_max) if isinstance(operator, dict) else scenario.filter.omega_max
    return float(w)


def cache_key(scenario, robot, n_speeds: int = AUTO_SPEEDS, with_delays: bool = True) -> str:
    """The hex key of ``robot``'s braking model: sha256 of (FMU sha256, parameters other than the
    start pose, ports, h, v_max, omega_max, delays, site, grid); without ``with_delays`` the key
    of the measurement alone (the delays and the site only enter ``delay_s``)."""
    from .fleet import start_parameters

    spec = robot.plant
    fmu = Path(spec.fmu)
    start = start_parameters(fmu.resolve())
    delay = loop_delay(scenario, robot)
    parts = {"fmu_sha256": _sha256(fmu),
             "parameters": sorted((k, float(v)) for k, v in spec.parameters.items() if k not in start),
             "ports": sorted((r, p.variable, p.scale) for r, p in spec.ports.items()),
             "h": scenario.h, "v_max": float(robot.v_max), "omega_max": _omega_limit(scenario, robot),
             "speeds": n_speeds, "version": 1}
    if with_delays:
        parts |= {"delays": delay, "site": delay["site"]}
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def _write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def auto_braking(scenario, robots, n_speeds: int = AUTO_SPEEDS) -> dict[str, BrakingModel]:
    """Each robot's :class:`BrakingModel`, measured at start-up (see the module docstring).

    ``scenario`` is a loaded :class:`orchestrator.scenario.Scenario`, ``robots`` some of its
    RobotConfig. Robots with the same key share one measurement (and robots that differ only in
    their delays share it within a process); a key found in memory or in :func:`cache_dir` is not
    measured again. A cache file that cannot be read is measured
    again and rewritten; one that cannot be written leaves the memory cache.
    """
    out = {}
    folder = cache_dir()
    for robot in robots:
        key = cache_key(scenario, robot, n_speeds)
        model = _MEMORY.get(key)
        if model is None:
            file = folder / f"{key}.json"
            try:
                model = BrakingModel.from_json(json.loads(file.read_text(encoding="utf-8")), str(file))
            except (OSError, ValueError, AnalysisError):
                model = None
            if model is None:
                plant_key = cache_key(scenario, robot, n_speeds, with_delays=False)
                measured = _MEASURED.get(plant_key)
                if measured is None:
                    w = _omega_limit(scenario, robot)
                    with Driver(robot.plant, scenario.h) as driver:
                        measured = _MEASURED[plant_key] = measure_braking(driver, float(robot.v_max), w, n_speeds)
                model = with_delay(measured, loop_delay(scenario, robot))
                try:
                    _write_atomic(file, json.dumps(model.to_json(), indent=1) + "\n")
                except OSError:
                    pass  # a read-only cache: measured again next process
            _MEMORY[key] = model
        out[robot.name] = model
    return out


def with_delay(model: BrakingModel, delay: dict) -> BrakingModel:
    """``model`` with the loop delay of :func:`loop_delay` (its ``counted_s``, s)."""
    return replace(model, delay_s=float(delay["counted_s"]), delays=dict(delay))

