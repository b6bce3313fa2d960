"""The black-box report: ``report.md``, ``analysis.json`` and four figures per analysed plant.

Figures are drawn on :class:`matplotlib.figure.Figure` objects (no pyplot state,
no display). Each plant case is named after its first robot: ``<name>_steps.png``
(normalised step responses at every amplitude, with the identified model),
``<name>_frequency.png`` (the sweep against the model, and the white-box model
where there is one) and ``<name>_lag.png`` (speed and distance after the cut) and ``<name>_braking.png``
(the stopping paths by speed against the braking model's B(v)).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import control
import numpy as np
from matplotlib.figure import Figure

from .blackbox import FRACTIONS, LINEARITY, STOPPED, LoopAnalysis
from .figures import finish_bode_column
from .identify import STEP_MEAN
from .linear import format_tf
from .safety import CaseAnalysis

__all__ = ["figure_names", "render", "summary", "to_json"]

_TITLES = {"v": "linear velocity (v_ref → v)", "omega": "angular velocity (ω_ref → ω)"}


def figure_names(a: CaseAnalysis) -> tuple[str, str, str, str]:
    return tuple(f"{a.case.name}_{kind}.png" for kind in ("steps", "frequency", "lag", "braking"))


def _f(x, digits: int = 4) -> str:
    if isinstance(x, float) and math.isnan(x):
        return "–"
    if isinstance(x, float) and math.isinf(x):
        return "∞"
    return f"{x:.{digits}g}"


def _clean(value):
    """The value with every non-finite float written as null (a static gain's bandwidth, a −3 dB
    point outside the sweep): strict JSON, no NaN or Infinity literals."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.bool_):
        return bool(value)
    return value


# -- analysis.json -----------------------------------------------------------------

def _structure(loop: LoopAnalysis, h: float) -> str:
    """The identified structure, and why a static gain is one."""
    return f"static gain: no lag measurable at h = {h:g} s" if loop.fit.static else loop.fit.structure


def _tf_text(loop: LoopAnalysis) -> str:
    return _f(loop.fit.dc_gain) if loop.fit.static else format_tf(loop.fit.tf)


def _loop_json(loop: LoopAnalysis, h: float) -> dict:
    fit = loop.fit
    return {
        "num": list(fit.num), "den": list(fit.den), "structure": _structure(loop, h),
        "fit_error": fit.fit_error, "fit_error_by_structure": fit.errors,
        "time_constants_s": list(fit.time_constants),
        "rise_time_s": loop.metrics["rise_time_s"], "settling_time_s": loop.metrics["settling_time_s"],
        "overshoot_pct": loop.metrics["overshoot_pct"], "bandwidth_rad_s": loop.metrics["bandwidth_rad_s"],
        "dc_gain": loop.metrics["dc_gain"],
        "measured": loop.measured,
        "limit": loop.limit, "linear_limit": loop.linear_limit, "saturated": loop.saturated,
        "identified_on_amplitude": loop.identified_on.amplitude, "measurement": loop.measurement,
        "steps": [{"amplitude": r.amplitude, "deviation_pct": r.deviation} for r in loop.runs],
        "sweep": [{"frequency_rad_s": p.frequency, "gain": abs(p.measured),
                   "phase_deg": math.degrees(np.angle(p.measured)), "model_gain": abs(p.model),
                   "model_phase_deg": math.degrees(np.angle(p.model))} for p in loop.sweep],
        "sweep_error_pct": loop.sweep_error, "sweep_bandwidth_rad_s": loop.sweep_bandwidth,
    }


