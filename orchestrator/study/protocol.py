"""Reading and validating a study's protocol (``PROTOCOL.toml``, docs/study.md).

A protocol names a scenario, the participants, how many of them drive at once (the seats),
the conditions (each a ``set`` of scenario keys), the order of the conditions and the
questionnaire. Every problem is collected and raised together in one :class:`ProtocolError`,
each naming the file, the key and the value and saying what to do, as the scenario loader
does; a condition whose ``set`` makes the scenario invalid is reported here too (every
condition is loaded once, dry, when the protocol is read).
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import Problem, ProblemsError
from ..scenario.keys import did_you_mean
from .. import questionnaire as q

#: the orders a protocol's ``[study] order`` may name (docs/study.md, "The design")
ORDERS = ("latin", "random", "fixed")
#: participant ids and condition names become file and folder names: one plain name each
ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")
ID_RULE = "a letter or digit, then letters, digits, '_', '-', '.', '+', at most 64 characters"


class ProtocolError(ProblemsError):
    """A protocol is malformed. ``problems`` lists every problem found."""

    subject = "protocol"


#: ``[study]`` keys: key -> (default, unit, meaning); a default of None is required
STUDY_KEYS: dict[str, tuple[object, str, str]] = {
    "scenario": (None, "", "the scenario TOML the trials run, relative to the protocol file; required"),
    "participants": (None, "", "how many participants (ids P01, P02, ...), or a list of their ids; required"),
    "seats": (None, "", "operators per trial, the scenario's first robots in its order; "
                        "default: every robot of the scenario"),
    "order": ("latin", "", "order of the conditions per group: latin, random or fixed"),
    "repetitions": (1, "", "times each group runs its sequence of conditions, >= 1"),
    "practice": (0, "", "practice trials per group before its first analysed trial, >= 0"),
    "seed": (0, "", "seed of every draw (random order, start layouts, pilot operators), an integer"),
}
CONDITION_KEYS = {"name": "the condition's name, unique; it names the trials' folders; required",
                  "set": "scenario keys this condition sets, dotted (\"filter.k_v\" = 0.0); default: none"}
QUESTIONNAIRE_KEYS = {"tlx": ("raw", "NASA-TLX: raw (RTLX, the mean of six scales), weighted (and the 15 "
                                     "pairwise comparisons) or none"),
                      "items": ([], "the study's own items, a list of texts; \"(1-7)\" at a text's end sets "
                                    "its scale, default 1-7")}
TOP_TABLES = ("study", "conditions", "questionnaire")


@dataclass(frozen=True)
class Condition:
    """One condition: its ``name``, the scenario keys it ``set``s (dotted key -> value), and its
    ``index`` among the protocol's ``[[conditions]]`` (from 0, as messages name it)."""

    name: str
    set: dict
    index: int = 0


@dataclass
class Protocol:
    """A validated protocol. Paths are absolute; ``scenario_raw`` is the scenario as tomllib read it."""

    path: Path
    text: str
    scenario_path: Path
    scenario_text: str
    scenario_raw: dict
    participants: list[str]
    seats: list[str]
    order: str
    repetitions: int
    practice: int
    seed: int
    conditions: list[Condition]
    tlx: str = "raw"
    items: list[str] = field(default_factory=list)

    @property
    def groups(self) -> int:
        """Groups of participants, one per ``len(seats)`` of them."""
        return len(self.participants) // len(self.seats)

    @property
    def questionnaire(self) -> dict:
        """The questionnaire's definition (:func:`orchestrator.questionnaire.definition`)."""
        return q.definition(self.tlx, self.items)

    @property
    def asks(self) -> bool:
        """Whether a trial asks anything (a TLX or an item)."""
        return self.tlx != "none" or bool(self.items)

    def condition(self, name: str) -> Condition:
        return next(c for c in self.conditions if c.name == name)


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


