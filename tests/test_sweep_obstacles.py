"""lvca sweep counts obstacle contacts: per record as summary.json's ``obstacles.contacts`` and
its footprint clearance, per method in results.md / results.csv; ``collided`` stays robot-robot;
records written before these fields resume.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from _in_process import lvca_main
from orchestrator import sweep

PROJECT = Path(__file__).resolve().parent.parent
CORRIDOR = PROJECT / "scenarios" / "corridor_pillar.toml"


def lvca(*args):
    """``lvca ARGS`` in process (none of these cases is about the process): exit status, stdout, stderr."""
    return lvca_main(*args, cwd=PROJECT)


def csv_rows(path: Path) -> dict[str, dict[str, str]]:
    head, *rows = path.read_text(encoding="utf-8").splitlines()
    return {r["method"]: r for r in (dict(zip(head.split(","), row.split(","))) for row in rows)}


@pytest.fixture(scope="module")
def corridor_sweep(tmp_path_factory):
    """Two episodes of the corridor with its pillar, lvca and none: the results file and the config."""
    folder = tmp_path_factory.mktemp("corridor")
    config = folder / "sweep.toml"
    config.write_text('episodes = 2\nt_end = 20.0\nmethods = ["lvca", "none"]\n[randomize]\nstart_jitter = 0.1\n',
                      encoding="utf-8")
    results = folder / "results.jsonl"
    proc = lvca("sweep", "--scenario", CORRIDOR, "--config", config, "--results", results, "--quiet")
    assert proc.returncode == 0, proc.stderr
    return results, config


def test_a_sweep_counts_the_obstacle_contacts_lvca_run_reports(corridor_sweep, tmp_path):
    results, config = corridor_sweep
    _, records = sweep.read_results(results)
    by = {(r["episode"], r["method"]): r for r in records}
    hit = by[(0, "none")]
    assert hit["obstacle_contacts"]["events"] >= 1 and hit["obstacle_contacts"]["max_depth"] > 0.05
    assert hit["collided"] is False  # one robot: robot-robot contact cannot happen
    # the same episode alone
    episode = tmp_path / "episode0_none.toml"
    printed = lvca("sweep", "--scenario", CORRIDOR, "--config", config, "--methods", "none", "--print-episode", "0")
    assert printed.returncode == 0, printed.stderr
    episode.write_text(printed.stdout, encoding="utf-8")
    run = lvca("run", episode, "--out", tmp_path / "run", "--quiet")
    assert run.returncode == 0, run.stderr
    alone = json.loads((tmp_path / "run" / "summary.json").read_text(encoding="utf-8"))["obstacles"]
    c = hit["obstacle_contacts"]
    assert (c["events"], c["steps"], c["robots"]) == (alone["contacts"]["events"], alone["contacts"]["steps"],
                                                      alone["contacts"]["robots"])
    assert c["max_depth"] == pytest.approx(alone["contacts"]["max_depth"], abs=1e-12)
    clearance = hit["obstacle_clearance"]
    assert clearance["min"] == pytest.approx(alone["min_clearance"], abs=1e-12)
    assert (clearance["robot"], clearance["obstacle"]) == (alone["robot"], alone["obstacle"]) == ("robot1", "pillar")
    assert clearance["time"] == pytest.approx(alone["time"], abs=1e-9)
    # LVCA keeps off the pillar in the same episodes
    assert all(by[(i, "lvca")]["obstacle_contacts"]["events"] == 0 for i in range(2))
    assert all(by[(i, "lvca")]["obstacle_clearance"]["min"] > 0 for i in range(2))


def test_the_tables_show_the_obstacle_contacts_per_method(corridor_sweep):
    results, _ = corridor_sweep
    _, records = sweep.read_results(results)
    none = [r for r in records if r["method"] == "none"]
    rows = csv_rows(results.with_suffix(".csv"))
    assert int(rows["none"]["obstacle_runs"]) == sum(r["obstacle_contacts"]["events"] > 0 for r in none) >= 1
    assert int(rows["none"]["obstacle_contacts"]) == sum(r["obstacle_contacts"]["events"] for r in none)
    assert float(rows["none"]["obstacle_max_depth"]) == max(r["obstacle_contacts"]["max_depth"] for r in none)
    assert float(rows["none"]["obstacle_clearance_worst"]) == min(r["obstacle_clearance"]["min"] for r in none) < 0
    assert (rows["lvca"]["obstacle_runs"], rows["lvca"]["obstacle_contacts"]) == ("0", "0")
    assert float(rows["lvca"]["obstacle_clearance_worst"]) > 0
    assert rows["none"]["collisions"] == "0"  # collisions stay robot-robot
    md = results.with_suffix(".md").read_text(encoding="utf-8")
    head = next(line for line in md.splitlines() if line.startswith("| method"))
    assert "obstacle contacts" in head and "obstacle depth (m)" in head and "obstacle clearance worst (m)" in head
    none_line = next(line for line in md.splitlines() if line.startswith("| none"))
    cells = [c.strip() for c in none_line.strip("|").split("|")]
    heads = [c.strip() for c in head.strip("|").split("|")]
    assert cells[heads.index("obstacle contacts")] == rows["none"]["obstacle_contacts"]
    assert cells[heads.index("obstacle depth (m)")] == f"{float(rows['none']['obstacle_max_depth']):.3f}"


def test_records_without_the_obstacle_fields_resume(corridor_sweep, tmp_path):
    """A results file as the old code wrote it (no obstacle fields, no status) resumes: its records
    are kept and counted, their obstacle cells are empty, the new records fill the rest."""
    results, config = corridor_sweep
    lines = results.read_text(encoding="utf-8").splitlines()
    old_keys = ("obstacle_contacts", "obstacle_clearance", "status", "hung")
    head, first = lines[0], json.loads(lines[1])
    for key in old_keys:
        first.pop(key, None)
    old = tmp_path / "results.jsonl"
    old.write_text(head + "\n" + json.dumps(first) + "\n", encoding="utf-8")
    proc = lvca("sweep", "--scenario", CORRIDOR, "--config", config, "--results", old, "--quiet",
                "--methods", first["method"])
    assert proc.returncode == 0, proc.stderr
    assert "moved to" not in proc.stderr and "Traceback" not in proc.stderr, proc.stderr
    assert f"2 of 2 tasks in {old} (1 run now, 1 from before)" in proc.stderr
    _, records = sweep.read_results(old)
    assert records[0] == first and "obstacle_contacts" in records[1]
    row = csv_rows(old.with_suffix(".csv"))[first["method"]]
    assert row["episodes"] == "2"  # the old record counts where it can
    # its obstacle figures are unknown, so they come from the new record alone
    assert int(row["obstacle_contacts"]) == records[1]["obstacle_contacts"]["events"]
