"""Issue 22's targets side by side, in one run: measured / baseline and PASS or MISS.

    python bench/bench_targets.py [--quick] [--repeat R] [--only GROUP,...] [--json FILE]

Groups (``--only``), each target measured as the issue defines it:

- ``paper``: scenarios/paper_four_robots.toml with ``filter.variant = "paper"`` (the filter
  the hand loop computes, as in bench_cosim.py; ``--variant safe``: the shipped file's, which
  the hand loop does not reproduce), h = 1 ms, 30 s simulated. ``lvca run`` against ecospy on
  the package ``lvca export --ssp`` makes of the same scenario and commands (ecospy writing a
  CSV of the same signals: each plant's ports, the commands, v_new and force; >= 1.5x faster;
  ecospy without a writer shown beside) and against the hand fmpy loop bench/_plain_loop.py
  (>= 4x faster); the fixed cost, ``lvca run --t-end 0.01``, against ``python -c "import
  numpy"`` (<= 1.5x); the marginal cost, (run of 30 s - run of 0.01 s) / (30 000 - 10) steps
  with signals.csv written (<= 4 us); ``lvca run RUN/replay.toml`` against its run (<= 1x).
- ``fleet1000``: ``lvca new random --robots 1000 --arena 63``, h = 10 ms, 10 s simulated,
  default settings: wall <= 8 s, peak RSS <= 1 GiB. ``fleet10k``: ``--robots 10000 --arena
  200``, 2 s simulated, LVCA and ``method = "orca"``: wall <= 60 s, peak RSS <= 4 GiB each.
- ``kernel``: one ``lvca.lvca_filter`` call from Python on bench_lvca.py's crowd (1 robot per
  4 m^2), its method (best of batches), n = 100, 1000, 10^4: <= 18 us, 0.3 ms, 3.5 ms.
- ``rvo2``: ORCA with RVO2's neighbour semantics against Python-RVO2 with its state set and
  read, n = 100, 1000, 10^4 (ours <= RVO2's): from bench/bench_orca.py's ``rvo2_timings(quick)``
  ({n: (ours, rvo2)} in s per call, or a str saying why not) when it has one, else measured
  here with bench/rvo2_build.py's ``python_rvo2()`` and bench_orca's ``RULE`` and ``crowd``
  (its method) when they exist, else skipped, saying why.

Whole processes run as a user's would, with warm bytecode: Python caches it
(PYTHONDONTWRITEBYTECODE unset, PYTHONPYCACHEPREFIX in the temporary folder), after one
unmeasured run of each command (of a 16-robot fleet for the fleets, which warms the same
code). Each command is repeated R times (default 5, 3 with --quick; fleets at most 3 times,
10^4 once), alternated, and the median is taken. Every child runs with the tree first on its
path, its caches (``XDG_CACHE_HOME``, ``LVCA_CACHE_DIR``, ``TMPDIR``) in the temporary folder,
so nothing is written outside it. Limits: a child whose target is a time is stopped after 3 x
that time (the paper's runs, whose targets are ratios, after 3 x their simulated time) and
reported MISS with its time; a fleet's address space is capped at 2 x its memory target (a run
that needs more fails with a MemoryError: MISS).

The table gives medians of wall time; its notes add the ratio of the best runs and of the CPU
times (user + system, which a loaded machine changes least), and whether the hand loop's and
the replay's signals.csv hold the same numbers as lvca run's. ecospy's CSV writer prints 6
decimals, lvca run's 17 significant digits: ecospy writes fewer bytes for the same rows.

--quick (about 2 minutes): the paper at 10 s simulated (the marginal cost over 10 000 - 10
steps), 3 repeats, fleets once, no 10^4, the kernel's shorter budget. The machine is shared:
compare ratios taken in one run.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import re
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

sys.dont_write_bytecode = True  # this process writes nothing into the tree
ROOT = Path(__file__).resolve().parent.parent
BENCH = Path(__file__).resolve().parent
sys.path[:0] = [str(ROOT), str(BENCH)]  # the kernel and rvo2 groups import this tree's lvca and benches
PAPER = ROOT / "scenarios" / "paper_four_robots.toml"
PLAIN_LOOP = BENCH / "_plain_loop.py"
GROUPS = ("paper", "fleet1000", "fleet10k", "kernel", "rvo2")
GIB = 2.0 ** 30

#: ecospy on an exported package, as a whole process: argv = SSP, h (s), steps, CSV file or "-"
#: (no writer). The CSV holds what signals.csv holds: each plant's ports, the commands, v_new, force.
ECOSPY_CHILD = """\
import sys
from orchestrator.ssp import load_ecospy
ecospy = load_ecospy()
ssp, h, steps, csv, robots = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5:]
with ecospy.EcosSimulation(step_size=h, ssp_path=ssp) as sim:
    if csv != "-":
        ids = []
        for i, r in enumerate(robots, 1):
            ids += [f"{r}::{s}" for s in ("x", "y", "theta", "v", "omega", "v_ref", "omega_ref")]
            ids += [f"operators::robot{i}.v_ref", f"operators::robot{i}.omega_ref",
                    f"lvca::robot{i}.v_new", f"lvca::robot{i}.force"]
        sim.add_csv_writer(csv, identifiers=ids)
    sim.init(parameter_set="initialValues")
    sim.step(steps)
    sim.terminate()
