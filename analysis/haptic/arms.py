"""The arms the haptic analysis holds the handle with (docs/haptics.md, "Arms").

An arm is a mass M (kg), a damping B (N·s/m) and a stiffness K (N/m) holding the handle.
The handle keeps the device's own mass m_d and damping b_d, so the loop's moving mass is
m_d + M, its damping B + b_d and its stiffness K. The operator model's own arm
(``--arm default``) has no mass of its own: docs/operators.md lumps it into m_d.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from ..errors import AnalysisError

__all__ = ["Arm", "LITERATURE", "parse_arm", "parse_arm_range"]


@dataclass(frozen=True)
class Arm:
    """An arm: ``mass`` M (kg, added to the handle's), ``damping`` B (N·s/m), ``stiffness`` K (N/m)."""

    name: str
    mass: float
    damping: float
    stiffness: float
    source: str = ""

    def to_json(self) -> dict:
        out = {"name": self.name, "M_kg": self.mass, "B_N_s_per_m": self.damping, "K_N_per_m": self.stiffness}
        if self.source:
            out["source"] = self.source
        return out


#: A human-arm impedance measured on a haptic device (docs/haptics.md, "Arms").
LITERATURE = Arm("literature", 0.554, 6.45, 135.0,
                 "human-arm impedance M 0.554 kg, B 6.45 N·s/m, K 135 N/m: the mass-damper-spring fit of "
                 "one trial of one participant's postural arm dynamics in F. E. van Beek, W. M. Bergmann "
                 "Tiest, W. Mugge, A. M. L. Kappers, Scientific Reports 5, 18004 (2015), Fig. 3 "
                 "(docs/haptics.md, Arms)")
#: The words ``--arm`` takes besides M,B,K.
ARM_NAMES = ("default", "literature", "hands_off")


def _number(text: str, what: str, option: str, value: str) -> float:
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not (math.isfinite(x) and x >= 0):
        raise AnalysisError(f"{option} {value!r}: {what} = {text!r} must be a finite number >= 0")
    return x


def parse_arm(value: str, default: Arm) -> Arm:
    """The arm ``--arm VALUE`` names; ``default`` is the operator's own.

    VALUE is ``default``, ``literature``, ``hands_off`` (K = B = 0, no arm mass) or
    ``M,B,K`` in kg, N·s/m, N/m (each >= 0). Raises :class:`AnalysisError` naming the value.
    """
    if value == "default":
        return default
    if value == "literature":
        return LITERATURE
    if value == "hands_off":
        return Arm("hands_off", 0.0, 0.0, 0.0, "no hand on the handle: K = B = 0")
    parts = value.split(",")
    if len(parts) != 3:
        raise AnalysisError(f"--arm {value!r}: give default, literature, hands_off or M,B,K "
                            "(kg, N·s/m, N/m), e.g. --arm 0.554,6.45,135")
    m, b, k = (_number(p.strip(), name, "--arm", value) for p, name in zip(parts, ("M", "B", "K")))
    return Arm(f"M={m:g},B={b:g},K={k:g}", m, b, k, "given on the command line")


def _range(text: str, name: str, value: str) -> list[float]:
    pieces = text.split(":")
    if len(pieces) not in (1, 2, 3):
        raise AnalysisError(f"--arm-range {value!r}: {name} = {text!r} must be VALUE, LO:HI or LO:HI:N")
    lo = _number(pieces[0], name, "--arm-range", value)
    if len(pieces) == 1:
        return [lo]
    hi = _number(pieces[1], name, "--arm-range", value)
    if hi < lo:
        raise AnalysisError(f"--arm-range {value!r}: {name} = {text!r} has HI < LO")
    n = 3
    if len(pieces) == 3:
        try:
            n = int(pieces[2])
        except ValueError:
            n = 0
        if n < 2:
            raise AnalysisError(f"--arm-range {value!r}: {name} = {text!r}: N must be an integer >= 2")
    return [lo + (hi - lo) * i / (n - 1) for i in range(n)]


def parse_arm_range(value: str, base: Arm) -> list[Arm]:
    """The grid of arms of ``--arm-range VALUE``: e.g. ``M=0.3:0.8,B=2:10,K=50:300``.

    Each of M (kg), B (N·s/m), K (N/m) is VALUE, LO:HI (3 points) or LO:HI:N (N points,
    evenly spaced); one not given keeps ``base``'s value. Raises :class:`AnalysisError`
    naming the value.
    """
    axes = {"M": [base.mass], "B": [base.damping], "K": [base.stiffness]}
    seen = set()
    for item in value.split(","):
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in axes or name in seen:
            raise AnalysisError(f"--arm-range {value!r}: {item!r} must be M=..., B=... or K=..., each at most "
                                "once, e.g. --arm-range M=0.3:0.8,B=2:10,K=50:300")
        seen.add(name)
        axes[name] = _range(text.strip(), name, value)
    if len(axes["M"]) * len(axes["B"]) * len(axes["K"]) > 1000:
        raise AnalysisError(f"--arm-range {value!r}: more than 1000 arms; use fewer points (LO:HI:N)")
    return [Arm(f"M={m:g},B={b:g},K={k:g}", m, b, k, "--arm-range")
            for m, b, k in itertools.product(axes["M"], axes["B"], axes["K"])]
