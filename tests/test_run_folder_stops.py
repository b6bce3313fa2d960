"""The run folder agrees with itself however the run stops, and `lvca summarize` repairs
without losing a row, through the command line.

- a file-size limit (RLIMIT_FSIZE, SIGXFSZ ignored: writes fail with EFBIG) or a full disk
  (ENOSPC, simulated in the writing process) stops the run with commands/, signals.csv and
  summary.json covering the same steps;
- a segfault in process loses at most 0.1 s of simulated time of rows;
- a read-only --out is a message, not a traceback;
- `lvca summarize` cuts a torn tail of any length, summarises a folder of no row, keeps
  (or rebuilds) the live section, and never changes a file it cannot parse;
- every file of a run is inside its folder, whatever a robot's name.

A case about the process (a limit, a crash, a mount, a signal) runs ``lvca`` as a subprocess;
the runs and ``lvca summarize`` it only reads or repairs are called in process (tests/_in_process.py).
"""
from __future__ import annotations

import asyncio
import dataclasses
import json
import re
import resource
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from _fault_fmu import write_fault_scenario
from _in_process import lvca_main
from models import build
from orchestrator.cli import DEFAULT_SCENARIO
from orchestrator.output import read_signals

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module", autouse=True)
def fmus():
    build.ensure_built(quiet=True)


def lvca(*args, timeout=120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, timeout=timeout, **kw)


def summary_of(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def table(path: Path) -> np.ndarray:
    """A row file's rows as an (m, columns) array, checking that every line is whole."""
    data = path.read_bytes()
    assert data.endswith(b"\n"), f"torn last line in {path}"
    lines = data.split(b"\n")[1:-1]
    width = len(data.split(b"\n", 1)[0].split(b","))
    assert all(len(line.split(b",")) == width for line in lines), path
    return np.array([[float(v) for v in line.split(b",")] for line in lines]).reshape(len(lines), width)


def assert_consistent(out: Path, h: float, stride: int = 1) -> int:
    """commands/<robot>.csv, signals.csv and summary.json cover the same steps; their count."""
    s = summary_of(out)
    commands = [table(p) for p in sorted((out / "commands").glob("*.csv"))]
    signals = table(out / "signals.csv")
    steps = {len(c) for c in commands}
    assert len(steps) == 1, f"the commands files disagree: {steps} rows"
    (n,) = steps
    assert s["rows_computed"] == n, (s["rows_computed"], n)
    assert len(signals) == s["rows_written"] == (n + stride - 1) // stride
    if n:
        assert np.array_equal(commands[0][:, 0], np.arange(n) * h)
        assert np.array_equal(signals[:, 0], np.arange(0, n, stride) * h)
        if s.get("error"):
            assert s["error"]["time"] == (n - 1) * h
    return n


# ---------------------------------------------------------------- stops


@pytest.mark.parametrize("extra,limit,first", [((), 1_000_000, "signals.csv"),
                                               (("--output-interval", "5", "--t-end", "400"), 400_000, "commands")],
                         ids=["signals-first", "commands-first"])
def test_file_size_limit_leaves_a_consistent_folder(tmp_path, extra, limit, first):
    out = tmp_path / "o"

    def cap():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # so that a write past the limit fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(DEFAULT_SCENARIO), "--out", str(out),
                           "--quiet", *extra], cwd=ROOT, capture_output=True, text=True, preexec_fn=cap, timeout=180)
    assert proc.returncode == 1, proc.stderr
    assert "size limit" in proc.stderr and first in proc.stderr and "Traceback" not in proc.stderr
    s = summary_of(out)
    assert s["status"] == "failed" and s["error"]["type"] == "OutputError"
    n = assert_consistent(out, 0.01, 500 if extra else 1)
    assert 1000 < n < s["steps_planned"] + 1
    assert max(p.stat().st_size for p in [out / "signals.csv", *(out / "commands").glob("*.csv")]) <= limit


