"""The C formatter of the run folder's rows (orchestrator/csrc/format.c).

Every double it prints must parse back, with Python's float(), numpy and
Arrow's CSV reader, to the same bits; the Python fallback ("%.17g") must give files that read back to
the same arrays; the cached powers must be what gen_powers.py generates.
"""
from __future__ import annotations

import ctypes
import math
import os
import shlex
import subprocess
import sys
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator import fastcall
from orchestrator.output import read_rows
from orchestrator.output.rows import CSVRows

CSRC = fastcall.CSRC


@pytest.fixture(scope="module")
def lib():
    lib = fastcall.library()
    assert lib is not None  # CI has a C compiler: the C path must be tested
    return lib


def c_format(lib, values) -> bytes:
    """values (m, n) as the C formatter's CSV text."""
    a = np.ascontiguousarray(values, dtype=np.float64)
    if a.ndim == 1:
        a = a.reshape(-1, 1)
    cap = lib.lvca_format_capacity(a.size)
    buf = ctypes.create_string_buffer(cap)
    n = lib.lvca_format_rows(a.ctypes.data, a.shape[0], a.shape[1], buf, cap)
    assert n <= cap
    return buf.raw[:n]


def c_texts(lib, values) -> list[bytes]:
    """One text per value."""
    return c_format(lib, np.asarray(values, dtype=np.float64).ravel()).split(b"\n")[:-1]


def parse_numpy(text: bytes) -> np.ndarray:
    return np.array(text.replace(b"\n", b",").split(b",")[:-1], dtype=float)


def parse_arrow(text: bytes) -> np.ndarray:
    """One number a line, as Apache Arrow's CSV reader parses it (fast_float: correctly rounding, as
    numpy and float() are), some 20 times faster than :func:`parse_numpy` on one column. Every line
    must be a number: no empty line is skipped and no text stands for a missing value."""
    import io

    import pyarrow as pa
    import pyarrow.csv as pcsv

    table = pcsv.read_csv(io.BytesIO(text), read_options=pcsv.ReadOptions(column_names=["v"], use_threads=False),
                          parse_options=pcsv.ParseOptions(ignore_empty_lines=False),
                          convert_options=pcsv.ConvertOptions(column_types={"v": pa.float64()}, null_values=[],
                                                              strings_can_be_null=False))
    return table.column("v").to_numpy()


def assert_same_bits(got: np.ndarray, want: np.ndarray):
    """Equal bit for bit; any NaN stands for any NaN."""
    want = np.asarray(want, dtype=np.float64).ravel()
    got = np.asarray(got, dtype=np.float64).ravel()
    assert got.shape == want.shape
    nan = np.isnan(want)
    assert np.array_equal(np.isnan(got), nan)
    bad = np.flatnonzero(got[~nan].view(np.uint64) != want[~nan].view(np.uint64))
    assert bad.size == 0, [(repr(want[~nan][i]), repr(got[~nan][i])) for i in bad[:10]]


