"""The safe variant of LVCA: footprints kept apart on the plant as it really moves (docs/method.md,
"The safe variant").

:func:`lvca_filter_safe` is the paper filter (:func:`lvca.lvca_filter`, unchanged) followed by a
last-resort pass: each robot may command a speed only if, after one more step at it, it can still
stop within its share of every footprint gap, whatever it turns meanwhile, by its plant's measured
braking model (:class:`Braking`); a robot held to 0 brakes against its measured motion and then
holds the place where it settled (:class:`HoldState`), so that creep while turning cannot close a
gap. omega is never changed. The pass is :mod:`lvca.safe_reference` (numpy); the C kernel repeats
it bit for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import safe_reference as _ref
from .errors import InputError
from .filter import _as_float, _as_obstacles, _checked, lvca_filter

#: The mode of each robot after the safe pass (:attr:`SafeDiagnostics.mode`).
MODES = ("free", "paper", "last_resort", "escape", "brake", "anchor")


@dataclass(frozen=True)
class Braking:
    """A plant's braking model, per robot (scalars or (n,) arrays), as ``lvca analyze`` measures it.

    Attributes
    ----------
    lag : float or array_like
        s; with ``decel``, the stopping path length from speed v is
        B(v) = lag*|v| + v^2 / (2 decel), m, an upper bound of the measured distances while
        turning at up to omega_max, forward and in reverse.
    decel : float or array_like
        m/s^2, > 0; ``math.inf`` when the plant has no deceleration limit.
    delay : float or array_like
        s, >= 0: the loop's delay (command and feedback); the filter reserves v_max*delay of
        every gap for the travel it cannot see.
    creep : float or array_like
        m/s, >= 0: the largest speed the plant creeps at while commanded 0 and turning.
    """

    lag: object = 0.0
    decel: object = math.inf
    delay: object = 0.0
    creep: object = 0.0

    def arrays(self, n: int) -> tuple[np.ndarray, ...]:
        """(lag, decel, delay, creep) as float64 arrays of shape (n,), checked, or InputError."""
        out = []
        for name, unit in (("lag", "s"), ("decel", "m/s^2"), ("delay", "s"), ("creep", "m/s")):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape not in ((), (n,)):
                raise InputError(f"braking.{name} has shape {a.shape}: expected a scalar or ({n},)")
            a = np.broadcast_to(a, (n,)).astype(float)
            bad = ~(a > 0) if name == "decel" else ~(a >= 0)
            bad |= np.isnan(a) | (np.isinf(a) & (name != "decel"))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                rule = "> 0 (inf for no limit)" if name == "decel" else ">= 0 and finite"
                raise InputError(f"braking.{name}[{i}] = {a[i]!r} {unit} (robot {i}): must be {rule}")
            out.append(a)
        return tuple(out)

    def stopping_distance(self, speed) -> np.ndarray:
        """B(v) (m) for speeds v (m/s), per robot."""
        v = np.asarray(speed, dtype=float)
        lag, decel, _, _ = self.arrays(v.shape[0] if v.ndim else 1)
        return _ref.stopping_distance(v, lag, decel)


@dataclass
class HoldState:
    """What the safe filter remembers between steps: where each held robot settled.

    ``anchor`` (n, 2), m: the position a held robot is kept at; ``anchored`` (n,): whether it is.
    One per run; :meth:`reset` before a new one.
    """

    n: int
    anchor: np.ndarray = field(init=False)
    anchored: np.ndarray = field(init=False)

    def __post_init__(self):
        self.reset()

    def reset(self) -> None:
        self.anchor = np.zeros((self.n, 2))
        self.anchored = np.zeros(self.n, dtype=bool)


@dataclass(frozen=True)
class SafeDiagnostics:
    """What the safe pass computed for one snapshot.

    Attributes
    ----------
    v_new : numpy.ndarray, shape (n,)
        The command (m/s), as :func:`lvca_filter_safe` returns it.
    v_paper : numpy.ndarray, shape (n,)
        The paper filter's v_new (m/s).
    mode : numpy.ndarray of int8, shape (n,)
        Index into :data:`MODES`: "free" (not cut), "paper" (the paper's cut binds),
        "last_resort" (the stopping bound binds), "escape" (a gap is already short, and the
        robot is let move only away), "brake" (held: braking against the measured motion),
        "anchor" (held at the place it settled).
    share : numpy.ndarray, shape (n,)
        m: the path length the robot may still travel (one step plus its stop), inf for none.
    bound : numpy.ndarray, shape (n,)
        m/s: the last-resort speed bound, inf for none, 0 when held.
    """

    v_new: np.ndarray
    v_paper: np.ndarray
    mode: np.ndarray
    share: np.ndarray
    bound: np.ndarray


def _run(positions, headings, speeds, v_ref, radius, v_max, tau, h, footprint, braking, state, obstacles):
    P, th, v, vr, r, vm, tau = _checked(positions, headings, speeds, v_ref, radius, v_max, tau)
    n = len(P)
    h = float(h)
    if not (math.isfinite(h) and h > 0):
        raise InputError(f"h = {h!r} s: the communication step must be > 0 and finite")
    fp = np.broadcast_to(_as_float("radius", footprint), (n,)).astype(float)
    if not (np.isfinite(fp).all() and (fp > 0).all()):
        i = int(np.flatnonzero(~(np.isfinite(fp) & (fp > 0)))[0])
        raise InputError(f"footprint[{i}] = {fp[i]!r} m (robot {i}): must be > 0 and finite")
    if not isinstance(braking, Braking):
        raise InputError(f"braking must be an lvca.Braking; got {type(braking).__name__}")
    lag, decel, delay, creep = braking.arrays(n)
    if state is None:
        state = HoldState(n)
    elif not isinstance(state, HoldState) or state.n != n:
        raise InputError(f"state must be an lvca.HoldState for {n} robots; got {state!r:.80}")
    ob = _as_obstacles(obstacles)
    v_paper = lvca_filter(P, th, v, vr, r, vm, tau, ob)
    vmax = np.broadcast_to(vm, (n,)).astype(float)
    v_new, mode, share, bound = _ref.solve(P, th, v, vr, vmax, np.abs(v_paper), h, fp, lag, decel, delay,
                                           creep, state.anchor, state.anchored, ob)
    return SafeDiagnostics(v_new, v_paper, mode, share, bound)


def lvca_filter_safe(positions, headings, speeds, v_ref, radius, v_max, tau, h, footprint, braking,
                     state=None, obstacles=None) -> np.ndarray:
    """New linear commands v_new (m/s) that keep the footprints apart (docs/method.md, "The safe variant").

    The paper filter's cut (:func:`lvca.lvca_filter`, with the same arguments) and the last-resort
    pass. Unlike the paper filter, a held robot may get a command of the other sign than v_ref:
    the hold brakes against the measured motion (at most v_max) and then holds its place against
    creep (at most max(4 creep, 0.05 v_max)).

    Parameters
    ----------
    positions, headings, speeds, v_ref, radius, v_max, tau
        As in :func:`lvca.lvca_filter` (m, rad, m/s, m/s, m, m/s, s).
    h : float
        The communication step (s): a command holds for h.
    footprint : float or array_like, shape (n,)
        The robots' real radii (m), > 0.
    braking : Braking
        Each robot's braking model.
    state : HoldState, optional
        The hold's memory, updated in place; pass the same one at every step of a run. None
        starts a fresh one (a single snapshot: every held robot brakes or anchors at once).
    obstacles : lvca.Obstacles, optional
        Static circles and segments, avoided by both passes.

    Returns
    -------
    numpy.ndarray, shape (n,)
        v_new (m/s).
    """
    return _run(positions, headings, speeds, v_ref, radius, v_max, tau, h, footprint, braking, state,
                obstacles).v_new


def lvca_filter_safe_diagnostics(positions, headings, speeds, v_ref, radius, v_max, tau, h, footprint,
                                 braking, state=None, obstacles=None) -> SafeDiagnostics:
    """:func:`lvca_filter_safe` with what explains its result (:class:`SafeDiagnostics`)."""
    return _run(positions, headings, speeds, v_ref, radius, v_max, tau, h, footprint, braking, state,
                obstacles)


__all__ = ["Braking", "HoldState", "MODES", "SafeDiagnostics", "lvca_filter_safe",
           "lvca_filter_safe_diagnostics"]