# Runs lvca with os.write failing with ENOSPC once BUDGET bytes went into the run folder
# (the block that reaches it is written in part, as a full disk does).
ENOSPC_LAUNCHER = """
import errno, os, runpy, sys
out, budget = os.path.realpath(sys.argv[1]), int(sys.argv[2])
real_write, used, inside = os.write, [0], {}
def write(fd, data):
    if fd not in inside:
        try:
            inside[fd] = os.readlink(f"/proc/self/fd/{fd}").startswith(out + "/")
        except OSError:
            inside[fd] = False
    if not inside[fd]:
        return real_write(fd, data)
    room = budget - used[0]
    if room <= 0:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    n = real_write(fd, bytes(data)[:room])
    used[0] += n
    return n
os.write = write
sys.argv = ["lvca", *sys.argv[3:]]
runpy.run_module("orchestrator.cli", run_name="__main__")
"""


def test_full_disk_leaves_a_consistent_folder(tmp_path):
    out = tmp_path / "o"
    proc = subprocess.run([sys.executable, "-c", ENOSPC_LAUNCHER, str(out), "700000", "run", str(DEFAULT_SCENARIO),
                           "--out", str(out), "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 1, proc.stderr
    assert "the disk is full" in proc.stderr and "Traceback" not in proc.stderr
    s = summary_of(out)
    assert s["status"] == "failed" and s["error"]["type"] == "OutputError"
    assert 100 < assert_consistent(out, 0.01) < s["steps_planned"] + 1


@pytest.mark.parametrize("at", [0.87, 1.33])
def test_segfault_in_process_loses_at_most_a_tenth_of_a_second(tmp_path, fault_fmu, at):
    h = 0.01
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, {"segfault_at": at}, t_end=3.0)
    crashed, isolated = tmp_path / "crashed", tmp_path / "isolated"
    proc = lvca("run", sc, "--out", crashed, "--quiet")
    assert proc.returncode == -signal.SIGSEGV, proc.stderr
    assert lvca_main("run", sc, "--out", isolated, "--quiet", "--isolate").returncode == 1
    computed = summary_of(isolated)["rows_written"]
    assert computed == round(at / h) + 1  # the row of the crashing step is recorded before its doStep
    kept = read_signals(crashed)["time"]
    assert at - 0.1 - 1e-9 <= kept[-1] <= at
    assert np.array_equal(read_signals(isolated)["time"][:len(kept)], kept)
    commands = table(crashed / "commands" / "robot1.csv")
    assert len(commands) == len(kept)  # written together
    done = lvca_main("summarize", crashed)
    assert done.returncode == 0, done.stderr
    assert summary_of(crashed)["rows_written"] == len(kept)


def _readonly(out: Path, *argv) -> subprocess.CompletedProcess:
    """lvca with ``out`` mounted read-only, in a mount namespace of its own (skips if none can be had)."""
    if shutil.which("unshare") is None:
        pytest.skip("no unshare")
    script = ('set -e; if [ -n "$(ls -A "$0")" ]; then mount --bind "$0" "$0"; mount -o remount,bind,ro "$0"; '
              'else mount -t tmpfs -o ro tmpfs "$0"; fi; exec "$@"')
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", script, str(out), "true"], capture_output=True, text=True)
    if probe.returncode:
        pytest.skip(f"cannot mount read-only here: {probe.stderr.strip()}")
    return subprocess.run(["unshare", "-rm", "sh", "-c", script, str(out), sys.executable, "-m", "orchestrator.cli",
                           *map(str, argv)], capture_output=True, text=True, cwd=ROOT, timeout=120)


@pytest.mark.parametrize("earlier", [False, True], ids=["empty", "earlier-run"])
def test_read_only_out_is_a_message(tmp_path, fault_fmu, earlier):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, t_end=0.2)
    out = tmp_path / "o"
    out.mkdir()
    if earlier:
        assert lvca_main("run", sc, "--out", out, "--quiet").returncode == 0
    before = sorted((p.relative_to(out), p.stat().st_size) for p in out.rglob("*"))
    proc = _readonly(out, "run", sc, "--out", out, "--quiet")
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and str(out) in proc.stderr and "give another --out" in proc.stderr
    assert ("cannot clear the earlier run" if earlier else "cannot write into the output folder") in proc.stderr
    assert sorted((p.relative_to(out), p.stat().st_size) for p in out.rglob("*")) == before


