"""bench/bench_targets.py without timing anything: its verdicts, its table, its options."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parent.parent / "bench"
sys.path.insert(0, str(BENCH))

import bench_targets as bt  # noqa: E402


@pytest.mark.parametrize("figure, op, limit, expected", [
    (1.5, ">=", 1.5, "PASS"), (1.4999, ">=", 1.5, "MISS"), (1.0, "<=", 1.0, "PASS"), (1.0001, "<=", 1.0, "MISS"),
    (None, "<=", 1.0, "MISS"), (float("nan"), ">=", 1.0, "MISS"), (float("inf"), ">=", 1.0, "MISS"),
])
def test_verdict_at_and_around_the_limit(figure, op, limit, expected):
    assert bt.verdict(figure, op, limit) == expected


def test_verdict_refuses_an_unknown_comparison():
    with pytest.raises(ValueError, match="'<'"):
        bt.verdict(1.0, "<", 2.0)


def test_ratio_is_a_speedup_or_measured_over_baseline():
    faster = bt.Row("paper", "vs ecospy", 0.5, "ecospy", 1.0, ">=", 1.5, speedup=True)
    assert faster.ratio == 2.0 and faster.verdict == "PASS"
    slower = bt.Row("paper", "fixed", 0.3, "import numpy", 0.15, "<=", 1.5)
    assert slower.ratio == 2.0 and slower.verdict == "MISS"
    stopped = bt.Row("fleet", "wall", None, "target", 8.0, "<=", 1.0, at_least=24.0)
    assert stopped.ratio is None and stopped.verdict == "MISS"
    assert bt.Row("rvo2", "n = 100", None, "", None, "<=", 1.0, skipped=True).verdict == "SKIP"
    # no baseline (ecospy failed to load): nothing to compare, not a miss of the measured program
    assert bt.Row("paper", "vs ecospy", 0.5, "ecospy", None, ">=", 1.5, speedup=True).verdict == "SKIP"


def test_table_shows_every_row_its_figures_and_verdict():
    rows = [bt.Row("paper", "lvca run vs ecospy", 0.5, "ecospy", 1.0, ">=", 1.5, speedup=True, note="a note"),
            bt.Row("fleet1000", "1000 robots: peak RSS", 0.5 * bt.GIB, "target", bt.GIB, "<=", 1.0, unit="B"),
            bt.Row("fleet1000", "1000 robots: wall", None, "target", 8.0, "<=", 1.0, at_least=24.0),
            bt.Row("kernel", "kernel n = 100", 20e-6, "target", 18e-6, "<=", 1.0),
            bt.Row("rvo2", "ORCA vs RVO2 n = 100", None, "", None, "<=", 1.0, skipped=True)]
    lines = bt.format_table(rows).splitlines()
    body = lines[2:2 + len(rows)]
    assert [line.split()[-1] for line in body] == ["PASS", "PASS", "MISS", "MISS", "SKIP"]
    assert "500.00 ms" in body[0] and "ecospy 1.00 s" in body[0] and "2.00x faster" in body[0]
    assert "512 MiB" in body[1] and "target 1.00 GiB" in body[1] and "0.50x" in body[1]
    assert ">= 24.00 s" in body[2]
    assert "20.00 us" in body[3] and "1.11x" in body[3]
    assert "skipped" in body[4]
    assert "  lvca run vs ecospy: a note" in lines
    assert bt.summary_line(rows) == "2 of 4 targets met, 1 skipped"


def test_only_names_the_unknown_group():
    assert bt.parse_only(None, quick=True) == ["paper", "fleet1000", "kernel", "rvo2"]
    assert bt.parse_only("kernel, paper", quick=False) == ["kernel", "paper"]
    with pytest.raises(ValueError, match=r"unknown group\(s\) \['kernels'\]; choose from paper"):
        bt.parse_only("kernels", quick=False)


def test_help_runs():
    done = subprocess.run([sys.executable, str(BENCH / "bench_targets.py"), "--help"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0 and "--only GROUP" in done.stdout and "fleet10k" in done.stdout