class _Problems:
    def __init__(self, file: str):
        self.file, self.list = file, []

    def add(self, key: str, value, message: str) -> None:
        self.list.append(Problem(self.file, key, value, message))

    def unknown(self, table: dict, known, prefix: str) -> None:
        for key in table:
            if key not in known:
                self.add(f"{prefix}{key}", table[key],
                         "unknown key; " + did_you_mean(key, known, f"known keys: {sorted(known)}"))

    def integer(self, table: dict, key: str, prefix: str, minimum: int) -> int:
        value = table.get(key, STUDY_KEYS[key][0])
        if not _is_int(value) or value < minimum:
            self.add(f"{prefix}{key}", value, f"must be a whole number >= {minimum}")
            return max(minimum, 1)
        return value


def participant_ids(n: int) -> list[str]:
    """The ids of ``participants = n``: P01, P02, ... (as many digits as n needs, at least 2)."""
    width = max(2, len(str(n)))
    return [f"P{i:0{width}d}" for i in range(1, n + 1)]


def read_protocol(path: str | Path, *, dry_load: bool = True) -> Protocol:
    """Read and validate ``path``; raise :class:`ProtocolError` listing every problem.

    With ``dry_load`` every condition's scenario is loaded once (its start layout drawn with
    the study's seed), so that a bad ``set`` is reported before any trial runs.
    """
    path = Path(path)
    label = str(path)
    p = _Problems(label)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ProtocolError([Problem(label, "<file>", None, f"cannot be read ({exc}); give the path of a "
                                                            "protocol TOML file")]) from exc
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProtocolError([Problem(label, "<syntax>", None, f"not valid TOML: {exc}")]) from exc
    p.unknown(raw, TOP_TABLES, "")

    study = raw.get("study")
    if not isinstance(study, dict):
        p.add("study", study, "missing or not a table: give [study] with scenario = ... and participants = ...")
        study = {}
    p.unknown(study, STUDY_KEYS, "study.")

    scenario_path, scenario_text, scenario_raw, robots = None, "", {}, None
    sc = study.get("scenario")
    if not isinstance(sc, str) or not sc.strip() or "\0" in sc:
        p.add("study.scenario", sc, "give the scenario TOML file, relative to the protocol file")
    else:
        scenario_path = (path.parent / sc).resolve()
        try:
            scenario_text = scenario_path.read_text(encoding="utf-8")
            scenario_raw = tomllib.loads(scenario_text)
        except (OSError, UnicodeDecodeError) as exc:
            p.add("study.scenario", sc, f"cannot read {scenario_path} ({exc.__class__.__name__}: "
                                        f"{getattr(exc, 'strerror', None) or exc}); the path is relative to "
                                        f"the protocol's folder {path.parent.resolve()}")
        except tomllib.TOMLDecodeError as exc:
            p.add("study.scenario", sc, f"{scenario_path} is not valid TOML: {exc}")
        else:
            rs = scenario_raw.get("robots")
            if isinstance(rs, list) and rs and all(isinstance(r, dict) for r in rs):
                robots = [r.get("name") for r in rs]

    participants: list[str] = []
    given = study.get("participants")
    if _is_int(given) and given >= 1:
        participants = participant_ids(given)
    elif isinstance(given, list) and given:
        bad = [v for v in given if not isinstance(v, str) or not ID_PATTERN.fullmatch(v)]
        twice = sorted({v for v in given if isinstance(v, str) and given.count(v) > 1})
        if bad:
            p.add("study.participants", bad[0], f"each id must be {ID_RULE} (ids become file names)")
        elif twice:
            p.add("study.participants", twice[0], "appears more than once; give each participant a unique id")
        else:
            participants = list(given)
    else:
        p.add("study.participants", given, "give how many participants (a whole number >= 1) or a list of "
                                           "their ids, e.g. [\"P01\", \"P02\"]")

    seats_n = study.get("seats", len(robots) if robots else None)
    seats: list[str] = []
    if not _is_int(seats_n) or seats_n < 1:
        if "seats" in study or robots:
            p.add("study.seats", seats_n, "must be a whole number >= 1: the operators of one trial")
    elif robots is not None:
        if seats_n > len(robots):
            p.add("study.seats", seats_n, f"the scenario {scenario_path} has {len(robots)} robot(s): give seats "
                                          f"= {len(robots)} or fewer (the first robots are the seats)")
        else:
            seats = [str(r) for r in robots[:seats_n]]
        if participants and len(participants) % seats_n:
            n = len(participants)
            lower, upper = n - n % seats_n, n + seats_n - n % seats_n
            p.add("study.participants", given if _is_int(given) else n,
                  f"{n} participants do not split into whole groups of seats = {seats_n}: give "
                  + (f"{lower} or " if lower else "") + f"{upper} participants, or seats that divide {n}")
    elif seats_n and participants and len(participants) % seats_n:
        p.add("study.participants", len(participants), f"do not split into whole groups of seats = {seats_n}")

    order = study.get("order", STUDY_KEYS["order"][0])
    if order not in ORDERS:
        p.add("study.order", order, f"must be one of {list(ORDERS)}; " + did_you_mean(order, ORDERS, ""))
    repetitions = p.integer(study, "repetitions", "study.", 1)
    practice = p.integer(study, "practice", "study.", 0)
    seed = study.get("seed", 0)
    if not _is_int(seed) or seed < 0 or seed >= 2**63:
        p.add("study.seed", seed, "must be a whole number from 0 to 2**63 - 1")
        seed = 0

    conditions = _conditions(raw.get("conditions"), p)
    tlx, items = _questionnaire(raw.get("questionnaire", {}), p)

    if dry_load and scenario_raw:  # with the other problems: every problem at once
        from .conditions import dry_load as load

        p.list += load(scenario_raw, scenario_path, conditions, seed, label)
    if p.list:
        raise ProtocolError(p.list)
    return Protocol(path.resolve(), text, scenario_path, scenario_text, scenario_raw, participants, seats,
                    order, repetitions, practice, seed, conditions, tlx, items)


