"""The study's design: the groups of participants, each group's order of conditions, its trials.

Participants are split into groups of ``seats`` in the protocol's order (the first ``seats``
ids are group 1, and so on); within a group each participant keeps its seat (robot) in every
trial. The order of the conditions per group (docs/study.md, "The design"):

- ``latin``: a Williams design (a Latin square balanced for first-order carry-over: each
  condition follows each other equally often) when the group count allows it (n conditions,
  n even: groups a multiple of n; n odd: a multiple of 2n, the square and its mirror); else
  the cyclic Latin square (group g runs conditions g, g+1, ... mod n), repeated. With n groups
  or a multiple, either way, each condition comes once (or equally often) in each position.
- ``random``: each group's order a permutation drawn from the seed.
- ``fixed``: the protocol's order for every group.

``repetitions`` repeats a group's sequence, positions counting on (1..n, then n+1..2n).
``practice`` trials come first in each group, in the group's first condition, and are listed
apart: they are not analysed and their positions count among practice trials only.
Each trial has a seed of its own, from the study's seed, the group and the trial
(:func:`trial_seed`): its start layout, and in a pilot its operators' noise, are drawn from it.
"""
from __future__ import annotations

import numpy as np

#: the designs ``latin`` gives, in the manifest's ``design``
DESIGNS = ("williams", "cyclic latin square", "random", "fixed")


def cyclic(n: int) -> list[list[int]]:
    """The cyclic Latin square of order n: row r is r, r+1, ..., r+n-1 (mod n)."""
    return [[(r + j) % n for j in range(n)] for r in range(n)]


def williams(n: int) -> list[list[int]]:
    """A Williams design for n conditions: n rows for n even, 2n (the square and each row reversed)
    for n odd. Every condition comes once in each position per n rows, and each ordered pair
    (a, b), a != b, is adjacent (b right after a) equally often."""
    # the first row 0, 1, n-1, 2, n-2, ...; row r adds r (mod n)
    first, lo, hi = [0], 1, n - 1
    while len(first) < n:
        first.append(lo)
        lo += 1
        if len(first) < n:
            first.append(hi)
            hi -= 1
    rows = [[(c + r) % n for c in first] for r in range(n)]
    if n % 2:
        rows += [row[::-1] for row in rows]
    return rows


def latin_orders(n: int, groups: int) -> tuple[list[list[int]], str]:
    """Each group's order (indices into the conditions) of ``latin``, and the design's name."""
    if n == 1:
        return [[0] for _ in range(groups)], "fixed"
    size = n if n % 2 == 0 else 2 * n
    if groups % size == 0:
        rows, name = williams(n), "williams"
    else:
        rows, name = cyclic(n), "cyclic latin square"
    return [list(rows[g % len(rows)]) for g in range(groups)], name


def random_orders(n: int, groups: int, seed: int) -> list[list[int]]:
    """Each group's order, a permutation of range(n) drawn from ``seed`` (one generator, group by group)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5EED0]))
    return [[int(i) for i in rng.permutation(n)] for _ in range(groups)]


def orders(kind: str, n: int, groups: int, seed: int) -> tuple[list[list[int]], str]:
    """Each group's order of the ``n`` conditions for the protocol's ``order`` ``kind``, and the design."""
    if kind == "latin":
        return latin_orders(n, groups)
    if kind == "random":
        return random_orders(n, groups, seed), "random"
    if kind == "fixed":
        return [list(range(n)) for _ in range(groups)], "fixed"
    raise ValueError(f"order = {kind!r}: give latin, random or fixed")


def trial_seed(seed: int, group: int, number: int, practice: bool) -> int:
    """The seed of a group's trial ``number`` (1-based; practice trials counted apart), from the study's."""
    state = np.random.SeedSequence([seed, group, number, int(practice)]).generate_state(2, dtype=np.uint32)
    return int(state[0]) << 31 | int(state[1]) >> 1  # 63 bits: a TOML integer, any seed a scenario takes


def build(protocol) -> dict:
    """The design of a :class:`~orchestrator.study.protocol.Protocol`: ``{"design", "groups", "trials",
    "practice"}``, each trial as the manifest lists it (docs/study.md, "The manifest"), status pending."""
    names = [c.name for c in protocol.conditions]
    k = len(protocol.seats)
    per_group, design = orders(protocol.order, len(names), protocol.groups, protocol.seed)
    groups, trials, practice = [], [], []
    for g in range(protocol.groups):
        members = protocol.participants[g * k:(g + 1) * k]
        order = [names[i] for i in per_group[g]]
        groups.append({"group": g + 1, "participants": members, "order": order})
        seats = dict(zip(protocol.seats, members))
        for i in range(protocol.practice):
            practice.append(_trial(protocol, g + 1, f"g{g + 1}-p{i + 1}", i + 1, 1, order[0], seats, True))
        sequence = order * protocol.repetitions
        for i, condition in enumerate(sequence):
            trials.append(_trial(protocol, g + 1, f"g{g + 1}-t{i + 1}", i + 1, i // len(order) + 1, condition,
                                 seats, False))
    return {"design": design, "groups": groups, "trials": trials, "practice": practice}


def _trial(protocol, group: int, tid: str, position: int, repetition: int, condition: str, seats: dict,
           practice: bool) -> dict:
    return {"id": tid, "group": group, "position": position, "repetition": repetition, "condition": condition,
            "participants": dict(seats), "seed": trial_seed(protocol.seed, group, position, practice),
            "folder": f"trials/{tid}-{condition}", "status": "pending", "practice": practice}


def run_order(manifest: dict) -> list[dict]:
    """The trials in the order they run: per group its practice trials, then its analysed trials."""
    out = []
    for g in manifest["groups"]:
        out += [t for t in manifest["practice"] if t["group"] == g["group"]]
        out += [t for t in manifest["trials"] if t["group"] == g["group"]]
    return out