def to_json(analyses: list[CaseAnalysis], source: str) -> dict:
    """The content of analysis.json: per robot its verdict and loops, per plant everything, and
    the number of analyses (one per distinct plant)."""
    from .braking import fmu_sha256

    robots, plants = {}, {}
    for a in analyses:
        loops = {k: _loop_json(v, a.case.h) for k, v in a.loops.items()}
        plants[a.case.name] = {
            "fmu": str(a.case.spec.fmu), "model_name": a.case.model_name,
            "fmu_sha256": fmu_sha256(Path(a.case.spec.fmu).resolve()),
            "parameters": a.case.spec.parameters, "start_parameters": sorted(a.case.start),
            "ports": {r: {"variable": p.variable, "scale": p.scale} for r, p in a.case.spec.ports.items()},
            "h_s": a.case.h, "v_max_mps": a.case.v_max, "omega_max_rad_s": a.case.omega_max,
            "robots": [r.name for r in a.case.robots], "fmu_runs": a.runs,
            "loops": loops, "lag_distance_m": a.lag.distance, "stop_time_s": a.lag.stop_time,
            "deceleration_limit_mps2": a.deceleration_limit, "deceleration_linear_mps2": a.deceleration_linear,
            "deceleration_limited": a.deceleration_limited,
            "lag_by_speed": [{"v_cut_mps": m.v_cut, "lag_distance_m": m.distance} for m in a.lags],
            "white_box": ({k: {"T": g.white_tf, "step_rms_pct": g.step_rms, "step_max_pct": g.step_max,
                               "dc_gain": g.dc_gain_white, "bandwidth_rad_s": g.bandwidth_white,
                               "bandwidth_ratio": g.bandwidth_ratio, "rise_time_s": g.rise_time_white,
                               "settling_time_s": g.settling_time_white, "overshoot_pct": g.overshoot_white}
                           for k, g in a.agreements.items()} | {"lag_distance_m": a.white_lag}
                          if a.agreements else {"none": a.white.reason}),
        }
        for v in a.verdicts:
            robots[v.robot.name] = {
                "plant": a.case.name, "v_max_mps": v.robot.v_max, "safety_radius_m": v.robot.safety_radius,
                "footprint_radius_m": v.robot.footprint_radius, "delay_s": v.robot.delay,
                "lag_distance_m": v.lag_distance, "recommended_safety_radius_m": v.recommended_safety_radius,
                "max_v_for_radius_mps": v.max_v_for_radius, "max_v_searched_mps": v.max_v_searched,
                "suffices": v.suffices, "verdict": "suffices" if v.suffices else "too small",
                "deceleration_limit_mps2": a.deceleration_limit,
                "saturated": {k: loop.saturated for k, loop in a.loops.items()},
                "loops": {k: {key: loops[k][key] for key in ("num", "den", "fit_error", "rise_time_s",
                                                             "settling_time_s", "overshoot_pct", "bandwidth_rad_s")}
                          for k in loops},
                "delays": dict(v.robot.delays), "delays_assumed": _delays_text(v.robot.delays, a.case.bare),
            }
            if v.braking is not None:
                robots[v.robot.name]["braking"] = v.braking.to_json()
    return {"source": source, "analyses": len(analyses), "robots": robots, "plants": plants}


# -- text ------------------------------------------------------------------------------

def _verdict_line(v) -> str:
    r = v.robot
    if v.suffices:
        more = ("at least up to " if v.max_v_for_radius >= v.max_v_searched else "up to ")
        return (f"**suffices**: {r.safety_radius:.3g} m ≥ {v.recommended_safety_radius:.3f} m; the radius would "
                f"hold {more}v_max = {v.max_v_for_radius:.3f} m/s")
    return (f"**too small**: {r.safety_radius:.3g} m < {v.recommended_safety_radius:.3f} m needed; use a safety radius "
            f"of at least {v.recommended_safety_radius:.3f} m, or v_max ≤ {v.max_v_for_radius:.3f} m/s")


#: What a bare FMU's report says of delays: ``--fmu`` has no scenario to take them from.
NO_DELAYS_BARE = ("none (--fmu analyses the plant alone: no scenario, so no top-level delay, [robots.delays] "
                  "or filter.site; analyse a scenario to count them)")