# ---------------------------------------------------------------- lvca summarize


def _finished(tmp_path, fault_fmu, **kw) -> Path:
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, t_end=0.5, **kw)
    out = tmp_path / "o"
    assert lvca_main("run", sc, "--out", out, "--quiet").returncode == 0
    return out


def _as_killed(out: Path) -> None:
    """summary.json as a SIGKILL leaves it: status running, of a process that is gone."""
    s = summary_of(out)
    s.update(status="running", pid=2**22 + 12345)
    (out / "summary.json").write_text(json.dumps(s))


def test_summarize_cuts_a_torn_tail_longer_than_64_kib(tmp_path, fault_fmu):
    out = _finished(tmp_path, fault_fmu)
    whole = (out / "signals.csv").read_bytes()
    with open(out / "signals.csv", "ab") as f:
        f.write(b"0.51," + b"1234567890," * 20_000)  # a 400-robot row torn after 200 kB
    done = lvca_main("summarize", out)
    assert done.returncode == 0, done.stderr
    assert "torn" in done.stdout and "51 row(s)" in done.stdout
    assert (out / "signals.csv").read_bytes() == whole
    assert summary_of(out)["rows_written"] == 51


def test_summarize_a_folder_of_no_row(tmp_path, fault_fmu):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, {"refuse": 1.0})
    out = tmp_path / "o"
    assert lvca_main("run", sc, "--out", out, "--quiet").returncode == 1  # fails before its first row
    _as_killed(out)
    done = lvca_main("summarize", out)
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "0 row(s)" in done.stdout
    s = summary_of(out)
    assert s["status"] == "killed" and s["rows_written"] == s["rows_computed"] == 0
    assert s["min_distance"] is None and s["mean_abs_v_ref_minus_v_new"] is None


def test_summarize_an_empty_signals_file_writes_a_repaired_copy(tmp_path, fault_fmu):
    out = _finished(tmp_path, fault_fmu)
    (out / "signals.csv").write_bytes(b"")  # killed before the header reached the disk
    _as_killed(out)
    done = lvca_main("summarize", out)
    assert done.returncode == 0, done.stderr
    assert (out / "signals.csv").read_bytes() == b""
    assert "signals.repaired.csv" in done.stdout
    assert (out / "signals.repaired.csv").read_text().startswith("time,robot1.x,")
    assert summary_of(out)["rows_written"] == 0


