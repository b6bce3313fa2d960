"""The documented Python API (``import orchestrator``; docs/api.md): scenarios from files and
dicts, changed through the dict, run in memory or into a folder, and the Result's arrays."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import tomllib
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

import orchestrator as oc

ROOT = Path(__file__).resolve().parent.parent
HEAD_ON = ROOT / "scenarios" / "scripted_head_on.toml"
REFERENCE = ROOT / "docs" / "reference" / "orchestrator.md"


def head_on_dict() -> dict:
    return tomllib.loads(HEAD_ON.read_text(encoding="utf-8"))


def straight_head_on(method: str = "lvca") -> dict:
    """Two robots 6 m apart on one line, 0.4 m/s at each other from t = 1 s: they meet unless filtered."""
    def robot(name, x0, theta0):
        return {"name": name, "fmu": "{fmus}/2.0/Unicycle.fmu", "safety_radius": 0.5, "footprint_radius": 0.3,
                "parameters": {"x0": x0, "y0": 0.0, "theta0": theta0},
                "operator": {"type": "scripted", "v_ref": {"type": "step", "t": 1.0, "value": 0.4}, "omega_ref": 0.0}}
    return {"name": "straight", "h": 0.01, "t_end": 12.0, "filter": {"method": method},
            "robots": [robot("west", -3.0, 0.0), robot("east", 3.0, math.pi)]}


@pytest.fixture(scope="module")
def from_file() -> oc.Result:
    result = oc.simulate(oc.load_scenario(HEAD_ON))
    assert result.completed, result.error
    return result


def first_cut(result: oc.Result) -> float:
    """The first time (s) the filter slowed any robot, inf if never."""
    cut = np.zeros(len(result.time), dtype=bool)
    for robot in result.robots:
        cut |= result[robot, "v_ref"] - result[robot, "v_new"] > 1e-9
    return float(result.time[np.argmax(cut)]) if cut.any() else math.inf


def min_centre_distance(result: oc.Result) -> float:
    """Brute force over every pair and row (m)."""
    return min(float(np.hypot(result[a, "x"] - result[b, "x"], result[a, "y"] - result[b, "y"]).min())
               for a, b in combinations(result.robots, 2))


def figures(summary: dict) -> dict:
    """A summary without its wall-clock figures."""
    return {k: v for k, v in summary.items() if k not in ("wall_time", "real_time_factor")}


# -- dict and file --------------------------------------------------------------------------

def test_a_dict_gives_the_signals_of_its_file(from_file):
    spec = head_on_dict()
    scenario = oc.load_scenario(spec, base_dir=HEAD_ON.parent)
    assert tomllib.loads(scenario.text) == spec  # what runs is what a run folder's scenario.toml holds
    assert scenario.text == oc.scenario_to_toml(spec)
    with pytest.raises(TypeError, match="robots"):
        oc.scenario_to_toml({**spec, "robots": [None]})
    for result in (oc.simulate(scenario), oc.simulate(spec)):  # a dict straight into simulate, too
        assert result.robots == from_file.robots
        assert np.array_equal(result.time, from_file.time)
        assert np.array_equal(result.data, from_file.data)
        assert figures(result.summary()) == figures(from_file.summary())


def test_the_same_scenario_runs_twice_alike():
    scenario = oc.load_scenario(ROOT / "scenarios" / "paper_four_robots.toml", t_end=5.0)  # human operators, seeded
    calls = []
    first, second = oc.simulate(scenario, progress=lambda k, n: calls.append((k, n))), oc.simulate(scenario)
    assert first.completed and np.array_equal(first.data, second.data)
    assert calls[0] == (0, 500) and calls[-1] == (500, 500) and len(calls) > 100
    assert np.ptp(first["robot1", "v_ref"]) > 0.1  # they did drive


def test_doubling_k_v_in_the_dict_doubles_the_force_and_nothing_else(from_file):
    spec = head_on_dict()
    spec["filter"]["k_v"] *= 2  # f = -k_v (v_ref - v_new); scripted operators do not feel it
    result = oc.simulate(oc.load_scenario(spec))
    for robot in result.robots:
        force = from_file[robot, "force"]
        assert np.abs(force).max() > 1.0
        assert np.array_equal(result[robot, "force"], 2 * force)  # x2 is exact in binary
        for name in oc.SIGNAL_UNITS:
            if name != "force":
                assert np.array_equal(result[robot, name], from_file[robot, name]), name


def test_a_longer_horizon_in_the_dict_cuts_no_later():
    # until the first cut both runs are the same, and the velocity obstacle of a longer horizon
    # contains that of a shorter one, so the longer horizon cuts first or at the same step
    spec = straight_head_on()
    cuts = []
    for tau in (0.5, 2.0, 5.0, math.inf):
        spec["filter"]["tau"] = tau
        cuts.append(first_cut(oc.simulate(spec)))
    assert all(math.isfinite(c) for c in cuts)
    assert cuts == sorted(cuts, reverse=True) and cuts[0] > cuts[-1]


def test_turning_the_filter_off_in_the_dict_lets_them_collide():
    on, off = oc.simulate(straight_head_on("lvca")), oc.simulate(straight_head_on("none"))
    contact = 0.3 + 0.3
    assert min_centre_distance(on) > contact and on.summary()["footprint_overlaps"]["count"] == 0
    assert min_centre_distance(off) < contact and off.summary()["footprint_overlaps"]["count"] == 1
    for robot in off.robots:
        assert np.array_equal(off[robot, "v_new"], off[robot, "v_ref"])


def test_v_max_changed_in_the_dict_reaches_the_operator_source():
    spec = straight_head_on()
    spec["robots"][1]["v_max"] = 0.25  # m/s; the scripted operator asks 0.4 and is clamped at load
    result = oc.simulate(spec)
    assert result["east", "v_ref"].max() == 0.25 and result["west", "v_ref"].max() == 0.4


def test_an_invalid_dict_names_each_key_and_value():
    spec = head_on_dict()
    spec["filter"]["tau"] = -1.0
    spec["robots"][1]["v_max"] = "fast"
    spec["robots"][0]["tua"] = 1.0
    with pytest.raises(oc.ScenarioError) as info:
        oc.load_scenario(spec)
    problems = {p.key: p for p in info.value.problems}
    assert problems["filter.tau"].value == -1.0 and "must be" in problems["filter.tau"].message
    assert problems["robots[1].v_max"].value == "fast" and "number" in problems["robots[1].v_max"].message
    assert "robots[0].tua" in problems
    text = str(info.value)
    assert "filter.tau = -1.0" in text and "robots[1].v_max = 'fast'" in text and "<dict>" in text
    with pytest.raises(oc.ScenarioError, match=r"filter\.tau"):
        oc.simulate(spec)  # a dict straight into simulate is validated the same way


def test_a_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(oc.ScenarioError, match="cannot read"):
        oc.simulate(tmp_path / "nowhere.toml")


# -- the result -----------------------------------------------------------------------------

def test_signals_by_robot_and_name(from_file):
    r = from_file
    n = r.scenario.n_steps
    assert np.array_equal(r.time, np.arange(n + 1) * r.h)  # integer steps times h
    assert r.data.shape == (n + 1, 2, len(oc.SIGNAL_UNITS))
    j = list(oc.SIGNAL_UNITS).index("v_new")
    assert np.array_equal(r["right", "v_new"], r.data[:, 1, j])
    assert np.array_equal(r["right.v_new"], r.signal("right", "v_new"))
    assert np.array_equal(r["time"], r.time)
    assert list(r.signals) == ["time"] + [f"{a}.{s}" for a in r.robots for s in oc.SIGNAL_UNITS]
    assert r.status == "completed" and r.error is None and r.folder is None and r.wall_time > 0
    with pytest.raises(ValueError):
        r["left", "v"][0] = 1.0  # read-only: the result stays what was computed
    with pytest.raises(KeyError, match=r"no robot 'robot1'.*\['left', 'right'\]"):
        r["robot1", "v"]
    with pytest.raises(KeyError, match="no signal 'speed'.*v_ref"):
        r.signal("left", "speed")
    with pytest.raises(KeyError, match="give"):
        r[0]


def test_to_dataframe_matches_the_arrays(from_file):
    df = from_file.to_dataframe()
    assert df.index.name == "time" and np.array_equal(df.index.to_numpy(), from_file.time)
    columns = {k: v for k, v in from_file.signals.items() if k != "time"}
    assert list(df.columns) == list(columns)
    for name, values in columns.items():
        assert np.array_equal(df[name].to_numpy(), values), name
    df.iloc[0, 0] = 99.0  # a copy: the result's arrays are untouched
    assert from_file["left", "x"][0] == -3.0


def test_to_dataframe_without_pandas_says_how_to_install(from_file, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(ImportError, match=re.escape('pip install "lvca-cosim[pandas]"')):
        from_file.to_dataframe()


def test_summary_figures_against_brute_force(from_file):
    s = from_file.summary()
    assert s == oc.summarize(from_file) and s["completed"] and s["error"] is None
    assert s["min_distance"] == pytest.approx(min_centre_distance(from_file), rel=1e-12)
    footprints = [r.footprint_radius for r in from_file.scenario.robots]
    assert s["min_separation"] == pytest.approx(min_centre_distance(from_file) - sum(footprints), rel=1e-12)
    active = from_file.time >= from_file.scenario.start_delay
    for robot in from_file.robots:
        gap = np.abs(from_file[robot, "v_ref"] - from_file[robot, "v_new"])[active].mean()
        assert s["robots"][robot]["mean_abs_v_ref_minus_v_new"] == pytest.approx(gap, rel=1e-12)
    with pytest.raises(TypeError, match="scenario"):
        oc.summarize(object())


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_run_to_folder_reads_its_rows_back(from_file, tmp_path, fmt):
    scenario = oc.load_scenario(HEAD_ON, output_interval=0.5, output_format=fmt)
    result = oc.run_to_folder(scenario, tmp_path / "run")
    assert result.completed and result.folder == tmp_path / "run"
    assert (result.folder / "summary.json").exists() and (result.folder / f"signals.{fmt}").exists()
    stride = 50  # 0.5 s / 0.01 s
    assert np.array_equal(result.time, from_file.time[::stride])
    assert np.array_equal(result.data, from_file.data[::stride])  # bit-identical through the file
    on_disk = oc.read_signals(result.folder)
    assert list(on_disk) == list(result.signals)
    assert all(np.array_equal(on_disk[k], v) for k, v in result.signals.items())
    # the summary covers every step, not only the rows kept
    assert result.summary()["status"] == "completed"
    assert result.summary()["min_distance"] == from_file.summary()["min_distance"]


def test_open_run_of_a_folder_written_by_lvca_run(from_file, tmp_path):
    spec = head_on_dict()
    del spec["name"]  # a dict without a name runs as "scenario"
    out = tmp_path / "run"
    (tmp_path / "s.toml").write_text(oc.scenario_to_toml(spec), encoding="utf-8")
    command = [sys.executable, "-m", "orchestrator.cli", "run", str(tmp_path / "s.toml"), "--out", str(out)]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    result = oc.open_run(out)
    assert result.scenario.name == "s" and result.completed and result.status == "completed" and result.error is None
    assert np.array_equal(result.data, from_file.data) and np.array_equal(result.time, from_file.time)
    assert result.summary() == json.loads((out / "summary.json").read_text())
    assert result.summary()["min_distance"] == from_file.summary()["min_distance"]
    with pytest.raises(FileNotFoundError, match="summary.json"):
        oc.open_run(tmp_path / "nothing")


def test_run_to_folder_refuses_a_foreign_folder(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(oc.OutputError, match="nothing was deleted"):
        oc.run_to_folder(HEAD_ON, tmp_path)
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_a_failing_run_keeps_its_rows_and_error(fault_fmu, tmp_path):
    spec = straight_head_on()
    # a test of a plant failing mid-run: the paper variant measures no braking at start-up, on
    # the failing plant, before the run
    spec["filter"]["variant"] = "paper"
    spec["robots"][0]["fmu"] = str(fault_fmu)
    spec["robots"][0]["parameters"]["nan_at"] = 0.5  # s: the plant's outputs turn NaN
    result = oc.simulate(spec)
    assert isinstance(result.error, oc.FMUError) and isinstance(result.error, oc.LVCAError)
    assert "west" in str(result.error) and "non-finite" in str(result.error)
    assert not result.completed and result.status == "failed"
    assert len(result.time) == 50 and result.time[-1] == 49 * 0.01  # rows up to t = 0.49 s
    assert np.isfinite(result.data).all()
    assert result.summary()["error"]["type"] == "FMUError"
    # the same run into a folder, opened again: the rows written, and the error as summary.json recorded it
    folder = oc.run_to_folder(spec, tmp_path / "failed")
    opened = oc.open_run(tmp_path / "failed")
    for r in (folder, opened):
        assert r.status == "failed" and not r.completed and np.array_equal(r.data, result.data)
    assert isinstance(opened.error, oc.LVCAError) and str(opened.error).startswith("FMUError: ")
    assert "non-finite" in str(opened.error)


# -- the public names -----------------------------------------------------------------------

def test_every_public_name_imports_and_has_a_docstring_in_the_generated_reference(from_file):
    """Each name of orchestrator.__all__ has its ``:::`` entry in docs/reference/orchestrator.md and a
    docstring there as griffe (mkdocstrings' reader) reads it, so the generated reference shows it;
    so have the Result's public members, and the Scenario's fields their line in its Attributes."""
    import dataclasses
    import importlib

    import griffe
    assert oc.__all__ and len(set(oc.__all__)) == len(oc.__all__)
    assert set(oc.__all__) <= set(dir(oc))
    entries = re.findall(r"^::: ([\w.]+)$", REFERENCE.read_text(encoding="utf-8"), flags=re.M)
    entry_of = {}
    for entry in entries:
        module, _, attr = entry.rpartition(".")
        entry_of[id(getattr(importlib.import_module(module), attr))] = entry
    package = griffe.load("orchestrator", search_paths=[str(ROOT)], docstring_parser="numpy")

    def doc(path: str) -> str:
        found = package[path.removeprefix("orchestrator.")].docstring
        return "" if found is None else found.value.strip()
    for name in oc.__all__:
        assert getattr(oc, name) is not None
        entry = entry_of.get(id(getattr(oc, name)))
        assert entry, f"{name} is public (orchestrator.__all__) but has no ::: entry in {REFERENCE.relative_to(ROOT)}"
        assert doc(entry), f"{entry} (orchestrator.{name}) has no docstring: its generated entry would be empty"
    members = {a for a in [*dir(oc.Result), *vars(from_file)] if not a.startswith("_")}  # vars: what __init__ sets
    for attr in sorted(members):
        assert doc(f"orchestrator.api.Result.{attr}"), f"Result.{attr} has no docstring in orchestrator/api.py"
    sections = package["scenario.Scenario"].docstring.parse("numpy")
    listed = {a.name for s in sections if s.kind.value == "attributes" for a in s.value}
    for field in dataclasses.fields(oc.Scenario):
        assert field.name in listed, f"Scenario.{field.name} is not in the Attributes of Scenario's docstring"


def test_import_orchestrator_loads_nothing_heavy():
    code = ("import sys, orchestrator\n"
            "heavy = ('numpy', 'fmpy', 'pandas', 'orchestrator.api', 'orchestrator.scenario')\n"
            "print(sorted(m for m in heavy if m in sys.modules))\n"
            "orchestrator.simulate\n"
            "print('orchestrator.api' in sys.modules)\n"
            "try:\n    orchestrator.simulte\nexcept AttributeError as exc:\n    print(exc)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.splitlines() == ["[]", "True", "module 'orchestrator' has no attribute 'simulte'"]
