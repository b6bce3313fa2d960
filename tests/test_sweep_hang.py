"""lvca sweep with a hanging FMU: the hung runs are recorded as such (robot, FMU, call, time),
the other episodes complete, and Ctrl-C ends the sweep within 2 s, keeping its records.

The fault FMU's ``hang_at`` makes a doStep sleep forever; ``arm_x0_above`` arms it only in
the episodes whose first robot starts beyond that x, so one seed gives both kinds.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from _fault_fmu import write_fault_scenario
from _in_process import lvca_main

from orchestrator import sweep
from orchestrator.sweep import load_config, make_episode

PROJECT = Path(__file__).resolve().parent.parent


def lvca_sweep(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", "sweep", *map(str, args)], cwd=PROJECT,
                          capture_output=True, text=True, timeout=timeout)


def arena_config(folder: Path, fault_fmu: Path, episodes: int, seed: int) -> Path:
    path = folder / "sweep.toml"
    path.write_text(f'episodes = {episodes}\nrobots = 2\narena = 6.0\nt_end = 2.0\nseed = {seed}\n'
                    f'methods = ["none"]\nfmu = "{fault_fmu}"\n[parameters]\nhang_at = 0.5\narm_x0_above = 0.0\n',
                    encoding="utf-8")
    return path


def arena_hanging(config) -> dict[int, str]:
    """Episode -> the robot that hangs first (the first to start at x0 > 0), over the config's episodes."""
    out = {}
    for i in range(config.episodes):
        armed = [j for j, (x, _) in enumerate(make_episode(config, i).starts) if x > 0]
        if armed:
            out[i] = f"robot{armed[0] + 1}"
    return out


def check_hung(records: list[dict], hanging: dict[int, str], fmu: Path, step_timeout: float) -> None:
    """The records of ``hanging`` episodes say hung, with their robot, its FMU, doStep, 0.5 s; the rest completed."""
    for r in records:
        if r["episode"] in hanging:
            robot = hanging[r["episode"]]
            assert r["status"] == "hung", r
            assert r["hung"] == {"robot": robot, "fmu": str(fmu), "call": "doStep", "t": 0.5,
                                 "step_timeout": step_timeout}, r["hung"]
            assert r["error"].startswith(f"FMUError: robot '{robot}' (FMU '{fmu}') did not return from doStep "
                                         f"within step_timeout = {step_timeout:g} s;"), r["error"]
            assert "(raise step_timeout if the FMU is only slow) at t = 0.5 s." in r["error"]
        else:
            assert r["status"] == "ok" and r["error"] is None and r["completed"], r


def hung_line(episode: int, method: str, step_timeout: float, robot: str = "robot1") -> str:
    return (f"episode {episode} / {method}: robot '{robot}' (FMU FaultPlant.fmu) did not return from doStep "
            f"at t = 0.5 s (step_timeout {step_timeout:g} s)")


def test_an_arena_sweep_records_a_hung_fmu_and_goes_on(tmp_path, fault_fmu):
    config_file = arena_config(tmp_path, fault_fmu, episodes=4, seed=2)
    config = load_config(config_file)
    hanging = arena_hanging(config)
    assert hanging and set(hanging) != set(range(4))  # the seed gives both kinds
    path = tmp_path / "results.jsonl"
    t0 = time.monotonic()
    # the least step_timeout that no healthy step of a loaded machine reaches (a doStep takes microseconds)
    result = lvca_sweep("--config", config_file, "--results", path, "--quiet", "--step-timeout", "0.5", timeout=120)
    assert result.returncode == 0, result.stderr
    assert time.monotonic() - t0 < 60  # two 0.5 s timeouts and a cluster, not a hang
    assert "Traceback" not in result.stderr, result.stderr
    _, records = sweep.read_results(path)
    assert sorted(r["episode"] for r in records) == [0, 1, 2, 3]
    check_hung(records, hanging, fault_fmu, 0.5)
    for i, robot in hanging.items():
        assert (f"lvca sweep: episode {i} / none: hung (recorded, in the hung column): robot '{robot}' "
                "(FMU FaultPlant.fmu) did not return from doStep at t = 0.5 s") in result.stderr, result.stderr
    md = path.with_suffix(".md").read_text(encoding="utf-8")
    assert "| errors | hung |" in md
    assert "## Hung runs" in md
    assert all(f"- {hung_line(i, 'none', 0.5, robot)}" in md for i, robot in hanging.items()), md
    head, row = path.with_suffix(".csv").read_text(encoding="utf-8").splitlines()
    cells = dict(zip(head.split(","), row.split(",")))
    assert (cells["episodes"], cells["errors"], cells["hung"]) == (str(4 - len(hanging)), "0", str(len(hanging)))