def test_summarize_never_cuts_a_file_it_cannot_parse(tmp_path, fault_fmu):
    out = _finished(tmp_path, fault_fmu)
    lines = (out / "signals.csv").read_bytes().split(b"\n")
    lines[11] = lines[11][: len(lines[11]) // 2]  # row 10 damaged in the middle of the file
    damaged = b"\n".join(lines) + b"0.51,1.2,3"  # and a torn tail
    (out / "signals.csv").write_bytes(damaged)
    _as_killed(out)
    done = lvca_main("summarize", out)
    assert done.returncode == 0, done.stderr
    assert (out / "signals.csv").read_bytes() == damaged  # untouched
    assert "signals.repaired.csv" in done.stdout and "line 12" in done.stdout
    repaired = table(out / "signals.repaired.csv")
    assert len(repaired) == 50 and 0.1 not in repaired[:, 0].round(9)
    assert summary_of(out)["rows_written"] == 50


def test_summarize_keeps_the_live_section(tmp_path, fault_fmu):
    out = _finished(tmp_path, fault_fmu)
    s = summary_of(out)
    live = {"host": "127.0.0.1", "port": 8765, "robots": ["robot1"], "ended_by": "t_end",
            "pacing": {"h": 0.01, "steps": 51, "lateness_ms": {"median": 0.1, "p99": 0.2, "max": 0.3},
                       "deadline_misses": 0}}
    s["live"] = live
    (out / "summary.json").write_text(json.dumps(s))
    done = lvca_main("summarize", out)
    assert done.returncode == 0, done.stderr
    assert summary_of(out)["live"] == live and summary_of(out)["status"] == "completed"


def test_summarize_after_a_killed_live_run_rebuilds_its_live_section(tmp_path, fault_fmu):
    from orchestrator.live.client import Station

    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, t_end=60.0)
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "live", str(sc), "--live", "robot1",
                             "--port", "0", "--out", str(out), "--quiet"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    log = out / "live" / "commands.csv"

    async def drive(url: str) -> int:
        async with Station(url, "robot1") as station:
            while station.state is None or station.state["status"] != "running":
                assert await station.recv() is not None
            for i in range(1500):  # 30 s at 50 Hz at most: until a second's commands are on disk
                await station.command(0.2, 0.0)
                await asyncio.sleep(0.02)
                if i % 10 == 0 and log.exists() and len(log.read_text().splitlines()) > 20:
                    return i + 1
        raise AssertionError("no command reached live/commands.csv")

    try:
        line = proc.stdout.readline()
        found = re.fullmatch(r"lvca: stations at (http://127\.0\.0\.1:\d+/)\?token=([\w-]{32})\n", line)
        assert found, (line, proc.stderr.read() if proc.poll() is not None else "")
        asyncio.run(asyncio.wait_for(drive(found.group(1) + "?token=" + found.group(2)), 60))
        proc.kill()
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert summary_of(out)["status"] == "running" and "live" not in summary_of(out)
    done = lvca_main("summarize", out)
    assert done.returncode == 0, done.stderr
    s = summary_of(out)
    on_disk = [row for row in (out / "live" / "commands.csv").read_text().splitlines()[1:]]
    live = s["live"]
    assert s["status"] == "killed" and live["robots"] == ["robot1"] and live["ended_by"] == "killed"
    assert live["stations"]["robot1"]["commands"] == len(on_disk) > 20
    assert live["pacing"]["steps"] == s["rows_computed"] == s["rows_written"] > 0


# ---------------------------------------------------------------- files inside the folder


def test_robot_name_cannot_write_outside_the_folder_through_the_cli(tmp_path, fault_fmu):
    victim = tmp_path / "victim"
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, t_end=0.2)
    sc.write_text(sc.read_text().replace('name = "robot2"', f'name = "{victim}"'))
    proc = lvca_main("run", sc, "--out", tmp_path / "o", "--quiet")
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and str(victim) in proc.stderr
    assert not victim.with_suffix(".csv").exists()


@pytest.mark.parametrize("name", ["/victim", "../victim", "a/../../victim", "x\0y"])
def test_run_to_folder_refuses_a_path_outside_the_folder(tmp_path, fault_fmu, name):
    """Whatever the scenario's checks let through, no file of a run leaves its folder."""
    from orchestrator.output.folder import OutsideRunFolder
    from orchestrator.run import run_to_folder
    from orchestrator import load_scenario

    sc = load_scenario(write_fault_scenario(tmp_path / "s.toml", fault_fmu, t_end=0.2))
    name = str(tmp_path / "victim") if name == "/victim" else name
    robots = [sc.robots[0], dataclasses.replace(sc.robots[1], name=name)]
    sc = dataclasses.replace(sc, robots=robots)
    out = tmp_path / "deep" / "o"
    with pytest.raises(OutsideRunFolder, match="outside its folder") as e:
        run_to_folder(sc, out)
    assert "plain name" in str(e.value)
    assert not out.exists()  # refused before anything was written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_run_file_refuses_a_symbolic_link_out(tmp_path):
    from orchestrator.output.folder import OutsideRunFolder, run_file

    (tmp_path / "o").mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "o" / "live").symlink_to(tmp_path / "elsewhere")
    assert run_file(tmp_path / "o", "commands", "r1.csv") == tmp_path / "o" / "commands" / "r1.csv"
    with pytest.raises(OutsideRunFolder, match="symbolic link"):
        run_file(tmp_path / "o", "live", "commands.csv")