def special_values() -> np.ndarray:
    """Subnormals, powers of two and ten and their neighbours, integers, decimals, ±0, inf, nan."""
    rng = np.random.default_rng(11)
    out = [np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 2.2250738585072014e-308,
                     2.225073858507201e-308, 1.7976931348623157e308, 2.0**53, 2.0**53 + 2, 2.0**53 - 1,
                     1e23, 9007199254740993.0, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, math.pi, math.e])]
    # subnormals: exponent field 0, random and extreme mantissas
    mant = np.concatenate([rng.integers(1, 2**52, 200_000, dtype=np.uint64),
                           np.arange(1, 2000, dtype=np.uint64), (2**52 - np.arange(1, 2000)).astype(np.uint64)])
    out.append(mant.view(np.float64))
    # powers of two over the whole range, and the doubles next to them
    p2 = np.ldexp(1.0, np.arange(-1074, 1024))
    out += [p2, np.nextafter(p2, np.inf), np.nextafter(p2, 0), np.nextafter(np.nextafter(p2, 0), 0)]
    # powers of ten (the nearest double to each), and their neighbours
    p10 = np.array([float(f"1e{k}") for k in range(-323, 309)])
    out += [p10, np.nextafter(p10, np.inf), np.nextafter(p10, 0)]
    # integers: small, random up to 2**53 and beyond
    out += [np.arange(-10_000, 10_000, dtype=np.float64),
            rng.integers(-2**53, 2**53, 200_000).astype(np.float64),
            rng.integers(-2**62, 2**62, 100_000).astype(np.float64)]
    # 0.1-style decimals: k / 10**d, and a time grid k * h
    k = rng.integers(1, 10**6, 300_000)
    d = rng.integers(1, 20, 300_000)
    out += [k / 10.0**d, np.arange(300_001) * 0.001, np.arange(30_001) * 1e-4]
    # random values of every binary exponent, of both signs
    out.append(np.ldexp(rng.uniform(1.0, 2.0, 200_000), rng.integers(-1080, 1024, 200_000)))
    a = np.concatenate(out)
    return np.concatenate([a, -a])


def chunks(values: np.ndarray, size: int = 250_000):
    """Pieces of a flat array, so that the texts and their parsing stay small in memory."""
    for i in range(0, len(values), size):
        yield values[i:i + size]


def test_random_bit_patterns_round_trip_exactly(lib):
    rng = np.random.default_rng(1)
    for _ in range(16):  # 4 million values in all
        values = rng.integers(0, 2**64, 250_000, dtype=np.uint64).view(np.float64).reshape(-1, 50)
        assert_same_bits(parse_numpy(c_format(lib, values)), values)


def test_special_values_round_trip_exactly(lib):
    rng = np.random.default_rng(2)
    for values in chunks(special_values()):
        text = c_format(lib, values.reshape(-1, 1))
        # every value through Arrow's parser (numpy's own parses every one of the random bit patterns above)
        assert_same_bits(parse_arrow(text), values)
        # Python's float() on a sample (numpy and float() are both correctly rounding)
        lines = text.split(b"\n")[:-1]
        idx = rng.choice(len(lines), min(len(lines), 40_000), replace=False)
        assert_same_bits(np.array([float(lines[i]) for i in idx]), values[idx])


@pytest.mark.parametrize("value, text", [
    (0.0, b"0"), (-0.0, b"-0"), (1.0, b"1"), (-1.5, b"-1.5"), (30.0, b"30"), (100.0, b"100"),
    (0.1, b"0.1"), (0.001, b"0.001"), (123.456, b"123.456"), (1 / 3, b"0.3333333333333333"),
    (2 / 3, b"0.6666666666666666"), (0.1 + 0.2, b"0.30000000000000004"), (1e-4, b"0.0001"),
    (0.00012, b"0.00012"), (1e-5, b"1e-5"), (2.5e-7, b"2.5e-7"), (1e15, b"1000000000000000"),
    (123456789012345.6, b"123456789012345.6"), (1e16, b"1e16"), (1.5e16, b"1.5e16"),
    (1e100, b"1e100"), (-1e-100, b"-1e-100"), (5e-324, b"5e-324"), (1.5e-323, b"1.5e-323"),
    (2.2250738585072014e-308, b"2.2250738585072014e-308"),
    (1.7976931348623157e308, b"1.7976931348623157e308"), (2.0**53, b"9007199254740992"),
    (math.pi, b"3.141592653589793"), (np.inf, b"inf"), (-np.inf, b"-inf"), (np.nan, b"nan"),
])
def test_hand_picked_texts(lib, value, text):
    assert c_texts(lib, [value]) == [text]


def test_rows_and_separators(lib):
    assert c_format(lib, np.array([[1.0, 2.0, 3.0], [0.5, -0.0, np.nan]])) == b"1,2,3\n0.5,-0,nan\n"
    assert c_format(lib, np.empty((0, 3))) == b""


