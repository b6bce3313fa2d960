"""The run folder under every way a run can stop, through the command line.

Each case runs ``lvca run`` on a scenario with one robot on the fault-injection FMU
(tests/_fault_fmu.py), and checks the exit status, that the message names the robot and
the cause, summary.json's status and error, and that the rows on disk are exactly those
computed before the fault. A case about the process (a crash, a signal, a hang, a limit, its
memory) runs ``lvca`` as a subprocess; the others call it in process (tests/_in_process.py).
"""
from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from _fault_fmu import write_fault_scenario
from _in_process import lvca_main
from models import build
from orchestrator.cli import DEFAULT_SCENARIO
from orchestrator.output import read_signals

ROOT = Path(__file__).resolve().parent.parent
H = 0.01


@pytest.fixture(scope="module", autouse=True)
def fmus():
    build.ensure_built(quiet=True)


def lvca(*args, timeout=120, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT, timeout=timeout, **kw)


def summary_of(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def csv_rows(out: Path) -> int:
    """Rows of signals.csv, checking that every line is whole."""
    data = (out / "signals.csv").read_bytes()
    assert data.endswith(b"\n"), "torn last line"
    lines = data.split(b"\n")[1:-1]
    width = len(data.split(b"\n", 1)[0].split(b","))
    assert all(len(line.split(b",")) == width for line in lines)
    return len(lines)


# fault, its time (s), the rows that must be on disk, what the message must name
FAULTS = [
    ("error_at", 0.5, 51, "injected error"),      # row k = 50 is recorded before its doStep fails
    ("nan_at", 0.5, 50, "non-finite"),            # the outputs at t = 0.5 are refused before row 50
    ("nan_at", 0.0, 0, "non-finite"),             # NaN at t = 0: a failure before the first row
]


@pytest.mark.parametrize("isolate", [False, True], ids=["in-process", "isolated"])
@pytest.mark.parametrize("fault,at,rows,cause", FAULTS, ids=[f"{f}={a}" for f, a, _, _ in FAULTS])
def test_fmu_fault_is_named_and_rows_kept(tmp_path, fault_fmu, fault, at, rows, cause, isolate):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, {fault: at})
    out = tmp_path / "out"
    # one case as a process of its own (its exit status, its stderr), the others in process
    run = lvca if (fault, at, isolate) == ("error_at", 0.5, True) else lvca_main
    proc = run("run", sc, "--out", out, "--quiet", *(["--isolate"] if isolate else []))
    assert proc.returncode == 1, proc.stderr
    assert "robot1" in proc.stderr and cause in proc.stderr and "Traceback" not in proc.stderr
    s = summary_of(out)
    assert s["status"] == "failed" and s["error"]["type"] == "FMUError" and "robot1" in s["error"]["message"]
    assert csv_rows(out) == rows == s["rows_written"]
    cmds = (out / "commands" / "robot1.csv").read_text().splitlines()
    assert len(cmds) - 1 == rows


@pytest.mark.parametrize("fault,signame", [("segfault_at", "SIGSEGV"), ("abort_at", "SIGABRT")])
def test_crashing_fmu_in_a_worker_is_an_error(tmp_path, fault_fmu, fault, signame):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, {fault: 0.3})
    out = tmp_path / "out"
    proc = lvca_main("run", sc, "--out", out, "--quiet", "--isolate")  # the crash is the worker's
    assert proc.returncode == 1, proc.stderr
    assert "robot1" in proc.stderr and signame in proc.stderr and str(fault_fmu) in proc.stderr
    s = summary_of(out)
    assert s["status"] == "failed" and signame in s["error"]["message"]
    assert csv_rows(out) == 31 == s["rows_written"]


