"""The braking experiments: cuts from each speed while turning, the creep, and the table they give."""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from .drive import Driver, FMUFailure, Session
from .errors import AnalysisError
from .model import BrakingModel, fit_quadratic, fit_time

__all__ = ["AUTO_SPEEDS", "BRAKE_CHUNK", "BRAKE_LIMIT", "CONFIRM", "CREEP_BAND", "CREEP_WINDOW", "PATTERNS",
           "PERIOD", "REPLAY_SPEEDS", "SPEEDS", "STOP_FRACTION", "measure_braking", "measurements",
           "omega_pattern"]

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


class _Hold:
    """The command LVCA's safe variant gives a held robot (docs/method.md, "The hold"): braking
    against the measured motion, then holding where it settled. The robot's stop is measured under
    that command, since it is the command the filter gives; ``creep`` (m/s) is the model's,
    ``gain_lag`` (s) the lag the hold's gain is taken from (lvca.safe_reference.hold_gain)."""

    def __init__(self, session: Session, creep: float, gain_lag: float):
        import lvca

        self.session, self.h = session, session.h
        self.braking = lvca.Braking(lag=gain_lag, creep=creep)  # the lag sets the hold's gain
        self.state = lvca.HoldState(1)
        self.filter = lvca.lvca_filter_safe
        self.zero = np.zeros(1)

    def command(self, v_max: float) -> float:
        x, y, theta = self.session.pose
        u = self.filter(np.array([[x, y]]), np.array([theta]), np.array([self.session.v]), self.zero, 1.0,
                        float(v_max), 1.0, self.h, 1.0, self.braking, self.state)
        return float(u[0])


def _brake_cut(session: Session, pattern: str, w: float, k_pattern: int, threshold: float, creep: float,
               v_max: float | None = None, hold_creep: float | None = None, gain_lag: float = 0.0) -> _Cut:
    """From the current point: v_ref = 0 (or, with ``hold_creep``, the safe variant's hold command
    for a robot of ``v_max``, its gain from ``gain_lag`` (s), step by step), omega_ref ``pattern`` (its time counted from step
    ``k_pattern``), until |v| has stayed below ``threshold`` for CONFIRM s. The distance is the
    path up to the stop, plus what the CONFIRM s after it travel beyond the pattern's ``creep``
    (m/s): the rest of a slow decay counts, the creep itself is the model's creep term."""
    h = session.h
    speeds = []
    chunk, confirm, limit = _steps(BRAKE_CHUNK, h), _steps(CONFIRM, h), _steps(BRAKE_LIMIT, h)
    hold = None if hold_creep is None else _Hold(session, hold_creep, gain_lag)
    while True:
        omega = omega_pattern(pattern, w, session.k - k_pattern, chunk, h)
        if hold is None:
            rec = session.advance(np.zeros(chunk), omega)
        else:  # closed loop: one step at a time, the command from the measured state
            v = [session.v]
            for k in range(chunk):
                session.advance([hold.command(v_max)], omega[k:k + 1], record=False)
                v.append(session.v)
            rec = SimpleNamespace(v=np.array(v))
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


