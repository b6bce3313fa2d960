"""The error of a sweep config, at the bottom of the sweep package: every module may raise it.

It lives apart from :mod:`.config` so that :mod:`.fleet` (which reads the scenario a config
names) and :mod:`.config` (which holds a fleet) import one way, config -> fleet -> errors.
"""
from __future__ import annotations

from ..errors import ProblemsError


class SweepConfigError(ProblemsError):
    """A sweep config (flags or TOML file) is invalid; ``problems`` lists every problem."""

    subject = "sweep config"
