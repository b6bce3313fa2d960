"""200 mutated scenarios through `lvca validate`, in process: each exits 0, 1 or 2, never with a
traceback. Seeded (random.Random(0)), so the same 200 every time (the first 200 of the 500 this
test once ran: every input of issue 18 and every exit status occur by case 148; the valid ones
cost a plant check in a worker process each, which made the 500 slow).

The mutations, cycled so that every class occurs about 200/16 times, on the paper's four
robots, the scripted head-on pair, the corridor with obstacles and the walled room with
[defaults]: bytes that are not UTF-8, a raw NUL, a cut file (the text); a NUL in a string, a
5000-character string, a robot name that is a path or too long, a value of another type, a
deleted key, a table where a value belongs and the reverse, NaN/inf/negative/huge numbers, a
scripted component's or operator's type that is a table, an unusable fmu path, an unknown key,
several at once, and a small change that keeps the scenario valid (so that FMUs are loaded:
exits 0 and 1 occur too).
"""
from __future__ import annotations

import copy
import math
import random
import time
import tomllib
from collections import Counter
from pathlib import Path

from orchestrator.cli import main
from orchestrator.scenario import dumps

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BASES = ("paper_four_robots", "scripted_head_on", "corridor_pillar", "room_walls")
CASES = 200


def _spots(doc, path=()):
    """Every (path, value) below ``doc``: keys and list indices, tables and lists included."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        out.append((path + (k,), v))
        out += _spots(v, path + (k,))
    return out


def _parent(doc, path):
    for p in path[:-1]:
        doc = doc[p]
    return doc


def _pick(rng, doc, want=lambda path, value: True):
    spots = [(p, v) for p, v in _spots(doc) if want(p, v)]
    return rng.choice(spots) if spots else rng.choice(_spots(doc))


def _set(doc, path, value):
    _parent(doc, path)[path[-1]] = value


def _number(path, value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_name(path, value):
    return path[-1] == "name" and "robots" in path


OTHER_TYPES = [{"x": 1}, {}, [], [1, 2], [[1.0, 2.0]], True, False, 0, 1, -1, 2**63 - 1, 0.5, "", "text", "lvca"]
BAD_NUMBERS = [math.nan, math.inf, -math.inf, -1.0, -1e-300, 0.0, -0.0, 1e308, -1e308, 2**63 - 1, -2**63, 1e-300]


def _mutate(kind: str, doc: dict, rng: random.Random, victim: Path) -> dict:
    """``doc`` with one mutation of class ``kind`` (a dict-level class)."""
    if kind == "nul_in_string":
        path, value = _pick(rng, doc, lambda p, v: isinstance(v, str))
        i = rng.randrange(len(value) + 1)
        _set(doc, path, value[:i] + "\0" + value[i:])
    elif kind == "huge_string":
        path, value = _pick(rng, doc, lambda p, v: isinstance(v, str))
        _set(doc, path, rng.choice([value + "x" * 5000, "/".join(["y" * 200] * 30), "z" * 5000]))
    elif kind == "path_name":
        path, _ = _pick(rng, doc, _is_name)
        _set(doc, path, rng.choice([str(victim), "/dev/null", "../victim", "a/b", f"{victim}/../up", "~/x", "a\0b",
                                    "C:\\victim", "name.csv", "a,b", "robot 1", "röbot", "-r", "_r"]))
    elif kind == "long_name":
        path, _ = _pick(rng, doc, _is_name)
        _set(doc, path, rng.choice(["r" * 65, "r" * 255, "r" * 256, "r" * 300, "r" * 5000]))
    elif kind == "type_swap":
        path, value = _pick(rng, doc, lambda p, v: not isinstance(v, (dict, list)))
        _set(doc, path, rng.choice([v for v in OTHER_TYPES if type(v) is not type(value)]))
    elif kind == "delete_key":
        path, _ = _pick(rng, doc)
        del _parent(doc, path)[path[-1]]
    elif kind == "wrong_table":
        path, value = _pick(rng, doc, lambda p, v: isinstance(v, (dict, list)) or rng.random() < 0.3)
        if isinstance(value, (dict, list)):
            _set(doc, path, rng.choice([1.0, "table", True, [value] if isinstance(value, dict) else {"v": value}]))
        else:
            _set(doc, path, rng.choice([{"value": value}, [value], {"x": {"y": 1}}]))
    elif kind == "bad_number":
        path, value = _pick(rng, doc, _number)
        _set(doc, path, rng.choice(BAD_NUMBERS + [-value, value * 1e300, value * 1e-300]))
    elif kind == "component_type":  # a scripted component's type if there is one, else the operator's
        path, _ = _pick(rng, doc, lambda p, v: p[-1] == "type" and ("v_ref" in p or "omega_ref" in p))
        path, _ = (path, _) if path[-1] == "type" else _pick(rng, doc, lambda p, v: p[-1] == "type")
        _set(doc, path, rng.choice([{"x": 1}, [1], 3, "stepp", "", "\0"]))
    elif kind == "fmu_path":
        path, _ = _pick(rng, doc, lambda p, v: p[-1] == "fmu")
        _set(doc, path, rng.choice(["p" * 5000, "a\0b.fmu", "missing.fmu", ".", "/", "/dev/null",
                                    "{fmus}/../../x.fmu", "{fmus}", "{fmus}/2.0/Nope.fmu", "/".join(["d" * 255] * 20),
                                    "s.toml" if rng.random() < 0.5 else str(victim)]))
    elif kind == "unknown_key":
        path, _ = _pick(rng, doc, lambda p, v: isinstance(v, dict))
        _parent(doc, path + ("",))[rng.choice(["nme", "unknown", "\0", "a.b", "k" * 300, "fmu ", "Type"])] = \
            rng.choice(OTHER_TYPES)
    elif kind == "valid":  # a small change: the scenario stays valid, so the FMUs are loaded
        path, value = _pick(rng, doc, lambda p, v: _number(p, v) and "parameters" in p)
        _set(doc, path, value * rng.choice([0.9, 1.1, 1.0, -1.0, 0.0]))
    else:
        raise AssertionError(kind)
    return doc


TEXT_KINDS = ("non_utf8", "raw_nul", "cut")
DICT_KINDS = ("nul_in_string", "huge_string", "path_name", "long_name", "type_swap", "delete_key", "wrong_table",
              "bad_number", "component_type", "fmu_path", "unknown_key", "several", "valid")
KINDS = TEXT_KINDS + DICT_KINDS
#: the inputs that gave tracebacks (issue 18), each of which the cases must contain
SIGNATURES = {
    "a byte that is not UTF-8": "not UTF-8: byte offset",
    "a NUL in fmu": "fmu = 'a\\x00b.fmu'",
    "a 5000-character fmu": "cannot be used as the FMU's path: File name too long (5000 characters)",
    "a robot name with '/'": ".name = '/dev/null'",
    "a robot name with a NUL": ".name = 'a\\x00b'",
    "a robot name over 255 bytes": ".name = 'rrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrrr... (300",
    "a scripted component's type that is a table": "_ref[0].type = {'x': 1}",
}


def _case(n: int, rng: random.Random, docs: dict, texts: dict, victim: Path) -> tuple[str, str, bytes]:
    kind = KINDS[n % len(KINDS)]
    base = rng.choice(BASES)
    if kind in TEXT_KINDS:
        data = texts[base].encode("utf-8")
        i = rng.randrange(len(data))
        if kind == "non_utf8":
            data = data[:i] + bytes([rng.choice([0x80, 0xBF, 0xC3, 0xE2, 0xED, 0xF5, 0xFE, 0xFF])]) + data[i:]
        elif kind == "raw_nul":
            data = data[:i] + b"\0" + data[i:]
        else:
            data = data[:i]
        return kind, base, data
    doc = copy.deepcopy(docs[base])
    for part in ([rng.choice(DICT_KINDS[:-2]) for _ in range(rng.randint(2, 4))] if kind == "several" else [kind]):
        doc = _mutate(part, doc, rng, victim)
    return kind, base, dumps(doc).encode("utf-8")


def test_200_mutated_scenarios_exit_0_1_or_2_without_a_traceback(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    victim = tmp_path / "victim"
    texts = {b: (SCENARIOS / f"{b}.toml").read_text(encoding="utf-8") for b in BASES}
    docs = {b: tomllib.loads(t) for b, t in texts.items()}
    rng = random.Random(0)
    codes: Counter = Counter()
    seen: set[str] = set()
    start = time.perf_counter()
    for n in range(CASES):
        kind, base, data = _case(n, rng, docs, texts, victim)
        path = tmp_path / f"case{n}.toml"
        path.write_bytes(data)
        try:
            code = main(["validate", str(path)])
        except SystemExit as exc:  # argparse's way out; anything else fails the test, with its traceback
            code = exc.code
        said = capsys.readouterr()
        where = f"case {n} ({kind} on {base}): exit {code}\n{said.err[-2000:]}"
        assert code in (0, 1, 2), where
        assert "Traceback" not in said.err + said.out, where
        if code == 2:
            assert "problem(s) in the scenario" in said.err and said.out == "", where
        if kind in ("non_utf8", "path_name", "long_name"):
            assert code == 2, where
        if kind == "non_utf8":
            assert f"{path}: <file> = b'\\x" in said.err and "not UTF-8: byte offset" in said.err, where
        if kind in ("path_name", "long_name"):
            assert ".name = " in said.err and "a letter, then letters, digits and '_'" in said.err, where
        codes[kind, code] += 1
        seen.update(what for what, text in SIGNATURES.items() if text in said.err)
        path.unlink()
    elapsed = time.perf_counter() - start
    print(f"{CASES} cases in {elapsed:.1f} s: {sorted(codes.items())}")
    assert seen == set(SIGNATURES), set(SIGNATURES) - seen
    # validate wrote nothing: not the victim's .csv a robot name pointed at, not a run folder
    assert list(tmp_path.iterdir()) == []
    exits = Counter()
    for (_, code), count in codes.items():
        exits[code] += count
    assert exits[0] and exits[1] and exits[2], exits  # the FMUs were loaded, some refused