def _delays_text(d: dict, bare: bool = False) -> str:
    """The delays a verdict assumed, in words: the site, what was counted, and what was not
    (the channels at site robot, a packet loss)."""
    if bare:
        return NO_DELAYS_BARE
    if not d:
        return "no delay"
    site = d.get("site", "robot")
    command, feedback = d.get("command_s", 0), d.get("feedback_s", 0)
    text = f"site {site}, delay {d.get('delay_s', 0):g} s"
    if site == "operator" and (command or feedback):
        text += f", command {command:g} s, feedback {feedback:g} s"
    text += f": {d.get('counted_s', 0):g} s counted"
    if site != "operator" and (command or feedback):
        text += (f"; the scenario's command {command:g} s, feedback {feedback:g} s delays of [robots.delays] are "
                 "not part of this analysis (at site robot the filter cuts on the true state)")
    if d.get("loss"):
        text += f"; packet loss {d['loss']:g} is outside the contract (docs/method.md)"
    return text


def _file_and_model(c) -> str:
    """'robot_a.fmu, model SkidBot', or just 'SkidBot.fmu' where the file is named after its model."""
    fmu = Path(c.spec.fmu)
    return fmu.name if fmu.stem == c.model_name else f"{fmu.name}, model {c.model_name}"


def _sharing(analyses: list[CaseAnalysis]) -> str:
    """One line: how many robots, how many analyses, and which robots share each."""
    robots = sum(len(a.case.robots) for a in analyses)
    parts = [f"{a.case.plant_name} " + ("(--fmu)" if a.case.bare else f"for {', '.join(r.name for r in a.case.robots)}")
             for a in analyses]
    return (f"{robots} robot{'s' if robots != 1 else ''}, {len(analyses)} "
            f"analys{'es' if len(analyses) != 1 else 'is'}: " + "; ".join(parts))


def summary(analyses: list[CaseAnalysis]) -> str:
    """A few lines per robot for stdout."""
    lines = [_sharing(analyses)]
    for a in analyses:
        for v in a.verdicts:
            b = v.braking
            lines.append(f"{v.robot.name} ({_file_and_model(a.case)}): lag distance {v.lag_distance:.3f} m from "
                         f"{v.robot.v_max:.3g} m/s; braking while turning B = {b.stopping_distance(v.robot.v_max):.3f} m, "
                         f"creep {b.creep_m_s:.3g} m/s; delays assumed: {_delays_text(v.robot.delays, a.case.bare)}; "
                         f"recommended safety radius {v.recommended_safety_radius:.3f} m; "
                         f"largest v_max for r = {v.robot.safety_radius:.3g} m: {v.max_v_for_radius:.3f} m/s; "
                         + ("suffices" if v.suffices else "TOO SMALL"))
        for k, loop in a.loops.items():
            lines.append(f"  {k}: {_tf_text(loop)} ({_structure(loop, a.case.h)}, fit error "
                         f"{loop.fit.fit_error:.2g} %), rise {loop.metrics['rise_time_s']:.3g} s, "
                         f"bandwidth {_f(loop.metrics['bandwidth_rad_s'], 3)} rad/s, "
                         + (f"SATURATED above {loop.linear_limit:.3g} {loop.unit}" if loop.saturated else "linear up to the limit"))
    return "\n".join(lines)


def _shared_text(c) -> str:
    """The plant's model name, and which robots share its analysis and why."""
    from .braking import fmu_sha256

    start = ", ".join(f"`{n}`" for n in sorted(c.start)) or "none known"
    same = (f"the FMU's content (sha256 {fmu_sha256(Path(c.spec.fmu).resolve())[:12]}…), the parameters but the "
            f"start pose, the ports, h, v_max and the ω limit")
    head = f"Model `{c.model_name}`; start-pose parameters (no part of the dynamics): {start}."
    if c.bare or len(c.robots) == 1:
        return f"{head}\n"
    names = ", ".join(r.name for r in c.robots)
    return (f"{head} One analysis for {len(c.robots)} robots ({names}): they share {same}; it was driven "
            f"from {c.robots[0].name}'s start.\n")


