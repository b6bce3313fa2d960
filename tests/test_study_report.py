"""The study report (analysis.study): the statistics against hand computations and brute force,
and the metrics of a study folder built here from real runs against signals.csv read on its own."""
from __future__ import annotations

import csv
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

import orchestrator as oc
from analysis.study import stats, write_report
from analysis.study.metrics import DEAD_BAND, StudyReportError, steering_reversals
from orchestrator.run import run_to_folder
from orchestrator.questionnaire import check_answer, definition

# ---------------------------------------------------------------- statistics


def holm_brute(pvalues):
    """Holm's adjusted p of each hypothesis: the smallest level alpha at which the step-down
    procedure (reject p_(j) while (m - j) p_(j) <= alpha, j = 0.., stop at the first that is not)
    rejects it, over every level that can matter; 1 when none does."""
    idx = [i for i, p in enumerate(pvalues) if p is not None]
    m = len(idx)
    levels = sorted({min(1.0, (m - j) * pvalues[i]) for i in idx for j in range(m)} | {1.0})
    out = [None] * len(pvalues)
    for i in idx:
        out[i] = 1.0
        for alpha in levels:
            order = sorted(idx, key=lambda q: pvalues[q])
            rejected = set()
            for j, q in enumerate(order):
                if (m - j) * pvalues[q] <= alpha:
                    rejected.add(q)
                else:
                    break
            if i in rejected:
                out[i] = alpha
                break
    return out


@settings(max_examples=200, deadline=None)
@given(st.lists(st.one_of(st.none(), st.floats(0, 1)), max_size=7))
def test_holm_matches_brute_force(pvalues):
    got = stats.holm(pvalues)
    want = holm_brute(pvalues)
    assert [g is None for g in got] == [w is None for w in want]
    for g, w in zip(got, want):
        if w is not None:
            assert g == pytest.approx(w, abs=1e-12)


def test_holm_small_case():
    # p = .01, .04, .03 (m = 3): sorted .01*3 = .03, .03*2 = .06, .04*1 -> max(.06, .04) = .06
    assert stats.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])


def test_friedman_against_the_textbook_formula():
    # 5 participants x 3 levels, no ties within a row
    t = np.array([[1.0, 2.5, 3.1], [2.0, 1.0, 4.0], [0.5, 3.0, 2.0], [1.2, 2.2, 3.2], [9.0, 7.0, 8.0]])
    n, k = t.shape
    ranks = np.zeros_like(t)
    for i, row in enumerate(t):  # rank within the row, by hand
        for j, v in enumerate(row):
            ranks[i, j] = 1 + sum(1 for u in row if u < v)
    R = ranks.sum(axis=0)
    chi2 = 12.0 / (n * k * (k + 1)) * float(np.sum(R**2)) - 3 * n * (k + 1)
    f = stats.friedman(t)
    assert f.note is None and (f.n, f.k, f.df) == (5, 3, 2)
    assert f.chi2 == pytest.approx(chi2, rel=1e-12)
    assert f.p == pytest.approx(math.exp(-chi2 / 2), rel=1e-9)  # chi² with 2 df: p = e^(-x/2)
    assert f.w == pytest.approx(chi2 / (n * (k - 1)), rel=1e-12)


def test_friedman_degenerate_says_why():
    assert "at least 3 levels" in stats.friedman(np.ones((4, 2))).note
    assert "at least 2" in stats.friedman(np.array([[1.0, 2.0, 3.0]])).note
    tied = stats.friedman(np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]))
    assert "tied" in tied.note and tied.chi2 is None and tied.p is None
    assert "at least 2" in stats.friedman(np.empty((0, 3))).note


