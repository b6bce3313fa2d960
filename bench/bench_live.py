"""Live pacing: the whole ``lvca live`` command with N Python stations at 50 Hz, against a bare
pacing loop, in the same run.

    python bench/bench_live.py [--quick] [--t-end S] [--one-process]

For 4 robots (scenarios/live_paper.toml, the paper's, all live) and 20 robots (``lvca new
circle --robots 20``, ``--live all``), each at h = 10 ms and h = 1 ms:

1. the whole ``lvca live`` command (``--port 0 --step H --t-end S --quiet --out TMP``), timed
   from its launch to its exit; once it prints ``lvca: stations at http://HOST:PORT/`` one
   station per live robot connects (``bench/_live_station.py``: a process per station, as N
   people on N machines each run their own; ``--one-process`` runs the N stations as asyncio
   tasks of one process), each sending a go-to-goal command every 20 ms (50 Hz) until the run
   ends at t_end. From the run's summary.json "live": the lateness of the steps (median, p99,
   max, ms) and the deadline misses (steps more than h late), the command-to-step latency
   and the state-to-send latency (median of the stations' medians, worst station's p99, ms),
   the slowest station's command rate (Hz), the whole command's wall time over the simulated
   time (start-up, the stations' connection, the output included; the wait for the stations
   is also given alone), and the CPU time per simulated s of the whole command and of the
   stations during the run (they share the 2 cores here; on N machines they would not);
2. right after it, the same-run baseline: ``bench/_live_bare_loop.py``, a bare pacing loop in
   a fresh Python process (the Pacer's sleep-then-spin until t0 + k*h, the same h and number
   of steps, no simulation, no server), and the ratio of the p99 lateness, lvca live / bare.

The issue's target: p99 lateness < 2 ms for the paper at h = 10 ms with 4 live clients at
50 Hz; the last line says whether this run met it. Machines here are noisy and shared: the
load average (/proc/loadavg) is printed before each case; compare the ratios.
Exits 1 with a message if ``lvca live`` fails or a station cannot connect or is cut off.
"""
from __future__ import annotations

import argparse
import json
import queue
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench_cosim import child_env, lvca_command  # noqa: E402
from models import build  # noqa: E402

PAPER_LIVE = ROOT / "scenarios" / "live_paper.toml"
STATION = ROOT / "bench" / "_live_station.py"
BARE_LOOP = ROOT / "bench" / "_live_bare_loop.py"
#: commands per second of each station (Hz), as the station page sends
RATE = 50.0
#: the issue's target, ms: p99 lateness of the paper at h = 10 ms with 4 stations
TARGET_P99_MS = 2.0
#: s to wait for lvca live's address line, and for it to end after t_end
STARTUP_TIMEOUT, END_TIMEOUT = 60.0, 60.0


class BenchFailed(Exception):
    """lvca live or a station failed; ``str`` says which and shows its stderr."""


def loadavg() -> str:
    """The 1, 5 and 15 min load averages, as /proc/loadavg gives them."""
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


def circle_live(n: int, folder: Path) -> Path:
    """The scenario of ``n`` robots on a circle swapping to the antipodes, from ``lvca new``."""
    path = folder / f"live_circle{n}.toml"
    done = subprocess.run(lvca_command() + ["new", "circle", "--robots", str(n), "--name", f"live_circle{n}",
                                            "-o", str(path), "--force"], capture_output=True, text=True)
    if done.returncode != 0:
        raise BenchFailed(f"lvca new circle --robots {n} failed (status {done.returncode}):\n{done.stderr}")
    return path


def _lines(stream, into: queue.Queue) -> None:
    for line in stream:
        into.put(line)
    into.put(None)


def _tail(path: Path, n: int = 20) -> str:
    text = path.read_text(errors="replace").strip().splitlines() if path.exists() else []
    return "\n".join("    " + line for line in text[-n:]) or "    (nothing on stderr)"


