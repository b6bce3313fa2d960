"""MkDocs hook: the docstrings' Sphinx roles (:func:`x`, :class:`~a.b.C`) rendered as code.

The docstrings are read by Sphinx-minded tools too, so they keep their roles; mkdocstrings
renders Markdown, where a role would show as ``:func:`` text before the code. This drops the
role and, as Sphinx does, the part of a ``~``-prefixed target before its last dot.
"""
from __future__ import annotations

import re

ROLE = re.compile(r":(?:py:)?(?:func|class|meth|attr|mod|data|exc|obj|const):<code>(~?)([^<]*)</code>")


def _code(match: re.Match) -> str:
    target = match.group(2).split(".")[-1] if match.group(1) else match.group(2)
    return f"<code>{target}</code>"


def on_page_content(html: str, **_kwargs) -> str:
    return ROLE.sub(_code, html)