@pytest.mark.parametrize("isolation", [None, "process"])
def test_a_scenario_sweep_records_a_hung_fmu_and_goes_on(tmp_path, fault_fmu, isolation):
    """The scenario's own step_timeout (0.5 s) applies; robot1 hangs where its jittered start is beyond
    x = -1.5 m. With isolation = "process" the plants' worker process times out by itself."""
    scenario = write_fault_scenario(tmp_path / "fault.toml", fault_fmu, {"hang_at": 0.5, "arm_x0_above": -1.5},
                                    robots=2, t_end=2.0, extra={"step_timeout": 0.5}, isolation=isolation)
    config_file = tmp_path / "sweep.toml"
    config_file.write_text('episodes = 4\nseed = 1\nmethods = ["lvca", "none"]\n'
                           '[randomize]\nstart_jitter = 0.3\n', encoding="utf-8")
    config = load_config(config_file, scenario=str(scenario))
    hanging = {i: "robot1" for i in range(4) if make_episode(config, i).starts[0][0] > -1.5}
    assert hanging and set(hanging) != set(range(4))
    path = tmp_path / "results.jsonl"
    # in process: what is checked is the records and the table (the arena case above checks the process's stderr)
    result = lvca_main("sweep", "--scenario", scenario, "--config", config_file, "--results", path, "--quiet",
                       cwd=PROJECT)
    assert result.returncode == 0, result.stderr
    _, records = sweep.read_results(path)
    assert sorted((r["episode"], r["method"]) for r in records) == [(i, m) for i in range(4) for m in ("lvca", "none")]
    check_hung(records, hanging, fault_fmu, 0.5)
    if isolation:
        assert all("its worker process was stopped" in r["error"] for r in records if r["episode"] in hanging)
    md = path.with_suffix(".md").read_text(encoding="utf-8")
    assert all(f"- {hung_line(i, m, 0.5)}" in md for i in hanging for m in ("lvca", "none")), md


def record_lines(path: Path) -> int:
    try:
        return max(0, len(path.read_text(encoding="utf-8").splitlines()) - 1)
    except FileNotFoundError:
        return 0


def _as_a_background_job(*args) -> list[str]:
    """``python ARGS`` started as a shell starts a background job: with SIGINT ignored, which a
    program inherits (Python then leaves it ignored) unless it takes SIGINT itself."""
    return [sys.executable, "-c", "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])", *args]


def test_ctrl_c_ends_a_hung_sweep_within_2_s_and_a_rerun_resumes(tmp_path, fault_fmu):
    """Episode 0 hangs with step_timeout = 60 s and holds one worker; once the other worker has
    written a record, SIGINT ends the sweep within 2 s with exit status 130 and that record on
    disk; the rerun (step_timeout 0.5 s, which a resume may change) runs only the rest. The sweep
    is started as a background job (SIGINT inherited ignored), as CI may run the suite: it takes
    SIGINT itself, so that case covers the terminal's too."""
    config_file = arena_config(tmp_path, fault_fmu, episodes=8, seed=3)
    config = load_config(config_file)
    hanging = arena_hanging(config)
    assert 0 in hanging and 1 not in hanging and set(hanging) != set(range(8))
    path = tmp_path / "results.jsonl"
    marker = f"LVCA_TEST_SWEEP_HANG={tmp_path}"  # inherited by every process the sweep starts
    proc = subprocess.Popen(_as_a_background_job("-m", "orchestrator.cli", "sweep", "--config", str(config_file),
                                                 "--results", str(path), "--quiet", "--step-timeout", "60"),
                            cwd=PROJECT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, LVCA_TEST_SWEEP_HANG=str(tmp_path)))
    try:
        deadline = time.monotonic() + 90
        while record_lines(path) < 1 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)  # polling the file: the first record is what we wait for
        assert record_lines(path) >= 1 and proc.poll() is None, proc.communicate(timeout=5)
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        proc.wait(timeout=10)
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
        out, err = proc.communicate(timeout=10)
    assert proc.returncode == 130, err
    assert elapsed < 2.0, f"{elapsed:.2f} s after SIGINT\n{err}"
    assert "interrupted" in err and "Traceback" not in err, err
    _, kept = sweep.read_results(path)
    assert kept and all(r["status"] == "ok" for r in kept)  # episode 0 had 60 s to go
    assert "interrupted; rerun to resume" in path.with_suffix(".md").read_text(encoding="utf-8")
    # no process of the interrupted sweep is left, in the hung FMU or elsewhere
    deadline = time.monotonic() + 5
    while _processes_with(marker) and time.monotonic() < deadline:
        time.sleep(0.05)  # SIGKILLed processes are gone once reaped
    assert not _processes_with(marker)
    result = lvca_sweep("--config", config_file, "--results", path, "--quiet", "--step-timeout", "0.5", timeout=120)
    assert result.returncode == 0, result.stderr
    assert f"8 of 8 tasks in {path} ({8 - len(kept)} run now, {len(kept)} from before)" in result.stderr
    _, records = sweep.read_results(path)
    assert sorted(r["episode"] for r in records) == list(range(8))
    assert records[:len(kept)] == kept
    check_hung(records, hanging, fault_fmu, 0.5)
    assert not any(r["hung"] and r["hung"]["step_timeout"] == 60 for r in records)


