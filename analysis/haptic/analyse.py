"""The stability figures of one robot's haptic loop, as the dict haptic.json holds.

Keys (docs/haptics.md, "Stability under delay"); gains in N·s/m, delays in s, frequencies
in Hz, ``None`` (json ``null``) for an unbounded value:

* ``stability``: one entry per delay each way of :data:`~analysis.haptic.setup.DELAYS_EACH_WAY`
  and the scenario's own: ``delay_each_way_s`` (effective, whole steps),
  ``delay_each_way_nominal_s``, ``round_trip_steps``, ``max_stable_k_v`` (exact at h),
  ``max_stable_k_v_continuous``, ``oscillation_hz`` (at the exact bound),
  ``oscillation_hz_continuous``;
* ``delay_limit_s`` (each way, equal channels, whole steps), ``delay_limit_round_trip_s``
  and their continuous values, at the scenario's k_v;
* ``delay_independent_k_v`` (exact) and ``delay_independent_k_v_continuous``.
"""
from __future__ import annotations

from .arms import Arm, LITERATURE
from .loop import HandleLoop
from .setup import DELAYS_EACH_WAY, EACH_WAY, PLANT_ASSUMPTION, RobotLoop, steps

__all__ = ["analyse_arm", "analyse_robot", "worst_case"]


def _round(x, digits=6):
    return None if x is None else round(float(x), digits)


def _entries(rl: RobotLoop) -> list[tuple[float, int, str | None]]:
    """(nominal each way s, round trip steps, None | "scenario" | "jitter") for every entry."""
    out = [(d, rl.round_trip_steps(d), None) for d in DELAYS_EACH_WAY]
    own = 0.5 * (rl.command_s + rl.feedback_s)
    out.append((own, rl.round_trip_steps(), "scenario"))
    if any(rl.jitter_s):
        out.append((own + 0.5 * sum(rl.jitter_s), rl.jitter_round_trip_steps(), "jitter"))
    return out


def _stability_row(loop: HandleLoop, n: int, cache: dict) -> dict:
    if n not in cache:
        k_c, f_c = loop.max_stable_k_v_continuous(n * loop.h)
        k, hz = loop.bound(n)
        cache[n] = {"max_stable_k_v": _round(k), "max_stable_k_v_continuous": _round(k_c),
                    "oscillation_hz": _round(hz, 4),
                    "oscillation_hz_continuous": _round(f_c, 4)}
    return dict(cache[n])


def analyse_arm(rl: RobotLoop, arm: Arm) -> dict:
    """The figures of robot ``rl``'s loop held by ``arm`` (see the module docstring)."""
    loop = rl.loop(arm)
    h = rl.h
    cache: dict = {}
    rows = []
    for nominal, n, kind in _entries(rl):
        extra = (0.0, 0.0) if kind != "jitter" else rl.jitter_s
        command, feedback = rl.command_s + extra[0], rl.feedback_s + extra[1]
        if not rl.local:
            each_way = n * h / 2
        elif kind:  # the delays act on the filter's view, not on the force
            each_way = (steps(command, h) + steps(feedback, h)) * h / 2
        else:
            each_way = steps(nominal, h) * h
        row = {"delay_each_way_s": _round(each_way, 9), "delay_each_way_nominal_s": _round(nominal, 9),
               "round_trip_steps": n}
        row.update(_stability_row(loop, n, cache))
        if kind:
            row[kind] = True  # "scenario": its own delays; "jitter": with every packet at its largest jitter
            row["command_s"], row["feedback_s"] = command, feedback
            row["command_steps"], row["feedback_steps"] = steps(command, h), steps(feedback, h)
        rows.append(row)
    out = {"arm": arm.to_json(),
           "loop": {"mass_kg": loop.mass, "damping_N_s_per_m": loop.damping, "stiffness_N_per_m": loop.stiffness,
                    "g_per_s": loop.g, "h_s": loop.h, "analysed": rl.loop_kind},
           "delay_independent_k_v": _round(loop.delay_independent_k_v()),
           "delay_independent_k_v_continuous": _round(loop.delay_independent_k_v_continuous()),
           "stability": rows}
    out.update(_delay_limit(rl, loop))
    return out


