"""Each ``lvca`` command's one-line help and the module of ``orchestrator.cli`` that adds it, so that
``lvca -h`` lists every command and ``lvca COMMAND`` imports that command's module only."""

#: the commands in the order of ``lvca -h``: name -> (module of orchestrator.cli, help line)
COMMANDS: dict[str, tuple[str, str]] = {
    "new": ("new",
        "write a starting scenario: robots on corners, a circle, a grid or at random, each "
        "heading for the opposite point"),
    "validate": ("validate",
        "check a scenario and load its FMUs, without running it; writes nothing"),
    "run": ("run",
        "run a scenario and write a run folder"),
    "summarize": ("run",
        "rebuild a run folder's summary.json from the rows on disk (after a kill)"),
    "live": ("live",
        "drive a scenario's robots live from operator stations (browser or any client of "
        "docs/live-protocol.md), paced by the wall clock"),
    "study": ("study",
        "run a user study's trials from its protocol (docs/study.md), with people at stations or "
        "with --pilot modelled participants: lvca study PROTOCOL.toml [--out DIR] [--pilot]; lvca "
        "study report DIR writes its results"),
    "view": ("view",
        "watch a run folder (live or simulated) in the browser: arena, bars, time slider, "
        "play/pause, speed"),
    "plot": ("plot",
        "draw Figs. 9-11 and the minimum separation of a run folder as PNG, and with --animate an "
        "animated GIF"),
    "compare": ("compare",
        "run a scenario once per avoidance method and compare them"),
    "analyze": ("analyze",
        "black-box analysis of each robot's plant FMU (identified v and omega loops, saturation, "
        "lag distance, braking model, safety-radius verdict), or with --haptic the haptic force "
        "loop's stability under delay (docs/haptics.md): lvca analyze [SCENARIO [--robot R] | "
        "--fmu FMU --ports TABLE] [--out DIR]; lvca analyze SCENARIO --haptic [--robot R] [--arm "
        "A] [--arm-range SPEC] [--out DIR]"),
    "sweep": ("sweep",
        "Monte-Carlo sweep of random arenas or of your scenario, per method on Dask, resumable"),
    "regress": ("regress",
        "compare a scenario's run with its fixed-step reference, or (re)make the reference"),
    "fmu": ("fmu",
        "inspect or validate a plant FMU"),
    "export": ("export",
        "write a scenario as an SSP 1.0 package for other FMI tools (plants, the LVCA FMU, the "
        "recorded commands; open loop)"),
}
#: each command's help line, by name
HELP: dict[str, str] = {name: text for name, (_, text) in COMMANDS.items()}
