"""orchestrator.study.design: Latin squares and Williams designs checked by brute force, random orders
reproducible from the seed, and the trials a protocol's design lists."""
from __future__ import annotations

import itertools
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from orchestrator.study import design
from orchestrator.study.protocol import Condition, Protocol


def _positions_balanced(rows: list[list[int]], n: int) -> bool:
    """Each condition equally often in each position, counted cell by cell."""
    for pos in range(n):
        count = Counter(row[pos] for row in rows)
        if set(count) != set(range(n)) or len(set(count.values())) != 1:
            return False
    return True


def _carry_over(rows: list[list[int]]) -> Counter:
    """How often b comes right after a, for every ordered pair, counted over every row."""
    return Counter((row[i], row[i + 1]) for row in rows for i in range(len(row) - 1))


def test_the_cyclic_square_is_latin():
    for n in range(1, 8):
        rows = design.cyclic(n)
        assert all(sorted(r) == list(range(n)) for r in rows)
        assert _positions_balanced(rows, n)


@pytest.mark.parametrize("n, groups", [(2, 2), (4, 4), (4, 8), (3, 6), (5, 10), (6, 6)])
def test_williams_each_condition_follows_each_other_equally_often(n, groups):
    orders, name = design.latin_orders(n, groups)
    assert name == "williams" and len(orders) == groups
    assert all(sorted(o) == list(range(n)) for o in orders)
    assert _positions_balanced(orders, n)
    pairs = _carry_over(orders)
    wanted = list(itertools.permutations(range(n), 2))
    assert set(pairs) == set(wanted)  # every ordered pair of different conditions, none repeated in place
    assert len({pairs[p] for p in wanted}) == 1


def test_a_cyclic_square_is_not_balanced_for_carry_over_so_the_check_can_fail():
    pairs = _carry_over(design.cyclic(4))
    assert len({pairs[p] for p in itertools.permutations(range(4), 2)}) > 1


@pytest.mark.parametrize("n, groups", [(3, 3), (3, 9), (4, 6), (5, 5)])
def test_latin_falls_back_to_the_cyclic_square_repeated(n, groups):
    orders, name = design.latin_orders(n, groups)
    assert name == "cyclic latin square"
    assert orders == [design.cyclic(n)[g % n] for g in range(groups)]
    full = groups - groups % n
    assert _positions_balanced(orders[:full], n)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 8), groups=st.integers(1, 12), seed=st.integers(0, 2**63 - 1))
def test_random_orders_are_permutations_reproducible_from_the_seed(n, groups, seed):
    a = design.random_orders(n, groups, seed)
    assert a == design.random_orders(n, groups, seed)
    assert len(a) == groups and all(sorted(o) == list(range(n)) for o in a)


def test_random_orders_differ_between_seeds():
    assert len({str(design.random_orders(4, 6, s)) for s in range(10)}) > 1


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**63 - 1), group=st.integers(1, 50), number=st.integers(1, 50),
       practice=st.booleans())
def test_trial_seeds_are_reproducible_and_fit_a_scenario_seed(seed, group, number, practice):
    s = design.trial_seed(seed, group, number, practice)
    assert s == design.trial_seed(seed, group, number, practice)
    assert 0 <= s < 2**63
    assert s != design.trial_seed(seed, group, number, not practice)


def _protocol(n_conditions=3, groups=3, seats=4, order="latin", repetitions=1, practice=0, seed=3) -> Protocol:
    participants = [f"P{i:02d}" for i in range(1, groups * seats + 1)]
    conditions = [Condition(f"c{i}", {}) for i in range(n_conditions)]
    return Protocol(Path("/p.toml"), "", Path("/s.toml"), "", {}, participants,
                    [f"robot{i + 1}" for i in range(seats)], order, repetitions, practice, seed, conditions)


def test_three_groups_of_three_conditions_give_each_condition_once_in_each_position():
    plan = design.build(_protocol())
    assert len(plan["trials"]) == 9 and plan["practice"] == []
    cells = Counter((t["condition"], t["position"]) for t in plan["trials"])
    assert cells == Counter({(f"c{c}", p): 1 for c in range(3) for p in range(1, 4)})
    assert [g["participants"] for g in plan["groups"]] == [["P01", "P02", "P03", "P04"],
                                                          ["P05", "P06", "P07", "P08"],
                                                          ["P09", "P10", "P11", "P12"]]
    t = plan["trials"][0]
    assert t["participants"] == {"robot1": "P01", "robot2": "P02", "robot3": "P03", "robot4": "P04"}
    assert t["folder"] == f"trials/{t['id']}-{t['condition']}" and t["status"] == "pending"
    assert len({x["seed"] for x in plan["trials"]}) == 9


def test_repetitions_count_positions_on_and_practice_comes_apart():
    plan = design.build(_protocol(groups=2, repetitions=2, practice=2, order="fixed"))
    g1 = [t for t in plan["trials"] if t["group"] == 1]
    assert [t["position"] for t in g1] == [1, 2, 3, 4, 5, 6]
    assert [t["repetition"] for t in g1] == [1, 1, 1, 2, 2, 2]
    assert [t["condition"] for t in g1] == ["c0", "c1", "c2"] * 2
    p1 = [t for t in plan["practice"] if t["group"] == 1]
    assert [(t["id"], t["position"], t["condition"], t["practice"]) for t in p1] == \
        [("g1-p1", 1, "c0", True), ("g1-p2", 2, "c0", True)]
    manifest = {**plan}
    order = [t["id"] for t in design.run_order(manifest)]
    assert order == ["g1-p1", "g1-p2", "g1-t1", "g1-t2", "g1-t3", "g1-t4", "g1-t5", "g1-t6",
                     "g2-p1", "g2-p2", "g2-t1", "g2-t2", "g2-t3", "g2-t4", "g2-t5", "g2-t6"]


def test_practice_runs_in_the_groups_own_first_condition():
    plan = design.build(_protocol(practice=1))
    for g in plan["groups"]:
        (p,) = [t for t in plan["practice"] if t["group"] == g["group"]]
        assert p["condition"] == g["order"][0]


def test_williams_is_used_when_the_groups_allow_it():
    plan = design.build(_protocol(n_conditions=3, groups=6, seats=2))
    assert plan["design"] == "williams"
    pairs = Counter()
    for g in plan["groups"]:
        pairs.update(zip(g["order"], g["order"][1:]))
    assert set(pairs.values()) == {2} and len(pairs) == 6