def test_too_small_a_buffer_is_refused_not_overrun(lib):
    a = np.full((4, 3), -1.2345678901234567e-300)
    cap = lib.lvca_format_capacity(a.size)
    assert cap >= a.size * lib.lvca_format_max_bytes()
    buf = ctypes.create_string_buffer(cap)
    refused = 2 ** (8 * ctypes.sizeof(ctypes.c_size_t)) - 1  # (size_t)-1
    for small in (0, 40, 100, 6 * 25):
        buf[small:] = b"#" * (cap - small)
        assert lib.lvca_format_rows(a.ctypes.data, 4, 3, buf, small) == refused
        assert buf.raw[small:] == b"#" * (cap - small)  # nothing written past the capacity given
    assert lib.lvca_format_rows(a.ctypes.data, 4, 3, buf, cap) == 4 * 3 * 25


def test_texts_fit_the_stated_bound_and_are_nearly_shortest(lib):
    values = special_values()
    for piece in chunks(values[np.isfinite(values) & (values != 0)]):
        texts = c_texts(lib, piece)
        assert max(map(len, texts)) + 1 <= lib.lvca_format_max_bytes()
        assert max(map(significant_digits, texts)) <= 17
    # Grisu2 is the shortest for about 99.9 % of doubles (Loitsch 2010); not on the boundary of
    # the rounding interval, where repr may use a number that rounds to v only by ties-to-even
    # (1e23 is printed 9.999999999999999e22)
    rng = np.random.default_rng(4)
    for sample in (rng.random(50_000) * 30, rng.integers(0, 2**64, 50_000, dtype=np.uint64).view(np.float64)):
        sample = sample[np.isfinite(sample)]
        digits = np.array([significant_digits(t) for t in c_texts(lib, sample)])
        shortest = np.array([significant_digits(repr(float(v)).encode()) for v in sample])
        assert (digits >= shortest).all()
        assert np.mean(digits == shortest) > 0.99


def significant_digits(text: bytes) -> int:
    return len(text.lstrip(b"-").split(b"e")[0].replace(b".", b"").strip(b"0"))


@settings(max_examples=3000, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True) | st.integers(0, 2**64 - 1).map(
    lambda b: float(np.array(b, dtype=np.uint64).view(np.float64))))
def test_any_double_round_trips_through_float(lib, value):
    (text,) = c_texts(lib, [value])
    back = float(text)
    if math.isnan(value):
        assert text == b"nan" and math.isnan(back)
    else:
        assert np.array(back).view(np.uint64) == np.array(value).view(np.uint64), (value, text)