def _assumed_delays_text(a: CaseAnalysis) -> str:
    """The delays the plant's analysis assumed: none in the experiments; per robot in its radius."""
    head = ("**Delays assumed.** The experiments below drive the FMU directly, without delay; the delay in each "
            "robot's loop enters only its recommended radius (v_max·delay, docs/analysis.md \"Braking\"). ")
    if a.case.bare:
        return head + f"Delays assumed: {NO_DELAYS_BARE}.\n"
    return head + "; ".join(f"{v.robot.name}: {_delays_text(v.robot.delays)}" for v in a.verdicts) + ".\n"


def _case_markdown(a: CaseAnalysis) -> list[str]:
    c = a.case
    steps, freq, lag, brake = figure_names(a)
    out = [f"## Plant {c.title}\n",
           f"FMU `{c.spec.fmu}` ({c.source}), parameters {c.spec.parameters or 'as the FMU starts'}; "
           f"h = {c.h:g} s; experiments up to v_max = {c.v_max:g} m/s and ω = {c.omega_max:g} rad/s; "
           f"{a.runs} FMU runs.\n",
           _shared_text(c), _assumed_delays_text(a),
           "| role | variable | scale to SI |", "|---|---|---|"]
    for role, port in c.spec.ports.items():
        out.append(f"| {role} | `{port.variable}` | {'from the FMU unit' if port.scale is None else _f(port.scale)} |")
    if "omega" not in c.spec.ports:
        out.append("| omega | (none) | estimated from theta over each step, as `lvca run` does |")
    out.append("")
    out.append("### Identified velocity loops\n")
    out.append("| loop | G(s) | structure | fit error (% RMS) | rise (s) | settling 2 % (s) | overshoot (%) "
               "| bandwidth (rad/s) | FMU step: rise / settling / overshoot | sweep error (%) | sweep −3 dB (rad/s) |")
    out.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for k, loop in a.loops.items():
        m, ms = loop.metrics, loop.measured
        out.append(f"| {k} | {_tf_text(loop)} | {_structure(loop, c.h)} | {loop.fit.fit_error:.2g} "
                   f"| {m['rise_time_s']:.3f} | {m['settling_time_s']:.3f} | {m['overshoot_pct']:.2f} "
                   f"| {_f(m['bandwidth_rad_s'])} | {ms['rise_time_s']:.3f} / {ms['settling_time_s']:.3f} / "
                   f"{ms['overshoot_pct']:.2f} | {loop.sweep_error:.2g} | {_f(loop.sweep_bandwidth)} |")
    out.append("")
    out.append(f"Each model was fitted to the FMU's step of {a.loops['v'].identified_on.amplitude:.4g} m/s "
               f"(v) and {a.loops['omega'].identified_on.amplitude:.4g} rad/s (ω) and its cut, simulated with the "
               "reference held over each step (exact ZOH); fit error = RMS of FMU − model, % of the step. The "
               "simplest structure whose error is not halved by the next one is kept. Rise, settling and overshoot "
               "are the identified model's (`control.step_info`), the FMU's own step beside them on the grid k·h; "
               "the sweep (sines at half the largest linear amplitude) checks the model in the frequency domain.\n")
    for k, loop in a.loops.items():
        if loop.measurement == STEP_MEAN:
            out.append("The ω output is the mean over each step of the FMU's yaw rate (from theta), and the model is "
                       "compared with that mean, so it is the yaw rate itself that is identified.\n")
    out.append("### Saturation\n")
    out.append(f"A step counts as linear when its response divided by its amplitude stays within {LINEARITY:g} % "
               "of the smallest step's, over the rise, the hold and the cut; the limit is refined by bisection.\n")
    out.append("| loop | steps (amplitude: deviation %) | largest linear amplitude | verdict |")
    out.append("|---|---|---|---|")
    for k, loop in a.loops.items():
        steps_text = ", ".join(f"{r.amplitude:.3g}: {r.deviation:.2g}" for r in loop.runs)
        out.append(f"| {k} | {steps_text} | {loop.linear_limit:.4g} {loop.unit} | "
                   + (f"**saturated** above {loop.linear_limit:.4g} {loop.unit} (limit {loop.limit:g})"
                      if loop.saturated else f"linear up to {loop.limit:g} {loop.unit}") + " |")
    out.append("")
    out.append(f"![steps]({steps})\n")
    out.append(f"![frequency response]({freq})\n")
    out.append("### Cut from v_max, lag distance and safety radius\n")
    out.append(f"v_ref is held at {c.v_max:g} m/s until the robot has settled ({a.lag.v_at_cut:.4f} m/s at the cut), "
               f"then set to 0. Peak deceleration **{a.deceleration_limit:.4g} m/s²** "
               f"(the identified linear model predicts {a.deceleration_linear:.4g} m/s²: "
               + ("**a deceleration limit binds**" if a.deceleration_limited else "no deceleration limit binds")
               + f"). Lag distance: **{a.lag.distance:.4f} m** along the heading until |v| < "
               f"{100 * STOPPED:g} % of v_max for good ({a.lag.stop_time:.2f} s after the cut).\n")
    out.append("| cut from (m/s) | lag distance (m) |")
    out.append("|---|---|")
    shown = [f * c.v_max for f in FRACTIONS] + [v.max_v_for_radius for v in a.verdicts]
    for m in a.lags:  # the grid and each robot's answer (analysis.json has the bisection's runs too)
        if any(math.isclose(m.v_cut, v, rel_tol=1e-12) for v in shown):
            out.append(f"| {m.v_cut:.4g} | {m.distance:.4f} |")
    out.append("")
    out.append(f"![lag]({lag})\n")
    out.append("| robot | v_max (m/s) | safety / footprint radius (m) | lag distance (m) | recommended safety radius (m) "
               "| largest v_max for its radius (m/s) | verdict |")
    out.append("|---|---|---|---|---|---|---|")
    for v in a.verdicts:
        r = v.robot
        out.append(f"| {r.name} | {r.v_max:g} | {r.safety_radius:g} / {r.footprint_radius:g} | {v.lag_distance:.4f} "
                   f"| {v.recommended_safety_radius:.4f} | {v.max_v_for_radius:.4f}"
                   f"{' (searched up to here)' if v.max_v_for_radius >= v.max_v_searched else ''} | {_verdict_line(v)} |")
    out.append("")
    out.append("The recommended safety radius is footprint + B(v_max) + creep·T(v_max) + v_max·delay, from "
               "the braking model below (not the straight lag distance): LVCA leaves ω to the operator, so a "
               "robot can turn toward a neighbour already at the safety distance, be cut from v_max to 0 in one "
               "step and keep turning while it brakes. With each robot's margin covering its own run, two robots "
               "cut at once at the edge of their discs stop before their footprints touch.\n")
    out.extend(_braking_markdown(a, brake))
    out.append("### White-box cross-check\n")
    if not a.agreements:
        out.append(f"None: {a.white.reason}. The black-box results above stand alone.\n")
        return out
    out.append("The FMU declares the parameters of docs/plant.md, so the PID + unicycle models of "
               "`analysis.linear` exist too. Unit-step responses compared over ten white-box settling times:\n")
    out.append("| loop | white-box T(s) | step RMS / max difference (% of step) | DC gain black / white "
               "| bandwidth black / white (rad/s) | rise white (s) | overshoot white (%) |")
    out.append("|---|---|---|---|---|---|---|")
    for k, g in a.agreements.items():
        out.append(f"| {k} | {g.white_tf} | {g.step_rms:.2g} / {g.step_max:.2g} | {g.dc_gain_black:.4f} / "
                   f"{g.dc_gain_white:.4f} | {g.bandwidth_black:.4g} / {g.bandwidth_white:.4g} "
                   f"| {g.rise_time_white:.3f} | {g.overshoot_white:.2f} |")
    out.append("")
    worst = max(g.step_rms for g in a.agreements.values())
    out.append(f"The two models agree to {worst:.2g} % RMS of the step. A slow mode that is hardly excited "
               "(a near pole-zero pair) is the least well identified part, so overshoot can differ more than "
               f"the step responses do. White-box lag distance at v_max (braking at the torque limit, then "
               f"the linear loop): {a.white_lag:.4f} m, against {a.lag.distance:.4f} m measured.\n")
    return out


