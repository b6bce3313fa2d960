"""Who came how close to whom: the pair figures of summary.json, block by block.

Distances are between robot centres (m); a pair's *separation* is its distance minus both
footprint radii (m, negative: the footprints overlap, a *contact*); an *event* is one
contiguous stretch of contact. Times in s.

- :class:`AllPairs` follows every pair of robots, as summary.json always did: for a fleet of
  at most :data:`TOP_PAIRS` pairs (14 robots), every pair is listed.
- :class:`FleetPairs`, for larger fleets, follows only the pairs within range and keeps
  O(robots) figures in the file: each robot's closest approach to any other (exact), the
  :data:`TOP_PAIRS` closest pairs (exact), every pair that came into contact, and the totals.

*Within range* (docs in :class:`FleetPairs`): a pair matters if it comes within
``tau = max(largest contact distance, the TOP_PAIRS-th closest approach so far)`` of centre
distance. Rows are screened :data:`SCREEN_ROWS` at a time with a k-d tree of the first row
(:class:`scipy.spatial.cKDTree`): a pair can come within ``tau`` in those rows only if it starts
within ``tau + a + b``, where a and b are how far each of its robots moves from there in them,
taken from the rows themselves (no speed limit is assumed).
"""
from __future__ import annotations

import math

import numpy as np

#: Pairs listed in summary.json's "pairs" (and contacts in "footprint_overlaps"), at most.
TOP_PAIRS = 100
#: Rows screened with one k-d tree.
SCREEN_ROWS = 64
#: Neighbours asked of the k-d tree per robot for its nearest-neighbour candidates.
NEIGHBOURS = 8


def _f(x) -> float | None:
    """JSON-safe float: None for NaN/inf."""
    x = float(x)
    return x if math.isfinite(x) else None


class Contacts:
    """Contiguous stretches of contact of ``n`` items (pairs of robots, robots at obstacles),
    taken block by block: ``events`` stretches and ``steps`` rows in contact, ``first`` the time
    (s) of the first row in contact (nan: none). A stretch goes on across blocks."""

    def __init__(self, n: int):
        self.events = np.zeros(n, dtype=np.int64)
        self.steps = np.zeros(n, dtype=np.int64)
        self.first = np.full(n, np.nan)
        self._was = np.zeros(n, dtype=bool)

    def update(self, times: np.ndarray, hit: np.ndarray) -> None:
        """Take ``hit`` (m, n), whether each item is in contact at ``times`` (m,) s."""
        prev = np.vstack([self._was[None], hit[:-1]])
        self.events += np.count_nonzero(hit & ~prev, axis=0)
        self.steps += hit.sum(axis=0)
        new = np.isnan(self.first) & hit.any(axis=0)
        self.first[new] = times[np.argmax(hit, axis=0)[new]]
        self._was = hit[-1]


