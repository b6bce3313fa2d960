"""``lvca view``: placeholder while the command is being built (issue 12)."""
from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser("view", help="(being built)")
    p.set_defaults(func=lambda args: 2)
