"""The readable numpy reference of the safe variant's last-resort pass (docs/method.md, "The safe variant").

The safe variant takes the paper filter's cut (:func:`lvca.lvca_filter`) and adds, per robot, a
last-resort bound on the speed computed from the **footprint** gaps and the plant's braking model,
and a hold that brakes against the measured motion. :func:`solve` below is the whole pass,
vectorised over the ordered pairs; the C kernel (``lvca/csrc/lvca_safe.c``) repeats its
operations in the same order, and the tests compare the two with ``==``.

Only + - * / and sqrt are used (cos and sin of the headings come from the kernel,
:func:`lvca._kernel.headings`); minima are exact whatever their order.

Inputs are checked float64 arrays of shape (n,) (positions (n, 2), anchor (n, 2)); ``u_paper``
is the magnitude of the paper filter's v_new (m/s).
"""
from __future__ import annotations

import math

import numpy as np

from . import _kernel

#: Modes of a robot after the safe pass (``SafeDiagnostics.mode``), numbered as the kernel does.
FREE, PAPER, LAST_RESORT, ESCAPE, BRAKE, ANCHOR = 0, 1, 2, 3, 4, 5

#: m, added to every footprint gap's reserve: what rounding and the plant's sampling may add.
MARGIN = 0.005
#: 1/s, the anchored hold's position gain: a creep c is held within c / HOLD_KP of the anchor.
HOLD_KP = 2.0
#: -, the hold's gain on the measured speed (command -HOLD_KD * v against the motion). Below 1, so
#: that the hold is stable on a plant that follows its command within a step (v' = u): at 2 it
#: swung such a plant to +-v_max for ever.
HOLD_KD = 0.9
#: -, the gain's ceiling, for a plant that lags: on a first-order lag of time constant T sampled at h
#: the hold is stable below coth(h / 2T) >= max(1, 2T / h), so the gain of a robot whose braking
#: model's lag is T is min(HOLD_KD_MAX, HOLD_KD max(1, 2T / h)): a stronger command brakes a
#: turning unicycle sooner (1.07 m from 0.5 m/s under a +-1 rad/s square wave at 2, 2.2 m at 0.5).
HOLD_KD_MAX = 2.0


def hold_gain(lag, h):
    """-, each robot's hold gain from its braking model's lag (s) and the step h (s)."""
    return np.minimum(HOLD_KD_MAX, HOLD_KD * np.maximum(1.0, 2.0 * lag / h))


def stopping_distance(speed, lag, decel):
    """B(v) = lag*|v| + v^2 / (2 decel) (m), the braking model's stopping path length.

    speed (m/s), lag (s), decel (m/s^2, inf for no limit: the term is 0).
    """
    a = np.abs(speed)
    with np.errstate(divide="ignore", invalid="ignore"):
        quad = np.where(np.isinf(decel), 0.0, a * a / (2.0 * decel))
    return lag * a + quad


def reserve(v_max, delay, creep):
    """m: what each gap keeps for what the braking model leaves out (docs/method.md, "The last-resort bound").

    The travel during the loop's delay, the creep around an anchor (c / HOLD_KP), and rounding.
    The creep during a stop is the braking model's: it is measured while turning, under the hold.
    """
    return v_max * delay + creep * (1.0 / HOLD_KP) + MARGIN


def recommended_radius(footprint, v_max, h, lag, decel, delay, creep):
    """m: the safety radius at which a disc holds its robot's whole stop from v_max, one step, and
    the reserve: two robots cut at once at the discs' edge stop apart, without the last resort."""
    return footprint + stopping_distance(v_max, lag, decel) + h * v_max + reserve(v_max, delay, creep)


def reach_speed(share, b_now, speed, h, lag, decel):
    """The largest command magnitude s >= 0 (m/s) whose reach h*s + B(max(|v|, s)) stays within share (m).

    For s <= |v| the reach is b_now + h*s; beyond, h*s + lag*s + s^2/(2 decel), solved in the
    stable form 2 share / ((h + lag) + sqrt((h + lag)^2 + 2 share / decel)). share < b_now gives 0.
    """
    hl = h + lag
    with np.errstate(divide="ignore", invalid="ignore"):
        below = (share - b_now) / h
        root = np.where(np.isinf(decel), share / hl,
                        2.0 * share / (hl + np.sqrt(hl * hl + 2.0 * share / decel)))
    s = np.where(h * speed + b_now >= share, below, root)
    return np.where(share < b_now, 0.0, np.where(share == math.inf, math.inf, s))


def _cosine(sig, hx, hy, dx, dy):
    """cos of the angle between the commanded direction sigma h and (dx, dy); NaN for (0, 0)."""
    return sig * (hx * dx + hy * dy) / np.sqrt(dx * dx + dy * dy)