def _delay_limit(rl: RobotLoop, loop: HandleLoop) -> dict:
    k_v, h = rl.k_v, rl.h
    if rl.local:
        stable = loop.stable(k_v, 0)
        where = ("the device renders the force locally" if rl.local_rate is not None else
                 "at site \"operator\"")
        return {"delay_limit_s": None, "delay_limit_round_trip_s": None, "delay_limit_s_continuous": None,
                "delay_limit_round_trip_s_continuous": None,
                "delay_limit": (f"unbounded: {where}, the delays do not enter the force loop" if stable
                                else "unstable at this k_v without any delay")}
    n = loop.delay_limit_steps(k_v)
    t_c = loop.delay_limit_continuous(k_v)
    out = {"delay_limit_s_continuous": _round(None if t_c is None else t_c / 2),
           "delay_limit_round_trip_s_continuous": _round(t_c)}
    if n is None:
        out.update(delay_limit_s=None, delay_limit_round_trip_s=None,
                   delay_limit="unbounded: k_v is at or below the delay-independent bound")
    elif n < 0:
        out.update(delay_limit_s=None, delay_limit_round_trip_s=None,
                   delay_limit="unstable at this k_v without any delay")
    else:
        # each way: the largest delay of whole steps on both channels, 2·m <= n
        out.update(delay_limit_s=_round((n // 2) * h, 9), delay_limit_round_trip_s=_round(n * h, 9),
                   delay_limit=f"finite: stable up to {n} steps round trip, unstable at {n + 1}")
    stable_own = loop.stable(k_v, rl.round_trip_steps())
    out["stable_at_scenario_delay"] = bool(stable_own)
    return out


def worst_case(rl: RobotLoop, arms: list[Arm]) -> dict:
    """The smallest bounds over ``arms``, each with the arm that gives it."""
    results = [(arm, analyse_arm(rl, arm)) for arm in arms]
    inf = float("inf")

    def key(x):
        return inf if x is None else x

    out = {"arms": len(arms), "axes": {
        "M_kg": sorted({a.mass for a in arms}), "B_N_s_per_m": sorted({a.damping for a in arms}),
        "K_N_per_m": sorted({a.stiffness for a in arms})}}
    arm, r = min(results, key=lambda ar: key(ar[1]["delay_independent_k_v"]))
    out["delay_independent_k_v"] = {"value": r["delay_independent_k_v"], "arm": arm.to_json()}
    def limit(r):  # unstable without delay is the worst case, unbounded the best
        if r["delay_limit"].startswith("unstable"):
            return -1.0
        return key(r["delay_limit_round_trip_s"])

    arm, r = min(results, key=lambda ar: limit(ar[1]))
    out["delay_limit_s"] = {"value": r["delay_limit_s"], "round_trip_s": r["delay_limit_round_trip_s"],
                            "delay_limit": r["delay_limit"], "arm": arm.to_json()}
    rows = []
    for i, row in enumerate(results[0][1]["stability"]):
        arm, r = min(results, key=lambda ar: key(ar[1]["stability"][i]["max_stable_k_v"]))
        worst = r["stability"][i]
        rows.append({"delay_each_way_s": row["delay_each_way_s"],
                     "delay_each_way_nominal_s": row["delay_each_way_nominal_s"],
                     "round_trip_steps": row["round_trip_steps"], "max_stable_k_v": worst["max_stable_k_v"],
                     "max_stable_k_v_continuous": worst["max_stable_k_v_continuous"],
                     "oscillation_hz": worst["oscillation_hz"], "arm": arm.to_json()})
    out["stability"] = rows
    return out


def analyse_robot(rl: RobotLoop, arm: Arm, arm_range: list[Arm] | None = None) -> dict:
    """haptic.json's entry of one robot: the chosen arm's figures at the top, the literature
    arm's beside them, and the worst case over ``arm_range`` when given."""
    out = {"operator": rl.operator_type,
           "arm_from": ("the operator model's parameters" if rl.modelled else
                        f"HumanParameters defaults: the operator is {rl.operator_type!r}, not a human model"),
           "handle": {"m_d_kg": rl.handle("m_d"), "b_d_N_s_per_m": rl.handle("b_d"), "g_per_s": rl.handle("g"),
                      "k_h_N_per_m": rl.handle("k_h"), "b_h_N_s_per_m": rl.handle("b_h"),
                      "reaction_delay_s": rl.handle("reaction_delay"),
                      "reaction_delay_in_loop": False},
           "k_v": rl.k_v, "h_s": rl.h, "site": rl.site, "haptic": rl.haptic, "each_way": EACH_WAY[rl.loop_kind],
           "loop_analysed": rl.loop_kind,
           "loop_step_s": rl.loop_step,
           "plant": {"in_loop": False, "assumption": PLANT_ASSUMPTION},
           "scenario_delays": {"command_s": rl.command_s, "feedback_s": rl.feedback_s,
                               "command_steps": steps(rl.command_s, rl.h),
                               "feedback_steps": steps(rl.feedback_s, rl.h),
                               "round_trip_steps": rl.round_trip_steps(),
                               "jitter_s": list(rl.jitter_s), "loss": list(rl.loss),
                               "note": ("the bounds are for constant delays; a jittered channel without "
                                        "buffer varies between delay and delay + jitter: the entry marked "
                                        "\"jitter\" has every packet at delay + jitter") if any(rl.jitter_s) else ""}}
    if rl.method == "none":
        out["note"] = ('filter.method = "none": the filter never cuts, so the force is 0 and there is no force '
                       "loop; the figures are those of a filter that would cut")
    out.update(analyse_arm(rl, arm))
    if arm.name != "literature":
        lit = analyse_arm(rl, LITERATURE)
        out["literature"] = {k: lit[k] for k in ("arm", "delay_independent_k_v", "delay_independent_k_v_continuous",
                                                 "delay_limit_s", "delay_limit_round_trip_s", "stability")}
    if arm_range:
        out["arm_range"] = worst_case(rl, arm_range)
    return out