"""


# ---- verdicts and the table -------------------------------------------------------------------

def verdict(figure: float | None, op: str, limit: float) -> str:
    """PASS when ``figure op limit`` holds (op is ">=" or "<="), else MISS (also for no figure:
    a run that failed or was stopped)."""
    if op not in (">=", "<="):
        raise ValueError(f"verdict: op must be '>=' or '<=', not {op!r}")
    if figure is None or not math.isfinite(figure):
        return "MISS"
    return "PASS" if (figure >= limit if op == ">=" else figure <= limit) else "MISS"


def fmt_time(seconds: float | None) -> str:
    """A duration in s, in the unit that reads best (us, ms or s)."""
    if seconds is None or not math.isfinite(seconds):
        return "-"
    if abs(seconds) < 1e-3:
        return f"{seconds * 1e6:.2f} us"
    if abs(seconds) < 1.0:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds:.2f} s"


def fmt_bytes(size: float | None) -> str:
    """A size in bytes, as MiB or GiB."""
    if size is None:
        return "-"
    return f"{size / GIB:.2f} GiB" if size >= GIB else f"{size / 2 ** 20:.0f} MiB"


@dataclass
class Row:
    """One target: the measured figure and its baseline (in ``unit``: "s" or "B"), the ratio
    measured / baseline (or baseline / measured when ``speedup``: "x faster"), compared with
    ``limit`` by ``op``. For an absolute target the baseline is the target itself."""
    group: str
    name: str
    measured: float | None
    baseline_name: str
    baseline: float | None
    op: str
    limit: float
    unit: str = "s"
    speedup: bool = False
    note: str = ""
    skipped: bool = False
    at_least: float | None = None  # when the run did not complete: the figure it had reached
    ratio: float | None = field(default=None)
    verdict: str = field(default="")

    def __post_init__(self):
        if self.skipped or (self.measured is not None and self.baseline is None and self.baseline_name):
            self.verdict = "SKIP"  # skipped, or no baseline to compare with (its note says why)
            return
        if self.measured is not None and self.baseline:
            self.ratio = self.baseline / self.measured if self.speedup else self.measured / self.baseline
        self.verdict = verdict(self.ratio, self.op, self.limit)


def _figure(value: float | None, unit: str) -> str:
    return fmt_bytes(value) if unit == "B" else fmt_time(value)


def format_table(rows: list[Row]) -> str:
    """The rows as a table a person reads at a glance, notes below it."""
    head = ("target", "measured", "baseline", "ratio", "needed", "verdict")
    lines = []
    for r in rows:
        ratio = "-" if r.ratio is None else f"{r.ratio:.2f}x"
        if r.speedup:
            ratio += " faster" if r.ratio is not None else ""
        target = f"{r.op} {r.limit:g}x" + (" faster" if r.speedup else "")
        if r.measured is not None:
            measured = _figure(r.measured, r.unit)
        elif r.at_least is not None:
            measured = f">= {_figure(r.at_least, r.unit)}"
        else:
            measured = "skipped" if r.skipped else "failed"
        baseline = f"{r.baseline_name} {_figure(r.baseline, r.unit)}" if r.baseline_name else "-"
        lines.append((r.name, measured, baseline, ratio, target, r.verdict))
    widths = [max(len(x[i]) for x in [head, *lines]) for i in range(len(head))]
    out = ["  ".join(c.ljust(w) for c, w in zip(head, widths)).rstrip(),
           "  ".join("-" * w for w in widths)]
    out += ["  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip() for line in lines]
    notes = [f"  {r.name}: {r.note}" for r in rows if r.note]
    if notes:
        out += ["", "notes:", *notes]
    return "\n".join(out)


# ---- whole processes ---------------------------------------------------------------------------

@dataclass
class Child:
    """One whole process: wall time and CPU time (user + system) in s, peak RSS (bytes), whether
    it succeeded, and why not."""
    wall: float
    rss: int
    ok: bool
    stopped: bool = False
    error: str = ""
    cpu: float = 0.0


def child_env(tmp: Path) -> dict[str, str]:
    """The children's environment: bytecode cached (in ``tmp``), the tree first on the path,
    every cache and temporary file in ``tmp``."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    for sub in ("pycache", "cache", "tmp"):
        (tmp / sub).mkdir(exist_ok=True)
    path = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return {**env, "PYTHONPYCACHEPREFIX": str(tmp / "pycache"), "PYTHONPATH": path, "PYTHONWARNINGS": "ignore",
            "XDG_CACHE_HOME": str(tmp / "cache"), "LVCA_CACHE_DIR": str(tmp / "cache" / "braking"),
            "TMPDIR": str(tmp / "tmp")}


