"""``lvca analyze``: parsed by ``analysis.cli``, listed here for ``lvca -h``."""
from __future__ import annotations


def add_parser(sub) -> None:
    sub.add_parser("analyze", help="black-box analysis of each robot's plant FMU (identified v and omega "
                   "loops, saturation, lag distance, braking model, safety-radius verdict), or with --haptic the "
                   "haptic force loop's stability under delay (docs/haptics.md): "
                   "lvca analyze [SCENARIO [--robot R] | --fmu FMU --ports TABLE] [--out DIR]; "
                   "lvca analyze SCENARIO --haptic [--robot R] [--arm A] [--arm-range SPEC] [--out DIR]")


def main(argv: list[str]) -> int:
    from analysis.cli import main as analyze

    return analyze(argv)
