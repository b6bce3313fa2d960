"""The robots' colours without matplotlib (orchestrator/plots/colors.py) are matplotlib's: its
tab20 and its hsv_to_rgb, so every figure and station keeps its colours; and a live station's
start-up (orchestrator/live/info.py) imports no matplotlib."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings, strategies as st
from matplotlib import colormaps
from matplotlib.colors import hsv_to_rgb as mpl_hsv_to_rgb

from orchestrator.plots import colors

ROOT = Path(__file__).resolve().parent.parent


def _sequence_with_matplotlib(n: int) -> np.ndarray:
    """colors._sequence as it was written on matplotlib (the reference)."""
    tab20 = np.array(colormaps["tab20"].colors)
    first = np.vstack([tab20[0::2], tab20[1::2]])
    if n <= len(first):
        return first
    per = len(colors._SATURATIONS) * len(colors._VALUES)
    hues = max(colors._HUES, -(-(n - len(first)) // per))
    h, s, v = np.meshgrid(np.arange(hues) / hues, colors._SATURATIONS, colors._VALUES, indexing="ij")
    grid = mpl_hsv_to_rgb(np.column_stack([h.ravel(), s.ravel(), v.ravel()]))
    out = [*first]
    d2 = ((grid[:, None, :] - first[None]) ** 2).sum(axis=2).min(axis=1)
    while len(out) < n:
        j = int(np.argmax(d2))
        out.append(grid[j])
        d2 = np.minimum(d2, ((grid - grid[j]) ** 2).sum(axis=1))
    return np.array(out)


def test_tab20_is_matplotlibs():
    ours = np.array([[int(c[i:i + 2], 16) / 255 for i in (0, 2, 4)] for c in colors._TAB20])
    assert np.array_equal(ours, np.array(colormaps["tab20"].colors))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=30))
def test_hsv_to_rgb_is_matplotlibs(rows):
    hsv = np.array(rows, dtype=np.float64)
    assert np.array_equal(colors.hsv_to_rgb(hsv), mpl_hsv_to_rgb(hsv))


def test_the_robots_colours_are_unchanged():
    for n in (1, 4, 20, 21, 150, 1200):
        assert np.array_equal(colors.robot_colors(n), _sequence_with_matplotlib(max(n, 20))[:n]), n


def test_a_station_start_imports_no_matplotlib(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", "import sys, orchestrator.live.info, orchestrator.plots; "
                           "print(' '.join(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == []
