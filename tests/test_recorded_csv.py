"""The recorded-command CSV's fast reader (numpy) against the line-by-line reader, its reference:
the same floats bit for bit, the same problems (file, line, value) on bad files."""
from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given, settings, strategies as st

from orchestrator.operators.recorded import (RECORDED_HEADER, _parse_fast, _parse_recorded_csv, _parse_text,
                                             write_recorded_csv)


def _bits(values) -> list[bytes]:
    return [struct.pack("<d", v) for v in values]


def _reference(path):
    return _parse_text(path.read_text(encoding="utf-8"), str(path), "file", str(path))


def _same(path):
    """The reader's answer for ``path`` and the reference's, compared bit for bit."""
    got, want = _parse_recorded_csv(path, "file", str(path)), _reference(path)
    assert [_bits(c) for c in got[:3]] == [_bits(c) for c in want[:3]]
    assert [(p.file, p.key, p.value, p.message) for p in got[3]] == \
           [(p.file, p.key, p.value, p.message) for p in want[3]]
    return got


doubles = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(doubles, doubles), min_size=1, max_size=40), st.integers(0, 2))
def test_written_files_read_fast_and_exact(tmp_path_factory, rows, form):
    """Any finite doubles, written as lvca writes them (repr) or as %.17g / %.6g, come back as
    float(cell) gives them, through numpy (the fast path is taken)."""
    path = tmp_path_factory.mktemp("rec") / "r.csv"
    fmt = (repr, lambda x: f"{x:.17g}", lambda x: f"{x:.6g}")[form]
    lines = [RECORDED_HEADER] + [f"{k * 0.001!r},{fmt(v)},{fmt(w)}" for k, (v, w) in enumerate(rows)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    times, v, w, problems = _same(path)
    assert not problems and _parse_fast(path.read_text()) is not None
    assert _bits(v) == _bits([float(fmt(a)) for a, _ in rows])
    assert _bits(w) == _bits([float(fmt(b)) for _, b in rows])


# texts of the characters the fast path takes, with a few that send a file to the reference
_CELL = st.text(alphabet="0123456789eE+-.", min_size=0, max_size=8)
_ROW = st.lists(_CELL, min_size=1, max_size=4).map(",".join)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.one_of(_ROW, st.sampled_from(["", "# note", " 1,2,3", "nan,0,0", "1,inf,0", "0x1,0,0",
                                                   "1_0,0,0", "\u0661,0,0", "1,2,3\r"])), max_size=8),
       st.booleans())
def test_any_text_reads_as_the_reference(tmp_path_factory, rows, header):
    """Whatever the rows (malformed numbers, wrong cell counts, blank lines, comments,
    unsorted times), the reader gives the reference's floats and problems."""
    path = tmp_path_factory.mktemp("rec") / "r.csv"
    path.write_text("\n".join(([RECORDED_HEADER] if header else []) + rows) + "\n", encoding="utf-8")
    _same(path)


def test_number_forms_python_takes(tmp_path):
    """Signed, exponent, leading/trailing point, subnormal and overflowing-to-zero forms."""
    cells = ["-0", "+1", ".5", "5.", "1e5", "1E-5", "-1.e3", "4.9e-324", "2.4703282292062327e-324", "1e-400",
             "0.1", "0.30000000000000004", "1.7976931348623157e308", "123456789012345678901234567890"]
    path = tmp_path / "r.csv"
    path.write_text(RECORDED_HEADER + "\n" + "".join(f"{k},{c},{c}\n" for k, c in enumerate(cells)))
    times, v, w, problems = _same(path)
    assert not problems and _bits(v) == _bits([float(c) for c in cells])
    assert math.copysign(1.0, v[0]) == -1.0


@pytest.mark.parametrize("body, line, shown, says", [
    ("0,0,0\n0,1,1\n", 3, "0", "strictly increasing"),
    ("0,0\n", 2, "0,0", "expected 3"),
    ("0,1e400,0\n", 2, "1e400", "not finite"),
    ("0,1-,0\n", 2, "1-", "not a number"),
    ("", 1, "", "no data rows"),
])
def test_problems_name_the_line_and_value(tmp_path, body, line, shown, says):
    path = tmp_path / "bad.csv"
    path.write_text(RECORDED_HEADER + "\n" + body)
    _, _, _, problems = _same(path)
    assert problems and problems[0].file == str(path) and problems[0].value == shown
    assert problems[0].message.startswith(f"line {line}:") and says in problems[0].message


