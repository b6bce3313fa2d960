"""``lvca analyze``: parsed by ``analysis.cli``, listed here for ``lvca -h``."""
from __future__ import annotations

from .commands import HELP


def add_parser(sub) -> None:
    sub.add_parser("analyze", help=HELP["analyze"])


def main(argv: list[str]) -> int:
    from analysis.cli import main as analyze

    return analyze(argv)