def test_wilcoxon_effect_size_by_hand():
    b = np.array([10.0, 10.0, 10.0, 10.0, 10.0, 10.0])
    d = np.array([1.0, -2.0, 3.0, 4.0, -5.0, 6.0])  # |d| ranks 1..6: R+ = 1+3+4+6 = 14, R- = 2+5 = 7
    a = b + d
    c = b - 0.5 * d[::-1]
    (ab, ac, bc) = stats.wilcoxon_pairs(np.column_stack([a, b, c]), ["a", "b", "c"])
    assert (ab.a, ab.b, ab.n, ab.nonzero) == ("a", "b", 6, 6)
    assert ab.r == pytest.approx((14 - 7) / 21)
    assert ab.statistic == 7.0  # scipy's two-sided statistic: the smaller rank sum
    assert ab.p == pytest.approx(sps.wilcoxon(a, b).pvalue)
    assert ab.method == "exact"
    ps = [ab.p, ac.p, bc.p]
    assert [ab.p_holm, ac.p_holm, bc.p_holm] == pytest.approx(holm_brute(ps))
    # b - c = 0.5 d reversed: [3, -2.5, 2, 1.5, -1, 0.5]; ranks by |.|: 6, 5, 4, 3, 2, 1 -> R+ = 14, R- = 7
    assert bc.r == pytest.approx(1 / 3)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.tuples(st.integers(-3, 3), st.integers(-3, 3)), min_size=2, max_size=16))
def test_wilcoxon_is_scipys(pairs):
    # ties and zeros take the sign-flip path for n <= 13: the same statistic and p as scipy.stats.wilcoxon
    a, b = (np.array(x, dtype=float) for x in zip(*pairs))
    (pr,) = stats.wilcoxon_pairs(np.column_stack([a, b]), ["a", "b"])
    if not np.any(a != b):
        assert pr.p is None
        return
    w = sps.wilcoxon(a, b, zero_method="wilcox", method="auto")
    assert pr.statistic == pytest.approx(float(w.statistic), abs=1e-12)
    assert pr.p == pytest.approx(float(w.pvalue), rel=1e-12, abs=1e-15)


def test_wilcoxon_zero_differences_are_left_out_of_the_effect_size():
    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = np.array([1.0, 1.0, 4.0, 2.0])  # d = 0, 1, -1, 2: ranks of 1, 1, 2 -> 1.5, 1.5, 3
    assert stats.rank_biserial(a, b) == pytest.approx((4.5 - 1.5) / 6)
    (pr,) = stats.wilcoxon_pairs(np.column_stack([a, b]), ["a", "b"])
    assert pr.nonzero == 3 and pr.method == "exhaustive permutation"
    (same,) = stats.wilcoxon_pairs(np.column_stack([a, a]), ["a", "b"])
    assert "every difference is 0" in same.note and same.p is None and same.p_holm is None


def test_t_interval_known_case():
    # 1..5: mean 3, s = sqrt(2.5); t_{0.975, 4} = 2.7764 (tables): 3 ± 2.7764 * 1.5811 / sqrt(5) = 3 ± 1.9632
    lo, hi = stats.t_interval([1, 2, 3, 4, 5])
    assert lo == pytest.approx(3 - 1.9632, abs=1e-4) and hi == pytest.approx(3 + 1.9632, abs=1e-4)
    assert stats.t_interval([4.0]) is None
    d = stats.describe([1, 2, 3, 4, 10])
    assert (d.n, d.mean, d.median) == (5, 4.0, 3.0)
    assert stats.describe([]).mean is None


def reversals_loop(w, band):
    last, count = 0, 0
    for x in w:
        side = 1 if x > band else -1 if x < -band else 0
        if side:
            if last and side != last:
                count += 1
            last = side
    return count


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-0.2, 0.2), max_size=40))
def test_steering_reversals_match_a_loop(w):
    assert steering_reversals(np.array(w)) == reversals_loop(w, DEAD_BAND)


def test_steering_reversals_hysteresis():
    assert steering_reversals(np.array([0.0, 0.06, 0.04, -0.04, 0.06, 0.0])) == 0  # wobble inside the band
    assert steering_reversals(np.array([0.06, 0.0, -0.051, 0.0, 0.07])) == 2
    assert steering_reversals(np.array([0.05, -0.05, 0.05])) == 0  # at the band, not beyond


