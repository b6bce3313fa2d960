"""orchestrator.questionnaire: the TLX scores against brute-force sums, and every field an answer
can get wrong named by its AnswerError."""
from __future__ import annotations

import itertools
import random

import pytest

from orchestrator import questionnaire as q

SIX = ("mental", "physical", "temporal", "performance", "effort", "frustration")


def _ratings(rng: random.Random) -> dict:
    return {k: rng.randrange(0, 101, 5) for k in SIX}


def _choices(rng: random.Random) -> dict:
    return {f"{a}|{b}": rng.choice((a, b)) for a, b in itertools.combinations(SIX, 2)}


def test_the_definitions_hold_nasa_six_scales_and_the_fifteen_pairs():
    assert q.TLX_KEYS == SIX
    d = q.definition("weighted", ["Easy (1-5)", "No scale given"])
    assert [s["key"] for s in d["scales"]] == list(SIX)
    assert len(d["pairs"]) == 15 and len({frozenset(p) for p in d["pairs"]}) == 15
    assert [(i["min"], i["max"]) for i in d["items"]] == [(1, 5), (1, 7)]
    assert q.definition("raw", [])["pairs"] == [] and q.definition("none", [])["scales"] == []
    with pytest.raises(ValueError, match="tlx = 'rtlx'"):
        q.definition("rtlx", [])


def test_the_raw_score_is_the_mean_of_the_six_ratings():
    rng = random.Random(1)
    for _ in range(200):
        r = _ratings(rng)
        got = q.check_answer(q.definition("raw", []), {"tlx": r, "items": []})
        mean = sum(r.values()) / 6
        assert got["tlx_score"] == pytest.approx(mean, abs=1e-12)
        assert got["tlx_weights"] is None and got["tlx"] == {k: float(v) for k, v in r.items()}


def test_the_weighted_score_by_brute_force_over_random_choices():
    """Each scale's weight is counted by walking the 15 choices one by one; the score is the
    weighted sum over 15, written independently of tlx_weights and tlx_score."""
    rng = random.Random(2)
    d = q.definition("weighted", [])
    for _ in range(300):
        r, choices = _ratings(rng), _choices(rng)
        count = {k: 0 for k in SIX}
        for chosen in choices.values():
            count[chosen] += 1
        expected = sum(count[k] * r[k] for k in SIX) / 15
        got = q.check_answer(d, {"tlx": r, "pairs": choices, "items": []})
        assert got["tlx_weights"] == count and sum(got["tlx_weights"].values()) == 15
        assert got["tlx_score"] == pytest.approx(expected, abs=1e-12)
    # a scale chosen in all its five comparisons weighs 5, one never chosen 0
    top = {f"{a}|{b}": ("mental" if "mental" in (a, b) else a) for a, b in itertools.combinations(SIX, 2)}
    w = q.tlx_weights(top)
    assert w["mental"] == 5 and w["frustration"] == 0


def test_items_keep_their_text_and_value():
    d = q.definition("none", ["Helped (1-7)", "Calm (0-10)"])
    got = q.check_answer(d, {"items": [7, 0]})
    assert got == {"tlx": None, "tlx_weights": None, "tlx_score": None,
                   "items": [{"text": "Helped (1-7)", "value": 7}, {"text": "Calm (0-10)", "value": 0}]}


def _good(mode="weighted"):
    rng = random.Random(3)
    return {"tlx": _ratings(rng), "pairs": _choices(rng), "items": [4]}


@pytest.mark.parametrize("mutate, field", [
    (lambda a: "not a dict", "answer"),
    (lambda a: a.pop("tlx"), "tlx"),
    (lambda a: a.update(tlx=[1, 2]), "tlx"),
    (lambda a: a["tlx"].pop("effort"), "tlx.effort"),
    (lambda a: a["tlx"].update(mental=101), "tlx.mental"),
    (lambda a: a["tlx"].update(physical=-1), "tlx.physical"),
    (lambda a: a["tlx"].update(physical=42), "tlx.physical"),
    (lambda a: a["tlx"].update(temporal=float("nan")), "tlx.temporal"),
    (lambda a: a["tlx"].update(performance=True), "tlx.performance"),
    (lambda a: a["tlx"].update(frustration="50"), "tlx.frustration"),
    (lambda a: a.pop("pairs"), "pairs"),
    (lambda a: a["pairs"].pop("mental|physical"), "pairs.mental|physical"),
    (lambda a: a["pairs"].update({"effort|frustration": "mental"}), "pairs.effort|frustration"),
    (lambda a: a.update(items=[]), "items"),
    (lambda a: a.update(items="4"), "items"),
    (lambda a: a.update(items=[8]), "items[0]"),
    (lambda a: a.update(items=[0]), "items[0]"),
    (lambda a: a.update(items=[4.0]), "items[0]"),
    (lambda a: a.update(items=[True]), "items[0]"),
])
def test_every_answer_error_names_its_field(mutate, field):
    d = q.definition("weighted", ["Helped (1-7)"])
    answer = _good()
    q.check_answer(d, answer)  # the good answer passes
    result = mutate(answer)
    bad = "not a dict" if result == "not a dict" else answer
    with pytest.raises(q.AnswerError) as exc:
        q.check_answer(d, bad)
    assert exc.value.field == field
    assert str(exc.value).startswith(f"{field} = ")


def test_weights_that_do_not_sum_to_fifteen_are_refused():
    with pytest.raises(q.AnswerError) as exc:
        q.tlx_score({k: 50.0 for k in SIX}, {k: 1 for k in SIX})
    assert exc.value.field == "weights"


def test_a_raw_questionnaire_ignores_pairs_and_none_asks_no_tlx():
    d = q.definition("raw", [])
    got = q.check_answer(d, {"tlx": {k: 10 for k in SIX}, "pairs": {"x": "y"}})
    assert got["tlx_score"] == 10.0 and got["tlx_weights"] is None
    assert q.check_answer(q.definition("none", []), {})["tlx"] is None
