"""One scenario, several avoidance methods: the paper's claims as numbers.

:func:`compare_methods` runs a scenario once per method (``lvca``, ``orca``,
``nh-orca``, ``none``) on identical operators and plants, writes each run folder under
``OUT/<method>/``, a table ``OUT/comparison.md`` and a figure
``OUT/comparison.png`` (the trajectories per method over the static obstacles, and how
far each method moved omega away from the command). With obstacles the table has two more
columns: the obstacle contact events and the closest footprint clearance.

Two figures say how much a method changes the command (docs/delays.md, "Transparency"):
the *filter's own* change, its output against the command it received (summary.json's
``filter_transparency``: 0 for LVCA's ω whatever the delays), and the *end-to-end* one,
what the plant applied against what the operator commanded (``transparency``), which with
a network link or a transport delay holds the delay's part as well.
"""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from .errors import LVCAError
from .run import run_to_folder
from .load import load_scenario

METHODS = ("lvca", "orca", "nh-orca", "none")

def _own(key: str):
    """The filter's own figure ``key`` of a summary (None for a summary from before it)."""
    return lambda s: (s.get("filter_transparency") or {}).get(key)


#: (key of comparison.json, unit, function of a summary) per column of the table. The
#: "ω dev." and "v dev." columns are end to end (applied against commanded: with the
#: delays' part), the "filter's own" ones the filter against the command it received.
COLUMNS = (
    ("overlap events", "", lambda s: s["footprint_overlaps"]["events"]),
    ("deepest overlap", "m", lambda s: s["footprint_overlaps"]["max_depth"]),
    ("min separation", "m", lambda s: s["min_separation"]),
    ("filter's own ω dev. RMS", "rad/s", _own("omega_rms")),
    ("filter's own ω dev. max", "rad/s", _own("omega_max")),
    ("filter's own v dev. RMS", "m/s", _own("v_rms")),
    ("filter's own v dev. max", "m/s", _own("v_max")),
    ("ω dev. RMS", "rad/s", lambda s: s["transparency"]["omega_rms"]),
    ("ω dev. max", "rad/s", lambda s: s["transparency"]["omega_max"]),
    ("v dev. RMS", "m/s", lambda s: s["transparency"]["v_rms"]),
    ("v dev. max", "m/s", lambda s: s["transparency"]["v_max"]),
    ("arrived", "", lambda s: sum(r.get("completion_time") is not None for r in s["robots"].values())),
    ("mean completion", "s", lambda s: _mean_completion(s)),
    ("mean force", "N", lambda s: s["force"]["mean_abs"]),
    ("peak force", "N", lambda s: s["force"]["peak_abs"]),
)


#: The columns of a scenario with static obstacles, after those of :data:`COLUMNS`.
OBSTACLE_COLUMNS = (
    ("obstacle contacts", "", lambda s: s["obstacles"]["contacts"]["events"]),
    ("min obstacle clearance", "m", lambda s: s["obstacles"]["min_clearance"]),
)


#: comparison.md's heading of a column whose key alone does not say what it compares
HEADINGS = {"ω dev. RMS": "end-to-end ω dev. RMS", "ω dev. max": "end-to-end ω dev. max",
            "v dev. RMS": "end-to-end v dev. RMS", "v dev. max": "end-to-end v dev. max"}


def columns(summaries: dict[str, dict]) -> tuple:
    """The table's columns for these summaries: the obstacle ones when they have obstacles."""
    return COLUMNS + (OBSTACLE_COLUMNS if any(s.get("obstacles") for s in summaries.values()) else ())


def _mean_completion(s: dict) -> float | None:
    times = [r["completion_time"] for r in s["robots"].values() if r.get("completion_time") is not None]
    return float(np.mean(times)) if times else None


class MethodRunError(LVCAError, RuntimeError):
    """One method's run of a comparison stopped: ``method``, ``error`` (the run's own
    exception, e.g. an FMUError naming the robot, the FMU and the FMU's log line) and
    ``folder``, which holds what the run computed."""

    def __init__(self, method: str, error: BaseException, folder: Path):
        super().__init__(f"the {method} run stopped: {error}")
        self.method, self.error, self.folder = method, error, Path(folder)


def compare_methods(scenario_path: Path, out_dir: Path, methods=METHODS, progress_factory=None) -> dict[str, dict]:
    """Run the scenario once per method; return {method: summary} and write the outputs.

    Raises
    ------
    ScenarioError
        Before any run, for an invalid scenario.
    MethodRunError
        When a method's run stops on an error (its folder is written first).
    """
    out_dir = Path(out_dir)
    summaries, scenarios = {}, {}
    for method in methods:
        scenario = load_scenario(scenario_path)
        scenario.filter = replace(scenario.filter, method=method)
        scenarios[method] = scenario
        result, summaries[method] = run_to_folder(
            scenario, out_dir / method, progress=progress_factory(method, scenario) if progress_factory else None)
        if result.error is not None:
            raise MethodRunError(method, result.error, out_dir / method) from result.error
    (out_dir / "comparison.md").write_text(format_table(summaries) + "\n", encoding="utf-8")
    table = {m: {h: f(s) for h, _, f in columns(summaries)} for m, s in summaries.items()}
    if "orca" in table:  # the neighbour rule ORCA ran with (docs/baselines.md)
        table["orca"].update(orca_rule(scenarios["orca"]))
    (out_dir / "comparison.json").write_text(json.dumps(table, indent=2), encoding="utf-8")
    plot_comparison(out_dir, list(methods), scenarios)
    return summaries