# ---------------------------------------------------------------- a study folder from real runs

CONDITIONS = ["lvca", "no-force", "none"]
SEATS = ["robot1", "robot2"]
POST = (-0.7, 0.35, 0.1)  # m: the obstacle's centre and radius
FOOTPRINT = 0.3  # m
GOALS = {"robot1": (5.0, 0.0), "robot2": (0.0, 0.0)}  # robot1's is out of reach in 5 s: it never arrives
START_DELAY, T_END, H = 0.5, 5.0, 0.01  # s


def _robot(name, x0, theta0, omega_ref):
    return {"name": name, "fmu": "{fmus}/2.0/Unicycle.fmu", "safety_radius": 0.5, "footprint_radius": FOOTPRINT,
            "v_max": 0.5, "goal": list(GOALS[name]), "parameters": {"x0": x0, "y0": 0.0, "theta0": theta0},
            "operator": {"type": "scripted", "v_ref": {"type": "step", "t": START_DELAY, "value": 0.5},
                         "omega_ref": omega_ref}}


def scenario(condition: str) -> dict:
    """Two robots head-on for 5 s; robot1 weaves (reversals), robot2 wobbles inside the dead band, then turns."""
    filt = {"lvca": {"method": "lvca", "tau": 2.0, "k_v": 25.0}, "no-force": {"method": "lvca", "tau": 2.0, "k_v": 0.0},
            "none": {"method": "none"}}[condition]
    return {"name": "tiny", "h": H, "t_end": T_END, "start_delay": START_DELAY, "filter": filt,
            "obstacles": [{"name": "post", "center": list(POST[:2]), "radius": POST[2]}],
            "robots": [_robot("robot1", -1.2, 0.0, {"type": "sine", "amplitude": 0.3, "frequency": 1.0}),
                       _robot("robot2", 1.2, math.pi, [{"type": "sine", "amplitude": 0.04, "frequency": 2.0},
                                                       {"type": "sine", "amplitude": 0.2, "frequency": 0.7,
                                                        "t_start": 2.0}])]}


def _interrupt(k, n):
    if k >= 100:
        raise KeyboardInterrupt  # Ctrl-C a second into the run


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    """Group 1 (P01, P02) runs the three conditions; group 2 (P03, P04) runs two, its second was
    interrupted (Ctrl-C) and its third is pending: both missing. P01 answered after its first trial."""
    out = tmp_path_factory.mktemp("study")
    groups = [{"group": 1, "participants": ["P01", "P02"], "order": CONDITIONS},
              {"group": 2, "participants": ["P03", "P04"], "order": ["none", "lvca", "no-force"]}]
    trials = []
    for g in groups:
        for pos, cond in enumerate(g["order"], 1):
            tid = f"g{g['group']}-t{pos}"
            folder = f"trials/{tid}-{cond}"
            status = "pending" if tid == "g2-t3" else "done"
            if status == "done":
                progress = _interrupt if tid == "g2-t2" else None
                _, summary = run_to_folder(oc.load_scenario(scenario(cond)), out / folder, progress=progress)
                assert summary["status"] == ("interrupted" if progress else "completed")
            trials.append({"id": tid, "group": g["group"], "position": pos, "repetition": 1, "condition": cond,
                           "participants": dict(zip(SEATS, g["participants"])), "seed": 1, "folder": folder,
                           "status": status})
    questionnaire = definition("raw", ["The force helped me (1-7)"])
    manifest = {"format": "lvca-study/1", "protocol": "/nowhere/protocol.toml", "protocol_text": "",
                "scenario": "/nowhere/tiny.toml", "pilot": False, "seed": 3, "seats": SEATS,
                "conditions": [{"name": c, "set": {}} for c in CONDITIONS], "questionnaire": questionnaire,
                "groups": groups, "trials": trials, "practice": []}
    (out / "study.json").write_text(json.dumps(manifest), encoding="utf-8")
    q = out / "questionnaires" / "g1-t1"
    q.mkdir(parents=True)
    ratings = {"mental": 40, "physical": 30, "temporal": 50, "performance": 45, "effort": 55, "frustration": 35}
    answer = check_answer(questionnaire, {"tlx": ratings, "items": [6]})  # as the study stores it
    assert answer["tlx_score"] == 42.5
    (q / "P01.json").write_text(json.dumps({"participant": "P01", "trial": "g1-t1", "robot": "robot1",
                                            "condition": "lvca", "submitted": "2026-01-01T10:00:00", **answer}))
    # P02's answer after its second trial is damaged: listed, not counted, no row
    q = out / "questionnaires" / "g1-t2"
    q.mkdir(parents=True)
    (q / "P02.json").write_text(json.dumps({"participant": "P02", "trial": "g1-t2", "tlx_score": 150, "items": []}))
    # P03 answered after the interrupted trial: a missing trial gives no row, its answer neither
    q = out / "questionnaires" / "g2-t2"
    q.mkdir(parents=True)
    (q / "P03.json").write_text(json.dumps({"participant": "P03", "trial": "g2-t2", "tlx_score": 70.0, "items": []}))
    write_report(out)
    return out


