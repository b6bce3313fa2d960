"""A pilot study: every seat driven by a modelled participant instead of a person (``lvca study --pilot``).

Each participant is the human-operator model (docs/operators.md) with parameters of its own,
drawn once per participant, uniformly in :data:`PILOT_RANGES`, from the study's seed and the
participant's number, and kept across all its trials: the sweep's operator ranges (reaction
time, veer habit, heading gain, speed noise; docs/sweep.md) and the arm holding the handle
(stiffness k_h, damping b_h) from the literature arm (van Beek et al. 2015, docs/haptics.md:
K 135 N/m, B 6.45 N·s/m) to the model's own (200 N/m, 10 N·s/m), the stiffness up to the top
of the ``--arm-range`` example's grid (300 N/m).
Its noise seed is its own per trial (from the trial's seed and the participant), so repeated
trials are not replays. What the scenario's operator gives besides (``patience``, ``goal``,
``omega_max``...) stays when the human model takes it.
"""
from __future__ import annotations

import copy

import numpy as np

from ..sweep.config import DEFAULT_OPERATOR_RANGES

#: parameter -> (low, high) a pilot participant is drawn from, in the units of the human model's
#: keys (s, rad, 1/s, m/s, N/m, N·s/m); docs/study.md lists them
PILOT_RANGES: dict[str, tuple[float, float]] = {
    **DEFAULT_OPERATOR_RANGES,
    "k_h": (135.0, 300.0),
    "b_h": (6.45, 10.0),
}
#: digits the drawn parameters are written with (readable in scenario.toml)
DIGITS = 6


def participant_parameters(participants: list[str], seed: int) -> dict[str, dict[str, float]]:
    """Each participant's drawn parameters, from ``seed`` and its number (its place in ``participants``)."""
    out = {}
    for number, pid in enumerate(participants, start=1):
        rng = np.random.default_rng(np.random.SeedSequence([seed, number, 0xA7]))
        out[pid] = {k: round(float(rng.uniform(lo, hi)), DIGITS) for k, (lo, hi) in PILOT_RANGES.items()}
    return out


def noise_seed(trial_seed: int, number: int) -> int:
    """The noise seed of participant ``number`` (1-based) in the trial of ``trial_seed``."""
    return int(np.random.SeedSequence([trial_seed, number]).generate_state(1, dtype=np.uint32)[0])


def human_keys() -> set[str]:
    from ..operators import PARAMETERS, SHARED_PARAMETERS

    return set(PARAMETERS["human"]) | set(SHARED_PARAMETERS)


def apply_pilot(raw: dict, seats: dict[str, str], parameters: dict[str, dict], participants: list[str],
                trial_seed: int) -> dict:
    """``raw`` (left as it is) with each seat's operator the human model of its participant.

    ``seats`` maps robot -> participant id; ``parameters`` is :func:`participant_parameters`. The
    ``[defaults] operator`` table, if any, is merged into each robot first, so that none of its
    keys meets the human model."""
    out = copy.deepcopy(raw)
    defaults = out.get("defaults")
    shared = defaults.pop("operator", None) if isinstance(defaults, dict) else None
    keep = human_keys()
    for robot in out.get("robots", []):
        own = robot.get("operator") if isinstance(robot.get("operator"), dict) else {}
        merged = {**(shared or {}), **own}
        if shared is not None:
            robot["operator"] = merged
        pid = seats.get(robot.get("name"))
        if pid is None:
            continue
        number = participants.index(pid) + 1
        op = {k: v for k, v in merged.items() if k in keep and k not in ("type", "seed", "delayed")}
        op.update(type="human", seed=noise_seed(trial_seed, number), **parameters[pid])
        robot["operator"] = op
    return out