def _braking_markdown(a: CaseAnalysis, figure: str) -> list[str]:
    from .braking import CONFIRM, CREEP_BAND, PERIOD, STOP_FRACTION

    b = a.braking
    if b is None:
        return []
    decel = "∞" if math.isinf(b.decel_m_s2) else f"{b.decel_m_s2:.4g} m/s²"
    out = ["### Braking\n",
           f"From each speed (held straight from rest until settled, and cut while accelerating on a step to "
           f"v_max) v_ref is cut to 0 while ω_ref is 0, +{b.omega_max_rad_s:g}, −{b.omega_max_rad_s:g} rad/s, "
           f"a sine or a square wave of ±{b.omega_max_rad_s:g} rad/s (period {PERIOD:g} s); the worst of them. "
           f"Stopped: |v| below {100 * STOP_FRACTION:g} % of v_max (or {CREEP_BAND:g} × the pattern's creep) for "
           f"{CONFIRM:g} s; the distance is the path length ∫|v| dt.\n",
           "| speed (m/s) | forward path (m) | forward time (s) | reverse path (m) | reverse time (s) | B(v) (m) |",
           "|---|---|---|---|---|---|"]
    for i, v in enumerate(b.speeds_m_s):
        out.append(f"| {v:.3g} | {b.forward_distance_m[i]:.4f} | {b.forward_time_s[i]:.2f} | "
                   f"{b.reverse_distance_m[i]:.4f} | {b.reverse_time_s[i]:.2f} | {b.stopping_distance(v):.4f} |")
    out.append("")
    out.append(f"Model (what the filter reads, `robots.<name>.braking.model`): **B(v) = {b.lag_s:.4g} s·|v| + "
               f"v²/(2·{decel})**, ≥ every measured path (+2 % + 1 mm); T(v) = {b.time_lag_s:.3g} s + |v|/"
               + ("∞" if math.isinf(b.time_decel_m_s2) else f"{b.time_decel_m_s2:.4g} m/s²")
               + f"; creep {b.creep_m_s:.4g} m/s (largest |v| with v_ref = 0 while turning), "
               f"{b.creep_drift_10s_m:.4f} m drifted in 10 s from rest.\n")
    if b.by_pattern:
        out.append("Which turning costs what, from v_max (path in m; creep from rest with v_ref = 0, m/s):\n")
        out.append("| ω_ref after the cut | forward path | reverse path | creep | drift in 10 s (m) |")
        out.append("|---|---|---|---|---|")
        for p, t in b.by_pattern.items():
            out.append(f"| {p} | {t['forward_distance_m'][-1]:.4f} | {t['reverse_distance_m'][-1]:.4f} "
                       f"| {t['creep_m_s']:.4g} | {t['creep_drift_10s_m']:.4f} |")
        out.append("")
    out.append("| robot | delays assumed | delay counted (s) | B(v_max) (m) | creep·T(v_max) (m) | v_max·delay (m) "
               "| recommended radius (m) |")
    out.append("|---|---|---|---|---|---|---|")
    for v in a.verdicts:
        m, r = v.braking, v.robot
        out.append(f"| {r.name} | {_delays_text(r.delays, a.case.bare)} | {m.delay_s:g} | {m.stopping_distance(r.v_max):.4f} "
                   f"| {m.creep_m_s * m.stopping_time(r.v_max):.4f} | {r.v_max * m.delay_s:.4f} "
                   f"| {v.recommended_safety_radius:.4f} |")
    out.append("")
    out.append(f"![braking]({figure})\n")
    return out