def run_child(cmd: list[str], env: dict[str, str], cwd: Path, timeout: float,
              address_space: float | None = None) -> Child:
    """Run ``cmd`` to its end, or stop it (its whole process group) after ``timeout`` s; with
    ``address_space`` (bytes) its virtual memory is capped there. Its wall time and peak RSS."""
    log = cwd / f"stderr-{os.getpid()}-{time.monotonic_ns()}.txt"
    with open(log, "wb") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=err,
                                start_new_session=True)
        if address_space:  # set from here: a preexec_fn is unsafe beside the timer threads
            try:
                resource.prlimit(proc.pid, resource.RLIMIT_AS, (int(address_space), int(address_space)))
            except ProcessLookupError:  # it has ended already: wait4 tells how
                pass
        stopped = threading.Event()

        def stop():
            stopped.set()
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass

        timer = threading.Timer(timeout, stop)
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            timer.cancel()
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
    text = log.read_text(errors="replace").strip().splitlines()
    log.unlink()
    rss = usage.ru_maxrss * 1024  # KiB on Linux
    cpu = usage.ru_utime + usage.ru_stime
    if stopped.is_set() and os.WIFSIGNALED(status):
        return Child(wall, rss, False, True, f"stopped after {timeout:.0f} s", cpu)
    if proc.returncode != 0:
        last = next((line for line in reversed(text) if line.strip()), "")
        memory = any("MemoryError" in line or "Unable to allocate" in line for line in text)
        why = "out of the address-space cap (MemoryError)" if memory else f"exit {proc.returncode}"
        return Child(wall, rss, False, False, f"{why} after {wall:.1f} s: {last[:160]}", cpu)
    return Child(wall, rss, True, cpu=cpu)


