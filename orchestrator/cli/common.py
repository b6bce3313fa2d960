"""What the commands share: the default scenario, the progress line of a run, a robot's plant spec,
the refusal of a scenario with live operators."""
from __future__ import annotations

import time
from pathlib import Path

from ..errors import Problem, ScenarioError
from ..progress import ProgressBar, Ticker, clock

#: the folder holding the packages: the repository root in a source checkout, site-packages when
#: installed; the shipped scenarios lie in its ``scenarios/`` either way (package data)
PROJECT = Path(__file__).resolve().parent.parent.parent
DEFAULT_SCENARIO = PROJECT / "scenarios" / "paper_four_robots.toml"


class Progress:
    """Progress of a run on stderr: simulated time, percentage, real-time factor, wall time
    elapsed and left.

    The master reports every n/200 steps; a :class:`~orchestrator.progress.Ticker` redraws
    the line every :attr:`TICK` s in between, so elapsed time, real-time factor and estimate
    move on even while a step takes long (the simulated time shown is the last reported).
    """

    #: s between redraws without a report
    TICK = 0.5

    def __init__(self, h: float, stream=None):
        self.h = h
        self.bar = ProgressBar(stream)
        self.t0 = time.perf_counter()
        self.state: tuple[int, int] | None = None  # (k, n) last reported, one assignment
        self._ticker = Ticker(self, self.TICK)

    def __call__(self, k: int, n: int) -> None:
        self.state = (k, n)
        self._draw(k, n, redraw=False)
        if k >= n:
            self._ticker.stop()

    def tick(self) -> None:
        """Redraw with the last reported step (the ticker's thread)."""
        state = self.state
        if state is not None:
            self._draw(*state, redraw=True)

    def close(self) -> None:
        """Stop redrawing and end an unfinished line (after Ctrl-C or a failure)."""
        self._ticker.stop()
        self.bar.close()

    def _draw(self, k: int, n: int, redraw: bool) -> None:
        wall = time.perf_counter() - self.t0
        rtf = k * self.h / wall if wall > 0 else float("inf")
        frac = k / n if n else 1.0
        left = "–" if k == 0 else clock(wall * (n - k) / k)
        self.bar.show(frac, f"t = {k * self.h:7.2f} / {n * self.h:.2f} s  {100 * frac:5.1f} %  "
                            f"{rtf:6.1f}x real time  {clock(wall)} elapsed, {left} left", redraw=redraw)


def plant_spec(args):
    """The robot's plant spec and the scenario's step h (s) from --scenario/--robot,
    or None for the default mapping."""
    from ..load import load_scenario

    if not args.scenario:
        return None
    scenario = load_scenario(args.scenario, check_fmus=False)
    names = scenario.robot_names
    if args.robot is None and len(names) == 1:
        return scenario.robots[0].plant, scenario.h
    for r in scenario.robots:
        if r.name == args.robot:
            return r.plant, scenario.h
    raise ScenarioError([Problem(str(args.scenario), "robots[].name", args.robot,
                                 f"no robot of this name; give --robot with one of {names}")])


def live_refusal(scenario, command: str) -> str | None:
    """Why ``lvca COMMAND`` cannot run ``scenario`` (a Scenario, or a path loaded to see): a
    robot with a live operator (``type = "live"``) is driven only by ``lvca live``; None if none.

    A path that does not load gives None: the command reports its problems itself.
    """
    from ..operators import live_robots
    from ..load import load_scenario

    if isinstance(scenario, (str, Path)):
        try:
            scenario = load_scenario(scenario, check_fmus=False)
        except Exception:
            return None
    names = live_robots(scenario)
    if not names:
        return None
    which = (f"robot {names[0]!r} of {scenario.path} has a live operator" if len(names) == 1 else
             f"robots {', '.join(map(repr, names))} of {scenario.path} have live operators")
    return (f"lvca {command}: {which} (type = \"live\"), driven by a person at an operator station: run it "
            f"with `lvca live {scenario.path}`, or run the replay.toml of a live run's folder")
