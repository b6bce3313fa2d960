"""The filter's own change of the command, apart from the delays' (docs/delays.md, "Transparency").

summary.json's old figures, ``max_abs_omega_new_minus_omega_ref`` and ``transparency``, compare
what the plant received (v_new, ω_new) with what the operator sent (v_ref, ω_ref): *end to
end*. With a network link or the top-level ``delay`` between the two, they hold the delay's
part as well: a delayed ω_ref differs from ω_ref although LVCA never touches ω.

:class:`FilterChange` measures the filter alone: its output (v_filter, ω_filter) against the
command it received, (v_in, ω_in). That input is the operator's command as sent, except at
filter site "robot" with a command channel, where it is what the channel delivered. That
signal is no column of signals.csv; :class:`FilterInput` rebuilds it by replaying each
robot's command channel (the same stream, hence the same losses and jitter,
:func:`orchestrator.delays.filter_command_channels`) on the recorded v_ref, ω_ref, step by
step.
"""
from __future__ import annotations

import math

import numpy as np

from .delays import filter_command_channels
from .units import COLUMN


def end_to_end_delay(scenario) -> str | None:
    """What lies between the operator's command and the plant's input besides the filter, in
    words ("the links' delay", "the transport delay", both), or None when nothing does."""
    links = any(r.delays is not None and not r.delays.command.ideal for r in scenario.robots)
    parts = (["the links'"] if links else []) + (["the transport"] if scenario.delay > 0 else [])
    return f"{' and '.join(parts)} delay" if parts else None


class FilterInput:
    """The command (v_in m/s, ω_in rad/s) each robot's filter received, step by step.

    :meth:`take` must be given every step from step 0 on, in order, unless the commands of
    every step were given first (:meth:`commands`, from ``commands/<robot>.csv``); given rows
    that skip a step without them (a signals file recorded every n-th step), it can no longer
    replay the channels and says so in :attr:`lost` (then it returns None from there on).
    """

    def __init__(self, scenario):
        self.h = scenario.h
        self._scenario = scenario
        self.channels = filter_command_channels(scenario)
        self.source = ("v_ref, omega_ref as the operators sent them" if self.channels is None else
                       "v_ref, omega_ref as each robot's command channel delivered them to its filter "
                       "(the channels replayed on the recorded commands)")
        self._next = 0  # the step the next row must be
        self._every: tuple[np.ndarray, np.ndarray] | None = None  # (v_in, w_in) of every step, when known
        self.lost: str | None = None

    def commands(self, v_ref: np.ndarray, w_ref: np.ndarray) -> None:
        """Replay the channels at once on the operators' commands of every step from step 0,
        ``v_ref`` (m/s) and ``w_ref`` (rad/s), each (steps, n_robots); :meth:`take` then looks
        each row's step up, so its rows may skip steps."""
        if self.channels is None or not len(v_ref):
            return
        self._every = FilterInput(self._scenario).take(np.arange(len(v_ref)) * self.h, v_ref, w_ref)

    def take(self, times: np.ndarray, v_ref: np.ndarray, w_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """(v_in, ω_in), each (m, n_robots), for the rows at ``times`` (m,) s with the operators'
        ``v_ref`` (m/s) and ``w_ref`` (rad/s), each (m, n_robots); None when they cannot be known."""
        if self.channels is None:
            return v_ref, w_ref
        if self.lost is not None:
            return None
        steps = np.rint(np.asarray(times) / self.h).astype(np.int64)
        if self._every is not None:
            if steps[-1] < len(self._every[0]):
                return self._every[0][steps], self._every[1][steps]
            self.lost = (f"the rows go on to step {int(steps[-1])}, the commands only to step "
                         f"{len(self._every[0]) - 1}: the command channels cannot be replayed there")
            return None
        if steps[0] != self._next or (np.diff(steps) != 1).any():
            self.lost = (f"the rows skip steps (after step {self._next - 1}, step {int(steps[0])} ...): the command "
                         "channels cannot be replayed without commands/<robot>.csv (every step) or rows of every step")
            return None
        v_in, w_in = v_ref.copy(), w_ref.copy()
        for j, channel in enumerate(self.channels):
            if channel is None:  # this robot's commands pass at once
                continue
            if steps[0] == 0:  # as LinkBlock: the receiver holds zero before the first arrival
                channel.start(self.h, np.zeros(2))
            for i, k in enumerate(steps):
                v_in[i, j], w_in[i, j] = channel.transmit(int(k), (v_ref[i, j], w_ref[i, j]))
        self._next = int(steps[-1]) + 1
        return v_in, w_in


class FilterChange:
    """Running figures of |filter output − filter input| over a run (rad/s and m/s).

    ``omega_max_all`` covers every row (as ``max_abs_omega_new_minus_omega_ref`` does); the
    sums cover the active rows (t ≥ start_delay), as ``transparency`` does.
    """

    def __init__(self, scenario):
        self.n = len(scenario.robots)
        self.input = FilterInput(scenario)
        self.delay = end_to_end_delay(scenario)
        self._w_all = 0.0
        self._rows = 0
        self._w_sq = self._w_max = self._v_sq = self._v_max = self._v_sum = 0.0

    def update(self, times: np.ndarray, rows: np.ndarray, active: np.ndarray) -> None:
        """Take m rows (``rows`` (m, n_robots, n_signals) at ``times`` (m,) s; ``active`` (m,) the
        rows from start_delay on)."""
        got = self.input.take(times, rows[:, :, COLUMN["v_ref"]], rows[:, :, COLUMN["omega_ref"]])
        if got is None:
            return
        v_in, w_in = got
        with np.errstate(invalid="ignore"):
            dw = np.abs(rows[:, :, COLUMN["omega_filter"]] - w_in)
            self._w_all = max(self._w_all, float(dw.max()))
            if active.any():
                dv = np.abs(v_in - rows[:, :, COLUMN["v_filter"]])[active]
                dw = dw[active]
                self._rows += int(active.sum())
                self._w_sq += float((dw**2).sum())
                self._w_max = max(self._w_max, float(dw.max()))
                self._v_sq += float((dv**2).sum())
                self._v_max = max(self._v_max, float(dv.max()))
                self._v_sum += float(dv.sum())

    def result(self) -> dict:
        """summary.json's entries: ``max_abs_omega_filter_minus_omega_in`` and ``filter_transparency``."""
        known = self.input.lost is None
        total = self._rows * self.n
        figures = known and total > 0

        def f(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {
            "max_abs_omega_filter_minus_omega_in": f(self._w_all) if known else None,
            "filter_transparency": {
                "omega_max": f(self._w_max) if figures else None,
                "omega_rms": f(math.sqrt(self._w_sq / total)) if figures else None,
                "v_max": f(self._v_max) if figures else None,
                "v_rms": f(math.sqrt(self._v_sq / total)) if figures else None,
                "v_mean": f(self._v_sum / total) if figures else None,
                "input": self.input.source,
                "end_to_end_delay": self.delay,
                "note": ("the filter's own change: |omega_filter - omega_in| and |v_in - v_filter| against the command "
                         "the filter received (input), over all robots from start_delay on; rad/s and m/s. "
                         "transparency and max_abs_omega_new_minus_omega_ref are end to end: they add "
                         "the end_to_end_delay's part" if known else f"not computed: {self.input.lost}"),
            },
        }
