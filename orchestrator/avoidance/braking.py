"""The plants' braking models for LVCA's safe variant (docs/method.md, "The safe variant").

``filter.braking`` names an analysis.json written by ``lvca analyze`` (each robot's
``braking.model``), or says "auto": then each distinct plant is measured at start-up
(:func:`orchestrator.avoidance.measure.auto_braking`, cached by FMU hash and parameters; the
measurement ``lvca analyze`` reports too). The measurement needs scipy and drives FMUs, so it is
imported only when "auto" is asked for.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

import lvca

from ..errors import FMUError, Problem, ScenarioError

#: The keys of a robot's ``braking.model`` in analysis.json, with lvca.Braking's field and unit.
MODEL_KEYS = {"lag_s": ("lag", "s"), "decel_m_s2": ("decel", "m/s^2"), "delay_s": ("delay", "s"),
              "creep_m_s": ("creep", "m/s")}


def _problem(path, key: str, value, message: str) -> ScenarioError:
    return ScenarioError([Problem(str(path), key, value, message)])


def _model_fields(model, path, key: str) -> dict:
    """lvca.Braking's fields from one robot's ``braking.model`` (``key`` names it in ``path``)."""
    if not isinstance(model, dict):
        raise _problem(path, key, model, "expected a table {lag_s, decel_m_s2, delay_s, creep_m_s}; rerun "
                                         "`lvca analyze`")
    out = {}
    for name_json, (name, unit) in MODEL_KEYS.items():
        value = model.get(name_json)
        if value is None and name_json == "decel_m_s2":
            value = math.inf  # JSON has no inf: null (or no key) means no deceleration limit
        if not isinstance(value, (int, float)) or isinstance(value, bool) or math.isnan(value):
            raise _problem(path, f"{key}.{name_json}", value, f"must be a number in {unit}; rerun `lvca analyze`")
        out[name] = float(value)
    return out


def read_braking(path: Path, names: list[str]) -> dict[str, dict]:
    """Each robot's braking model fields (lvca.Braking's, per robot) from an analysis.json."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise _problem(path, "<file>", None, f"filter.braking cannot be read ({exc}); give the analysis.json that "
                                             "`lvca analyze SCENARIO --out DIR` wrote, or say \"auto\"") from None
    robots = data.get("robots") if isinstance(data, dict) else None
    if not isinstance(robots, dict):
        raise _problem(path, "robots", None, "missing: not an analysis.json of `lvca analyze`")
    out = {}
    for name in names:
        entry = robots.get(name)
        if not isinstance(entry, dict) or not isinstance(entry.get("braking"), dict):
            raise _problem(path, f"robots.{name}.braking", None,
                           f"robot {name!r} has no braking model (robots in the file: {sorted(robots)[:8]}); run "
                           "`lvca analyze` on this scenario and give its analysis.json, or say filter.braking = "
                           "\"auto\"")
        out[name] = _model_fields(entry["braking"].get("model"), path, f"robots.{name}.braking.model")
    return out


def braking_for(scenario) -> lvca.Braking:
    """The lvca.Braking of a scenario's robots, from ``filter.braking``."""
    names = [r.name for r in scenario.robots]
    source = scenario.filter.braking
    if source == "auto":
        try:
            from .measure import auto_braking  # scipy and the FMU driver: only for "auto"

            measured = auto_braking(scenario, scenario.robots)
        except Exception as exc:  # the analysis's own errors (a plant that fails, diverges or never stops) too
            raise FMUError(f"filter.braking = \"auto\": the plants' braking could not be measured: {exc}. What to "
                           "do: give filter.braking the analysis.json of `lvca analyze`, or set filter.variant = "
                           "\"paper\" (the paper's filter, which needs no braking model)") from exc
        fields = {name: _model_fields(measured[name].to_json()["model"], "filter.braking = auto", name)
                  for name in names}
    else:
        fields = read_braking(Path(source), names)
    return lvca.Braking(**{f: [fields[n][f] for n in names] for f in ("lag", "decel", "delay", "creep")})


def recommended_radii(scenario, braking: lvca.Braking) -> list[float]:
    """m, per robot: the safety radius its braking model recommends (docs/method.md, "What the user does")."""
    from lvca.safe_reference import recommended_radius

    n = len(scenario.robots)
    lag, decel, delay, creep = braking.arrays(n)
    fp = [r.footprint_radius for r in scenario.robots]
    vm = [r.v_max for r in scenario.robots]
    return [float(x) for x in recommended_radius(np.asarray(fp), np.asarray(vm), scenario.h, lag, decel, delay,
                                                 creep)]


def prepare(scenario, note=None) -> None:
    """Resolve a safe-variant scenario's braking models once (``scenario.filter.braking_model``),
    give ``safety_radius = "auto"`` its recommendation, and note a safety radius below it, one
    note for the robots of one radius and one recommendation: the run stays contact-free, but
    LVCA's cuts will be harder."""
    f = scenario.filter
    if f.method != "lvca" or getattr(f, "braking_model", None) is not None:
        return
    if f.variant != "safe" and not any(r.safety_auto for r in scenario.robots):
        return  # the paper's filter needs no braking model, unless for its radius
    f.braking_model = braking_for(scenario)
    below: dict[tuple[str, str], list[str]] = {}  # robots of one radius and one recommendation get one note
    for r, rec in zip(scenario.robots, recommended_radii(scenario, f.braking_model)):
        if r.safety_auto:
            r.safety_radius = rec
        elif r.safety_radius < rec - 1e-12:
            below.setdefault((f"{r.safety_radius:g}", f"{rec:.3f}"), []).append(repr(r.name))
    for (radius, rec), names in below.items():
        if note is not None:
            who = f"robot {names[0]}" if len(names) == 1 else f"robots {', '.join(names)}"
            note(f"{who}: safety_radius = {radius} m is below the {rec} m its plant's braking model recommends "
                 f"(filter.braking = {str(f.braking)!r}): the run stays contact-free, but LVCA's cuts will come "
                 'later and harder; safety_radius = "auto" takes the recommendation')
