"""The braking model (:class:`BrakingModel`) and its conservative fits (linear programmes)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import AnalysisError

__all__ = ["BrakingModel", "MARGIN_ABS", "MARGIN_REL", "TIME_MARGIN_ABS", "fit_quadratic", "fit_time", "with_delay"]

#: Margins of the fit: B >= (1 + MARGIN_REL)·d + MARGIN_ABS (m).
MARGIN_REL, MARGIN_ABS = 0.02, 0.001
#: Margin of the time fit, s.
TIME_MARGIN_ABS = 0.01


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


def fit_time(points) -> tuple[float, float]:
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


def with_delay(model: BrakingModel, delay: dict) -> BrakingModel:
    """``model`` with the loop delay of :func:`.delay.loop_delay` (its ``counted_s``, s)."""
    return replace(model, delay_s=float(delay["counted_s"]), delays=dict(delay))
