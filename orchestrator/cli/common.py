"""What the commands share: the default scenario, the progress line of a run, a robot's plant spec,
the refusal of a scenario with live operators."""
from __future__ import annotations

from pathlib import Path

from ..errors import Problem, ScenarioError

#: the folder holding the packages: the repository root in a source checkout, site-packages when
#: installed; the shipped scenarios lie in its ``scenarios/`` either way (package data)
PROJECT = Path(__file__).resolve().parent.parent.parent
DEFAULT_SCENARIO = PROJECT / "scenarios" / "paper_four_robots.toml"


def __getattr__(name: str):
    # ``Progress``, orchestrator.progress's RunProgress by the name the commands use: imported when a
    # bar is drawn, not by ``lvca run --quiet``
    if name == "Progress":
        from ..progress import RunProgress

        return RunProgress
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