def _conditions(table, p: _Problems) -> list[Condition]:
    if not isinstance(table, list) or not table:
        p.add("conditions", table, "give at least one [[conditions]] table with name = ... and set = {...}")
        return []
    from .conditions import set_problems

    out, names = [], set()
    for i, c in enumerate(table):
        key = f"conditions[{i}]"
        if not isinstance(c, dict):
            p.add(key, c, "must be a table: [[conditions]] name = \"...\" set = {...}")
            continue
        p.unknown(c, CONDITION_KEYS, f"{key}.")
        name = c.get("name")
        if not isinstance(name, str) or not ID_PATTERN.fullmatch(name):
            p.add(f"{key}.name", name, f"give the condition a name: {ID_RULE} (it names the trials' folders)")
            name = None
        elif name in names:
            p.add(f"{key}.name", name, "another condition has this name; give each condition its own")
        names.add(name)
        st = c.get("set", {})
        if not isinstance(st, dict):
            p.add(f"{key}.set", st, "must be a table of scenario keys, e.g. set = { \"filter.k_v\" = 0.0 }")
            st = {}
        for problem in set_problems(st, p.file, f"{key} ({name})"):
            p.list.append(problem)
        if name is not None:
            out.append(Condition(name, dict(st), i))
    return out


def _questionnaire(table, p: _Problems) -> tuple[str, list[str]]:
    if not isinstance(table, dict):
        p.add("questionnaire", table, "must be a table: [questionnaire] tlx = \"raw\" items = [...]")
        return "raw", []
    p.unknown(table, QUESTIONNAIRE_KEYS, "questionnaire.")
    tlx = table.get("tlx", QUESTIONNAIRE_KEYS["tlx"][0])
    if tlx not in q.TLX_MODES:
        p.add("questionnaire.tlx", tlx, f"must be one of {list(q.TLX_MODES)}")
        tlx = "raw"
    items = table.get("items", [])
    if not isinstance(items, list) or not all(isinstance(t, str) and t.strip() for t in items):
        p.add("questionnaire.items", items, "must be a list of texts, e.g. [\"The force helped me (1-7)\"]")
        items = []
    return tlx, list(items)