def _processes_with(marker: str) -> list[int]:
    """Live processes (not zombies) whose environment holds ``marker``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if marker.encode() in (entry / "environ").read_bytes().split(b"\0") and \
                    (entry / "stat").read_text().split(")")[-1].split()[0] != "Z":
                found.append(int(entry.name))
        except OSError:
            continue
    return found


def test_the_watcher_leaves_isolated_plants_to_time_their_own_calls(tmp_path):
    """While the master waits on plants in isolation workers (which time each call and name the
    robot, FMU and call themselves), the sweep's watcher does not report them at step_timeout,
    where the two clocks would race: only at the backstop, naming the unit. In a forked child,
    since the watcher ends its process."""
    import mmap
    import threading
    from types import SimpleNamespace

    from orchestrator.isolation import IsolatedPlants
    from orchestrator.sweep.watch import _watch, backstop

    unit = IsolatedPlants.__new__(IsolatedPlants)  # never started: the master "waits" on it for good
    unit.name = "plants of 'a', 'b'"
    # the plants' read is under way and never returns (the master's own view of it)
    master = SimpleNamespace(unit=unit, phase="read", h=0.01, current_step=7, fmu_state=lambda: (True, 0))
    scenario = SimpleNamespace(step_timeout=0.1)
    read_fd, write_fd = os.pipe()
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:
        try:
            os.close(read_fd)
            _watch(master, SimpleNamespace(rows=7), scenario, write_fd, mmap.mmap(-1, 16), threading.Event(),
                   threading.Lock())
        finally:
            os._exit(1)
    os.close(write_fd)
    try:
        data = b""
        while chunk := os.read(read_fd, 1 << 16):  # the watcher writes its report, then exits
            data += chunk
        elapsed = time.monotonic() - t0
    finally:
        os.close(read_fd)
        _, code = os.waitpid(pid, 0)
    report = json.loads(data)
    assert os.waitstatus_to_exitcode(code) == 0
    assert elapsed >= backstop(0.1), f"reported after {elapsed:.2f} s, before the backstop"
    assert report["status"] == "hung"
    assert report["hung"] == {"robot": None, "fmu": None, "call": "get outputs", "t": 0.07,
                              "step_timeout": 0.1, "unit": "plants of 'a', 'b'"}


class _Master:
    """What the sweep watcher reads of a master: ``fmu_state`` says whether an FMU call is under way."""

    unit, phase, h, current_step = None, "step", 0.01, 7

    def __init__(self, in_call: bool, polls: int):
        self.in_call, self.polls, self.seen = in_call, polls, 0
        self.enough = threading.Event()

    def fmu_state(self):
        self.seen += 1
        if self.seen >= self.polls:
            self.enough.set()
        return self.in_call, 0


class _Rows:
    rows = 7  # never a new row: every stretch is as long as the watcher's life


@pytest.mark.parametrize("in_call", [False, True])
def test_the_sweep_watcher_blames_an_fmu_only_for_time_inside_an_fmu_call(monkeypatch, in_call):
    """A master busy with its own work (a slow block, the summary) is not a hung FMU; a call that does
    not return is, with the time of the step being computed."""
    from orchestrator.sweep import watch

    sent, exited = [], threading.Event()
    monkeypatch.setattr(watch, "_send", lambda fd, message: sent.append(message))

    class Exited(Exception):
        pass

    def exit_thread(code):
        exited.set()
        raise Exited(code)

    def watcher(*args):
        try:
            watch._watch(*args)
        except Exited:
            pass  # where the child process would have ended

    monkeypatch.setattr(watch.os, "_exit", exit_thread)
    scenario = type("S", (), {"step_timeout": 0.1})()
    # 3x step_timeout of polls, so a watcher that timed the master's own work would have reported
    master = _Master(in_call, polls=int(3 * 0.1 / watch.WATCH_PERIOD) + 2)
    beat = bytearray(16)
    thread = threading.Thread(target=watcher, args=(master, _Rows(), scenario, -1, beat, threading.Event(),
                                                         threading.Lock()), daemon=True)
    thread.start()
    if in_call:
        assert exited.wait(30)
        thread.join(5)
        (message,) = sent
        assert message["hung"]["t"] == pytest.approx(0.07) and "did not return from doStep" in message["error"]
    else:
        assert master.enough.wait(30)
        assert sent == [] and not exited.is_set()