def test_crashing_fmu_in_process_leaves_a_folder_summarize_can_rebuild(tmp_path, fault_fmu):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, {"segfault_at": 0.3})
    out = tmp_path / "out"
    proc = lvca("run", sc, "--out", out, "--quiet")
    assert proc.returncode == -signal.SIGSEGV
    assert summary_of(out)["status"] == "running"  # the process could not say more
    rows = csv_rows(out)
    assert rows >= 1  # the first row is written at once
    proc = lvca_main("summarize", out)
    assert proc.returncode == 0, proc.stderr
    s = summary_of(out)
    assert s["status"] == "killed" and s["rows_written"] == rows and "min_distance" in s


@pytest.mark.parametrize("isolate", [False, True], ids=["in-process", "isolated"])
def test_hung_fmu_is_stopped_by_the_watchdog(tmp_path, fault_fmu, isolate):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, {"hang_at": 0.5}, t_end=2.0)
    out = tmp_path / "out"
    t0 = time.monotonic()
    proc = lvca("run", sc, "--out", out, "--quiet", "--step-timeout", "0.5", *(["--isolate"] if isolate else []),
                timeout=60)
    assert time.monotonic() - t0 < 30
    assert proc.returncode == 1, proc.stderr
    assert "robot1" in proc.stderr and "step_timeout = 0.5 s" in proc.stderr and "doStep" in proc.stderr
    s = summary_of(out)
    assert s["status"] == "failed" and "step_timeout" in s["error"]["message"]
    assert csv_rows(out) == 51 == s["rows_written"]


@pytest.mark.parametrize("parameters,cause", [({"refuse": 1.0}, "refuse"), ({"m": -30.0}, "m")])
def test_refused_parameter_before_the_first_row(tmp_path, fault_fmu, parameters, cause):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, parameters)
    out = tmp_path / "out"
    proc = lvca_main("run", sc, "--out", out, "--quiet")
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "robot1" in proc.stderr and "could not be initialised" in proc.stderr
    s = summary_of(out)
    assert s["status"] == "failed" and s["rows_written"] == 0 and cause in s["error"]["message"]
    assert csv_rows(out) == 0


def test_unicycle_refusing_m_names_the_fmu_message(tmp_path):
    text = DEFAULT_SCENARIO.read_text()
    assert "m = 30.0 " in text
    text = text.replace("m = 30.0 ", "m = -30.0 ", 1)  # robot1 only
    # the FMU's refusal in the run folder: the paper variant, which measures no braking before the run
    assert text.count('variant = "safe"') == 1
    text = text.replace('variant = "safe"', 'variant = "paper"')
    (tmp_path / "s.toml").write_text(text)
    proc = lvca_main("run", tmp_path / "s.toml", "--out", tmp_path / "out", "--quiet")
    assert proc.returncode == 1
    assert "m = -30 is out of range" in proc.stderr and "robot1" in proc.stderr
    assert "m = -30 is out of range" in summary_of(tmp_path / "out")["error"]["message"]


def long_run(out: Path, *extra) -> subprocess.Popen:
    """The paper scenario at h = 1 ms for 600 s, started and waited for until more than 1000 rows
    (1 s of simulated time) are on disk.

    LVCA's paper variant: these are tests of the run folder, and the safe variant would first
    measure the plant's braking at h = 1 ms, tens of seconds before the first row.
    """
    text = DEFAULT_SCENARIO.read_text()
    assert text.count('variant = "safe"') == 1
    scenario = out.parent / "paper_variant.toml"
    scenario.write_text(text.replace('variant = "safe"', 'variant = "paper"'))
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(scenario), "--out",
                             str(out), "--step", "0.001", "--t-end", "600", *extra], cwd=ROOT,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    while line and not line.startswith("t ="):
        line = proc.stderr.readline()
    assert line, "the run ended before it recorded"
    signals, deadline = out / "signals.csv", time.monotonic() + 120
    # polling the file: a whole flush of more than 1000 rows is what we wait for
    while not (signals.exists() and signals.read_bytes().count(b"\n") > 1001) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it recorded 1000 rows"
    return proc


@pytest.mark.parametrize("signum,code,status", [(signal.SIGTERM, 143, "terminated"),
                                                (signal.SIGHUP, 129, "terminated"),
                                                (signal.SIGINT, 130, "interrupted")])