def _results(study: Path) -> dict[tuple[str, str, str], float]:
    with open(study / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["participant", "group", "condition", "position", "trial", "metric", "value"]
    out = {}
    for r in rows:
        key = (r["participant"], r["trial"], r["metric"])
        assert key not in out, key
        out[key] = float(r["value"])
    return out


def _signals_by_hand(folder: Path) -> dict[str, list[float]]:
    with open(folder / "signals.csv", newline="") as f:
        reader = csv.reader(f)
        names = next(reader)
        cols = {n: [] for n in names}
        for line in reader:
            for n, v in zip(names, line):
                cols[n].append(float(v))
    return cols


def _edges(flags):
    return sum(1 for i, f in enumerate(flags) if f and (i == 0 or not flags[i - 1]))


def expected(folder: Path, robot: str) -> dict[str, float]:
    """The metrics of ``robot`` computed from signals.csv alone, by loops."""
    s = _signals_by_hand(folder)
    t = s["time"]
    n = len(t)
    assert n == round(T_END / H) + 1 and all(t[k] == pytest.approx(k * H, abs=1e-12) for k in range(n))
    other = [r for r in SEATS if r != robot][0]
    x, y = s[f"{robot}.x"], s[f"{robot}.y"]
    gx, gy = GOALS[robot]
    reached = next((t[k] for k in range(n) if math.hypot(x[k] - gx, y[k] - gy) <= 0.2), None)
    gap = [math.hypot(x[k] - s[f"{other}.x"][k], y[k] - s[f"{other}.y"][k]) - 2 * FOOTPRINT for k in range(n)]
    clear = [math.hypot(x[k] - POST[0], y[k] - POST[1]) - POST[2] - FOOTPRINT for k in range(n)]
    cut = sum(abs(s[f"{robot}.v_ref"][k] - s[f"{robot}.v_new"][k]) * H for k in range(n - 1))
    force = [s[f"{robot}.force"][k] for k in range(n) if k * H >= START_DELAY - 1e-9]
    return {
        "completion_time_s": T_END if reached is None else reached,
        "arrived": 0.0 if reached is None else 1.0,
        "contacts_robot": _edges([g < 0 for g in gap]),
        "contacts_obstacle": _edges([c < 0 for c in clear]),
        "min_separation_m": min(gap),
        "obstacle_clearance_m": min(clear),
        "cut_integral_m": cut,
        "force_rms_N": math.sqrt(sum(f * f for f in force) / len(force)),
        "force_peak_N": max(abs(f) for f in force),
        "steering_reversals": reversals_loop(s[f"{robot}.omega_ref"], DEAD_BAND),
    }


def test_metrics_match_the_signals(study):
    got = _results(study)
    manifest = json.loads((study / "study.json").read_text())
    reported = [t for t in manifest["trials"] if t["id"] not in ("g2-t2", "g2-t3")]
    seen = set()
    for trial in reported:
        for robot, participant in trial["participants"].items():
            want = expected(study / trial["folder"], robot)
            for metric, value in want.items():
                assert got[(participant, trial["id"], metric)] == pytest.approx(value, rel=1e-9, abs=1e-9), \
                    (participant, trial["id"], metric)
                seen.add((metric, value))
    assert {k[2] for k in got} == set(expected(study / reported[0]["folder"], "robot1")) | {"tlx", "item1"}
    # the data covers what it must: arrivals and a censored time, contacts with and without the filter
    values = {m: {v for mm, v in seen if mm == m} for m, _ in seen}
    assert values["arrived"] == {0.0, 1.0} and T_END in values["completion_time_s"]
    assert max(values["contacts_robot"]) >= 1 and max(values["contacts_obstacle"]) >= 1
    assert max(values["steering_reversals"]) >= 2 and 0.0 in values["force_rms_N"]
    none_trial = next(t for t in reported if t["condition"] == "none")
    assert got[("P01", none_trial["id"], "contacts_robot")] >= 1
    lvca_trial = next(t for t in reported if t["condition"] == "lvca" and t["group"] == 1)
    assert got[("P01", lvca_trial["id"], "contacts_robot")] == 0


def test_cut_integral_agrees_with_the_summary(study):
    # summary.json's per-robot mean |v_ref - v_new| over the rows from start_delay on, times their count and h:
    # the same sum but for the last row's gap, which the integral leaves out (it lies after t_end)
    got = _results(study)
    summary = json.loads((study / "trials/g1-t1-lvca/summary.json").read_text())
    s = _signals_by_hand(study / "trials/g1-t1-lvca")
    active = sum(1 for k in range(len(s["time"])) if k * H >= START_DELAY - 1e-9)
    for robot, participant in zip(SEATS, ["P01", "P02"]):
        last = abs(s[f"{robot}.v_ref"][-1] - s[f"{robot}.v_new"][-1]) * H
        total = summary["robots"][robot]["mean_abs_v_ref_minus_v_new"] * active * H
        assert got[(participant, "g1-t1", "cut_integral_m")] == pytest.approx(total - last, rel=1e-9)


def test_missing_trials_are_reported_not_dropped(study):
    got = _results(study)
    assert not any(k[1] in ("g2-t2", "g2-t3") for k in got)
    md = (study / "report.md").read_text()
    assert "| g2-t2 | 2 | 2 | lvca | P03, P04 | done | its run's status is 'interrupted'" in md
    assert "| g2-t3 | 2 | 3 | no-force | P03, P04 | pending | not run yet |" in md
    # the tests use complete cases: P03 and P04 lack lvca and no-force
    assert "| cut_integral_m | 2 | 2 (P03, P04) |" in md
    assert "The positions are not balanced over the conditions" in md  # position 1 holds lvca and none, no no-force
    assert "nan" not in md.lower()


def test_answers_give_tlx_and_item_rows(study):
    got = _results(study)
    assert got[("P01", "g1-t1", "tlx")] == 42.5
    assert got[("P01", "g1-t1", "item1")] == 6
    assert [k for k in got if k[2] in ("tlx", "item1")] == [("P01", "g1-t1", "tlx"), ("P01", "g1-t1", "item1")]
    md = (study / "report.md").read_text()
    assert "1 answer(s) found of 8 expected" in md and "`item1`: The force helped me (1-7)" in md
    assert "1 answer(s) of missing trials left out" in md
    assert "- could not be read: " in md and "g1-t2/P02.json: tlx_score = 150, expected a number 0-100" in md


def test_report_has_the_tests_and_the_figures(study):
    md = (study / "report.md").read_text()
    for heading in ("## Per condition", "### Friedman across conditions", "### Pairwise Wilcoxon signed-rank",
                    "## Order effect", "## Figures"):
        assert heading in md
    # Friedman of cut_integral_m over the complete cases, recomputed from results.csv
    got = _results(study)
    table = np.array([[np.mean([v for (p, t, m), v in got.items() if p == who and m == "cut_integral_m"
                                and t in trials]) for trials in (["g1-t1"], ["g1-t2"], ["g1-t3"])]
                      for who in ("P01", "P02")])
    f = stats.friedman(table)
    assert f"| cut_integral_m | 2 | 2 (P03, P04) | {f.chi2:.4g} | 2 | {f.p:.3g} | {f.w:.3g} |" in md
    for metric in ("completion_time_s", "cut_integral_m", "tlx"):
        png = study / f"report_{metric}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"![{metric} per condition](report_{metric}.png)" in md


def test_a_folder_without_a_manifest_is_refused(tmp_path):
    with pytest.raises(StudyReportError, match="study.json does not exist"):
        write_report(tmp_path)
    (tmp_path / "study.json").write_text(json.dumps({"format": "other/1"}))
    with pytest.raises(StudyReportError, match="format = 'other/1'"):
        write_report(tmp_path)


def test_pairs_are_every_combination():
    t = np.arange(12.0).reshape(4, 3) + np.array([[0.0], [0.3], [0.1], [0.7]]) * np.arange(3)
    pairs = stats.wilcoxon_pairs(t, ["x", "y", "z"])
    assert [(p.a, p.b) for p in pairs] == list(itertools.combinations("xyz", 2))


# the pilot of the paper's protocol through the CLI, and its report: tests/test_study_pilot.py (one pilot
# run serves both files' checks)


def test_thinned_rows_integrate_on_their_grid(tmp_path):
    # output_interval = 0.05 s: a row every 5 steps; the cut integral holds each row's gap over 0.05 s,
    # and the arrival and contacts still come from the summary, which sees every step
    from analysis.study.metrics import robot_metrics

    spec = scenario("lvca")
    spec["output_interval"] = 0.05
    run_to_folder(oc.load_scenario(spec), tmp_path / "run")
    s = _signals_by_hand(tmp_path / "run")
    assert len(s["time"]) == round(T_END / 0.05) + 1
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    arrivals = []
    for robot in SEATS:
        got = robot_metrics(tmp_path / "run", robot)
        cut = sum(abs(s[f"{robot}.v_ref"][k] - s[f"{robot}.v_new"][k]) * 0.05 for k in range(len(s["time"]) - 1))
        assert got["cut_integral_m"] == pytest.approx(cut, rel=1e-9)
        reached = summary["robots"][robot]["completion_time"]
        assert got["completion_time_s"] == (T_END if reached is None else reached)
        arrivals += [] if reached is None else [reached]
    assert any(round(t / H) % 5 for t in arrivals)  # an arrival between two recorded rows: to the step


def test_a_study_not_yet_run_reports_its_trials_missing(tmp_path):
    trials = [{"id": f"g1-t{i}", "group": 1, "position": i, "repetition": 1, "condition": c,
               "participants": {"robot1": "P01", "robot2": "P02"}, "seed": i, "folder": f"trials/g1-t{i}-{c}",
               "status": "pending"} for i, c in enumerate(CONDITIONS, 1)]
    manifest = {"format": "lvca-study/1", "pilot": False, "seats": SEATS, "questionnaire": definition("raw", []),
                "conditions": [{"name": c, "set": {}} for c in CONDITIONS], "trials": trials, "practice": [],
                "groups": [{"group": 1, "participants": ["P01", "P02"], "order": CONDITIONS}]}
    (tmp_path / "study.json").write_text(json.dumps(manifest))
    bad = tmp_path / "questionnaires" / "g1-t1"
    bad.mkdir(parents=True)
    (bad / "P01.json").write_text("{not json")
    written = write_report(tmp_path)
    assert [p.name for p in written] == ["results.csv", "report.md"]
    assert (tmp_path / "results.csv").read_text() == "participant,group,condition,position,trial,metric,value\n"
    md = (tmp_path / "report.md").read_text()
    assert md.count("| pending | not run yet |") == 3 and "No metric: no trial gave a row." in md
    assert "1 answer(s) of missing trials left out" in md