class Runner:
    """Runs the named commands: once each unmeasured, then ``repeat`` times alternated."""

    def __init__(self, tmp: Path, variant: str = "paper"):
        self.tmp, self.variant = tmp, variant  # the paper group's filter.variant
        self.env = child_env(tmp)
        self.raw: dict[str, list[dict]] = {}

    def once(self, cmd: list[str], timeout: float, address_space: float | None = None) -> Child:
        return run_child(cmd, self.env, self.tmp, timeout, address_space)

    def measure(self, commands: dict[str, tuple[list[str], float]], repeat: int, before=None,
                warm: dict[str, list[str]] | None = None, address_space: dict[str, float] | None = None
                ) -> dict[str, list[Child]]:
        """``commands``: name -> (argv, timeout s). ``warm``: name -> the argv of its warm-up run
        (default: the command itself). ``before(name)`` runs before each measured run (outside
        the timing). A command stopped or failed once is not repeated."""
        caps = address_space or {}
        for name, (cmd, timeout) in commands.items():
            w = self.once((warm or {}).get(name, cmd), timeout, caps.get(name))
            if not w.ok:
                print(f"    warm-up of {name} did not succeed: {w.error}", flush=True)
        runs: dict[str, list[Child]] = {name: [] for name in commands}
        for _ in range(repeat):
            for name, (cmd, timeout) in commands.items():
                if runs[name] and not runs[name][-1].ok:
                    continue
                if before:
                    before(name)
                runs[name].append(self.once(cmd, timeout, caps.get(name)))
        for name, rs in runs.items():
            self.raw[name] = [asdict(c) for c in rs]
            walls = [c.wall for c in rs if c.ok]
            cpus = [c.cpu for c in rs if c.ok]
            shown = (f"median {fmt_time(statistics.median(walls))} of {len(walls)} "
                     f"({fmt_time(min(walls))} .. {fmt_time(max(walls))}), CPU median "
                     f"{fmt_time(statistics.median(cpus))}, peak RSS {fmt_bytes(max(c.rss for c in rs))}"
                     if walls else "")
            failed = next((c.error for c in rs if not c.ok), "")
            print(f"    {name}: {shown}{'; ' if shown and failed else ''}{failed}", flush=True)
        return runs


def median_wall(runs: list[Child]) -> float | None:
    """Median wall time of the runs that succeeded, or None when one did not."""
    if not runs or not all(c.ok for c in runs):
        return None
    return statistics.median(c.wall for c in runs)


def best_ratio(a: list[Child], b: list[Child]) -> str:
    """A / B of the best wall times (the least disturbed on a shared machine) and of the median
    CPU times (user + system: what the load on the machine changes least)."""
    if not (a and b and all(c.ok for c in a + b)):
        return ""
    best = min(c.wall for c in a) / min(c.wall for c in b)
    cpu = statistics.median(c.cpu for c in a) / statistics.median(c.cpu for c in b)
    return f"best runs {best:.2f}x, CPU {cpu:.2f}x"


def notes(*parts: str) -> str:
    return "; ".join(p for p in parts if p)


def incomplete_at(runs: list[Child]) -> float | None:
    """The wall time (s) of a run that was stopped or failed, if one was: the least its time would be."""
    return next((c.wall for c in runs if not c.ok), None)


def failure(runs: list[Child]) -> str:
    return next((c.error for c in runs if not c.ok), "")


def lvca(*args: str) -> list[str]:
    """``lvca ARGS`` from this tree (the console script would run the installed package)."""
    return [sys.executable, "-m", "orchestrator.cli", *args]


# ---- the groups ------------------------------------------------------------------------------------