def _markdown(analyses: list[CaseAnalysis], source: str) -> str:
    out = ["# Black-box control analysis\n", f"Source: {source}.\n", f"{_sharing(analyses)}.\n", "## Verdicts\n",
           "| robot | plant FMU | lag distance (m) | braking path B(v_max) (m) | delays assumed "
           "| recommended safety radius (m) | largest v_max (m/s) | saturated (v / ω) | verdict |",
           "|---|---|---|---|---|---|---|---|---|"]
    for a in analyses:
        for v in a.verdicts:
            sat = " / ".join("yes" if a.loops[k].saturated else "no" for k in ("v", "omega"))
            braking = "–" if v.braking is None else f"{v.braking.stopping_distance(v.robot.v_max):.4f}"
            out.append(f"| {v.robot.name} | {a.case.plant_name} | {v.lag_distance:.4f} | {braking} "
                       f"| {_delays_text(v.robot.delays, a.case.bare)} | {v.recommended_safety_radius:.4f} "
                       f"| {v.max_v_for_radius:.4f} | {sat} | {_verdict_line(v)} |")
    out.append("")
    out.append("The recommended radius covers the braking while turning, the creep and the delay (see each "
               "plant's Braking section); the lag distance is the straight cut's, for comparison.\n")
    out.append("")
    for a in analyses:
        out.extend(_case_markdown(a))
    return "\n".join(out)


