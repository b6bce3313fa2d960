"""haptic.json, the "Haptic loop" section of report.md and the figure of max stable k_v against delay."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .setup import RobotLoop

__all__ = ["render", "section", "summary"]

#: Markers of the section inside report.md, so that a later run replaces it in place.
BEGIN, END = "<!-- haptic: begin -->", "<!-- haptic: end -->"
#: Delays each way (s) the figure's curves are drawn at (besides the table's).
_CURVE = np.array([0, 0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08, 0.1, 0.125, 0.15, 0.2, 0.25,
                   0.3, 0.4, 0.5])


def _f(x, digits=3) -> str:
    if x is None:
        return "unbounded"
    return f"{x:.{digits}g}"


def _ms(x) -> str:
    return "unbounded" if x is None else f"{1000 * x:.0f} ms"


def section(doc: dict) -> str:
    """The markdown section of report.md for haptic.json's dict ``doc``."""
    out = [BEGIN, "## Haptic loop: stability under delay\n",
           f"Scenario {doc['scenario']}; arm `{doc['arm_choice']}`. Method, formulas and sources: docs/haptics.md. "
           "Gains in N·s/m, delays in ms; \"unbounded\" where no limit exists.\n"]
    for name, r in doc["robots"].items():
        out.append(f"### {name}\n")
        arm = r["arm"]
        out.append(f"- Loop: handle mass {r['loop']['mass_kg']:g} kg, damping {r['loop']['damping_N_s_per_m']:g} "
                   f"N·s/m, stiffness {r['loop']['stiffness_N_per_m']:g} N/m, g = {r['loop']['g_per_s']:g} "
                   f"(m/s)/m, h = {r['h_s']:g} s"
                   + (f", the force held over the device's tick of {r['loop_step_s']:g} s"
                      if r.get("loop_analysed") == "local" else "") + f"; arm {arm['name']} (M {arm['M_kg']:g} kg, B {arm['B_N_s_per_m']:g} "
                   f"N·s/m, K {arm['K_N_per_m']:g} N/m; {arm.get('source', '')}); parameters from {r['arm_from']}.")
        out.append(f"- Each way: {r['each_way']}.")
        out.append(f"- Plant: {r['plant']['assumption']}. The operator's reaction delay does not act on the force.")
        if r.get("note"):
            out.append(f"- {r['note']}.")
        if r.get("haptic", {}).get("note"):
            out.append(f"- Haptic layer: {r['haptic']['note']}.")
        out.append(f"- Delay-independent bound: k_v < {_f(r['delay_independent_k_v'], 4)} (continuous "
                   f"{_f(r['delay_independent_k_v_continuous'], 4)})"
                   + (", what the force would need were it to travel." if r["site"] == "operator"
                      or r.get("loop_analysed") == "local" else "."))
        if r["delay_limit"].startswith("finite"):
            out.append(f"- At the scenario's k_v = {r['k_v']:g}: delay limit {_ms(r['delay_limit_s'])} each way, "
                       f"{_ms(r['delay_limit_round_trip_s'])} round trip (continuous "
                       f"{_ms(r['delay_limit_round_trip_s_continuous'])}); {r['delay_limit']}.")
        else:
            out.append(f"- At the scenario's k_v = {r['k_v']:g}: {r['delay_limit']}.")
        if "stable_at_scenario_delay" in r:
            out.append(f"- At the scenario's own delays ({_ms(r['scenario_delays']['command_s'])} command, "
                       f"{_ms(r['scenario_delays']['feedback_s'])} feedback) the loop is "
                       + ("stable." if r["stable_at_scenario_delay"] else "**unstable**: the force oscillates."))
        if r["scenario_delays"].get("note"):
            out.append(f"- {r['scenario_delays']['note']}.")
        out.append("")
        lit = r.get("literature")
        head = ("| delay each way (ms) | nominal (ms) | round trip (steps) | max stable k_v | continuous "
                "| oscillation (Hz) |")
        cols = "|---|---|---|---|---|---|"
        if lit:
            head += " literature arm |"
            cols += "---|"
        if "arm_range" in r:
            head += " arm range, worst | worst arm |"
            cols += "---|---|"
        out += [head, cols]
        for i, row in enumerate(r["stability"]):
            own = " (scenario)" if row.get("scenario") else " (scenario + jitter)" if row.get("jitter") else ""
            line = (f"| {1000 * row['delay_each_way_s']:g}{own} | {1000 * row['delay_each_way_nominal_s']:g} "
                    f"| {row['round_trip_steps']} | {_f(row['max_stable_k_v'], 4)} "
                    f"| {_f(row['max_stable_k_v_continuous'], 4)} | {_f(row['oscillation_hz'])} |")
            if lit:
                line += f" {_f(lit['stability'][i]['max_stable_k_v'], 4)} |"
            if "arm_range" in r:
                w = r["arm_range"]["stability"][i]
                line += f" {_f(w['max_stable_k_v'], 4)} | {w['arm']['name']} |"
            out.append(line)
        out.append("")
        if lit:
            out.append(f"Literature arm ({lit['arm'].get('source', '')}): delay-independent bound "
                       f"{_f(lit['delay_independent_k_v'], 4)}, delay limit at k_v = {r['k_v']:g}: "
                       f"{_ms(lit['delay_limit_round_trip_s'])} round trip.\n")
        if "arm_range" in r:
            w = r["arm_range"]
            out.append(f"Arm range ({w['arms']} arms, M {w['axes']['M_kg']} kg, B {w['axes']['B_N_s_per_m']} N·s/m, "
                       f"K {w['axes']['K_N_per_m']} N/m): worst delay-independent bound "
                       f"{_f(w['delay_independent_k_v']['value'], 4)} ({w['delay_independent_k_v']['arm']['name']}), "
                       f"worst delay limit {_ms(w['delay_limit_s']['round_trip_s'])} round trip "
                       f"({w['delay_limit_s']['arm']['name']}).\n")
        out.append(f"![max stable k_v against delay, {name}]({doc['figures'][name]})\n")
    out.append(END)
    return "\n".join(out)