def test_signal_keeps_the_rows(tmp_path, signum, code, status):
    out = tmp_path / "o"
    proc = long_run(out)
    proc.send_signal(signum)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == code, err
    s = summary_of(out)
    assert s["status"] == status and not s["completed"]
    # the machine's load at both ends, also of a stopped run (load_end None only without getloadavg)
    assert s["machine"]["cpus"] == os.cpu_count() and len(s["machine"]["load_start"]) == 3
    assert len(s["machine"]["load_end"]) == 3 and isinstance(s["machine"]["nice"], int)
    rows = csv_rows(out)
    assert rows == s["rows_written"] > 1000
    sig = read_signals(out)
    assert np.array_equal(sig["time"], np.arange(rows) * 0.001)


def test_double_ctrl_c_still_writes_a_consistent_folder(tmp_path):
    out = tmp_path / "o"
    proc = long_run(out)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    s = summary_of(out)
    assert s["status"] == "interrupted" and csv_rows(out) == s["rows_written"]


def test_sigkill_then_summarize(tmp_path):
    out = tmp_path / "o"
    proc = long_run(out)
    proc.kill()
    proc.communicate(timeout=30)
    assert summary_of(out)["status"] == "running"
    # the kill may stop a write part-way: the reader takes whole rows only
    rows = len(read_signals(out)["time"])
    assert rows > 1000  # at least the first second's worth
    done = lvca_main("summarize", out)
    assert done.returncode == 0, done.stderr
    assert csv_rows(out) == rows  # and summarize cuts any torn tail off
    s = summary_of(out)
    assert s["status"] == "killed" and s["rows_written"] == rows and not s["completed"]
    assert s["min_distance"] > 0.5 and f"{rows} row(s)" in done.stdout


def test_file_size_limit_stops_the_run_cleanly(tmp_path):
    out = tmp_path / "o"
    limit = 1_000_000  # bytes: signals.csv reaches it after a few hundred rows; summary.json fits

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(DEFAULT_SCENARIO), "--out", str(out),
                           "--quiet"], cwd=ROOT, capture_output=True, text=True, preexec_fn=cap, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "size limit" in proc.stderr and "signals.csv" in proc.stderr and "Traceback" not in proc.stderr
    s = summary_of(out)
    assert s["status"] == "failed" and s["error"]["type"] == "OutputError"
    rows = csv_rows(out)
    assert 0 < rows == s["rows_written"] < 4001
    assert (out / "signals.csv").stat().st_size <= limit


def test_earlier_run_is_cleared_and_other_folders_refused(tmp_path, fault_fmu):
    out = tmp_path / "o"
    big = write_fault_scenario(tmp_path / "big.toml", fault_fmu, robots=4, t_end=0.5)
    small = write_fault_scenario(tmp_path / "small.toml", fault_fmu, robots=2, t_end=0.2)
    assert lvca_main("run", big, "--out", out, "--quiet").returncode == 0
    (out / "fig9_velocities.png").write_bytes(b"old figure")
    assert lvca_main("run", small, "--out", out, "--quiet").returncode == 0
    assert sorted(p.name for p in (out / "commands").iterdir()) == ["robot1.csv", "robot2.csv"]
    assert not (out / "fig9_velocities.png").exists()
    assert csv_rows(out) == 21
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    proc = lvca_main("run", small, "--out", other, "--quiet")
    assert proc.returncode == 2 and "not empty" in proc.stderr
    assert (other / "notes.txt").read_text() == "keep me" and len(list(other.iterdir())) == 1


def test_unusable_output_folder_is_found_before_the_run(tmp_path, fault_fmu):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu)
    (tmp_path / "file").write_text("x")
    proc = lvca_main("run", sc, "--out", tmp_path / "file" / "sub", "--quiet")
    assert proc.returncode == 1 and "cannot create the output folder" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_free_space_is_checked_before_the_run(tmp_path, fault_fmu, monkeypatch):
    import shutil

    from orchestrator.errors import OutputError
    from orchestrator.run import run_to_folder
    from orchestrator import load_scenario

    sc = load_scenario(write_fault_scenario(tmp_path / "s.toml", fault_fmu))
    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10**9, 10**9 - 1000, 1000))
    with pytest.raises(OutputError, match="MB free"):
        run_to_folder(sc, tmp_path / "o")


