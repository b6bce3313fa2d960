"""Errors raised by :mod:`lvca`."""
from __future__ import annotations


class InputError(ValueError):
    """An input of the filter is malformed: wrong shape, non-finite, out of range.

    The message names the field, the robot index where one applies, the
    offending value or shapes, and what is expected.
    """
