"""Onboarding a plant FMU: the port mapping and start parameters ``lvca new --fmu`` proposes.

Each role is mapped to a variable that could serve it (:func:`~orchestrator.fmu.ports.candidates`:
the role's causality, a scalar Real/Float64, a unit of the role's dimension or none), chosen by
name: our own variable name first, then words of the role in the name (``px`` and ``pos_x`` for
x, ``yaw_deg`` for theta, ``u_speed`` for v_ref), then, if the FMU declares units, the only
variable of the role's dimension. A role with no such variable, or with two equally good ones,
is left to the user, with the candidates. The start parameters are :func:`.start.guess_start`'s,
their factors to SI from their units (:func:`.start.resolve_start`).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from fmpy.model_description import ModelDescription

from .ports import INPUT_ROLES, OPTIONAL_ROLES, OUTPUT_ROLES, ROLE_UNITS, Port, _expected, _fit, candidates
from .start import START_ROLES, guess_start, known_start, resolve_start

#: words that name each role in a variable's name (split at '_', digits and camelCase)
ROLE_WORDS = {
    "v_ref": ("v", "speed", "vel", "velocity", "linear", "fwd", "forward", "throttle"),
    "omega_ref": ("omega", "w", "turn", "yaw", "rate", "angular", "steer", "r"),
    "x": ("x",), "y": ("y",),
    "theta": ("theta", "heading", "yaw", "psi", "angle", "phi", "hdg"),
    "v": ("v", "speed", "vel", "velocity", "linear", "fwd", "forward"),
    "omega": ("omega", "w", "rate", "angular", "turn", "r"),
}


@dataclass
class Proposal:
    """What ``lvca new --fmu`` writes for a plant: ``ports`` role -> variable (``False`` for an
    omega estimated from theta), ``missing`` role -> why it is not mapped and what could be,
    ``start`` role -> Port of the start parameters (None if not all found, ``start_missing``
    says what to fill in), ``known_start`` whether they are our plants' own names."""

    ports: dict[str, object] = field(default_factory=dict)
    missing: dict[str, str] = field(default_factory=dict)
    start: dict[str, Port] | None = None
    start_missing: list[str] = field(default_factory=list)
    known_start: bool = False


def _words(name: str) -> list[str]:
    spaced = re.sub(r"([a-z])([A-Z])", r"\1_\2", name)
    return [w for w in re.split(r"[^a-z]+", spaced.lower()) if w]


def name_score(role: str, name: str) -> int:
    """How well a variable's name says ``role``: 3 for our own name, else the number of the
    role's words in it (a one-letter word also as a prefix's tail: ``px``, ``posx``)."""
    if name == role:
        return 3
    words = _words(name)
    score = 0
    for w in ROLE_WORDS[role]:
        if w in words:
            score += 1
        elif len(w) == 1 and any(len(t) in (2, 3, 4) and t.endswith(w) and t[:-1] in ("p", "pos") for t in words):
            score += 1
    if role in ("theta", "v") and "rate" in words:
        score -= 1  # yaw_rate is omega's, speed_rate no speed
    return score


def propose(md: ModelDescription) -> Proposal:
    """The port mapping and start parameters proposed for the FMU (see the module's doc)."""
    out = Proposal()
    options = {role: candidates(md, role) for role in INPUT_ROLES + OUTPUT_ROLES}
    variables = {v.name: v for v in md.modelVariables}
    scored = []
    for role, names in options.items():
        ok = [n for n in names if _fit(md, variables[n], role)[0] == "ok"]
        for n in names:
            s = name_score(role, n)
            if s > 0 or (len(ok) == 1 and n in ok):
                scored.append((s + (1 if n in ok else 0), role, n))
    used: set[str] = set()
    for s, role, name in sorted(scored, key=lambda t: -t[0]):
        if role in out.ports or name in used:
            continue
        rivals = [n for t, r, n in scored if r == role and t == s and n != name and n not in used]
        if rivals:
            out.missing[role] = (f"{name!r} and {rivals} fit {role} equally well ({_expected(role)}): "
                                 "choose one")
            out.ports[role] = None
            continue
        out.ports[role] = name
        used.add(name)
    for role in INPUT_ROLES + OUTPUT_ROLES:
        if out.ports.get(role):
            continue
        out.ports.pop(role, None)
        if role in OPTIONAL_ROLES and role not in out.missing:
            out.ports[role] = False  # estimated from theta
            continue
        if role not in out.missing:
            want = "input" if role in INPUT_ROLES else "output"
            left = [n for n in options[role] if n not in used]
            out.missing[role] = (f"the {want}s that could be {role} ({_expected(role)}) are {left}" if left else
                                 f"the FMU has no scalar Real/Float64 {want} that is {_expected(role)}")
    out.ports = {role: out.ports[role] for role in INPUT_ROLES + OUTPUT_ROLES if role in out.ports}
    names = guess_start(md)
    if len(names) == len(START_ROLES):
        ports, problems = resolve_start(md, {r: Port(r, n) for r, n in names.items()})
        if ports is not None:
            out.start = ports
            out.known_start = known_start(md) == names
        else:
            out.start_missing = [m for _, _, m in problems]
    else:
        params = sorted(v.name for v in md.modelVariables if v.causality == "parameter")
        out.start_missing = [f"no parameter found for the start's {role} ({ROLE_UNITS[role][0]} after its "
                             f"unit's factor); its parameters are {params}"
                             for role in START_ROLES if role not in names]
    return out