def test_a_written_run_round_trips(tmp_path):
    """write_recorded_csv then the reader: every float back, bit for bit."""
    import random

    rng = random.Random(5)
    times = [k * 0.001 for k in range(2000)]
    v = [rng.uniform(-2, 2) for _ in times]
    w = [struct.unpack("<d", struct.pack("<Q", rng.getrandbits(62)))[0] for _ in times]
    path = tmp_path / "r.csv"
    write_recorded_csv(path, times, v, w)
    got = _same(path)
    assert [_bits(c) for c in got[:3]] == [_bits(times), _bits(v), _bits(w)]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=30),
       st.sampled_from(["zoh", "linear"]), st.sampled_from([0.001, 0.01, 0.1, 0.37]), st.floats(-2.0, 2.0),
       st.integers(0, 400))
def test_on_grid_is_step_at_the_masters_times(rows, interpolation, h, t0, n_steps):
    """RecordedSource.on_grid against at(t0 + k * h), the rule, one by one: the same bits, held before
    the first row and after the last, rows hit within the tolerance, linear in between."""
    from orchestrator.operators.recorded import RecordedSource

    rows = sorted({round(t, 3): (t, v, w) for t, v, w in rows}.values())
    times = [t for t, _, _ in rows]
    if any(b <= a for a, b in zip(times, times[1:])):
        return
    source = RecordedSource(times, [v for _, v, _ in rows], [w for _, _, w in rows], interpolation)
    v, w = source.on_grid(t0, h, n_steps)
    want = [source.at(t0 + k * h) for k in range(n_steps + 1)]
    assert _bits(v.tolist()) == _bits([a for a, _ in want])
    assert _bits(w.tolist()) == _bits([b for _, b in want])


@pytest.mark.parametrize("interpolation", ["zoh", "linear"])
@pytest.mark.parametrize("offset", [0.0, 0.0005, 1e-13, -1e-13])
def test_on_grid_of_a_run_recorded_at_its_step(interpolation, offset):
    """A replay's table: a row per step (or between steps), at the same h."""
    import random

    from orchestrator.operators.recorded import RecordedSource

    rng = random.Random(3)
    h = 0.001
    times = [k * h + offset for k in range(300)]
    source = RecordedSource(times, [rng.uniform(-1, 1) for _ in times], [rng.uniform(-1, 1) for _ in times],
                            interpolation)
    v, w = source.on_grid(0.0, h, 320)
    want = [source.at(k * h) for k in range(321)]
    assert _bits(v.tolist()) == _bits([a for a, _ in want]) and _bits(w.tolist()) == _bits([b for _, b in want])


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(["zoh", "linear"]), st.sampled_from([0.001, 0.01, 0.3]), st.floats(-1.0, 3.0),
       st.lists(st.floats(-0.5, 5.0), max_size=20))
def test_step_after_reset_is_the_rule(interpolation, h, first, extra_times):
    """step(k, t) after reset(h): the tabled commands where t is the run's k * h, the rule
    (at) for any other t, the same bits either way."""
    import random

    from orchestrator.operators.recorded import RecordedSource

    rng = random.Random(7)
    times = [first + 0.0137 * i for i in range(120)]
    source = RecordedSource(times, [rng.uniform(-1, 1) for _ in times], [rng.uniform(-1, 1) for _ in times],
                            interpolation)
    source.reset(h)
    ks = list(range(int((times[-1] + 1.0) / h)))
    for k in ks:
        assert _bits(source.step(k, k * h, 0, 0, 0, 0, 0, 0)) == _bits(source.at(k * h))
    for t in extra_times:  # off the grid, or k and t that do not match
        k = int(t / h)
        assert _bits(source.step(k, t, 0, 0, 0, 0, 0, 0)) == _bits(source.at(t))
        assert _bits(source.step(k + 1, t, 0, 0, 0, 0, 0, 0)) == _bits(source.at(t))


@pytest.mark.parametrize("n", [3, 200])
@pytest.mark.parametrize("bad, row", [(math.nan, 1), (math.inf, 2), (-1.0, 2), ("same", 2)])
def test_a_bad_time_is_refused_at_its_row(n, bad, row):
    """RecordedSource refuses times that are not finite and increasing, naming the first bad row,
    short table or long (numpy's check)."""
    from orchestrator.operators.recorded import RecordedSource

    times = [0.1 * i for i in range(n)]
    times[row] = times[row - 1] if bad == "same" else bad
    with pytest.raises(ValueError, match=rf"row {row} has time"):
        RecordedSource(times, [0.0] * n, [0.0] * n)
    RecordedSource([0.1 * i for i in range(n)], [0.0] * n, [0.0] * n)  # a good one is taken
