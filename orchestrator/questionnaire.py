"""The questionnaires a study's stations show after each trial: NASA-TLX and the study's own items.

Below both ``orchestrator.study`` (which defines a study's questionnaire) and
``orchestrator.live`` (whose trial desk checks the stations' answers), so that neither imports
the other for it.

NASA-TLX (Hart & Staveland 1988) rates a trial's workload on six scales from 0 to 100 in
steps of 5. ``raw`` (RTLX) scores it as the mean of the six ratings; ``weighted`` asks
also the 15 pairwise comparisons ("which of the two contributed more to your workload?"):
a scale's weight is the number of comparisons it won (0 to 5, 15 in all), and the score is
sum(weight * rating) / 15. Scores are 0-100, higher meaning more workload (Performance
is rated from 0 "perfect" to 100 "failure", so that it runs the same way). docs/study.md
shows the wording the stations use.

An answer, as a station sends it and as the study stores it
(``DIR/questionnaires/<trial id>/<participant>.json``), is :func:`check_answer`'s dict.
"""
from __future__ import annotations

import itertools
import math

#: TLX modes a protocol's ``[questionnaire] tlx`` may name
TLX_MODES = ("raw", "weighted", "none")
#: the six scales: (key, title, question, low anchor, high anchor), in NASA's order
TLX_SCALES = (
    ("mental", "Mental demand", "How mentally demanding was the task?", "very low", "very high"),
    ("physical", "Physical demand", "How physically demanding was the task?", "very low", "very high"),
    ("temporal", "Temporal demand", "How hurried or rushed was the pace of the task?", "very low", "very high"),
    ("performance", "Performance", "How successful were you in accomplishing what you were asked to do?",
     "perfect", "failure"),
    ("effort", "Effort", "How hard did you have to work to accomplish your level of performance?",
     "very low", "very high"),
    ("frustration", "Frustration", "How insecure, discouraged, irritated, stressed and annoyed were you?",
     "very low", "very high"),
)
TLX_KEYS = tuple(s[0] for s in TLX_SCALES)
#: the 15 pairwise comparisons of the weighted TLX, each a pair of scale keys
TLX_PAIRS = tuple(itertools.combinations(TLX_KEYS, 2))
#: the ratings' resolution (points of 0-100)
TLX_STEP = 5
#: an item's scale when its text does not say "(lo-hi)"
ITEM_SCALE = (1, 7)


class AnswerError(ValueError):
    """An answer that does not fit the questionnaire; ``field`` names the part at fault."""

    def __init__(self, field: str, value, message: str):
        super().__init__(f"{field} = {value!r}: {message}")
        self.field, self.value = field, value


def item_scale(text: str) -> tuple[int, int]:
    """The integer range of a study item: ``"... (1-7)"`` gives (1, 7); without one, :data:`ITEM_SCALE`."""
    import re

    m = re.search(r"\((\d+)\s*[-\u2013]\s*(\d+)\)\s*$", text)
    if m and int(m.group(1)) < int(m.group(2)):
        return int(m.group(1)), int(m.group(2))
    return ITEM_SCALE


def definition(tlx: str, items: list[str]) -> dict:
    """What a station needs to show the questionnaire (JSON): the TLX scales, its pairs, the items."""
    if tlx not in TLX_MODES:
        raise ValueError(f"tlx = {tlx!r}: give one of {', '.join(TLX_MODES)}")
    return {
        "tlx": tlx,
        "scales": [] if tlx == "none" else [
            {"key": k, "title": t, "question": q, "low": lo, "high": hi, "min": 0, "max": 100, "step": TLX_STEP}
            for k, t, q, lo, hi in TLX_SCALES],
        "pairs": [list(p) for p in TLX_PAIRS] if tlx == "weighted" else [],
        "items": [{"index": i, "text": text, "min": item_scale(text)[0], "max": item_scale(text)[1]}
                  for i, text in enumerate(items)],
    }


def tlx_weights(choices: dict[str, str]) -> dict[str, int]:
    """Each scale's weight (0-5) from the 15 choices, keyed ``"a|b"`` -> the chosen key."""
    weights = dict.fromkeys(TLX_KEYS, 0)
    for a, b in TLX_PAIRS:
        chosen = choices.get(f"{a}|{b}")
        if chosen not in (a, b):
            raise AnswerError(f"pairs.{a}|{b}", chosen, f"choose {a!r} or {b!r}")
        weights[chosen] += 1
    return weights


def tlx_score(ratings: dict[str, float], weights: dict[str, int] | None = None) -> float:
    """The TLX score (0-100): the mean rating (raw), or sum(weight * rating) / 15 (weighted)."""
    if weights is None:
        return sum(ratings[k] for k in TLX_KEYS) / len(TLX_KEYS)
    total = sum(weights[k] for k in TLX_KEYS)
    if total != len(TLX_PAIRS):
        raise AnswerError("weights", weights, f"the weights must sum to {len(TLX_PAIRS)} (one per comparison)")
    return sum(weights[k] * ratings[k] for k in TLX_KEYS) / total


def check_answer(questionnaire: dict, answer: dict) -> dict:
    """A station's answer, checked against ``questionnaire`` (:func:`definition`) and normalised.

    ``answer`` holds ``"tlx"``: {scale key: rating 0-100}, for ``weighted`` ``"pairs"``:
    {"a|b": chosen key} for the 15 pairs, and ``"items"``: a list of integers, one per
    item in its range. Returns {"tlx": ratings or None, "tlx_weights": weights or None,
    "tlx_score": score or None, "items": [{"text", "value"}]}. Raises
    :class:`AnswerError` naming the first field at fault.
    """
    if not isinstance(answer, dict):
        raise AnswerError("answer", answer, "send a JSON object")
    out = {"tlx": None, "tlx_weights": None, "tlx_score": None, "items": []}
    mode = questionnaire["tlx"]
    if mode != "none":
        given = answer.get("tlx")
        if not isinstance(given, dict):
            raise AnswerError("tlx", given, "give a rating 0-100 for each of " + ", ".join(TLX_KEYS))
        ratings = {}
        for k in TLX_KEYS:
            r = given.get(k)
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or not 0 <= r <= 100:
                raise AnswerError(f"tlx.{k}", r, "give a rating from 0 to 100")
            if r % TLX_STEP:  # the scales' 21 marks: a rating between them is no answer a person gave
                raise AnswerError(f"tlx.{k}", r, f"give a rating on the scale's marks, a multiple of {TLX_STEP}")
            ratings[k] = float(r)
        weights = None
        if mode == "weighted":
            pairs = answer.get("pairs")
            if not isinstance(pairs, dict):
                raise AnswerError("pairs", pairs, "give the chosen scale of each of the 15 pairs, as {\"a|b\": key}")
            weights = tlx_weights(pairs)
        out.update(tlx=ratings, tlx_weights=weights, tlx_score=tlx_score(ratings, weights))
    items = answer.get("items", [])
    if not isinstance(items, list) or len(items) != len(questionnaire["items"]):
        raise AnswerError("items", items, f"give {len(questionnaire['items'])} answers, one per item")
    for item, value in zip(questionnaire["items"], items):
        if isinstance(value, bool) or not isinstance(value, int) or not item["min"] <= value <= item["max"]:
            raise AnswerError(f"items[{item['index']}]", value,
                              f"give a whole number from {item['min']} to {item['max']}")
        out["items"].append({"text": item["text"], "value": value})
    return out
