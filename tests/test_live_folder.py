"""``lvca live`` never clears a folder that holds an earlier trial (issue 21: data lost between trials).

The default folder (runs/<scenario>) moves on to the next free numbered one (runs/<scenario>-2,
-3 ...), an explicit --out that holds a run is refused; ``lvca run`` still clears its folder.
"""
from __future__ import annotations

import asyncio
import json
import re
import subprocess
import sys

from websockets.exceptions import ConnectionClosed

from orchestrator.live.client import Station

URL = re.compile(r"lvca: stations at (http://127\.0\.0\.1:\d+/)\n")


def _scenario(path):
    path.write_text('name = "fold"\nh = 0.02\nt_end = 0.3\n\n[[robots]]\nname = "r0"\n'
                    'fmu = "{fmus}/2.0/Unicycle.fmu"\ngoal = [1.0, 0.0]\n[robots.operator]\ntype = "live"\n')
    return path


async def _drive(url: str) -> None:
    async with Station(url, "r0") as st:  # the one live robot taken: the run starts
        while await st.recv() is not None:
            if st.state is not None and st.state["status"] == "running" and st.ended is None:
                try:
                    await st.command(0.2, 0.0)
                except ConnectionClosed:  # the run ended after this state
                    return


def _live(cwd, *args) -> tuple[int, list[str], str]:
    """Run lvca live with a station that drives r0 once the URL is printed; (status, stdout lines, stderr)."""
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "live", *map(str, args), "--port", "0",
                             "--no-token", "--quiet"], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    lines = []
    try:
        for line in proc.stdout:  # until the URL, or the end of a refused run
            lines.append(line)
            found = URL.fullmatch(line)
            if found:
                asyncio.run(asyncio.wait_for(_drive(found.group(1)), 60))
                break
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, lines + stdout.splitlines(keepends=True), stderr


def test_an_explicit_out_holding_a_run_is_refused_and_kept_byte_for_byte(tmp_path):
    scenario, out = _scenario(tmp_path / "fold.toml"), tmp_path / "trial"
    status, _, stderr = _live(tmp_path, scenario, "--out", out)
    assert status == 0, stderr
    first = (out / "signals.csv").read_bytes()
    assert len(first.splitlines()) > 5
    status, lines, stderr = _live(tmp_path, scenario, "--out", out)
    assert status == 2, (lines, stderr)
    assert str(out) in stderr and "give another --out" in stderr and "move it" in stderr
    assert not any(URL.fullmatch(line) for line in lines)  # refused before listening
    assert (out / "signals.csv").read_bytes() == first


def test_the_default_folder_moves_on_to_the_next_free_number(tmp_path):
    scenario = _scenario(tmp_path / "fold.toml")
    status, _, stderr = _live(tmp_path, scenario)
    assert status == 0, stderr
    runs = tmp_path / "runs"
    first = (runs / "fold" / "signals.csv").read_bytes()
    for n in (2, 3):
        status, lines, stderr = _live(tmp_path, scenario)
        assert status == 0, stderr
        assert any(f"runs/fold-{n}" in line for line in lines), lines  # it says which
        assert (runs / f"fold-{n}" / "signals.csv").exists()
    assert (runs / "fold" / "signals.csv").read_bytes() == first
    assert json.loads((runs / "fold-2" / "summary.json").read_text())["status"] == "completed"


def test_lvca_run_still_clears_its_folder(tmp_path):
    scenario, out = tmp_path / "s.toml", tmp_path / "out"
    scenario.write_text('name = "s"\nh = 0.02\nt_end = 0.1\n\n[[robots]]\nname = "r0"\n'
                        'fmu = "{fmus}/2.0/Unicycle.fmu"\n[robots.operator]\ntype = "scripted"\nv_ref = 0.1\nomega_ref = 0.0\n')
    for _ in range(2):
        p = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(scenario), "--out", str(out),
                            "--quiet"], capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stderr
    assert not (tmp_path / "out-2").exists()


def test_what_holds_a_run_and_what_is_free(tmp_path):
    from orchestrator.output.folder import free_folder, holds_run

    empty = tmp_path / "empty"
    empty.mkdir()
    assert not holds_run(tmp_path / "missing") and not holds_run(empty)
    norows = tmp_path / "norows"  # a live run whose server could not listen: nothing ran
    norows.mkdir()
    (norows / "summary.json").write_text(json.dumps({"status": "failed", "rows_written": 0}))
    assert not holds_run(norows)
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").write_text(json.dumps({"status": "completed", "rows_written": 3}))
    assert holds_run(run)
    killed = tmp_path / "killed"  # a SIGKILL left "running" and rows
    killed.mkdir()
    (killed / "summary.json").write_text(json.dumps({"status": "running"}))
    assert holds_run(killed)
    assert free_folder(run) == tmp_path / "run-2"
    (tmp_path / "run-2").mkdir()
    (tmp_path / "run-2" / "notes.txt").write_text("mine")  # not free: someone's files
    assert free_folder(run) == tmp_path / "run-3"
    assert free_folder(norows) == norows and free_folder(empty) == empty
