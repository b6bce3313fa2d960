"""The safe variant of LVCA: footprints kept apart on the plant as it really moves (docs/method.md,
"The safe variant").

:func:`lvca_filter_safe` is the paper filter (:func:`lvca.lvca_filter`, unchanged) followed by a
last-resort pass: each robot may command a speed only if, after one more step at it, it can still
stop within its share of every footprint gap, whatever it turns meanwhile, by its plant's measured
braking model (:class:`Braking`); a robot held to 0 brakes against its measured motion and then
holds the place where it settled (:class:`HoldState`), so that creep while turning cannot close a
gap. omega is never changed. The pass runs in the C kernel (``lvca/csrc/lvca_safe.c``), which
repeats its numpy reference :mod:`lvca.safe_reference` bit for bit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import _kernel
from . import safe_reference as _ref
from .errors import InputError
from .filter import _as_obstacles, _checked, lvca_filter
from .obstacles import Obstacles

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
            try:
                a = np.asarray(getattr(self, name), dtype=float)
            except (TypeError, ValueError) as exc:
                raise InputError(f"braking.{name} must be numbers ({unit}): {exc}") from None
            if a.shape not in ((), (n,)):
                raise InputError(f"braking.{name} has shape {a.shape}: expected a scalar or ({n},)")
            a = np.broadcast_to(a, (n,)).astype(float)
            bad = ~(a > 0) if name == "decel" else ~(a >= 0)
            bad |= np.isnan(a) | (np.isinf(a) & (name != "decel"))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                rule = "> 0 (inf for no limit)" if name == "decel" else ">= 0 and finite"
                raise InputError(f"braking.{name}[{i}] = {float(a[i])!r} {unit} (robot {i}): must be {rule}")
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


def _hold_arrays(state):
    """The state's anchor and anchored as the kernel updates them in place (C-contiguous float64
    (n, 2) and bool (n,)); a state whose arrays were replaced is given such copies first."""
    n = state.n
    for name, dtype, shape in (("anchor", np.float64, (n, 2)), ("anchored", np.bool_, (n,))):
        a = getattr(state, name)
        if not (isinstance(a, np.ndarray) and a.dtype == dtype and a.shape == shape
                and a.flags.c_contiguous and a.flags.writeable):
            try:
                a = np.array(a, dtype=dtype).reshape(shape)
            except (TypeError, ValueError) as exc:
                raise InputError(f"state.{name} must be an array of shape {shape}: {exc}; "
                                 "HoldState.reset() makes a fresh one") from None
            setattr(state, name, a)
    return state.anchor, state.anchored


def _footprint(footprint, n):
    """The footprint radii (m) as a float64 array of shape (n,), or InputError naming the field."""
    try:
        a = np.asarray(footprint)
    except (TypeError, ValueError) as exc:
        raise InputError(f"footprint must be numeric (m): {exc}") from None
    if a.dtype.kind not in "fiu":
        raise InputError(f"footprint must be real numbers (m); got dtype {a.dtype}")
    if a.shape not in ((), (n,)):
        raise InputError(f"footprint has shape {a.shape}: expected a scalar or ({n},)")
    return np.broadcast_to(a.astype(float), (n,)).astype(float)


def _fast(positions, headings, speeds, v_ref, radius, v_max, tau, h, footprint, braking, state, obstacles):
    """Both passes on the fast kind of input (float64 arrays, floats: lvca.filter's, and the
    kernel's own check of every value), or None for :func:`_run` to convert, check and word."""
    if not (isinstance(positions, np.ndarray) and positions.ndim == 2 and isinstance(braking, Braking)
            and (obstacles is None or isinstance(obstacles, Obstacles))):
        return None
    n = positions.shape[0]
    if state is None:
        state = HoldState(n)
    elif not isinstance(state, HoldState) or state.n != n:
        return None
    ob = obstacles if obstacles is not None and len(obstacles) else None
    v_paper = lvca_filter(positions, headings, speeds, v_ref, radius, v_max, tau, ob)
    circles, segments = (ob.circles, ob.segments) if ob is not None else (None, None)
    out = _kernel.solve_safe(positions, headings, speeds, v_ref, v_max, v_paper, h, footprint, braking.lag,
                             braking.decel, braking.delay, braking.creep, state.anchor, state.anchored,
                             circles, segments)
    return None if out is None else SafeDiagnostics(out[0], v_paper, *out[1:])


def _run(positions, headings, speeds, v_ref, radius, v_max, tau, h, footprint, braking, state, obstacles):
    fast = _fast(positions, headings, speeds, v_ref, radius, v_max, tau, h, footprint, braking, state, obstacles)
    if fast is not None:
        return fast
    P, th, v, vr, r, vm, tau = _checked(positions, headings, speeds, v_ref, radius, v_max, tau)
    n = len(P)
    try:
        h = float(h)
    except (TypeError, ValueError):
        raise InputError(f"h = {h!r:.40}: the communication step must be a number of seconds") from None
    if not (math.isfinite(h) and h > 0):
        raise InputError(f"h = {h!r} s: the communication step must be > 0 and finite")
    fp = _footprint(footprint, n)
    if not (np.isfinite(fp).all() and (fp > 0).all()):
        i = int(np.flatnonzero(~(np.isfinite(fp) & (fp > 0)))[0])
        raise InputError(f"footprint[{i}] = {float(fp[i])!r} m (robot {i}): must be > 0 and finite")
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
    circles, segments = (ob.circles, ob.segments) if ob is not None else (None, None)
    # the kernel (lvca/csrc/lvca_safe.c): safe_reference.solve bit for bit
    out = _kernel.solve_safe(P, th, v, vr, vmax, v_paper, h, fp, lag, decel, delay, creep, *_hold_arrays(state),
                             circles, segments)
    if out is None:  # every input was checked above
        raise RuntimeError("lvca._kernel.solve_safe refused checked inputs: please report this as a bug")
    return SafeDiagnostics(out[0], v_paper, *out[1:])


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