def paper_group(runner: Runner, repeat: int, quick: bool) -> list[Row]:
    tmp, h = runner.tmp, 0.001
    t_end = 10.0 if quick else 30.0
    steps, short_steps = round(t_end / h), round(0.01 / h)
    scenario = tmp / "paper.toml"
    text = PAPER.read_text(encoding="utf-8").replace('"{fmus}', f'"{ROOT / "fmus"}')
    scenario.write_text(re.sub(r'(?m)^variant = "\w+"', f'variant = "{runner.variant}"', text), encoding="utf-8")
    timeout = 3 * t_end
    print(f"paper: h = 1 ms, {t_end:g} s simulated, variant {runner.variant!r}, {repeat} runs each", flush=True)

    run_args = ["run", str(scenario), "--step", str(h), "--quiet", "--out"]
    ref = tmp / "paper-ref"  # the run whose commands the package and the replay replay (not timed)
    first = runner.once(lvca(*run_args, str(ref), "--t-end", str(t_end)), 600)
    if not first.ok:
        raise RuntimeError(f"lvca run of the paper scenario failed: {first.error}")
    ssp = tmp / "paper.ssp"
    export = runner.once(lvca("export", str(scenario), "--ssp", str(ssp), "--commands", str(ref), "--step", str(h),
                              "--t-end", str(t_end)), 600)
    robots = re.findall(r'(?m)^name = "(robot\d+)"', text)
    out = {name: tmp / f"out-{i}" for i, name in enumerate(("lvca run", "lvca run 0.01 s", "replay", "plain"))}
    commands = {
        "lvca run": (lvca(*run_args, str(out["lvca run"]), "--t-end", str(t_end)), timeout),
        "lvca run 0.01 s": (lvca(*run_args, str(out["lvca run 0.01 s"]), "--t-end", "0.01"), timeout),
        "replay": (lvca("run", str(ref / "replay.toml"), "--quiet", "--out", str(out["replay"])), timeout),
        "plain fmpy loop": ([sys.executable, str(PLAIN_LOOP), str(scenario), "--step", str(h), "--t-end",
                             str(t_end), "--out", str(out["plain"])], timeout),
        "import numpy": ([sys.executable, "-c", "import numpy"], timeout),
    }
    if export.ok:
        eco = [sys.executable, "-c", ECOSPY_CHILD, str(ssp), str(h), str(steps)]
        commands["ecospy"] = (eco + [str(tmp / "ecospy.csv")] + robots, timeout)
        commands["ecospy, no writer"] = (eco + ["-"] + robots, timeout)
    else:
        print(f"    lvca export --ssp failed: {export.error}", flush=True)

    def fresh(name):  # each run into a new folder, cleared outside the timing
        if name in out:
            shutil.rmtree(out[name], ignore_errors=True)

    runs = runner.measure(commands, repeat, before=fresh)
    med = {name: median_wall(rs) for name, rs in runs.items()}
    run, short = med["lvca run"], med["lvca run 0.01 s"]
    span = f"{t_end:g} s"
    eco_note = "" if export.ok else f"lvca export --ssp failed: {export.error}"
    eco_free = med.get("ecospy, no writer")
    if eco_free:
        eco_note = f"ecospy without a writer {fmt_time(eco_free)}" + (f" ({eco_free / run:.2f}x)" if run else "")
    r = runs
    same_plain = same_rows(out["lvca run"], out["plain"], "the hand loop's")
    same_replay = same_rows(out["lvca run"], out["replay"], "the replay's")
    eco = r.get("ecospy", [])
    marginal = (run - short) / (steps - short_steps) if run and short else None
    best_marginal = ""
    if marginal is not None:
        best = (min(c.wall for c in r["lvca run"]) - min(c.wall for c in r["lvca run 0.01 s"])) / (steps - short_steps)
        cpu = (statistics.median(c.cpu for c in r["lvca run"]) - statistics.median(c.cpu for c in r["lvca run 0.01 s"]))
        best_marginal = f"best runs {fmt_time(best)}, CPU {fmt_time(cpu / (steps - short_steps))}"
    return [
        Row("paper", f"paper {span}: lvca run vs ecospy", run, "ecospy", med.get("ecospy"), ">=", 1.5, speedup=True,
            at_least=incomplete_at(r["lvca run"]),
            note=notes(failure(r["lvca run"]), failure(eco), best_ratio(eco, r["lvca run"]), eco_note)),
        Row("paper", f"paper {span}: lvca run vs hand fmpy loop", run, "plain", med["plain fmpy loop"], ">=", 4.0,
            speedup=True, at_least=incomplete_at(r["lvca run"]),
            note=notes(failure(r["plain fmpy loop"]), best_ratio(r["plain fmpy loop"], r["lvca run"]), same_plain)),
        Row("paper", "paper: fixed cost (--t-end 0.01)", short, "import numpy", med["import numpy"], "<=", 1.5,
            at_least=incomplete_at(r["lvca run 0.01 s"]),
            note=notes(failure(r["lvca run 0.01 s"]), best_ratio(r["lvca run 0.01 s"], r["import numpy"]))),
        Row("paper", f"paper: marginal per step ({span} - 0.01 s)", marginal, "target", 4e-6, "<=", 1.0,
            note=notes(f"over {steps - short_steps} steps, signals.csv written", best_marginal)),
        Row("paper", f"paper {span}: replay.toml vs its run", med["replay"], "run", run, "<=", 1.0,
            at_least=incomplete_at(r["replay"]),
            note=notes(failure(r["replay"]), best_ratio(r["replay"], r["lvca run"]), same_replay)),
    ]


