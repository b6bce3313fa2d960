"""``lvca analyze SCENARIO --haptic``: the command's haptic branch (parsed by analysis.cli)."""
from __future__ import annotations

import copy
import sys

from orchestrator.errors import LVCAError

from ..defaults import DEFAULT_SCENARIO
from ..errors import AnalysisError
from .analyse import analyse_robot
from .arms import parse_arm, parse_arm_range
from .report import render, summary
from .setup import robot_loop

__all__ = ["main"]


def analyse(scenario_path, robot: str | None, arm: str, arm_range: str | None,
            h: float | None = None) -> tuple[dict, dict, dict]:
    """(haptic.json's dict, each robot's RobotLoop, each robot's arm) of a scenario file or dict,
    at its own step or ``h`` (s)."""
    import orchestrator as oc

    scenario = oc.load_scenario(scenario_path, check_fmus=False)
    names = [robot] if robot is not None else scenario.robot_names
    doc = {"scenario": str(scenario.path), "arm_choice": arm,
           "method": "exact discrete-time loop at h (zero-order hold, whole-step delays) and the continuous "
                     "loop with e^{-sT}; docs/haptics.md",
           "units": {"k_v": "N*s/m", "delay": "s", "frequency": "Hz", "null": "unbounded"},
           "robots": {}}
    loops, arms = {}, {}
    done = {}  # robots that differ only in their name share one analysis
    for name in names:
        rl = robot_loop(scenario, name, h)
        chosen = parse_arm(arm, rl.default_arm())
        grid = parse_arm_range(arm_range, chosen) if arm_range else None
        key = repr((rl.signature(), chosen, grid))
        if key not in done:
            done[key] = analyse_robot(rl, chosen, grid)
        doc["robots"][name] = copy.deepcopy(done[key])
        loops[name], arms[name] = rl, chosen
    return doc, loops, arms


def main(args) -> int:
    """Run the haptic analysis for the parsed ``args`` of ``lvca analyze``; the exit status."""
    scenario = args.scenario or DEFAULT_SCENARIO
    try:
        if args.fmu is not None:
            raise AnalysisError("--haptic analyses a scenario's robots (their operator, delays and site): "
                                "give a SCENARIO, not --fmu")
        # parse the arm options before the (slower) scenario, so a typo is named at once
        from .arms import Arm

        probe = Arm("probe", 0.0, 0.0, 0.0)
        parse_arm(args.arm, probe)
        if args.arm_range:
            parse_arm_range(args.arm_range, probe)
        for option in ("v_max", "omega_max", "ports", "safety_radius", "footprint_radius"):
            if getattr(args, option) is not None:
                raise AnalysisError(f"--{option.replace('_', '-')} is not used by --haptic: the force loop "
                                    "does not depend on the plant (docs/haptics.md, The loop)")
        if args.param:
            raise AnalysisError("--param is not used by --haptic: the force loop does not depend on the plant")
        doc, loops, arms = analyse(scenario, args.robot, args.arm, args.arm_range, args.step)
    except LVCAError as exc:
        print(f"lvca analyze: {exc}", file=sys.stderr)
        return 2
    try:
        path = render(doc, loops, arms, args.out)
    except OSError as exc:
        print(f"lvca analyze: cannot write the haptic analysis into {str(args.out)!r}: {exc}", file=sys.stderr)
        return 1
    print(summary(doc))
    print(f"haptic analysis: {path}")
    return 0
