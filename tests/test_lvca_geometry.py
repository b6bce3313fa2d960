"""lvca.geometry: membership, closed-form entry of a line into VO^tau, contact time."""
from __future__ import annotations

import math

import numpy as np
import pytest

import lvca
from lvca import geometry as G
from _lvca_reference import first_entry, member, refine

TAUS = (0.5, 2.0, 5.0, math.inf)


def random_lines(rng, m, tau):
    """m random lines a + s b and obstacles (p, R) with |p| > R.

    Half of them are aimed: they pass, at some s in (0, 2), through a point
    drawn around VO^tau, so that every piece of its boundary gets hit.
    """
    R = rng.uniform(0.2, 1.2, m)
    dist = R * rng.uniform(1.001, 6.0, m)
    ang = rng.uniform(-math.pi, math.pi, m)
    p = np.column_stack((dist * np.cos(ang), dist * np.sin(ang)))
    heading = rng.uniform(-math.pi, math.pi, m)
    b = np.column_stack((np.cos(heading), np.sin(heading)))
    a = rng.uniform(-1.0, 1.0, (m, 2))
    aimed = rng.random(m) < 0.5
    near = (dist - R) / (tau if tau != math.inf else 4.0)
    mu = near * rng.uniform(0.5, 2.5, m)
    off = np.arcsin(R / dist) * rng.uniform(-1.5, 1.5, m)
    q = mu[:, None] * np.column_stack((np.cos(ang + off), np.sin(ang + off)))
    a_aimed = q - rng.uniform(0.05, 2.0, m)[:, None] * b
    a[aimed] = a_aimed[aimed]
    return a, b, p, R


def entry_case(a, b, p, R, tau):
    """Which piece of the boundary the closed form enters through."""
    ax, ay, bx, by, px, py = a[:, 0], a[:, 1], b[:, 0], b[:, 1], p[:, 0], p[:, 1]
    R2, d2 = R * R, px * px + py * py
    tol = G.TOL * (np.abs(a).sum(axis=1) + np.abs(b).sum(axis=1))
    with np.errstate(all="ignore"):
        left, right = G.leg_entries_xy(ax, ay, bx, by, px, py, R, d2, np.sqrt(d2 - R2), tau, tol)
        cap = G.cap_entry_xy(ax, ay, bx, by, px, py, R, R2, tau, tol) if tau != math.inf else np.full(len(a), np.nan)
    pieces = np.column_stack([np.where(np.isnan(x), np.inf, x) for x in (left, right, cap)])
    case = np.array(["left", "right", "cap"])[pieces.argmin(axis=1)]
    return np.where(np.isinf(pieces.min(axis=1)), "none", case)


class TestMembership:
    def test_against_a_scan_over_t(self):
        rng = np.random.default_rng(1)
        for tau in TAUS:
            m = 1500
            w = rng.uniform(-1.5, 1.5, (m, 2))
            p = rng.uniform(-4, 4, (m, 2))
            R = rng.uniform(0.2, 1.5, m)
            t_end = 60.0 if tau == math.inf else tau
            t = np.linspace(0.0, t_end, 4001)
            dist = np.linalg.norm(t[None, :, None] * w[:, None, :] - p[:, None, :], axis=2).min(axis=1)
            clear = np.abs(dist - R) > 2e-3 * (1 + np.linalg.norm(w, axis=1) * t_end / 4000)
            if tau == math.inf:
                # beyond the scanned t, only a slowly closing cone remains
                clear &= (w * p).sum(axis=1) <= 0
            got = lvca.vo_contains(w, p, R, tau)
            assert np.array_equal(got[clear], (dist <= R)[clear])
            assert clear.sum() > 700

    def test_zero_velocity_is_in_only_when_overlapping(self):
        assert lvca.vo_contains([0.0, 0.0], [0.5, 0.0], 1.0, 5.0)
        assert lvca.vo_contains([0.0, 0.0], [1.0, 0.0], 1.0, 5.0)  # touching counts
        assert not lvca.vo_contains([0.0, 0.0], [1.5, 0.0], 1.0, math.inf)

    def test_point_symmetry(self):
        rng = np.random.default_rng(2)
        w = rng.uniform(-1, 1, (500, 2))
        p = rng.uniform(-3, 3, (500, 2))
        for tau in TAUS:
            assert np.array_equal(lvca.vo_contains(w, p, 0.8, tau), lvca.vo_contains(-w, -p, 0.8, tau))


