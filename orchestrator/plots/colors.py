"""One colour per robot, the same in every figure.

Robot i (its position in the scenario) gets the i-th colour of one fixed
sequence, whatever the number of robots: tab10 for the first 10 (matplotlib's
default cycle, so the paper's figures keep their colours), tab20's light
shades for the next 10, then, one by one, the colour of an HSV grid farthest
in RGB from every colour before it. No two of the first 200 colours are
closer than tab20's closest pair (0.098 in RGB, components 0..1; 0.057 for
500), and, up to 884 robots, robot i's colour does not depend on how many
robots there are.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

# matplotlib's tab20 (its _cm.py), here so that a station's colours (orchestrator/live/info.py)
# need not import matplotlib, seconds on a cold start; tests/test_colors_alone.py checks both
_TAB20 = ("1f77b4", "aec7e8", "ff7f0e", "ffbb78", "2ca02c", "98df8a", "d62728", "ff9896", "9467bd", "c5b0d5",
          "8c564b", "c49c94", "e377c2", "f7b6d2", "7f7f7f", "c7c7c7", "bcbd22", "dbdb8d", "17becf", "9edae5")

#: saturations and values of the HSV grid after tab20 (no greys, no near-blacks)
_SATURATIONS = (0.55, 0.8, 1.0)
_VALUES = (0.45, 0.65, 0.85, 1.0)
_HUES = 72


def robot_colors(n: int) -> np.ndarray:
    """(n, 3) RGB colours (0..1) of robots 0 .. n-1."""
    if n < 0:
        raise ValueError(f"number of robots n = {n!r} must be >= 0")
    return _sequence(max(n, 20))[:n].copy()


def color_map(names) -> dict[str, tuple[float, float, float]]:
    """Robot name -> RGB, by the names' order (the scenario's)."""
    names = list(names)
    return {name: tuple(float(c) for c in rgb) for name, rgb in zip(names, robot_colors(len(names)))}


@lru_cache(maxsize=8)
def _sequence(n: int) -> np.ndarray:
    tab20 = np.array([[int(c[i:i + 2], 16) / 255 for i in (0, 2, 4)] for c in _TAB20])
    first = np.vstack([tab20[0::2], tab20[1::2]])  # tab20's dark shades are tab10
    if n <= len(first):
        return first
    hues = max(_HUES, -(-(n - len(first)) // (len(_SATURATIONS) * len(_VALUES))))
    h, s, v = np.meshgrid(np.arange(hues) / hues, _SATURATIONS, _VALUES, indexing="ij")
    grid = hsv_to_rgb(np.column_stack([h.ravel(), s.ravel(), v.ravel()]))
    out = [*first]
    d2 = ((grid[:, None, :] - first[None]) ** 2).sum(axis=2).min(axis=1)
    while len(out) < n:
        j = int(np.argmax(d2))  # the lowest index on ties: deterministic
        out.append(grid[j])
        d2 = np.minimum(d2, ((grid - grid[j]) ** 2).sum(axis=1))
    return np.array(out)


def hsv_to_rgb(hsv: np.ndarray) -> np.ndarray:
    """(m, 3) HSV (0..1) to RGB (0..1) of float64 rows, as matplotlib.colors.hsv_to_rgb computes it."""
    h, s, v = hsv[:, 0], hsv[:, 1], hsv[:, 2]
    i = (h * 6.0).astype(int)
    f = (h * 6.0) - i
    p = v * (1.0 - s)
    q = v * (1.0 - s * f)
    t = v * (1.0 - s * (1.0 - f))
    rgb = np.empty_like(hsv)
    for sector, (r, g, b) in enumerate(((v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q))):
        idx = i % 6 == 0 if sector == 0 else i == sector
        rgb[idx, 0], rgb[idx, 1], rgb[idx, 2] = r[idx], g[idx], b[idx]
    grey = s == 0
    rgb[grey] = v[grey, None]
    return rgb