def _gaps(P, hx, hy, sig, footprint, reserve, b_now, obstacles):
    """Every constraint of every robot: (robot, share (m), cosine).

    A robot pair leaves each of its robots half of its spare gap; an obstacle leaves its robot the
    whole gap. ``cosine`` is the cos of the angle between the robot's commanded direction sigma h
    and the direction to the other robot (or to the obstacle's nearest point): < 0 moves away.
    """
    n = len(P)
    rob, share, cosine = [], [], []
    if n > 1:
        I, J = (a.astype(np.intp) for a in np.triu_indices(n, 1))
        dx = P[J, 0] - P[I, 0]
        dy = P[J, 1] - P[I, 1]
        # K = footprint + reserve + reach per robot, and K_I + K_J (which commutes): the same bits
        # whichever of the two has the lower index, so that no result depends on the robots' order
        K = footprint + reserve + b_now
        spare = (np.sqrt(dx * dx + dy * dy) - (K[I] + K[J])) * 0.5
        for a, sgn in ((I, 1.0), (J, -1.0)):
            rob.append(a)
            share.append(b_now[a] + spare)
            cosine.append(_cosine(sig[a], hx[a], hy[a], dx * sgn, dy * sgn))
    if obstacles is not None:
        c, s = obstacles.circles, obstacles.segments
        for k in range(len(c)):
            dx = c[k, 0] - P[:, 0]
            dy = c[k, 1] - P[:, 1]
            d = np.sqrt(dx * dx + dy * dy) - c[k, 2]
            rob.append(np.arange(n))
            share.append(d - footprint - reserve)
            cosine.append(_cosine(sig, hx, hy, dx, dy))
        for k in range(len(s)):
            ax, ay, bx, by = s[k]
            abx, aby = bx - ax, by - ay
            t = ((P[:, 0] - ax) * abx + (P[:, 1] - ay) * aby) / (abx * abx + aby * aby)
            t = np.minimum(np.maximum(t, 0.0), 1.0)
            dx = ax + t * abx - P[:, 0]
            dy = ay + t * aby - P[:, 1]
            rob.append(np.arange(n))
            share.append(np.sqrt(dx * dx + dy * dy) - footprint - reserve)
            cosine.append(_cosine(sig, hx, hy, dx, dy))
    if not rob:
        return np.zeros(0, np.intp), np.zeros(0), np.zeros(0)
    return np.concatenate(rob), np.concatenate(share), np.concatenate(cosine)


def solve(P, theta, v, v_ref, v_max, u_paper, h, footprint, lag, decel, delay, creep,
          anchor, anchored, obstacles=None):
    """The safe pass of one snapshot: ``(v_new, mode, share, bound)``; ``anchor`` and
    ``anchored`` are updated in place.

    ``share`` (m) is each robot's reach allowance (min over its constraints, inf for none),
    ``bound`` (m/s) its last-resort speed bound (inf for none; 0 when held).
    """
    n = len(P)
    hx, hy = _kernel.headings(theta)
    sig = np.sign(v_ref)
    speed = np.abs(v)
    b_now = stopping_distance(v, lag, decel)
    with np.errstate(invalid="ignore", divide="ignore"):
        rob, share_c, cosine = _gaps(P, hx, hy, sig, footprint, reserve(v_max, delay, creep), b_now,
                                     obstacles)
    violated = share_c < b_now[rob]
    share = np.full(n, math.inf)
    share_ok = np.full(n, math.inf)
    np.minimum.at(share, rob, share_c)
    np.minimum.at(share_ok, rob[~violated], share_c[~violated])
    # a gap already short: the robot may only move away from it, and only as fast as it heads away
    # (-cos v_max), so that sliding past at full speed and turning in cannot deepen it
    any_viol = np.zeros(n, bool)
    any_viol[rob[violated]] = True
    away = np.full(n, math.inf)
    with np.errstate(invalid="ignore"):
        np.minimum.at(away, rob[violated], np.where(cosine[violated] < 0.0, -cosine[violated], 0.0))
    escape = any_viol & (away > 0.0)
    with np.errstate(invalid="ignore"):
        bound = np.minimum(reach_speed(share_ok, b_now, speed, h, lag, decel),
                           np.where(any_viol, away * v_max, math.inf))
    allowed = np.minimum(u_paper, bound)
    moving = allowed > 0.0
    mode = np.where(escape, ESCAPE, np.where(bound < u_paper, LAST_RESORT,
                                             np.where(u_paper < np.minimum(np.abs(v_ref), v_max), PAPER, FREE)))
    v_new = sig * allowed + 0.0
    # held: brake against the measured motion, then hold the place where it settled
    settle = 2.0 * creep + 0.01 * v_max
    anchored[moving] = False
    start = ~moving & ~anchored & (speed <= settle)
    anchor[start] = P[start]
    anchored[start] = True
    brake = ~moving & ~anchored
    hold = ~moving & anchored
    authority = np.maximum(4.0 * creep, 0.05 * v_max)
    e = (P[:, 0] - anchor[:, 0]) * hx + (P[:, 1] - anchor[:, 1]) * hy
    kd = hold_gain(lag, h)
    u_hold = np.minimum(np.maximum(-HOLD_KP * e - kd * v, -authority), authority)
    u_brake = np.minimum(np.maximum(-kd * v, -v_max), v_max)
    v_new = np.where(hold, u_hold, np.where(brake, u_brake, v_new)) + 0.0
    mode = np.where(hold, ANCHOR, np.where(brake, BRAKE, mode))
    return v_new, mode.astype(np.int8), share, bound