def _figure(name: str, r: dict, curves: dict, path: Path) -> None:
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.subplots()
    for label, (x, y, yc), style in curves:
        ax.plot(1000 * x, y, style, lw=1.4, label=f"{label}, exact at h")
        ax.plot(1000 * x, yc, style.replace("-", ":"), lw=1.0, label=f"{label}, continuous")
    ax.axhline(r["k_v"], color="k", lw=0.8, ls="--", label=f"scenario k_v = {r['k_v']:g}")
    di = r["delay_independent_k_v"]
    if di:
        ax.axhline(di, color="C0", lw=0.6, ls="-.", label=f"delay-independent {di:.3g}")
    for row in r["stability"]:
        if row.get("scenario") and row["max_stable_k_v"] is not None:
            ax.plot(1000 * row["delay_each_way_s"], row["max_stable_k_v"], "k*", ms=9, label="scenario's delay")
    ax.set_yscale("log")
    ax.set_xlabel("delay each way (ms)" if r.get("loop_analysed", r["site"]) == "robot"
                  else "delay each way (ms), not in the force loop")
    ax.set_ylabel("largest stable k_v (N·s/m)")
    ax.set_title(f"{name}: haptic loop at the wall, h = {r['h_s']:g} s, site {r['site']}"
                 + (f", rendered locally at {r['loop_step_s']:g} s" if r.get("loop_analysed") == "local" else ""))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=100)


def _curve(rl: RobotLoop, arm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    loop = rl.loop(arm)
    x, y, yc = [], [], []
    cache = {}
    for d in _CURVE:
        n = rl.round_trip_steps(float(d))
        if n not in cache:
            k_c, _ = loop.max_stable_k_v_continuous(n * loop.h)
            cache[n] = (loop.max_stable_k_v(n), k_c)
        k, k_c = cache[n]
        x.append(d)
        y.append(math.nan if k is None else k)
        yc.append(math.nan if k_c is None else k_c)
    return np.array(x), np.array(y), np.array(yc)


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def render(doc: dict, loops: dict, arms: dict, out_dir) -> Path:
    """Write haptic.json, the figures and the report.md section into ``out_dir``; return haptic.json.

    ``loops`` maps each robot to its :class:`RobotLoop`, ``arms`` to the arm analysed; the
    literature arm's curve is drawn beside it. An existing report.md keeps its other
    sections: the haptic section is replaced in place, or appended.
    """
    from .arms import LITERATURE

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc["figures"] = {}
    drawn = {}
    for name, r in doc["robots"].items():
        figure = f"haptic_{name}.png"
        doc["figures"][name] = figure
        key = repr((loops[name].signature(), arms[name]))
        if key not in drawn:
            drawn[key] = {arms[name].name: (_curve(loops[name], arms[name]), "C0-")}
            if arms[name].name != "literature":
                drawn[key]["literature"] = (_curve(loops[name], LITERATURE), "C3-")
        curves = drawn[key]
        _figure(name, r, [(label, c, s) for label, (c, s) in curves.items()], out / figure)
    path = out / "haptic.json"
    path.write_text(json.dumps(_clean(doc), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    report = out / "report.md"
    text = section(doc)
    if report.exists():
        old = report.read_text(encoding="utf-8")
        if BEGIN in old and END in old:
            new = old[:old.index(BEGIN)] + text + old[old.index(END) + len(END):]
        else:
            new = old.rstrip("\n") + "\n\n" + text + "\n"
    else:
        new = "# Analysis\n\n" + text + "\n"
    report.write_text(new, encoding="utf-8")
    return path


def summary(doc: dict) -> str:
    """A few lines for the terminal."""
    lines = []
    for name, r in doc["robots"].items():
        own = next(row for row in r["stability"] if row.get("scenario"))
        limit = (f"delay limit {_ms(r['delay_limit_round_trip_s'])} round trip"
                 if r["delay_limit"].startswith("finite") else r["delay_limit"])
        loop = " (the device's local loop)" if r.get("loop_analysed") == "local" else ""
        lines.append(f"{name}: k_v = {r['k_v']:g} N·s/m, site {r['site']}{loop}: {limit}; delay-independent bound "
                     f"{_f(r['delay_independent_k_v'], 4)} N·s/m; at the scenario's delay max stable k_v "
                     f"{_f(own['max_stable_k_v'], 4)} N·s/m"
                     + ("" if r.get("stable_at_scenario_delay", True) else " (UNSTABLE at the scenario's k_v)"))
    return "\n".join(lines)