def same_rows(a: Path, b: Path, label: str) -> str:
    """Whether the signals.csv of run folders ``a`` and ``b`` hold the same numbers (the two programs
    computed the same thing, or their comparison means little)."""
    import numpy as np

    try:
        x, y = (np.loadtxt(d / "signals.csv", delimiter=",", skiprows=1) for d in (a, b))
    except (OSError, ValueError) as error:
        return f"{label} rows not compared ({error})"
    return f"{label} rows {'equal' if x.shape == y.shape and np.array_equal(x, y) else 'DIFFER'}"


def fleet_scenario(runner: Runner, robots: int, arena: float, name: str) -> Path:
    """``lvca new random --robots N --arena A -o TMP/NAME.toml`` (not timed)."""
    path = runner.tmp / f"{name}.toml"
    made = runner.once(lvca("new", "random", "--robots", str(robots), "--arena", str(arena), "-o", str(path),
                            "--force"), 900)
    if not made.ok:
        raise RuntimeError(f"lvca new random --robots {robots} failed: {made.error}")
    return path


def with_method(path: Path, method: str) -> Path:
    """A copy of the scenario ``path`` (written by ``lvca new``) with ``filter.method = method``."""
    text = path.read_text(encoding="utf-8")
    changed, count = re.subn(r'(?m)^method = "lvca"', f'method = "{method}"', text, count=1)
    if count != 1:
        raise RuntimeError(f"{path}: no line 'method = \"lvca\"' to change to {method!r}")
    out = path.with_name(f"{path.stem}-{method}.toml")
    out.write_text(changed, encoding="utf-8")
    return out


def fleet_rows(runner: Runner, label: str, cases: list[tuple[str, Path, Path]], h: float, t_end: float,
               wall_target: float, memory_target: float, repeat: int) -> list[Row]:
    """Each case: (name, scenario, a 16-robot scenario of the same filter for the warm-up)."""
    timeout, cap = 3 * wall_target, 2 * memory_target
    commands, warm = {}, {}
    for name, path, small in cases:
        args = ["--step", str(h), "--quiet", "--out", str(runner.tmp / f"out-{name}")]
        commands[name] = (lvca("run", str(path), "--t-end", str(t_end), *args), timeout)
        warm[name] = lvca("run", str(small), "--t-end", str(10 * h), *args)

    def fresh(name):
        shutil.rmtree(runner.tmp / f"out-{name}", ignore_errors=True)

    runs = runner.measure(commands, repeat, before=fresh, warm=warm, address_space={n: cap for n in commands})
    rows = []
    for name, _, _ in cases:
        rs = runs[name]
        wall = median_wall(rs)
        why = failure(rs)
        peak = max(c.rss for c in rs) if rs else None
        rows.append(Row(label, f"{name}: wall", wall, "target", wall_target, "<=", 1.0, at_least=incomplete_at(rs),
                        note=why or f"h = {h * 1e3:g} ms, {t_end:g} s simulated"))
        rows.append(Row(label, f"{name}: peak RSS", peak if wall is not None else None, "target", memory_target,
                        "<=", 1.0, unit="B", at_least=peak if wall is None else None,
                        note="the run did not complete: its peak when it ended" if wall is None else ""))
    return rows


def fleet1000_group(runner: Runner, repeat: int, quick: bool) -> list[Row]:
    print("fleet1000: 1000 robots, arena 63 m, h = 10 ms, 10 s simulated, default settings", flush=True)
    path = fleet_scenario(runner, 1000, 63, "random1000")
    small = fleet_scenario(runner, 16, 8, "random16")
    return fleet_rows(runner, "fleet1000", [("1000 robots", path, small)], 0.01, 10.0, 8.0, 1 * GIB,
                      1 if quick else min(repeat, 3))


