"""Running a scenario and writing what it computed.

:func:`simulate` builds the units of a :class:`~orchestrator.scenario.Scenario`
and runs the master; :func:`write_outputs` writes a run folder:

- ``signals.csv``: one row per communication point, ``time`` and
  ``<robot>.<signal>`` columns (see :data:`orchestrator.units.SIGNALS`);
  ``v_new`` and ``omega_new`` are exactly what the plant received;
- ``summary.json``: safety, transparency and timing figures, and the error if
  the run stopped early;
- ``scenario.toml``: a verbatim copy of the scenario;
- ``commands/<robot>.csv`` and ``replay.toml``: the operator commands of the
  run, and a scenario that replays them bit-identically.

A run that fails part-way writes all of this for the rows it computed.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import fastcall
from .fastcall import FMUFleet
from .fmu import FMUCache, FMUPlant
from .master import Master, ProgressCallback, RunResult
from .scenario import Scenario, toml_value
from .summary import summarize
from .units import SIGNALS, Bus, DelayBlock, HapticBlock, LVCABlock, ORCABlock, SourcesBlock, Unit


def build_units(scenario: Scenario, cache: FMUCache, fast: bool = True) -> tuple[list[Unit], Bus]:
    """The units of a scenario in schedule order, and their bus.

    With ``fast`` the plants are stepped together by one C call per phase
    (:mod:`orchestrator.fastcall`) where it can be compiled, else one by one.
    """
    bus = Bus(scenario.robot_names)
    robots = scenario.robots
    f = scenario.filter
    radius, v_max = [r.safety_radius for r in robots], [r.v_max for r in robots]
    if f.method == "orca":
        avoidance: Unit = ORCABlock(radius, v_max, f.tau, k_theta=f.k_theta, omega_max=f.omega_max)
    else:
        avoidance = LVCABlock(radius, v_max, f.tau, enabled=f.method == "lvca")
    units: list[Unit] = [
        SourcesBlock([r.source for r in robots], t_start=scenario.start_delay),
        avoidance,
        HapticBlock(f.k_v),
        DelayBlock(scenario.delay),
    ]
    plants = []
    for i, r in enumerate(robots):
        unzip, md = cache.get(r.plant.fmu)
        plants.append(FMUPlant(r.plant, i, unzip, md))
    lib = fastcall.library() if fast else None
    units += [FMUFleet(plants, lib)] if lib is not None else plants
    return units, bus


def simulate(scenario: Scenario, progress: ProgressCallback | None = None) -> RunResult:
    """Run a scenario from t = 0 to t_end; the result holds any error."""
    cache = FMUCache()
    try:
        units, bus = build_units(scenario, cache)
        return Master(units, bus, scenario.h).run(scenario.n_steps, progress)
    except Exception as exc:  # an FMU that cannot even be extracted or loaded
        empty = np.empty((0, len(scenario.robots), len(SIGNALS)))
        return RunResult(scenario.robot_names, scenario.h, np.empty(0), empty, scenario.n_steps, 0.0, exc)
    finally:
        cache.close()


def write_signals(path: Path, result: RunResult) -> None:
    """signals.csv with round-trip precision, so equal runs give equal files."""
    names = [f"{r}.{s}" for r in result.robot_names for s, _ in SIGNALS]
    table = np.column_stack([result.times, result.signals.reshape(len(result.times), -1)])
    np.savetxt(path, table, fmt="%.17g", delimiter=",", header=",".join(["time", *names]), comments="")


def read_signals(path: Path) -> dict[str, np.ndarray]:
    """signals.csv as a dict of column name -> array."""
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


def write_outputs(out_dir: Path, result: RunResult, scenario: Scenario) -> dict:
    """Write the run folder (see the module docstring); return the summary."""
    from .operators import write_recorded_csv

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_signals(out_dir / "signals.csv", result)
    (out_dir / "scenario.toml").write_text(scenario.text, encoding="utf-8")
    commands = out_dir / "commands"
    commands.mkdir(exist_ok=True)
    v_ref, w_ref = result.signal("v_ref"), result.signal("omega_ref")
    for i, name in enumerate(result.robot_names):
        write_recorded_csv(commands / f"{name}.csv", result.times, v_ref[:, i], w_ref[:, i])
    (out_dir / "replay.toml").write_text(replay_toml(scenario), encoding="utf-8")
    summary = summarize(result, scenario)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    return summary


def replay_toml(scenario: Scenario) -> str:
    """The scenario with each operator replaced by the commands this run recorded."""
    lines = [f"# Replays the run of {str(scenario.path)!r} from commands/<robot>.csv", ""]
    top = {
        "name": scenario.name + "_replay", "h": scenario.h, "t_end": scenario.t_end,
        "start_delay": scenario.start_delay, "delay": scenario.delay,
        "goal_tolerance": scenario.goal_tolerance,
    }
    lines += [f"{k} = {toml_value(v)}" for k, v in top.items()]
    f = scenario.filter
    lines += ["", "[filter]", f"method = {toml_value(f.method)}", f"tau = {toml_value(f.tau)}", f"k_v = {toml_value(f.k_v)}",
              f"k_theta = {toml_value(f.k_theta)}", f"omega_max = {toml_value(f.omega_max)}"]
    for r in scenario.robots:
        lines += ["", "[[robots]]", f"name = {toml_value(r.name)}", f"fmu = {toml_value(str(r.plant.fmu))}",
                  f"safety_radius = {toml_value(r.safety_radius)}", f"footprint_radius = {toml_value(r.footprint_radius)}",
                  f"v_max = {toml_value(r.v_max)}"]
        if r.goal is not None:
            lines.append(f"goal = {toml_value(list(r.goal))}")
        lines += ["[robots.parameters]"] + [f"{k} = {toml_value(v)}" for k, v in r.plant.parameters.items()]
        lines += ["[robots.ports]"]
        for role, port in r.plant.ports.items():
            scale = "" if port.scale is None else f", scale = {toml_value(port.scale)}"
            lines.append(f"{role} = {{ variable = {toml_value(port.variable)}{scale} }}")
        if "omega" not in r.plant.ports:
            lines.append("omega = false")
        lines += ["[robots.operator]", 'type = "recorded"', f"file = {toml_value(f'commands/{r.name}.csv')}",
                  'interpolation = "zoh"']
    return "\n".join(lines) + "\n"
