"""ORCA's neighbour rule as settings: ``[filter] orca_neighbor_dist`` and ``orca_max_neighbors``
in a scenario, the ORCA block they build, a replay, and the sweep's header and episodes."""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from orchestrator import load_scenario
from orchestrator.avoidance import ORCABlock, make_avoidance
from orchestrator.errors import ScenarioError
from orchestrator.run import replay_toml
from orchestrator.sweep import SweepConfig, SweepConfigError, load_config, make_episode, scenario_toml

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper_four_robots.toml"
FMU = "{fmus}/2.0/Unicycle.fmu"


def _scenario(filter_table, radii=(0.5, 0.5), v_max=(0.5, 0.5)):
    robots = [{"name": f"r{i}", "fmu": FMU, "operator": {"type": "scripted", "v_ref": 0.0},
               "parameters": {"x0": 2.0 * i, "y0": 0.0}, "safety_radius": r, "footprint_radius": 0.2,
               "v_max": v} for i, (r, v) in enumerate(zip(radii, v_max))]
    return {"filter": {"method": "orca", **filter_table}, "robots": robots}


def _rule(filter_table, **kw):
    scenario = load_scenario(_scenario(filter_table, **kw), check_fmus=False)
    block = make_avoidance(scenario)
    assert isinstance(block, ORCABlock)
    return block.neighbor_dist, block.max_neighbors


def test_the_paper_scenarios_default_is_rvo2s_3_5_m_and_10():
    scenario = load_scenario(PAPER, check_fmus=False)
    scenario.filter.method = "orca"
    block = make_avoidance(scenario)
    assert (block.neighbor_dist, block.max_neighbors) == (3.5, 10)


@pytest.mark.parametrize("table, kw, want", [
    ({}, {}, (2 * 0.5 + 5.0 * 0.5, 10)),
    ({}, dict(radii=(0.4, 0.7), v_max=(0.5, 0.8)), (2 * 0.7 + 5.0 * 0.8, 10)),  # the largest of each
    ({"tau": 2.0}, {}, (2 * 0.5 + 2.0 * 0.5, 10)),
    ({"tau": math.inf}, {}, (math.inf, 10)),
    ({"tau": math.inf}, dict(v_max=(0.0, 0.0)), (1.0, 10)),  # at rest nothing is reached
    ({"orca_neighbor_dist": 2}, {}, (2.0, 10)),
    ({"orca_max_neighbors": 3}, {}, (3.5, 3)),
    ({"orca_max_neighbors": "all"}, {}, (3.5, None)),
    ({"orca_neighbor_dist": "all"}, {}, (math.inf, None)),  # the exact all-neighbours mode
    ({"orca_neighbor_dist": math.inf}, {}, (math.inf, None)),
    ({"orca_neighbor_dist": "all", "orca_max_neighbors": 4}, {}, (math.inf, 4)),
])
def test_keys_give_the_blocks_rule(table, kw, want):
    assert _rule(table, **kw) == want


@pytest.mark.parametrize("key, value, words", [
    ("orca_neighbor_dist", 0.0, 'must be a number of m > 0, or "all"'),
    ("orca_neighbor_dist", -2, "must be a number of m > 0"),
    ("orca_neighbor_dist", "far", "must be a number of m > 0"),
    ("orca_neighbor_dist", True, "must be a number of m > 0"),
    ("orca_neighbor_dist", math.nan, "must be a number of m > 0"),
    ("orca_max_neighbors", 0, 'must be a whole number >= 1 (at most 2**31 - 1), or "all"'),
    ("orca_max_neighbors", 2.0, "must be a whole number >= 1"),
    ("orca_max_neighbors", "none", "must be a whole number >= 1"),
    ("orca_max_neighbors", 2**31, "must be a whole number >= 1"),
])
def test_bad_values_name_the_key_and_the_value(key, value, words):
    with pytest.raises(ScenarioError) as info:
        load_scenario(_scenario({key: value}), check_fmus=False)
    [problem] = info.value.problems
    assert problem.key == f"filter.{key}" and words in problem.message
    assert repr(value) in str(problem) or str(value) in str(problem)


@pytest.mark.parametrize("table", [{}, {"orca_neighbor_dist": 2.5}, {"orca_max_neighbors": 4},
                                   {"orca_max_neighbors": "all"}, {"orca_neighbor_dist": "all"},
                                   {"orca_neighbor_dist": "all", "orca_max_neighbors": 7}])
