"""The plants' braking models for LVCA's safe variant (docs/method.md, "The safe variant").

``filter.braking`` names an analysis.json written by ``lvca analyze`` (each robot's
``braking.model``), or says "auto": then the analysis measures each distinct plant at start-up
(:func:`analysis.braking.auto_braking`, cached by FMU hash and parameters). The analysis steps
FMUs with the orchestrator's own tools, so it is imported only when "auto" is asked for.
"""
from __future__ import annotations

import importlib
import json
import math
from pathlib import Path

import numpy as np

import lvca

from ..errors import ScenarioError

#: The keys of a robot's ``braking.model`` in analysis.json, with lvca.Braking's field and unit.
MODEL_KEYS = {"lag_s": ("lag", "s"), "decel_m_s2": ("decel", "m/s^2"), "delay_s": ("delay", "s"),
              "creep_m_s": ("creep", "m/s")}


def _model_fields(model: dict, where: str) -> dict:
    if not isinstance(model, dict):
        raise ScenarioError(f"{where}: expected a table {{lag_s, decel_m_s2, delay_s, creep_m_s}}, got {model!r:.80}; "
                            "rerun `lvca analyze`")
    out = {}
    for key, (name, unit) in MODEL_KEYS.items():
        value = model.get(key, math.inf if key == "decel_m_s2" else None)
        if value is None and key == "decel_m_s2":
            value = math.inf  # JSON has no inf: null means no deceleration limit
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise ScenarioError(f"{where}.{key} = {value!r}: must be a number in {unit}; rerun `lvca analyze`")
        out[name] = float(value)
    return out


def read_braking(path: Path, names: list[str]) -> dict[str, dict]:
    """Each robot's braking model fields (lvca.Braking's, per robot) from an analysis.json."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ScenarioError(f"{path}: filter.braking cannot be read: {exc}; give the analysis.json that "
                            "`lvca analyze SCENARIO --out DIR` wrote, or say \"auto\"") from None
    robots = data.get("robots") if isinstance(data, dict) else None
    if not isinstance(robots, dict):
        raise ScenarioError(f"{path}: no \"robots\" table: not an analysis.json of `lvca analyze`")
    out = {}
    for name in names:
        entry = robots.get(name)
        if not isinstance(entry, dict) or "braking" not in entry:
            have = sorted(robots)[:8]
            raise ScenarioError(f"{path}: robot {name!r} has no braking model (robots in the file: {have}); "
                                "run `lvca analyze` on this scenario (a current version) and give its "
                                "analysis.json, or say filter.braking = \"auto\"")
        out[name] = _model_fields(entry["braking"].get("model") if isinstance(entry["braking"], dict) else None,
                                  f"{path}: robots.{name}.braking.model")
    return out


def braking_for(scenario) -> lvca.Braking:
    """The lvca.Braking of a scenario's robots, from ``filter.braking``."""
    names = [r.name for r in scenario.robots]
    source = scenario.filter.braking
    if source == "auto":
        measured = importlib.import_module("analysis.braking").auto_braking(scenario, scenario.robots)
        fields = {name: _model_fields(measured[name].to_json()["model"], f"auto braking of {name!r}")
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
    give ``safety_radius = "auto"`` its recommendation, and note, once per robot, a safety radius
    below it: the run stays contact-free, but LVCA's cuts will be harder."""
    f = scenario.filter
    if f.method != "lvca" or f.variant != "safe" or getattr(f, "braking_model", None) is not None:
        return
    f.braking_model = braking_for(scenario)
    for r, rec in zip(scenario.robots, recommended_radii(scenario, f.braking_model)):
        if r.safety_auto:
            r.safety_radius = rec
        elif r.safety_radius < rec - 1e-12 and note is not None:
            note(f"robot {r.name!r}: safety_radius = {r.safety_radius:g} m is below the {rec:.3f} m its plant's "
                 f"braking model recommends (filter.braking = {str(f.braking)!r}): the run stays contact-free, but "
                 'LVCA\'s cuts will come later and harder; safety_radius = "auto" takes the recommendation')