def test_commands_formatted_together_are_the_bytes_of_one_file_at_a_time(tmp_path):
    """CSVRows.append_each (one C call for every robot's commands) writes what append does."""
    from orchestrator.output.rows import CSVRows

    rng = np.random.default_rng(1)
    for trial in range(20):
        n, m = int(rng.integers(2, 7)), int(rng.integers(1, 300))
        values = rng.normal(size=(m, n, 2)) * 10.0 ** rng.integers(-300, 300, size=(m, n, 2))
        values[rng.random(values.shape) < 0.05] = np.nan
        values[rng.random(values.shape) < 0.05] = -0.0
        times = np.arange(m) * 0.001
        together = [CSVRows(tmp_path / f"t{trial}_{i}.csv", ["v_ref", "omega_ref"]) for i in range(n)]
        alone = [CSVRows(tmp_path / f"a{trial}_{i}.csv", ["v_ref", "omega_ref"]) for i in range(n)]
        CSVRows.append_each(together, times, values)
        CSVRows.append_each(together, times + 1.0, values[::-1].copy())
        for i, f in enumerate(alone):
            f.append(times, values[:, i])
            f.append(times + 1.0, values[::-1, i])
        for a, b in zip(together, alone):
            a.close()
            b.close()
            assert a.path.read_bytes() == b.path.read_bytes() and a.rows == b.rows == 2 * m


#: Runs the command line with one set-up phase replaced by a wait that says on disk when it
#: started: a Ctrl-C sent then lands in that phase whatever the machine's load.
_BLOCKING_LAUNCHER = """
import pathlib, sys, time
import orchestrator.run as run
marker = pathlib.Path(sys.argv[1])
def blocked(*args, **kwargs):
    marker.write_text("in " + sys.argv[2])
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        time.sleep(0.05)
    raise SystemExit("the Ctrl-C never came")
setattr(run, sys.argv[2], blocked)
from orchestrator.cli import main
sys.argv = ["lvca", *sys.argv[3:]]
sys.exit(main())
"""


@pytest.mark.parametrize("command, phase", [("run", "prepare"), ("run", "build_units"), ("live", "build_units")])
def test_a_ctrl_c_while_the_run_is_set_up_is_a_stop_not_a_traceback(tmp_path, command, phase):
    """Ctrl-C before the run's guard is in place: while the scenario's plants are measured
    (`prepare`, before the folder exists) nothing is written; once the folder is prepared
    (building the units), the folder says "interrupted" with its 0 rows. Exit 130 either way."""
    import os
    import time

    marker, out = tmp_path / "marker", tmp_path / "out"
    scenario = ROOT / "scenarios" / ("live_paper.toml" if command == "live" else "paper_four_robots.toml")
    args = [command, str(scenario), "--out", str(out), *(["--port", "0", "--no-token"] if command == "live"
                                                           else ["--quiet"])]
    proc = subprocess.Popen([sys.executable, "-c", _BLOCKING_LAUNCHER, str(marker), phase, *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert marker.exists(), proc.communicate()[1]
        os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "never came" not in err, err
    if phase == "prepare":
        assert "interrupted (Ctrl-C)" in err, err
        assert not out.exists()
    else:
        summary = summary_of(out)
        assert summary["status"] == "interrupted" and summary["rows_written"] == 0, summary
        assert "while the run was set up" in summary["error"]["message"], summary
        assert (out / "signals.csv").read_text().count("\n") == 1  # the header alone