def test_a_replay_keeps_the_rule(tmp_path, table):
    scenario = load_scenario(_scenario(table), check_fmus=False)
    text = replay_toml(scenario, tmp_path)
    replayed = tomllib.loads(text)
    replayed["robots"] = _scenario(table)["robots"]  # its operators replay recorded commands
    again = load_scenario(replayed, check_fmus=False)
    assert again.filter.orca_neighbours([0.5], [0.5]) == scenario.filter.orca_neighbours([0.5], [0.5])
    if not table:  # the default writes nothing: replays of before stay byte for byte
        assert "orca_" not in text


def test_the_block_passes_the_rule_to_orca(monkeypatch):
    got = {}

    def spy(*args, **kwargs):
        got.update(kwargs)
        return np.asarray(args[2], dtype=float), None

    block = ORCABlock([0.5, 0.5], [0.5, 0.5], 5.0, neighbor_dist=3.0, max_neighbors=2)
    from orchestrator.units import Bus

    bus = Bus(["a", "b"])
    block.start(bus, 0.01, 0.0)
    block._orca = spy
    block.step(0, 0.0)
    assert got["neighbor_dist"] == 3.0 and got["max_neighbors"] == 2


def test_a_bad_block_rule_is_refused_at_construction():
    from lvca.errors import InputError

    with pytest.raises(InputError, match="max_neighbors"):
        ORCABlock([0.5], [0.5], 5.0, max_neighbors=-3)


# -- the sweep ----------------------------------------------------------------------------

SMALL = dict(episodes=1, robots=2, t_end=1.0)


@pytest.mark.parametrize("given, header", [
    ({}, (3.5, 10)),
    (dict(tau=2.0), (2.0, 10)),
    (dict(orca_neighbor_dist=2.0, orca_max_neighbors=4), (2.0, 4)),
    (dict(orca_neighbor_dist="all"), ("all", "all")),
    (dict(orca_neighbor_dist=math.inf, orca_max_neighbors=3), ("all", 3)),
    (dict(orca_max_neighbors="all"), (3.5, "all")),
    (dict(randomize={"filter": {"tau": [2.0, 8.0]}}), ("2 safety_radius + tau v_max", 10)),
])
def test_the_sweep_header_records_the_rule(given, header):
    config = SweepConfig(**SMALL, **given).validated()
    d = config.to_dict()
    assert (d["orca_neighbor_dist"], d["orca_max_neighbors"]) == header
    # and every episode's runs use it
    text = scenario_toml(config, make_episode(config, 0), "orca", FMU)
    scenario = load_scenario(tomllib.loads(text), check_fmus=False)
    radii = [r.safety_radius for r in scenario.robots]
    rule = scenario.filter.orca_neighbours(radii, [r.v_max for r in scenario.robots])
    if isinstance(header[0], float):
        assert rule[0] == header[0]
    assert rule[1] == (None if header[1] == "all" else header[1])


def test_a_scenario_sweep_records_the_scenarios_rule(tmp_path):
    text = PAPER.read_text(encoding="utf-8").replace("k_v = 25.0", "k_v = 25.0\norca_max_neighbors = 2", 1)
    path = tmp_path / "paper.toml"
    path.write_text(text, encoding="utf-8")
    d = load_config(scenario=str(path), episodes=1).to_dict()
    assert (d["orca_neighbor_dist"], d["orca_max_neighbors"]) == (3.5, 2)
    d = load_config(scenario=str(path), episodes=1, orca_neighbor_dist=1.5).to_dict()
    assert (d["orca_neighbor_dist"], d["orca_max_neighbors"]) == (1.5, 2)


def test_a_sweep_with_another_rule_does_not_resume_a_file():
    from orchestrator.sweep import config_differences

    a, b = SweepConfig(**SMALL), SweepConfig(**SMALL, orca_max_neighbors=3)
    assert [d.split(":")[0] for d in config_differences(a.to_dict(), b.to_dict())] == ["orca_max_neighbors"]


@pytest.mark.parametrize("key, value", [("orca_neighbor_dist", -1.0), ("orca_max_neighbors", 0),
                                        ("orca_max_neighbors", "many")])
def test_bad_sweep_values_name_the_key(key, value):
    with pytest.raises(SweepConfigError) as info:
        load_config(None, **SMALL, **{key: value})
    assert [p.key for p in info.value.problems] == [key]


@pytest.mark.parametrize("table, want", [({}, (3.5, 10)), ({"orca_neighbor_dist": "all"}, ("all", "all")),
                                         ({"orca_max_neighbors": "all"}, (3.5, "all"))])
def test_compare_records_the_rule(table, want):
    from orchestrator.compare import orca_rule

    rule = orca_rule(load_scenario(_scenario(table), check_fmus=False))
    assert (rule["orca_neighbor_dist"], rule["orca_max_neighbors"]) == want
