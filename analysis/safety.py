"""One plant case analysed as a black box, with each robot's safety-radius verdict.

:func:`analyse_case` drives the plant of a :class:`~analysis.fleet.PlantCase`
(:mod:`analysis.drive`), analyses both loops (:mod:`analysis.blackbox`), cuts
v_ref from v_max to 0 for the deceleration limit and the lag distance, measures
the braking model (:mod:`analysis.braking`: stopping path and time from each speed,
both directions, while turning; the creep), and for each robot of the case derives

* the recommended safety radius: footprint radius + B(v_max) + creep·T(v_max)
  + v_max·delay, B and T the braking model's fits and the delay that of the robot's
  loop (:func:`analysis.braking.loop_delay`). Each disc covers its own robot's run, so
  two robots cut at once at the edge of their discs stop apart;
* the largest v_max for which the robot's safety radius suffices: the largest v with
  footprint + B(v) + creep·T(v) + v·delay <= safety radius (bisection on the model;
  above the measured v_max the fit is extrapolated);

and, where the FMU declares them, the white-box models (:mod:`analysis.crosscheck`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .blackbox import FRACTIONS, LagMeasure, analyse_loop, measure_lag
from .braking import SPEEDS, BrakingModel, measure_braking, with_delay
from .crosscheck import WhiteBox, agreement, predicted_lag, white_box
from .drive import Driver
from .fleet import PlantCase, RobotCase
from .identify import discrete_response

__all__ = ["CaseAnalysis", "Verdict", "analyse_case", "max_speed_for_radius"]

#: The largest v_max searched above a robot's own v_max, as a multiple of it.
SEARCH_ABOVE = 4.0
#: Bisection steps of the v_max search (the bracket shrinks 2^-n).
SEARCH_STEPS = 10
#: A measured deceleration below this fraction of the linear model's counts as a rate limit.
RATE_LIMITED = 0.98


@dataclass(frozen=True)
class Verdict:
    """One robot's safety radius against its plant's lag distance.

    Attributes
    ----------
    robot : RobotCase
    lag_distance : float
        Straight cut at the robot's v_max, m (the former criterion, kept for comparison).
    recommended_safety_radius : float
        footprint_radius + B(v_max) + creep·T(v_max) + v_max·delay, m.
    max_v_for_radius : float
        Largest v_max (m/s) for which the robot's safety radius suffices.
    max_v_searched : float
        Upper end of that search, m/s: when max_v_for_radius equals it, the radius suffices
        at least up to there.
    suffices : bool
        safety_radius >= recommended_safety_radius.
    braking : BrakingModel
        The plant's braking model with this robot's loop delay.
    """

    robot: RobotCase
    lag_distance: float
    recommended_safety_radius: float
    max_v_for_radius: float
    max_v_searched: float
    suffices: bool
    braking: BrakingModel | None = None


@dataclass
class CaseAnalysis:
    """Everything ``lvca analyze`` found for one plant case.

    Attributes
    ----------
    case : PlantCase
    loops : dict of str to LoopAnalysis
        ``"v"`` and ``"omega"``.
    lag : LagMeasure
        Cut from v_max to 0.
    lags : list of LagMeasure
        Every cut measured (the grid and the v_max searches), by speed.
    deceleration_limit : float
        Peak deceleration after the cut from v_max, m/s².
    deceleration_linear : float
        What the identified v model predicts for the same cut, m/s².
    verdicts : list of Verdict
    white : WhiteBox
    agreements : dict of str to LoopAgreement
        Per loop, when the white-box models exist.
    white_lag : float
        The white-box prediction of the lag distance at v_max, m (nan without the models).
    runs : int
        FMU runs made.
    braking : BrakingModel
        The plant's braking model (no delay: each verdict's carries its robot's).
    """

    case: PlantCase
    loops: dict
    lag: LagMeasure
    lags: list
    deceleration_limit: float
    deceleration_linear: float
    verdicts: list = field(default_factory=list)
    white: WhiteBox | None = None
    agreements: dict = field(default_factory=dict)
    white_lag: float = math.nan
    runs: int = 0
    braking: BrakingModel | None = None

    @property
    def deceleration_limited(self) -> bool:
        return self.deceleration_limit < RATE_LIMITED * self.deceleration_linear


class _Lags:
    """Lag distance as a function of the cut speed, each speed measured once by an FMU run."""

    def __init__(self, driver: Driver, hold: float, v_max: float):
        self.driver, self.hold, self.v_max = driver, hold, v_max
        self.measured: dict[float, LagMeasure] = {}

    def __call__(self, v: float) -> LagMeasure:
        if v not in self.measured:
            self.measured[v] = measure_lag(self.driver, v, self.hold, self.v_max)
        return self.measured[v]


def max_speed_for_radius(lags, robot: RobotCase) -> tuple[float, float]:
    """Largest v with footprint + lag(v) + v·delay <= safety radius, and the top of the search (m/s).

    ``lags(v)`` gives the lag measure (``.distance``, m) of a cut from v (m/s); it is assumed to
    grow with v. Below v_max the bracket comes from the step grid, above it from 1.5, 2, 3 and
    4 times v_max; then SEARCH_STEPS bisection steps.
    """
    def fits(v: float) -> bool:
        return robot.footprint_radius + lags(v).distance + v * robot.delay <= robot.safety_radius

    top = SEARCH_ABOVE * robot.v_max
    if fits(robot.v_max):
        low, high = robot.v_max, None
        for factor in (1.5, 2.0, 3.0, SEARCH_ABOVE):
            if not fits(factor * robot.v_max):
                high = factor * robot.v_max
                break
            low = factor * robot.v_max
        if high is None:
            return top, top
    else:
        grid = [f * robot.v_max for f in FRACTIONS[:-1]]
        ok = [v for v in grid if fits(v)]
        low = max(ok) if ok else 0.0
        high = min(v for v in grid + [robot.v_max] if v > low)
    for _ in range(SEARCH_STEPS):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if fits(middle) else (low, middle)
    return low, top


@dataclass(frozen=True)
class _Run:
    distance: float


def _model_run(model: BrakingModel):
    """``lags`` for :func:`max_speed_for_radius` from the braking model: B(v) + creep·T(v) (m)."""
    return lambda v: _Run(model.stopping_distance(v) + model.creep_m_s * model.stopping_time(v))


#: Plant cases analysed by this process (for tests: one analysis per distinct case).
analyses = 0


def analyse_case(case: PlantCase) -> CaseAnalysis:
    """Drive, identify and measure ``case``'s plant; a verdict for each of its robots."""
    global analyses
    analyses += 1
    with Driver(case.spec, case.h) as driver:
        loops = {"v": analyse_loop(driver, "v", case.v_max), "omega": analyse_loop(driver, "omega", case.omega_max)}
        hold = loops["v"].runs[0].hold
        lags = _Lags(driver, hold, case.v_max)
        lag = lags(case.v_max)
        # the linear model's deceleration for the same cut, to tell a rate limit from the loop's own speed
        n = round(hold / case.h)
        u = np.concatenate((np.full(n, case.v_max), np.zeros(len(lag.velocity))))
        fit = loops["v"].fit
        predicted = discrete_response(fit.num, fit.den, case.h, u)[n:]
        braking = measure_braking(driver, case.v_max, case.omega_max, SPEEDS)
        verdicts = []
        for robot in case.robots:
            robot_lag = lags(robot.v_max).distance
            model = with_delay(braking, robot.delays or {"counted_s": robot.delay})
            recommended = model.radius(robot.footprint_radius, robot.v_max)
            best, top = max_speed_for_radius(_model_run(model), replace(robot, delay=model.delay_s))
            verdicts.append(Verdict(robot, robot_lag, recommended, best, top,
                                    robot.safety_radius >= recommended, model))
        runs = driver.runs
    result = CaseAnalysis(case=case, loops=loops, lag=lag, lags=sorted(lags.measured.values(), key=lambda m: m.v_cut),
                          deceleration_limit=lag.peak_deceleration,
                          deceleration_linear=float(np.max(-np.diff(predicted)) / case.h),
                          verdicts=verdicts, runs=runs, braking=braking)
    result.white = white_box(case.spec.fmu, case.spec.parameters)
    if result.white.loops is not None:
        result.agreements = {k: agreement(loops[k].fit, result.white.loops[k]) for k in ("v", "omega")}
        result.white_lag = predicted_lag(case.spec.fmu, case.spec.parameters, case.v_max)
    return result