class TestRayEntry:
    @pytest.mark.parametrize("tau", TAUS)
    def test_closed_form_matches_scan_and_bisect(self, tau):
        rng = np.random.default_rng(10 + (99 if tau == math.inf else int(tau * 10)))
        m, s_max, step = 4000, 3.0, 2e-3
        a, b, p, R = random_lines(rng, m, tau)
        closed = lvca.ray_entry(a, b, p, R, tau)
        brute = first_entry(a, b, p, R, tau, s_max, step)
        closed_c = np.where(closed <= s_max, closed, np.inf)
        # chords shorter than the scan step are found by a finer scan near the closed form
        missed = np.flatnonzero(np.isfinite(closed_c) & ~(brute <= closed_c + 1e-7))
        if missed.size:
            brute[missed] = np.fmin(brute[missed], refine(a[missed], b[missed], p[missed], R[missed], tau,
                                                          closed_c[missed], 2 * step, step / 2000))
        both = np.isfinite(closed_c) & np.isfinite(brute)
        assert np.array_equal(np.isfinite(closed_c), np.isfinite(brute))
        assert np.max(np.abs(closed_c[both] - brute[both]), initial=0.0) < 1e-7
        # every piece of the boundary, and starts inside, were exercised
        case = entry_case(a, b, p, R, tau)
        inside = np.asarray(member(a, p, R, tau))
        counts = {c: int(np.sum((case == c) & ~inside & (closed <= s_max))) for c in ("left", "right", "cap")}
        counts["none"] = int(np.sum(np.isinf(closed)))
        counts["inside"] = int(inside.sum())
        wanted = ("left", "right", "none") if tau == math.inf else ("left", "right", "cap", "none")
        assert all(counts[c] >= 100 for c in wanted), counts
        assert counts["inside"] >= 20 and np.all(closed[inside] == 0.0)

    def test_exact_tangency_to_the_cap_counts(self):
        # the vertical line x = 0.4 touches VO^5 of p = (3, 0), R = 1 only at (0.4, 0)
        assert lvca.ray_entry([0.4, -1.0], [0.0, 1.0], [3.0, 0.0], 1.0, 5.0) == 1.0
        # and misses it when moved away by 1e-6
        assert lvca.ray_entry([0.4 - 1e-6, -1.0], [0.0, 1.0], [3.0, 0.0], 1.0, 5.0) == math.inf

    def test_exact_tangency_along_a_leg(self):
        # p = (3, 1), R = 1: the x axis is a leg (L = 3); the ray from 0 along it
        # reaches the cap's tangent point (0.6, 0) at s = 0.6 and runs on the boundary
        s = lvca.ray_entry([0.0, 0.0], [1.0, 0.0], [3.0, 1.0], 1.0, 5.0)
        assert s == pytest.approx(0.6, abs=1e-12)
        assert lvca.ray_entry([0.0, 0.0], [1.0, 0.0], [3.0, 1.0], 1.0, math.inf) == pytest.approx(0.0, abs=1e-12)

    def test_following_through_the_apex(self):
        # j drives away along +x at 0.3 m/s: with tau = inf, i may not go faster
        s = lvca.ray_entry([-0.3, 0.0], [1.0, 0.0], [3.0, 0.0], 1.0, math.inf)
        assert s == pytest.approx(0.3, abs=1e-12)
        # with tau = 5 it may close the 2 m gap in 5 s: 0.3 + 2 / 5
        assert lvca.ray_entry([-0.3, 0.0], [1.0, 0.0], [3.0, 0.0], 1.0, 5.0) == pytest.approx(0.7, abs=1e-12)

    def test_static_worked_check_is_exact(self):
        assert lvca.ray_entry([0.0, 0.0], [1.0, 0.0], [3.0, 0.0], 1.0, 5.0) == 0.4

    def test_overlap_is_refused(self):
        with pytest.raises(ValueError, match="overlap"):
            lvca.ray_entry([0.0, 0.0], [1.0, 0.0], [0.5, 0.0], 1.0, 5.0)


class TestContactTime:
    def test_head_on(self):
        assert lvca.contact_time([1.0, 0.0], [3.0, 0.0], 1.0) == 2.0

    def test_against_a_scan(self):
        rng = np.random.default_rng(5)
        m = 1000
        R = rng.uniform(0.3, 1.0, m)
        dist = R * rng.uniform(1.01, 8.0, m)
        ang = rng.uniform(-math.pi, math.pi, m)
        p = np.column_stack((dist * np.cos(ang), dist * np.sin(ang)))
        # a velocity toward the disc: inside VO^inf
        off = rng.uniform(-1, 1, m) * np.arcsin(R / dist) * 0.999
        speed = rng.uniform(0.05, 1.0, m)
        w0 = speed[:, None] * np.column_stack((np.cos(ang + off), np.sin(ang + off)))
        t_c = lvca.contact_time(w0, p, R)
        # the distance travelled to the first contact is the first entry of the
        # ray s w0/|w0| into VO^1 (t* <= 1 for s >= |p|), so t_c = s / |w0|
        brute = first_entry(np.zeros((m, 2)), w0 / speed[:, None], p, R, 1.0, 10.0, 2e-3) / speed
        assert np.all(np.isfinite(t_c))
        assert np.max(np.abs(t_c - brute) * speed) < 1e-9