def _stop(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def live_run(scenario: Path, robots: list[str], h: float, t_end: float, out: Path, env: dict,
             one_process: bool, live_all: bool) -> tuple[float, float, float, dict]:
    """The whole ``lvca live`` command driven by stations: its wall time (s), its CPU time and
    the stations' from the run's start (user + system, s), and its summary."""
    cmd = lvca_command() + ["live", str(scenario), "--port", "0", "--step", repr(h), "--t-end", repr(t_end),
                            "--quiet", "--out", str(out)] + (["--live", "all"] if live_all else [])
    out.mkdir(parents=True, exist_ok=True)
    err_path = out.parent / f"{out.name}.lvca.stderr"
    stations: list[subprocess.Popen] = []
    with open(err_path, "w") as err:
        cpu0, start = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        lvca = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=err, text=True)
        try:
            lines: queue.Queue = queue.Queue()
            threading.Thread(target=_lines, args=(lvca.stdout, lines), daemon=True).start()
            url = _address(lines, lvca, err_path)
            groups = [robots] if one_process else [[r] for r in robots]
            station_errs = [out.parent / f"{out.name}.station{i}.stderr" for i in range(len(groups))]
            for group, path in zip(groups, station_errs):
                with open(path, "w") as serr:
                    stations.append(subprocess.Popen([sys.executable, str(STATION), url, *group,
                                                      "--rate", str(RATE)], cwd=ROOT, env=env,
                                                     stdout=subprocess.PIPE, stderr=serr, text=True))
            _wait(lvca, stations, station_errs, err_path, t_end)
            wall = time.perf_counter() - start
        finally:
            _stop([lvca, *stations])
    if lvca.returncode != 0:
        raise BenchFailed(f"lvca live exited with status {lvca.returncode}: {' '.join(cmd)}\n{_tail(err_path)}")
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    station_cpu = station_run = 0.0
    for p, path in zip(stations, station_errs):
        if p.returncode != 0:
            raise BenchFailed(f"a station ({' '.join(p.args[2:])}) exited with status {p.returncode}\n{_tail(path)}")
        line = json.loads(p.stdout.readline())
        station_cpu, station_run = station_cpu + line["cpu_s"], station_run + line["cpu_run_s"]
    children = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    summary = json.loads((out / "summary.json").read_text())
    live = summary["live"]
    if live["ended_by"] != "t_end":
        raise BenchFailed(f"the live run ended by {live['ended_by']!r}, not at t_end ({out}/summary.json)")
    idle = [r for r in robots if not live["stations"].get(r, {}).get("applied")]
    if idle:
        raise BenchFailed(f"no command of the stations of {idle} was applied ({out}/summary.json)")
    return wall, children - station_cpu, station_run, summary


def _address(lines: queue.Queue, lvca: subprocess.Popen, err_path: Path) -> str:
    """The http://HOST:PORT/ of ``lvca: stations at ...`` on lvca live's stdout."""
    prefix, limit = "lvca: stations at ", time.perf_counter() + STARTUP_TIMEOUT
    while True:
        try:
            line = lines.get(timeout=max(0.0, limit - time.perf_counter()))
        except queue.Empty:
            raise BenchFailed(f"lvca live printed no '{prefix}http://HOST:PORT/' line within "
                              f"{STARTUP_TIMEOUT:g} s\n{_tail(err_path)}") from None
        if line is None:
            lvca.wait()
            raise BenchFailed(f"lvca live exited (status {lvca.returncode}) before it listened\n{_tail(err_path)}")
        if line.startswith(prefix):
            return line[len(prefix):].strip()


def _wait(lvca: subprocess.Popen, stations: list, station_errs: list, err_path: Path, t_end: float) -> None:
    """Wait for lvca live to exit; fail at once if a station fails first, or if it never ends."""
    allowed = STARTUP_TIMEOUT + t_end + END_TIMEOUT
    limit = time.perf_counter() + allowed
    while lvca.poll() is None:
        for p, path in zip(stations, station_errs):
            if p.poll() not in (None, 0):
                raise BenchFailed(f"a station ({' '.join(p.args[2:])}) exited with status {p.returncode} "
                                  f"while lvca live ran\n{_tail(path)}")
        if time.perf_counter() > limit:
            raise BenchFailed(f"lvca live did not end within {allowed:g} s of the stations' launch\n{_tail(err_path)}")
        time.sleep(0.2)
    for p in stations:  # they end on the server's "ended"
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            pass