@pytest.mark.parametrize("name", ["", "../x", "a/b", ".hidden", "-x"])
def test_scenario_name_cannot_leave_runs(tmp_path, fault_fmu, name):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, name=name)
    proc = lvca_main("run", sc, "--quiet", cwd=tmp_path)  # runs/ of the test's folder, had it been let through
    assert proc.returncode == 2 and "name" in proc.stderr


def test_output_interval_thins_rows_only(tmp_path, fault_fmu):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, robots=4, t_end=1.0)
    assert lvca_main("run", sc, "--out", tmp_path / "full", "--quiet").returncode == 0
    assert lvca_main("run", sc, "--out", tmp_path / "thin", "--quiet", "--output-interval", "0.1").returncode == 0
    full, thin = read_signals(tmp_path / "full"), read_signals(tmp_path / "thin")
    assert np.array_equal(thin["time"], np.arange(0, 101, 10) * H)
    for name in full:
        assert np.array_equal(thin[name], full[name][::10]), name
    # the commands keep every step, so the replay stays exact
    assert (tmp_path / "thin" / "commands" / "robot1.csv").read_text() == \
        (tmp_path / "full" / "commands" / "robot1.csv").read_text()
    assert summary_of(tmp_path / "thin")["min_distance"] == summary_of(tmp_path / "full")["min_distance"]
    bad = lvca_main("run", sc, "--out", tmp_path / "bad", "--quiet", "--output-interval", "0.015")
    assert bad.returncode == 2 and "output_interval" in bad.stderr


def test_isolated_run_equals_in_process_run(tmp_path):
    for flag, name in (([], "a"), (["--isolate"], "b")):
        proc = lvca_main("run", DEFAULT_SCENARIO, "--out", tmp_path / name, "--quiet", "--t-end", "8", *flag)
        assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "a" / "signals.csv").read_bytes() == (tmp_path / "b" / "signals.csv").read_bytes()


def test_start_overlap_is_warned(tmp_path, fault_fmu):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, robots=2)
    text = sc.read_text().replace("x0 = 1.5\ny0 = 1.5", "x0 = -1.2\ny0 = -1.5")
    sc.write_text(text)
    proc = lvca_main("run", sc, "--out", tmp_path / "o", "--quiet")
    assert "warning" in proc.stderr and "'robot1' and 'robot2'" in proc.stderr
    assert summary_of(tmp_path / "o")["start_overlaps"][0]["pair"] == ["robot1", "robot2"]


def test_parquet_gives_the_same_arrays_as_csv(tmp_path, fault_fmu):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, robots=3, t_end=2.0)
    assert lvca_main("run", sc, "--out", tmp_path / "csv", "--quiet").returncode == 0
    proc = lvca_main("run", sc, "--out", tmp_path / "pq", "--quiet", "--format", "parquet")
    assert proc.returncode == 0, proc.stderr
    assert not (tmp_path / "pq" / "signals.csv").exists()
    parts = sorted((tmp_path / "pq" / "signals.parquet").iterdir())
    assert parts and all(p.name.startswith("part-") and p.suffix == ".parquet" for p in parts)
    a, b = read_signals(tmp_path / "csv"), read_signals(tmp_path / "pq")
    assert list(a) == list(b)
    for name in a:
        assert np.array_equal(a[name], b[name]), name
    assert summary_of(tmp_path / "pq")["output_format"] == "parquet"
    assert lvca_main("plot", tmp_path / "pq").returncode == 0