# -- figures --------------------------------------------------------------------------

def _steps_figure(a: CaseAnalysis, path: Path) -> None:
    from .identify import discrete_response

    fig = Figure(figsize=(12, 4.8), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, (k, loop) in zip(axes, a.loops.items()):
        for r in loop.runs:
            rec = r.record
            ax.plot(rec.time, rec.output(k) / r.amplitude, lw=0.9,
                    label=f"{r.amplitude:.3g} {loop.unit}: {r.deviation:.2g} %")
        rec = loop.identified_on.record
        model = discrete_response(loop.fit.num, loop.fit.den, a.case.h, rec.reference(k), loop.measurement)
        ax.plot(rec.time, model / loop.identified_on.amplitude, "k--", lw=1.2, label="identified model")
        ax.set_title(f"{_TITLES[k]}: linear up to {loop.linear_limit:.3g} {loop.unit}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("output / step amplitude")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.savefig(path, dpi=100)


def _db(values) -> np.ndarray:
    """20·log10|values|; a gain of 0 (a sine sampled at its zeros) is -inf dB, which a plot leaves out."""
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(np.asarray(values)).reshape(-1))


def _frequency_figure(a: CaseAnalysis, path: Path) -> None:
    fig = Figure(figsize=(12, 6), layout="constrained")
    axes = fig.subplots(2, 2, sharex="col")
    for col, (k, loop) in enumerate(a.loops.items()):
        w = np.array([p.frequency for p in loop.sweep])
        grid = np.geomspace(w[0] / 3, w[-1] * 3, 400)
        curves = [("identified model", loop.fit.tf, "k-")]  # continuous
        if k in a.agreements:
            curves.append(("white-box model", a.white.loops[k].closed_loop, "C3:"))
        for label, sys, style in curves:
            resp = control.frequency_response(sys, grid)
            axes[0, col].semilogx(grid, _db(resp.magnitude), style, label=label)
            axes[1, col].semilogx(grid, np.degrees(np.unwrap(np.asarray(resp.phase).reshape(-1))), style, label=label)
        # the sweep is sampled with the input held: it matches the model's ZOH equivalent, whose
        # phase lags the continuous curve by about w·h/2 near the Nyquist frequency
        for values, style, label in (([p.measured for p in loop.sweep], "o", "FMU sweep (sampled)"),
                                     ([p.model for p in loop.sweep], "kx", "identified model, sampled (ZOH)")):
            values = np.array(values)
            axes[0, col].semilogx(w, _db(values), style, label=label)
            axes[1, col].semilogx(w, np.degrees(np.unwrap(np.angle(values))), style, label=label)
        axes[0, col].axhline(float(_db(abs(loop.fit.dc_gain) / math.sqrt(2))[0]), color="0.6", ls=":", lw=0.8)
        finish_bode_column(axes, col, f"{_TITLES[k]}: bandwidth {_f(loop.metrics['bandwidth_rad_s'], 3)} rad/s",
                           "gain (dB)")
    fig.savefig(path, dpi=100)


def _lag_figure(a: CaseAnalysis, path: Path) -> None:
    fig = Figure(figsize=(12, 4.5), layout="constrained")
    ax_v, ax_x = fig.subplots(1, 2)
    lag = a.lag
    shown = lag.time <= max(3 * lag.stop_time, 2.0)
    ax_v.plot(lag.time[shown], lag.velocity[shown], label="FMU")
    ax_v.axhline(STOPPED * a.case.v_max, color="0.6", ls=":", lw=0.8, label=f"{100 * STOPPED:g} % of v_max")
    ax_v.axvline(lag.stop_time, color="C3", ls=":", lw=0.8, label=f"stopped {lag.stop_time:.2f} s")
    ax_v.set_title(f"speed after the cut {a.case.v_max:g} → 0 m/s (peak deceleration {a.deceleration_limit:.3g} m/s²)")
    ax_v.set_ylabel("v (m/s)")
    ax_x.plot(lag.time[shown], lag.travel[shown], label=f"lag distance {lag.distance:.3f} m")
    for i, v in enumerate(a.verdicts):
        margin = v.robot.safety_radius - v.robot.footprint_radius
        ax_x.axhline(margin, color=f"C{i + 1}", lw=1, ls="--", label=f"{v.robot.name}: margin {margin:.3g} m")
    ax_x.set_title("distance along the heading after the cut")
    ax_x.set_ylabel("m")
    for ax in (ax_v, ax_x):
        ax.set_xlabel("time after the cut (s)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=100)


def _braking_figure(a: CaseAnalysis, path: Path) -> None:
    b = a.braking
    fig = Figure(figsize=(7, 4.5), layout="constrained")
    ax = fig.subplots()
    v = np.array(b.speeds_m_s)
    ax.plot(v, b.forward_distance_m, "o-", label="forward, worst turning")
    ax.plot(v, b.reverse_distance_m, "s-", label="reverse, worst turning")
    grid = np.linspace(0, v[-1], 200)
    ax.plot(grid, [b.stopping_distance(x) for x in grid], "k--", label="model B(v)")
    ax.set_xlabel("speed at the cut (m/s)")
    ax.set_ylabel("stopping path (m)")
    ax.set_title(f"braking of {Path(a.case.spec.fmu).name} while turning (±{b.omega_max_rad_s:g} rad/s)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=100)


def render(analyses: list[CaseAnalysis], out_dir, source: str) -> Path:
    """Write report.md, analysis.json and every plant's figures into ``out_dir``; return report.md."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for a in analyses:
        steps, freq, lag, brake = figure_names(a)
        _steps_figure(a, out / steps)
        _frequency_figure(a, out / freq)
        _lag_figure(a, out / lag)
        if a.braking is not None:
            _braking_figure(a, out / brake)
    (out / "analysis.json").write_text(json.dumps(_clean(to_json(analyses, source)), indent=2, allow_nan=False) + "\n",
                                       encoding="utf-8")
    report = out / "report.md"
    report.write_text(_markdown(analyses, source), encoding="utf-8")
    return report