def bare_loop(h: float, steps: int, env: dict) -> dict:
    """The "pacing" figures of the bare loop in a fresh process."""
    done = subprocess.run([sys.executable, str(BARE_LOOP), repr(h), str(steps)], cwd=ROOT, env=env,
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise BenchFailed(f"the bare pacing loop failed (status {done.returncode}):\n{done.stderr}")
    return json.loads(done.stdout)


def _stations(live: dict, key: str) -> tuple[float, float]:
    """Median of the stations' medians and the worst station's p99 of ``key`` (ms)."""
    figures = [s[key] for s in live["stations"].values() if s.get(key) and s[key]["n"]]
    if not figures:
        return float("nan"), float("nan")
    return statistics.median(f["median"] for f in figures), max(f["p99"] for f in figures)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="a ~40 s version (t_end 4 s)")
    p.add_argument("--t-end", type=float, help="simulated (and wall) s per case (default 15, --quick 4)")
    p.add_argument("--one-process", action="store_true",
                   help="run the N stations as asyncio tasks of one process (default: a process each)")
    args = p.parse_args()
    t_end = args.t_end if args.t_end is not None else (4.0 if args.quick else 15.0)
    if not t_end > 0:
        p.error(f"--t-end {t_end!r}: give a positive number of seconds")
    build.ensure_built(quiet=True)
    how = ("one process running the N stations as asyncio tasks" if args.one_process
           else "one process per station, as N people on N machines")
    print(f"lvca live, whole command, t_end = {t_end:g} s per case; stations: {how}, "
          f"{RATE:g} Hz each, go-to-goal; baseline: a bare pacing loop in a fresh process")
    print(f"load average at the start: {loadavg()} (2 cores shared)")
    header = (f"{'case':30s} {'load':>5s} | {'lateness ms: med':>16s} {'p99':>7s} {'max':>7s} {'miss':>5s} | "
              f"{'bare p99':>8s} {'ratio':>7s} | {'cmd->step ms':>13s} | {'state->send ms':>14s} | "
              f"{'Hz':>4s} | {'wall/sim':>8s} {'wait s':>6s} | {'CPU/sim lvca':>12s} {'stations':>8s}")
    print(header)
    print("-" * len(header))
    paper_p99 = None
    with tempfile.TemporaryDirectory(prefix="bench_live_") as tmp:
        tmp = Path(tmp)
        env = child_env(tmp / "pycache")
        try:
            cases = [("4 robots (paper)", PAPER_LIVE, [f"robot{i}" for i in range(1, 5)], False),
                     ("20 robots (circle)", circle_live(20, tmp), [f"robot{i}" for i in range(1, 21)], True)]
            for label, scenario, robots, live_all in cases:
                for h in (0.01, 0.001):
                    load = loadavg().split()[0]
                    out = tmp / f"n{len(robots)}_h{h:g}"
                    wall, cpu, station_cpu, summary = live_run(scenario, robots, h, t_end, out, env,
                                                               args.one_process, live_all)
                    live = summary["live"]
                    pacing = live["pacing"]
                    late = pacing["lateness_ms"]
                    bare = bare_loop(h, pacing["steps"], env)["lateness_ms"]
                    sim = (summary["rows_computed"] - 1) * h
                    c_med, c_p99 = _stations(live, "command_to_step_ms")
                    s_med, s_p99 = _stations(live, "state_to_send_ms")
                    rate = min(s["commands"] for s in live["stations"].values()) / sim
                    ratio = late["p99"] / bare["p99"] if bare["p99"] > 0 else float("inf")
                    print(f"{label + f', h = {h * 1e3:g} ms':30s} {load:>5s} | {late['median']:16.3f} "
                          f"{late['p99']:7.3f} {late['max']:7.2f} {pacing['deadline_misses']:5d} | "
                          f"{bare['p99']:8.3f} {ratio:6.1f}x | {c_med:6.2f} {c_p99:6.2f} | "
                          f"{s_med:6.2f} {s_p99:7.2f} | {rate:4.0f} | {wall / sim:8.2f} {live['waited']:6.2f} | "
                          f"{cpu / sim:12.2f} {station_cpu / sim:8.2f}", flush=True)
                    if len(robots) == 4 and h == 0.01:
                        paper_p99 = late["p99"]
        except BenchFailed as exc:
            print(f"bench_live: FAILED: {exc}", file=sys.stderr)
            return 1
    print(f"load average at the end: {loadavg()}")
    print("lateness: start of step k minus t0 + k*h; miss: steps more than h late; bare p99, ratio: the bare "
          "loop's p99 (ms) and p99 lvca live / bare loop;\ncmd->step, state->send: median of the stations' "
          "medians, worst station's p99 (cmd->step is within h + the lateness by the zero-order hold; its median "
          "depends on the phase of the stations' 20 ms against the step grid); Hz: the slowest station's commands per simulated s;\nwall/sim: the "
          "whole command's wall time / simulated time; wait: s from the server listening to the start (the "
          "stations connecting);\nCPU/sim: CPU s (user + system) per simulated s of the whole lvca live command "
          "and of all the stations during the run, on the same 2 cores (on N machines the stations' would not be)")
    met = paper_p99 < TARGET_P99_MS
    print(f"target (issue 12): p99 lateness < {TARGET_P99_MS:g} ms for the paper at h = 10 ms with 4 live "
          f"stations at 50 Hz: {'MET' if met else 'NOT MET'} in this run (p99 {paper_p99:.3f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
