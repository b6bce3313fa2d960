"""Description and repeated-measures tests of a study's metrics (scipy.stats), docs/study.md "Report".

Every test works on a participants x levels table (levels: the conditions, or the positions),
each cell a participant's mean over its trials at that level (its repetitions), and uses the
complete cases only: the participants with a value at every level. Where a figure cannot be
had (too few participants or levels, every value tied) the result carries ``note``, a reason
in words, and None for its numbers, never NaN.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

__all__ = ["Description", "FriedmanResult", "PairResult", "describe", "t_interval", "holm", "rank_biserial",
           "friedman", "wilcoxon_pairs", "wide", "complete_cases"]

#: the confidence level of the per-condition intervals
LEVEL = 0.95


@dataclass(frozen=True)
class Description:
    """n values' mean, median and the t interval of the mean (None where not computable)."""

    n: int
    mean: float | None
    median: float | None
    ci_low: float | None
    ci_high: float | None


@dataclass(frozen=True)
class FriedmanResult:
    """Friedman's test over k levels of n participants: chi² (tie-corrected), df = k − 1, p, Kendall's W."""

    n: int
    k: int
    chi2: float | None = None
    df: int | None = None
    p: float | None = None
    w: float | None = None
    note: str | None = None


@dataclass
class PairResult:
    """Wilcoxon's signed-rank test of levels ``a`` against ``b`` (differences a − b): the
    statistic (scipy's: the smaller rank sum, two-sided), p, Holm's adjusted p over the metric's
    pairs, the matched-pairs rank-biserial r (positive: a above b), the p's method."""

    a: str
    b: str
    n: int
    statistic: float | None = None
    p: float | None = None
    p_holm: float | None = None
    r: float | None = None
    method: str | None = None
    note: str | None = None
    nonzero: int = field(default=0)


def t_interval(values, level: float = LEVEL) -> tuple[float, float] | None:
    """The t interval for the mean: mean ± t_{(1+level)/2, n−1} · s / √n (s the sample standard
    deviation); None for fewer than 2 values."""
    x = np.asarray(values, dtype=float)
    n = len(x)
    if n < 2:
        return None
    m = float(np.mean(x))
    half = float(stats.t.ppf((1 + level) / 2, n - 1) * np.std(x, ddof=1) / math.sqrt(n))
    return m - half, m + half


def describe(values) -> Description:
    """Mean, median and the t interval (:func:`t_interval`) of ``values``."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return Description(0, None, None, None, None)
    ci = t_interval(x)
    return Description(len(x), float(np.mean(x)), float(np.median(x)), *(ci if ci else (None, None)))


def holm(pvalues: list[float | None]) -> list[float | None]:
    """Holm's step-down adjusted p-values: sorted ascending p_(1) <= ... <= p_(m),
    p_holm_(i) = max_{j <= i} min(1, (m − j + 1) p_(j)). A None (a test not computable) stays
    None and is not counted in m."""
    idx = [i for i, p in enumerate(pvalues) if p is not None]
    m = len(idx)
    out: list[float | None] = [None] * len(pvalues)
    running = 0.0
    for j, i in enumerate(sorted(idx, key=lambda i: pvalues[i])):
        running = max(running, min(1.0, (m - j) * pvalues[i]))
        out[i] = running
    return out


def rank_biserial(a, b) -> float | None:
    """The matched-pairs rank-biserial correlation of ``a`` against ``b``: (R+ − R−) / (R+ + R−), the
    rank sums of the positive and the negative differences a − b, ranked by |a − b| (ties
    averaged), zero differences left out as in Wilcoxon's test; None when every difference is 0."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = d[d != 0]
    if d.size == 0:
        return None
    ranks = stats.rankdata(np.abs(d))
    plus, minus = ranks[d > 0].sum(), ranks[d < 0].sum()
    return float((plus - minus) / (plus + minus))