def fleet10k_group(runner: Runner, repeat: int, quick: bool) -> list[Row]:
    print("fleet10k: 10^4 robots, arena 200 m, h = 10 ms, 2 s simulated, lvca and orca", flush=True)
    big, small = fleet_scenario(runner, 10000, 200, "random10k"), fleet_scenario(runner, 16, 8, "random16")
    cases = [("10^4 robots, lvca", big, small),
             ("10^4 robots, orca", with_method(big, "orca"), with_method(small, "orca"))]
    return fleet_rows(runner, "fleet10k", cases, 0.01, 2.0, 60.0, 4 * GIB, 1)


KERNEL_TARGETS_S = {100: 18e-6, 1000: 0.3e-3, 10000: 3.5e-3}


def kernel_group(runner: Runner, repeat: int, quick: bool) -> list[Row]:
    """In this process, bench_lvca.py's method: best seconds per call over batches."""
    import lvca as kernel
    from bench_lvca import crowd, per_call

    print("kernel: lvca.lvca_filter from Python, bench_lvca.py's crowd", flush=True)
    rows = []
    for n, target in KERNEL_TARGETS_S.items():
        best, median = per_call(kernel.lvca_filter, crowd(n), 0.2 if quick else 1.0)
        print(f"    n = {n}: best {fmt_time(best)}, median {fmt_time(median)}", flush=True)
        runner.raw[f"kernel n={n}"] = [{"best": best, "median": median}]
        rows.append(Row("kernel", f"kernel n = {n}", best, "target", target, "<=", 1.0,
                        note=f"median {fmt_time(median)}" if n == 10000 else ""))
    return rows


RVO2_SIZES = (100, 1000, 10000)


def rvo2_measured(quick: bool) -> dict[int, tuple[float, float]] | str:
    """bench_orca.py's method where it has no ``rvo2_timings``: best s per call of ours
    (``orca_velocities(..., **bench_orca.RULE)``) and of Python-RVO2 (``rvo2_build.python_rvo2()``)
    with every agent's position, velocity and preferred velocity set, doStep, velocities read."""
    import numpy as np

    import bench_orca
    from bench_lvca import per_call
    from lvca import orca
    from rvo2_build import python_rvo2

    rule, rvo2 = bench_orca.RULE, python_rvo2()
    if rvo2 is None:
        return "Python-RVO2 could not be built (bench/rvo2_build.py says why above)"
    figures = {}
    for n in RVO2_SIZES:
        args = bench_orca.crowd(n)
        pos, vel, pref, r, vm, tau, dt = args
        sim = rvo2.PyRVOSimulator(dt, rule["neighbor_dist"], rule["max_neighbors"], tau, tau, r, vm)
        state = list(zip(pos.tolist(), vel.tolist(), pref.tolist()))
        for p, _, _ in state:
            sim.addAgent(tuple(p))

        def theirs():
            for i, (p, v, w) in enumerate(state):
                sim.setAgentPosition(i, tuple(p))
                sim.setAgentVelocity(i, tuple(v))
                sim.setAgentPrefVelocity(i, tuple(w))
            sim.doStep()
            return np.array([sim.getAgentVelocity(i) for i in range(n)])

        budget = 0.3 if quick else 1.0
        figures[n] = (per_call(lambda *a: orca.orca_velocities(*a, **rule), args, budget)[0],
                      per_call(theirs, (), budget)[0])
    return figures


def rvo2_group(runner: Runner, repeat: int, quick: bool) -> list[Row]:
    """bench_orca.rvo2_timings(quick) when it exists ({n: (ours, rvo2)} s per call, or a str saying
    why not), else rvo2_measured(quick) when bench/rvo2_build.py is there, else skipped."""
    print("rvo2: ORCA (RVO2 semantics) vs Python-RVO2, state set and read", flush=True)
    result: dict | str = {}
    try:
        import bench_orca
        if hasattr(bench_orca, "rvo2_timings"):
            result = bench_orca.rvo2_timings(quick)
        elif (BENCH / "rvo2_build.py").is_file() and hasattr(bench_orca, "RULE"):
            result = rvo2_measured(quick)
        else:
            result = "no RVO2 comparison in this tree (bench_orca.rvo2_timings, bench/rvo2_build.py)"
    except Exception as error:  # another helper's bench: its failure is reported, not raised
        result = f"the RVO2 comparison failed: {type(error).__name__}: {error}"
    reason = result if isinstance(result, str) else ""
    if reason:
        print(f"    skipped: {reason}", flush=True)
    rows = []
    for n in RVO2_SIZES:
        ours, rvo2 = (None, None) if reason else result.get(n, (None, None))
        if not reason:
            print(f"    n = {n}: ours {fmt_time(ours)}, RVO2 {fmt_time(rvo2)}", flush=True)
        runner.raw[f"rvo2 n={n}"] = [{"ours": ours, "rvo2": rvo2}]
        rows.append(Row("rvo2", f"ORCA vs RVO2 n = {n}", ours, "RVO2" if rvo2 else "", rvo2, "<=", 1.0,
                        skipped=bool(reason), note=(reason if n == 100 else "") if reason else
                        ("" if ours is not None else "no figure for this n")))
    return rows