def test_memory_does_not_grow_with_the_run(tmp_path):
    """100 robots at h = 0.01 s: the peak resident memory of 20 s and of 80 s runs.

    In memory the 80 s run would hold 6000 more rows of 100 x 12 doubles than the short
    one, 58 MB. Stated bound: 400 MB peak, and the long run within 40 MB of the short one.
    The short run is past the start's growth (the peak rises to about 10 s, then levels).
    """
    import math

    fmu = build.fmu_path("Unicycle", 2)
    lines = ['name = "fleet100"', "h = 0.01", "output_interval = 1.0", "[filter]", "tau = 5.0"]
    for i in range(100):
        a = 2 * math.pi * i / 100
        x, y = 40 * math.cos(a), 40 * math.sin(a)
        lines += ["[[robots]]", f'name = "r{i}"', f'fmu = "{fmu}"', "[robots.parameters]", f"x0 = {x!r}",
                  f"y0 = {y!r}", f"theta0 = {a!r}", "[robots.operator]", 'type = "scripted"', "v_ref = 0.0",
                  "omega_ref = 0.0"]
    path = tmp_path / "fleet.toml"
    path.write_text("\n".join(lines) + "\n")
    # VmHWM of the run's own address space: ru_maxrss would carry over the peak of the
    # pytest process that forked it (Linux keeps the larger of the two across exec)
    launcher = ("import atexit, runpy, sys\n"
                "def peak():\n"
                "    line = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0]\n"
                "    print('PEAK', int(line.split()[1]), file=sys.stderr)\n"
                "atexit.register(peak)\n"
                "sys.argv = ['lvca', *sys.argv[1:]]\n"
                "runpy.run_module('orchestrator.cli', run_name='__main__')\n")
    # the plants' braking measured first, in a run of one step (filter.braking = "auto" caches it for the
    # session): the measurement's own peak, in the short run, would hide the long run's growth
    warm = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(path), "--t-end", "0.01", "--out",
                           str(tmp_path / "warm"), "--quiet"], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert warm.returncode == 0, warm.stderr
    peaks = {}
    for t_end in (20, 80):
        proc = subprocess.run([sys.executable, "-c", launcher, "run", str(path), "--t-end", str(t_end),
                               "--out", str(tmp_path / f"o{t_end}"), "--quiet"], cwd=ROOT, capture_output=True,
                              text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
        peaks[t_end] = int(proc.stderr.split("PEAK")[-1]) / 1024  # kB -> MB
        assert summary_of(tmp_path / f"o{t_end}")["rows_written"] == t_end + 1
    assert peaks[80] < 400, peaks
    assert peaks[80] - peaks[20] < 40, peaks


def test_rows_reach_the_disk_during_a_long_step(tmp_path, fault_fmu):
    """A hung FMU: the rows before it are on disk after about a second, long before the timeout."""
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, {"hang_at": 0.5}, t_end=2.0)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(sc), "--out", str(out), "--quiet",
                             "--step-timeout", "30"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            time.sleep(0.2)
            if (out / "signals.csv").exists() and csv_rows(out) == 51:
                break
        assert csv_rows(out) == 51  # every row before the hung doStep
        assert summary_of(out)["status"] == "running"
    finally:
        proc.terminate()
        proc.communicate(timeout=30)
    assert proc.returncode == 143  # SIGTERM works while the FMU hangs
    s = summary_of(out)
    assert s["status"] == "terminated" and s["rows_written"] == 51


def test_summarize_cuts_a_torn_last_line(tmp_path, fault_fmu):
    sc = write_fault_scenario(tmp_path / "s.toml", fault_fmu, t_end=0.5)
    out = tmp_path / "o"
    assert lvca_main("run", sc, "--out", out, "--quiet").returncode == 0
    with open(out / "signals.csv", "ab") as f:
        f.write(b"0.51,1.2,3")  # what a kill in the middle of a write leaves
    assert len(read_signals(out)["time"]) == 51
    done = lvca_main("summarize", out)
    assert done.returncode == 0 and "torn" in done.stdout and "signals.csv" in done.stdout
    assert csv_rows(out) == 51 and summary_of(out)["rows_written"] == 51