def friedman(table: np.ndarray) -> FriedmanResult:
    """Friedman's test on a complete n x k table (rows: participants, columns: levels)."""
    t = np.asarray(table, dtype=float)
    n, k = t.shape if t.ndim == 2 else (0, 0)
    if k < 3:
        return FriedmanResult(n, k, note=f"not computable: Friedman's test needs at least 3 levels (here {k})")
    if n < 2:
        return FriedmanResult(n, k, note=f"not computable: {n} complete participant(s), at least 2 are needed")
    if all(np.all(row == row[0]) for row in t):
        return FriedmanResult(n, k, note="not computable: every participant's values are tied across the levels")
    chi2, p = stats.friedmanchisquare(*t.T)
    chi2, p = float(chi2), float(p)
    if not (math.isfinite(chi2) and math.isfinite(p)):
        return FriedmanResult(n, k, note="not computable: scipy gave no finite statistic")
    return FriedmanResult(n, k, chi2, k - 1, p, chi2 / (n * (k - 1)))


def _wilcoxon_method(d: np.ndarray) -> str:
    """The method scipy.stats.wilcoxon's ``method="auto"`` takes for the differences ``d``."""
    nz = d[d != 0]
    ties = len(np.unique(np.abs(nz))) < len(nz)
    if len(d) > 50:
        return "normal approximation"
    if not ties and len(nz) == len(d):
        return "exact"
    return "exhaustive permutation" if len(d) <= 13 else "normal approximation"


def _signflip(d: np.ndarray) -> tuple[float, float]:
    """Wilcoxon's statistic min(R+, R−) and its two-sided p from every sign flip of the differences
    ``d`` (at least 2): what scipy.stats.wilcoxon's ``method="auto"`` computes where there are ties or
    zeros and n <= 13, the same p (its permutation test on the ranks, by scipy.stats.permutation_test),
    but with the statistic vectorised over the flips (scipy's own takes about a second at n = 12)."""
    ranks = np.zeros(len(d))  # a zero difference has no rank (Wilcoxon's method), and flips to itself
    ranks[d != 0] = stats.rankdata(np.abs(d[d != 0]))

    def r_plus(x, axis=-1):
        return np.sum(ranks * (x > 0), axis=axis)

    res = stats.permutation_test((d,), r_plus, permutation_type="samples", vectorized=True, n_resamples=np.inf,
                                 alternative="two-sided")
    plus = float(r_plus(d))
    return min(plus, float(ranks.sum()) - plus), float(res.pvalue)


def wilcoxon_pairs(table: np.ndarray, names: list[str]) -> list[PairResult]:
    """Wilcoxon's signed-rank test of each pair of the table's columns, Holm-corrected over the pairs."""
    t = np.asarray(table, dtype=float)
    n = t.shape[0]
    out = []
    for i, j in itertools.combinations(range(len(names)), 2):
        a, b = t[:, i], t[:, j]
        d = a - b
        res = PairResult(names[i], names[j], n, nonzero=int(np.count_nonzero(d)))
        if n < 2:
            res.note = f"not computable: {n} complete participant(s), at least 2 are needed"
        elif res.nonzero == 0:
            res.note = "not computable: every difference is 0"
        else:
            method = _wilcoxon_method(d)
            if method == "exhaustive permutation":
                statistic, p = _signflip(d)
            else:
                w = stats.wilcoxon(a, b, zero_method="wilcox", alternative="two-sided", method="auto")
                statistic, p = float(w.statistic), float(w.pvalue)
            if math.isfinite(statistic) and math.isfinite(p):
                res.statistic, res.p, res.r, res.method = statistic, p, rank_biserial(a, b), method
            else:
                res.note = "not computable: scipy gave no finite statistic"
        out.append(res)
    for res, p in zip(out, holm([r.p for r in out])):
        res.p_holm = p
    return out


def wide(values: dict[tuple[str, object], list[float]], participants: list[str], levels: list) -> np.ndarray:
    """The participants x levels table of the means of ``values[(participant, level)]`` (NaN: none)."""
    t = np.full((len(participants), len(levels)), np.nan)
    for i, p in enumerate(participants):
        for j, lv in enumerate(levels):
            v = values.get((p, lv))
            if v:
                t[i, j] = float(np.mean(v))
    return t


def complete_cases(table: np.ndarray, participants: list[str]) -> tuple[np.ndarray, list[str], list[str]]:
    """The rows of ``table`` without NaN, and the participants kept and dropped."""
    ok = ~np.isnan(table).any(axis=1) if table.size else np.zeros(len(participants), dtype=bool)
    return (table[ok], [p for p, k in zip(participants, ok) if k], [p for p, k in zip(participants, ok) if not k])