def mixed_block(m: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    values = rng.standard_normal((m, 6)) * 10.0 ** rng.integers(-8, 8, (m, 6))
    values[::7, 0] = -0.0
    values[::11, 1] = np.nan
    values[::13, 2] = np.inf
    values[3::13, 2] = -np.inf
    values[::5, 3] = rng.integers(-1000, 1000, len(values[::5, 3]))
    values[:, 4] = np.ldexp(rng.random(m), rng.integers(-1074, 1000, m))
    return values


@pytest.mark.parametrize("fast", [True, False])
def test_csvrows_files_read_back_identically(lib, tmp_path, fast):
    path = tmp_path / "rows.csv"
    w = CSVRows(path, [f"c{i}" for i in range(6)], fast=fast)
    assert (w._lib is not None) == fast
    times = np.arange(3000) * 0.001
    values = mixed_block(3000)
    for lo, hi in ((0, 1), (1, 1024), (1024, 1024), (1024, 3000)):
        w.append(times[lo:hi], values[lo:hi])
    w.close()
    assert w.rows == 3000
    table = np.column_stack([times, values])
    rows = read_rows(path)
    assert list(rows) == ["time", *(f"c{i}" for i in range(6))]
    assert_same_bits(np.column_stack(list(rows.values())), table)
    assert_same_bits(np.loadtxt(path, delimiter=",", skiprows=1), table)


def test_c_and_fallback_files_parse_to_the_same_arrays(lib, tmp_path):
    times = np.arange(2048) * 0.01
    values = mixed_block(2048, seed=5)
    tables = {}
    for fast in (True, False):
        path = tmp_path / f"{fast}.csv"
        w = CSVRows(path, [f"c{i}" for i in range(6)], fast=fast)
        w.append(times, values)
        w.close()
        tables[fast] = np.loadtxt(path, delimiter=",", skiprows=1)
    assert_same_bits(tables[True], tables[False])
    assert (tmp_path / "True.csv").read_bytes() != (tmp_path / "False.csv").read_bytes()  # two formats indeed


def test_fallback_without_the_library_is_the_old_text(monkeypatch, tmp_path):
    monkeypatch.setattr(fastcall, "_lib", None)  # as with LVCA_FASTCALL=0 or no compiler
    w = CSVRows(tmp_path / "rows.csv", ["a", "b"])
    assert w._lib is None
    w.append(np.array([0.0, 0.001]), np.array([[0.1, -0.0], [np.nan, 1e-5]]))
    w.close()
    assert (tmp_path / "rows.csv").read_bytes() == b"time,a,b\n0,0.10000000000000001,-0\n0.001,nan,1.0000000000000001e-05\n"


def test_equal_rows_give_equal_bytes(lib, tmp_path):
    for name in ("a.csv", "b.csv"):
        w = CSVRows(tmp_path / name, [f"c{i}" for i in range(6)])
        w.append(np.arange(500) * 0.5, mixed_block(500, seed=9))
        w.close()
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


@pytest.mark.parametrize("sources, flags", [
    (["format.c"], ["-Wall", "-Wextra", "-pedantic", "-Wconversion"]),
    (["fastcall.c", "format.c"], ["-Wall", "-Wextra"]),  # fastcall.c casts void * to FMI function pointers
])
def test_c_sources_compile_without_warnings(tmp_path, sources, flags):
    cc = shlex.split(os.environ.get("CC", "cc"))
    result = subprocess.run([*cc, "-O2", "-std=c99", *flags, "-shared", "-fPIC", "-o", str(tmp_path / "lib.so"),
                             *(str(CSRC / s) for s in sources)], capture_output=True, text=True)
    assert result.returncode == 0 and result.stderr == "", result.stderr


def test_cached_powers_are_what_the_generator_writes():
    result = subprocess.run([sys.executable, str(CSRC / "gen_powers.py"), "--check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_cached_powers_are_ten_to_the_k_within_half_a_unit():
    sys.path.insert(0, str(CSRC))
    try:
        import gen_powers
    finally:
        sys.path.remove(str(CSRC))
    k_min, _, powers = gen_powers.table()
    assert powers[-k_min] == (2**63, -63)  # 10^0
    for k in range(k_min, k_min + len(powers), 7):
        c, e = powers[k - k_min]
        assert 2**63 <= c < 2**64
        assert abs(Fraction(c) * Fraction(2) ** e - Fraction(10) ** k) <= Fraction(2) ** e / 2


@pytest.mark.parametrize("fast", [True, False])
def test_a_signal_as_a_write_returns_leaves_only_the_counted_rows(lib, tmp_path, monkeypatch, fast):
    """Ctrl-C or SIGTERM raise in the main thread as soon as os.write returns: the block goes."""
    path = tmp_path / "rows.csv"
    w = CSVRows(path, ["a", "b"], fast=fast)
    first = mixed_block(100)[:, :2]
    w.append(np.arange(100) * 0.5, first)
    real_write = os.write

    def write_then_interrupt(fd, data):
        real_write(fd, data)
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "write", write_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        w.append(np.arange(100, 150) * 0.5, mixed_block(50, seed=1)[:, :2])
    monkeypatch.undo()
    assert w.rows == 100
    w.append(np.array([75.0]), np.array([[1.0, 2.0]]))  # and the file goes on from the last whole row
    w.close()
    rows = read_rows(path)
    assert_same_bits(np.column_stack(list(rows.values())),
                     np.vstack([np.column_stack([np.arange(100) * 0.5, first]), [[75.0, 1.0, 2.0]]]))