RUNNERS = {"paper": paper_group, "fleet1000": fleet1000_group, "fleet10k": fleet10k_group,
           "kernel": kernel_group, "rvo2": rvo2_group}


def parse_only(text: str | None, quick: bool) -> list[str]:
    """The groups to run: ``--only`` (comma-separated names), else all (without fleet10k
    when quick)."""
    if not text:
        return [g for g in GROUPS if not (quick and g == "fleet10k")]
    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [t for t in names if t not in GROUPS]
    if unknown:
        raise ValueError(f"--only {text!r}: unknown group(s) {unknown}; choose from {', '.join(GROUPS)}")
    return names


def git_commit() -> str:
    done = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=30)
    return done.stdout.strip()


def summary_line(rows: list[Row]) -> str:
    """How many targets were met, of those not skipped, and how many were skipped."""
    passed, skipped = (sum(r.verdict == v for r in rows) for v in ("PASS", "SKIP"))
    return f"{passed} of {len(rows) - skipped} targets met" + (f", {skipped} skipped" if skipped else "")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="groups: " + ", ".join(GROUPS) + " (see the module docstring)")
    p.add_argument("--quick", action="store_true", help="about 2 minutes: shorter runs, fewer repeats, no 10^4")
    p.add_argument("--repeat", type=int, help="measured runs per command (default 5, 3 with --quick)")
    p.add_argument("--only", metavar="GROUP,...", help=f"run only these groups ({', '.join(GROUPS)})")
    p.add_argument("--json", metavar="FILE", help="also write the figures to FILE as JSON")
    p.add_argument("--variant", choices=("paper", "safe"), default="paper",
                   help="filter.variant of the paper group's scenario (default paper: what the hand loop computes)")
    args = p.parse_args(argv)
    try:
        groups = parse_only(args.only, args.quick)
    except ValueError as error:
        p.error(str(error))
    if args.repeat is not None and args.repeat < 1:
        p.error(f"--repeat {args.repeat}: give at least 1")
    repeat = args.repeat or (3 if args.quick else 5)
    started, load_at_start = time.time(), os.getloadavg()
    rows: list[Row] = []
    with tempfile.TemporaryDirectory(prefix="bench_targets-") as tmp:
        runner = Runner(Path(tmp), args.variant)
        for group in groups:
            try:
                rows += RUNNERS[group](runner, repeat, args.quick)
            except RuntimeError as error:  # a set-up step failed: the group's targets are missed
                print(f"    {group}: {error}", flush=True)
                rows.append(Row(group, f"{group}: set-up", None, "", None, "<=", 1.0, note=str(error)))
        raw = runner.raw
    load = (load_at_start, os.getloadavg())
    print(f"\nissue 22's targets ({'quick' if args.quick else 'full'}, {repeat} runs each, medians; "
          f"{time.time() - started:.0f} s; load average {load[0][0]:.1f} at the start, {load[1][0]:.1f} at the end, "
          f"{os.cpu_count()} CPUs)\n")
    print(format_table(rows))
    print("\n" + summary_line(rows))
    if args.json:
        doc = {"commit": git_commit(), "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)),
               "quick": args.quick, "repeat": repeat, "groups": groups, "variant": args.variant,
               "python": sys.version.split()[0], "machine": platform.platform(), "cpus": os.cpu_count(),
               "load_average": load, "targets": [asdict(r) for r in rows], "runs": raw}
        Path(args.json).write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