def orca_rule(scenario) -> dict:
    """``orca_neighbor_dist`` (m, or "all") and ``orca_max_neighbors`` (or "all") of a scenario's ORCA."""
    dist, count = scenario.filter.orca_neighbours([r.safety_radius for r in scenario.robots],
                                                  [r.v_max for r in scenario.robots])
    return {"orca_neighbor_dist": "all" if dist == float("inf") else dist,
            "orca_max_neighbors": "all" if count is None else count}


def format_table(summaries: dict[str, dict]) -> str:
    """A Markdown table, one row per method."""
    cols = columns(summaries)
    head = "| method | " + " | ".join(f"{HEADINGS.get(h, h)} [{u}]" if u else h for h, u, _ in cols) + " |"
    rule = "|---|" + "---:|" * len(cols)
    rows = []
    for method, s in summaries.items():
        cells = []
        for _, _, f in cols:
            v = f(s)
            cells.append("–" if v is None else (f"{v:d}" if isinstance(v, int) else f"{v:.3g}"))
        rows.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join([head, rule, *rows])


def filter_change(sig: dict, scenario, names: list[str]) -> np.ndarray | None:
    """max over robots of |ω_filter − ω_in| (rad/s) at each row of the signals ``sig``: the
    filter's output against the command it received (the operator's, or at filter site
    "robot" what the command channel delivered, replayed as the summary does); None when the
    rows skip steps, so the channels cannot be replayed on them."""
    from .transparency import FilterInput

    v_ref = np.column_stack([sig[f"{n}.v_ref"] for n in names])
    w_ref = np.column_stack([sig[f"{n}.omega_ref"] for n in names])
    got = FilterInput(scenario).take(np.asarray(sig["time"]), v_ref, w_ref)
    if got is None:
        return None
    w_filter = np.column_stack([sig[f"{n}.omega_filter"] for n in names])
    return np.max(np.abs(w_filter - got[1]), axis=1)


def _run_scenario(folder: Path, summary: dict):
    """The scenario of a run folder (its copy, anchored where the original lay, as ``lvca
    summarize`` reads it), None when it no longer loads."""
    copy = folder / "scenario.toml"
    original = Path(summary["scenario_file"]) if summary.get("scenario_file") else copy
    try:
        return load_scenario(original, check_fmus=False, text=copy.read_text(encoding="utf-8"))
    except (OSError, LVCAError):
        return None


def plot_comparison(out_dir: Path, methods: list[str], scenarios: dict | None = None) -> Path:
    """Trajectories per method (top); over time (bottom) the filter's own change of ω (solid,
    :func:`filter_change`) and the end-to-end |ω_new − ω_ref| (dashed, with the delays' part).
    ``scenarios`` are the runs' scenarios by method (read from each run's scenario.toml if not
    given)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .output import read_signals
    from .plots.colors import color_map
    from .plots.obstacles import draw_obstacles
    from .scenario.world import read_world

    runs = {m: read_signals(out_dir / m) for m in methods}
    summaries = {m: json.loads((out_dir / m / "summary.json").read_text()) for m in methods}
    names = list(summaries[methods[0]]["robots"])  # the scenario's order, which sets the colours
    colors = color_map(names)
    fig = plt.figure(figsize=(4.2 * len(methods), 7.5))
    grid = fig.add_gridspec(2, len(methods), height_ratios=[3, 1.4])
    for k, m in enumerate(methods):
        ax = fig.add_subplot(grid[0, k])
        sig = runs[m]
        draw_obstacles(ax, read_world(out_dir / m / "scenario.toml"), zorder=0.5)
        for n in names:
            ax.plot(sig[f"{n}.x"], sig[f"{n}.y"], color=colors[n], lw=1.6, label=n, gid=f"robot:{n}")
            ax.plot(sig[f"{n}.x"][0], sig[f"{n}.y"][0], "o", color=colors[n], mec="k", gid=f"robot:{n}")
        s = summaries[m]
        sep = s.get("min_separation")  # None for a single robot
        title = (f"{m}: min separation {'–' if sep is None else f'{sep:.2f}'} m,\n"
                 f"{s['footprint_overlaps']['events'] if 'footprint_overlaps' in s else 0} overlap event(s)")
        if s.get("obstacles"):
            title += f", {s['obstacles']['contacts']['events']} obstacle contact(s)"
        ax.set_title(title, fontsize=10)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("x [m]")
        if k == 0:
            ax.set_ylabel("y [m]")
            if len(names) <= 10:
                ax.legend(fontsize=8, loc="lower left")
    ax = fig.add_subplot(grid[1, :])
    for k, m in enumerate(methods):
        sig = runs[m]
        scenario = (scenarios or {}).get(m) or _run_scenario(out_dir / m, summaries[m])
        own = None if scenario is None else filter_change(sig, scenario, names)
        if own is not None:
            ax.plot(sig["time"], own, label=f"{m}: the filter's own", color=f"C{k + 4}", gid=f"filter:{m}")
        dev = np.max([np.abs(sig[f"{n}.omega_new"] - sig[f"{n}.omega_ref"]) for n in names], axis=0)
        ax.plot(sig["time"], dev, "--", lw=1.0, label=f"{m}: end to end (with the delays)", color=f"C{k + 4}",
                gid=f"end-to-end:{m}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("max over robots [rad/s]")
    ax.set_title("How much each method changes ω: |ω_filter − ω_in| (the filter's own, solid), "
                 "|ω_new − ω_ref| (end to end, dashed)", fontsize=10)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path = out_dir / "comparison.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