def _measure(driver: Driver, v_max: float, omega_max: float, n_speeds: int, live: bool = False,
             gain_lag: float = 0.0) -> dict:
    """Every experiment of one plant (see the module docstring): raw figures by direction.
    ``live``: a :class:`Session` even for an FMU allowed once per process (inside its child);
    ``gain_lag`` (s): the lag the hold's gain is taken from."""
    h = driver.h
    speeds = np.linspace(0.0, v_max, n_speeds)
    floor = STOP_FRACTION * v_max
    with (Session(driver) if live else driver.session()) as session:
        rest = session.save()
        creep = _creep(session, rest, omega_max)
        threshold = {p: max(floor, CREEP_BAND * creep[p][0]) for p in PATTERNS}
        # the cuts are measured under the hold the filter gives, with the model's creep
        held = max(c for c, _ in creep.values())

        def _brake(session, p, w, k0, thr, c):
            # a session that replays from rest cannot close the loop step by step: a zero command,
            # which stops no sooner than the hold does
            return _brake_cut(session, p, w, k0, thr, c, v_max, None if session.replays else held, gain_lag)
        result = {"speeds": speeds.tolist(), "creep": creep, "threshold": threshold, "hold_creep": held}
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
    (:class:`.drive.ReplaySession`) on a grid of at most :data:`REPLAY_SPEEDS` speeds.
    """
    global measurements
    if not (math.isfinite(v_max) and v_max > 0 and math.isfinite(omega_max) and omega_max >= 0 and n_speeds >= 2):
        raise AnalysisError(f"braking: v_max = {v_max!r} m/s must be > 0, omega_max = {omega_max!r} rad/s >= 0 "
                            f"and the grid at least 2 speeds (got {n_speeds!r})")
    measurements += 1
    from lvca.safe_reference import HOLD_KD, HOLD_KD_MAX, hold_gain

    def raw_at(gain_lag: float) -> dict:
        # the hold's gain from gain_lag (s): first the lag that gives the strongest gain, which the
        # filter uses on a lagging plant; where the plant then does not stop, or its fitted lag would
        # give the filter a weaker gain, again at 0 (the gain that is stable on any plant), so that
        # the filter never brakes less than measured
        if driver.once and driver.can_save:  # one child holds one instance and branches by its state
            from ..child import in_child

            return in_child(driver.spec.fmu, _measure, driver, v_max, omega_max, n_speeds, True, gain_lag)
        if driver.once:  # every piece replayed from rest in a child of its own: a short grid
            return _measure(driver, v_max, omega_max, min(n_speeds, REPLAY_SPEEDS), gain_lag=gain_lag)
        return _measure(driver, v_max, omega_max, n_speeds, gain_lag=gain_lag)

    strong = driver.h * HOLD_KD_MAX / (2.0 * HOLD_KD)
    try:
        raw = raw_at(strong)
        points = [(v, d) for part in ("forward", "reverse") for v, d, _ in _table(raw, part)[2]]
        lag_fit, _ = fit_quadratic(points)
        if float(hold_gain(lag_fit, driver.h)) < HOLD_KD_MAX:
            raw = None  # the filter would brake with a weaker gain than this measurement did
    except (FMUFailure, AnalysisError):
        raw = None  # the strongest gain does not stop this plant
    if raw is None:
        raw = raw_at(0.0)
    fd, ft, fp, fpat = _table(raw, "forward")
    rd, rt, rp, rpat = _table(raw, "reverse")
    tails = [c.tail for part in ("forward", "reverse") for cuts in raw[part]["settled"] for c in cuts.values()]
    tails += [c.tail for part in ("forward", "reverse") for cuts in raw[part]["accelerating"].values() for c in cuts]
    # the filter's hold uses the model's creep, so it is the creep the cuts were measured with
    creep = raw["hold_creep"]
    table_points = list(zip(raw["speeds"], fd)) + list(zip(raw["speeds"], rd))
    lag, quad = fit_quadratic([(v, d) for v, d, _ in fp + rp] + table_points)
    t_points = list(zip(raw["speeds"], ft)) + list(zip(raw["speeds"], rt)) + [(v, t) for v, _, t in fp + rp]
    t_lag, t_slope = fit_time(t_points)
    return BrakingModel(
        lag_s=lag, decel_m_s2=math.inf if quad <= 0 else 1.0 / (2.0 * quad), creep_m_s=creep, delay_s=0.0,
        time_lag_s=t_lag, time_decel_m_s2=math.inf if t_slope <= 0 else 1.0 / t_slope,
        speeds_m_s=tuple(raw["speeds"]), forward_distance_m=tuple(fd), reverse_distance_m=tuple(rd),
        forward_time_s=tuple(ft), reverse_time_s=tuple(rt), omega_max_rad_s=float(omega_max),
        creep_drift_10s_m=max(p for _, p in raw["creep"].values()), v_max_m_s=float(v_max), h_s=driver.h,
        by_pattern={p: {"forward_distance_m": fpat[p], "reverse_distance_m": rpat[p],
                        "creep_m_s": raw["creep"][p][0], "creep_drift_10s_m": raw["creep"][p][1]} for p in PATTERNS})