def _squared(x: np.ndarray, y: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Squared centre distances (m²) of pairs (i, j) at every row of ``x``, ``y`` (m, n) m."""
    d2 = x[:, j] - x[:, i]
    d2 *= d2
    dy = y[:, j] - y[:, i]
    dy *= dy
    d2 += dy
    return d2


def overlap_warning(a: str, b: str, depth: float) -> str:
    return (f"robots {a!r} and {b!r} start with their footprints overlapping by {depth:.3g} m; "
            "the filter can only keep them from closing in further")


class AllPairs:
    """Every pair's closest approach and contacts (O(robots²) figures)."""

    def __init__(self, footprint: np.ndarray, names: list[str], warn=None):
        self.names, self.warn = names, warn
        n = len(names)
        self._iu, self._ju = np.triu_indices(n, 1)
        p = len(self._iu)
        self._contact = footprint[self._iu] + footprint[self._ju]
        self._contact2 = self._contact**2
        self._min_d = np.full(p, np.inf)
        self._min_d_t = np.full(p, np.nan)
        self._contacts = Contacts(p)
        self._max_depth = np.full(p, -np.inf)
        self.start_overlaps: list[tuple[str, str, float]] = []
        self.rows = 0

    def update(self, times: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        """Take m rows of centre positions ``x``, ``y`` (m, n_robots) m at ``times`` (m,) s."""
        if len(self._iu):
            # squared distances: one square root per pair and block, not per row
            d2 = _squared(x, y, self._iu, self._ju)
            k = np.argmin(d2, axis=0)
            best = np.sqrt(d2[k, np.arange(d2.shape[1])])
            better = best < self._min_d
            self._min_d[better] = best[better]
            self._min_d_t[better] = times[k[better]]
            self._max_depth = np.maximum(self._max_depth, self._contact - best)
            hit = d2 < self._contact2
            if self.rows == 0:
                for q in np.flatnonzero(hit[0]):
                    a, b = self.names[self._iu[q]], self.names[self._ju[q]]
                    dq = float(self._contact[q] - np.sqrt(d2[0, q]))
                    self.start_overlaps.append((a, b, dq))
                    if self.warn is not None:
                        self.warn(overlap_warning(a, b, dq))
            self._contacts.update(times, hit)
        self.rows += len(times)

    def robot(self, i: int) -> dict:
        """No per-robot entry: every pair is listed."""
        return {}

    def result(self) -> dict:
        """summary.json's ``pairs``, ``min_distance``, ``min_separation`` and ``footprint_overlaps``
        (without its ``variant``)."""
        names = self.names
        pairs, overlaps = [], []
        contacts = self._contacts
        for q, (i, j) in enumerate(zip(self._iu, self._ju)):
            pairs.append({"pair": [names[i], names[j]], "min_distance": _f(self._min_d[q]),
                          "time": _f(self._min_d_t[q]), "min_separation": _f(-self._max_depth[q])})
            if contacts.steps[q]:
                overlaps.append({"pair": [names[i], names[j]], "events": int(contacts.events[q]),
                                 "steps": int(contacts.steps[q]), "first_time": _f(contacts.first[q]),
                                 "max_depth": _f(self._max_depth[q]), "deepest_time": _f(self._min_d_t[q])})
        return {
            "pairs": pairs,
            "min_distance": min((p["min_distance"] for p in pairs), default=None),
            "min_separation": min((p["min_separation"] for p in pairs), default=None),
            "footprint_overlaps": {
                "count": len(overlaps),
                "events": sum(o["events"] for o in overlaps),
                "max_depth": max((o["max_depth"] for o in overlaps), default=0.0),
                "pairs": overlaps,
            },
        }


class FleetPairs:
    """The pairs within range of a large fleet, and each robot's closest approach (see the module
    docstring); O(robots) memory for a fleet that keeps its distances, and O(robots) bytes out.

    Exact, against all pairs: each robot's smallest centre distance to another (with its time,
    the first row it is reached, and the robot), its smallest separation, the TOP_PAIRS pairs of
    smallest centre distance (their distance, time and separation), and every contact (events,
    rows, first time, depth). A pair outside these is not listed: it never came within range.
    """

    def __init__(self, footprint: np.ndarray, names: list[str], h: float, warn=None):
        self.names, self.warn, self.h = names, warn, h
        n = len(names)
        self.n = n
        self._foot = np.asarray(footprint, dtype=float)
        self._cmax = 2 * float(self._foot.max())
        self._spread = float(self._foot.max() - self._foot.min())
        # the pairs followed, by code i*n + j (i < j), sorted
        self._code = np.empty(0, dtype=np.int64)
        self._min_d = np.empty(0)
        self._min_t = np.empty(0)
        self._events = np.empty(0, dtype=np.int64)
        self._steps = np.empty(0, dtype=np.int64)
        self._first = np.empty(0)
        self._was = np.empty(0, dtype=bool)
        # each robot's closest approach
        self.robot_d = np.full(n, np.inf)
        self.robot_t = np.full(n, np.nan)
        self.robot_near = np.full(n, -1, dtype=np.int64)
        self.robot_sep = np.full(n, np.inf)
        self.robot_events = np.zeros(n, dtype=np.int64)  # contact events with any other robot
        self.start_overlaps: list[tuple[str, str, float]] = []
        self.rows = 0
        self.screened = 0  # candidate pair-rows computed, for the record

    # ------------------------------------------------------------------ update

    def update(self, times: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        """Take m rows of centre positions ``x``, ``y`` (m, n_robots) m at ``times`` (m,) s."""
        for lo in range(0, len(times), SCREEN_ROWS):
            hi = min(lo + SCREEN_ROWS, len(times))
            self._screen(times[lo:hi], x[lo:hi], y[lo:hi])
            self.rows += hi - lo

    def _tau(self, tree, p0: np.ndarray) -> float:
        """Centre distance within which a pair matters (m): the largest contact distance, or the
        TOP_PAIRS-th smallest closest approach known (of the pairs followed, or of the first row)."""
        known = np.inf
        if len(self._min_d) >= TOP_PAIRS:
            known = float(np.partition(self._min_d, TOP_PAIRS - 1)[TOP_PAIRS - 1])
        else:  # the TOP_PAIRS closest pairs of this row are among each robot's TOP_PAIRS nearest
            k = min(self.n, TOP_PAIRS + 1)
            d, j = tree.query(p0, k=k)
            i = np.repeat(np.arange(self.n), k - 1)
            j, d = j[:, 1:].ravel(), d[:, 1:].ravel()
            code = np.minimum(i, j) * self.n + np.maximum(i, j)
            _, first = np.unique(code, return_index=True)
            d = d[first]
            if len(d) >= TOP_PAIRS:
                known = float(np.partition(d, TOP_PAIRS - 1)[TOP_PAIRS - 1])
        return max(self._cmax, known)

    def _candidates(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Pairs (i, j), i < j, that may come within tau, or be a robot's closest, in these rows."""
        from scipy.spatial import cKDTree

        p0 = np.column_stack([x[0], y[0]])
        moved = np.sqrt(((x - x[0]) ** 2 + (y - y[0]) ** 2).max(axis=0))  # (n,) m
        dm = float(moved.max())
        tree = cKDTree(p0)
        tau = self._tau(tree, p0)
        slack = 1e-9 * (1.0 + tau + dm)
        near = tree.query_pairs(tau + 2 * dm + slack, output_type="ndarray")
        i, j = near[:, 0], near[:, 1]
        keep = np.hypot(x[0, j] - x[0, i], y[0, j] - y[0, i]) <= tau + moved[i] + moved[j] + slack
        codes = [np.minimum(i, j)[keep] * self.n + np.maximum(i, j)[keep]]
        # each robot's closest: within its nearest's distance + 4 dm (+ the footprints' spread)
        k = min(self.n, NEIGHBOURS + 1)
        d, nb = tree.query(p0, k=k)
        reach = d[:, 1] + 4 * dm + self._spread + slack
        inside = d[:, 1:] <= reach[:, None]
        ii = np.repeat(np.arange(self.n), k - 1).reshape(self.n, k - 1)
        codes.append(np.minimum(ii, nb[:, 1:])[inside] * self.n + np.maximum(ii, nb[:, 1:])[inside])
        for r in np.flatnonzero(inside.all(axis=1)) if k < self.n else ():  # more than NEIGHBOURS within reach
            js = np.asarray(tree.query_ball_point(p0[r], reach[r]), dtype=np.int64)
            js = js[js != r]
            codes.append(np.minimum(js, r) * self.n + np.maximum(js, r))
        code = np.unique(np.concatenate(codes))
        return code // self.n, code % self.n, tau

    def _screen(self, times: np.ndarray, x: np.ndarray, y: np.ndarray) -> None:
        m = len(times)
        i, j, tau = self._candidates(x, y)
        code = i * self.n + j
        contact = self._foot[i] + self._foot[j]
        d2 = _squared(x, y, i, j)
        self.screened += d2.size
        k = np.argmin(d2, axis=0)
        best = np.sqrt(d2[k, np.arange(len(code))])
        when = times[k]
        hit = d2 < contact**2
        if self.rows == 0:
            for q in np.flatnonzero(hit[0]):
                a, b = self.names[i[q]], self.names[j[q]]
                dq = float(contact[q] - np.sqrt(d2[0, q]))
                self.start_overlaps.append((a, b, dq))
                if self.warn is not None:
                    self.warn(overlap_warning(a, b, dq))
        self._robots(i, j, best, when, -(contact - best))
        self._pairs(code, best, when, hit, times, tau)

    def _robots(self, i, j, best, when, sep) -> None:
        """Each robot's closest approach: the smallest of its candidate pairs, the earliest on a tie."""
        who = np.concatenate([i, j])
        other = np.concatenate([j, i])
        d = np.concatenate([best, best])
        t = np.concatenate([when, when])
        order = np.lexsort((t, d, who))
        robots, first = np.unique(who[order], return_index=True)
        pick = order[first]
        better = d[pick] < self.robot_d[robots]
        r = robots[better]
        self.robot_d[r] = d[pick][better]
        self.robot_t[r] = t[pick][better]
        self.robot_near[r] = other[pick][better]
        np.minimum.at(self.robot_sep, who, np.concatenate([sep, sep]))

    def _pairs(self, code, best, when, hit, times, tau) -> None:
        """Merge the candidates into the pairs followed: those already followed, and those that
        came within ``tau`` (m) in these rows."""
        pos = np.searchsorted(self._code, code)
        known = np.zeros(len(code), dtype=bool)
        inside = pos < len(self._code)
        known[inside] = self._code[pos[inside]] == code[inside]
        new = ~known & (best <= tau)
        take = known | new
        if new.any():
            add = np.flatnonzero(new)
            self._code = np.concatenate([self._code, code[add]])
            self._min_d = np.concatenate([self._min_d, np.full(len(add), np.inf)])
            self._min_t = np.concatenate([self._min_t, np.full(len(add), np.nan)])
            self._events = np.concatenate([self._events, np.zeros(len(add), dtype=np.int64)])
            self._steps = np.concatenate([self._steps, np.zeros(len(add), dtype=np.int64)])
            self._first = np.concatenate([self._first, np.full(len(add), np.nan)])
            self._was = np.concatenate([self._was, np.zeros(len(add), dtype=bool)])
            order = np.argsort(self._code, kind="stable")
            for name in ("_code", "_min_d", "_min_t", "_events", "_steps", "_first", "_was"):
                setattr(self, name, getattr(self, name)[order])
        # every followed pair not among the candidates is out of contact all these rows
        at = np.searchsorted(self._code, code[take])
        was = np.zeros(len(self._code), dtype=bool)
        was[at] = self._was[at]
        b, t, h = best[take], when[take], hit[:, take]
        better = b < self._min_d[at]
        self._min_d[at[better]] = b[better]
        self._min_t[at[better]] = t[better]
        prev = np.vstack([was[at][None], h[:-1]])
        events = np.count_nonzero(h & ~prev, axis=0)
        self._events[at] += events
        for who in divmod(code[take], self.n):
            np.add.at(self.robot_events, who, events)
        self._steps[at] += h.sum(axis=0)
        first = np.isnan(self._first[at]) & h.any(axis=0)
        self._first[at[first]] = times[np.argmax(h, axis=0)[first]]
        was[at] = h[-1]
        self._was = was

    # ------------------------------------------------------------------ result

    def robot(self, r: int) -> dict:
        """Robot r's entries: its closest approach to any other robot (m, s), its smallest separation
        (m) and its contact events with other robots."""
        near = int(self.robot_near[r])
        return {"min_distance": _f(self.robot_d[r]), "min_distance_time": _f(self.robot_t[r]),
                "nearest": self.names[near] if near >= 0 else None, "min_separation": _f(self.robot_sep[r]),
                "contact_events": int(self.robot_events[r])}

    def _pair(self, q: int) -> tuple[str, str, float]:
        i, j = divmod(int(self._code[q]), self.n)
        return self.names[i], self.names[j], float(self._foot[i] + self._foot[j])

    def result(self) -> dict:
        """summary.json's ``pairs`` (the TOP_PAIRS closest, closest first), ``min_distance``,
        ``min_separation``, ``footprint_overlaps`` (without its ``variant``; the TOP_PAIRS deepest
        contacts listed) and ``pairs_note``."""
        order = np.lexsort((self._code, self._min_d))[:TOP_PAIRS]
        pairs = []
        for q in order:
            a, b, c = self._pair(q)
            pairs.append({"pair": [a, b], "min_distance": _f(self._min_d[q]), "time": _f(self._min_t[q]),
                          "min_separation": _f(-(c - self._min_d[q]))})
        touched = np.flatnonzero(self._steps > 0)
        depth = np.array([self._pair(q)[2] for q in touched]) - self._min_d[touched]
        overlaps = []
        for q, dq in sorted(zip(touched.tolist(), depth.tolist()), key=lambda e: (-e[1], e[0]))[:TOP_PAIRS]:
            a, b, _ = self._pair(q)
            overlaps.append({"pair": [a, b], "events": int(self._events[q]), "steps": int(self._steps[q]),
                             "first_time": _f(self._first[q]), "max_depth": _f(dq),
                             "deepest_time": _f(self._min_t[q])})
        steps = int(self._steps.sum())
        return {
            "pairs": pairs,
            "pairs_note": (f"the {len(pairs)} pairs of smallest centre distance of {self.n * (self.n - 1) // 2}, "
                           "closest first; each robot's own closest approach is in robots.<name> "
                           "(min_distance, nearest, min_separation, contact_events); footprint_overlaps lists the "
                           f"{TOP_PAIRS} deepest contacts at most and counts them all"),
            "min_distance": _f(self.robot_d.min()),
            "min_separation": _f(self.robot_sep.min()),
            "footprint_overlaps": {
                "count": len(touched),
                "events": int(self._events.sum()),
                "max_depth": _f(depth.max()) if len(depth) else 0.0,
                "steps": steps,
                "contact_time": steps * self.h,
                "pairs": overlaps,
            },
        }
