"""Figures that scale (orchestrator/plots): colours, pages, the minimum separation, the GIF.

A 20-robot run of 2 s (robots on a circle driving at its centre, so LVCA acts)
is written by the real run folder; every figure of it is kept open to look at
its artists, and the minimum separation is checked against a brute force over
every pair of every row.
"""
from __future__ import annotations

import itertools
import math
import shutil

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image
from scipy.spatial.distance import pdist

from orchestrator.cli import main
from orchestrator.compare import plot_comparison
from orchestrator.output import read_signals
from orchestrator.plots import animate_run, color_map, min_separation, plot_run, robot_colors
from orchestrator.plots.animation import frame_rows
from orchestrator.plots.timeseries import PER_PAGE, pages
from orchestrator.run import run_to_folder
from orchestrator import load_scenario

N = 20
T_END, H = 2.0, 0.02


def circle_scenario(n: int) -> dict:
    robots = []
    for i in range(n):
        a = 2 * math.pi * i / n
        robots.append({
            "name": f"robot{i + 1}", "fmu": "{fmus}/2.0/Unicycle.fmu",
            "footprint_radius": 0.2 + 0.01 * (i % 3), "safety_radius": 0.35 + 0.02 * (i % 2),
            "goal": [-3.0 * math.cos(a), -3.0 * math.sin(a)],
            "parameters": {"x0": 3.0 * math.cos(a), "y0": 3.0 * math.sin(a), "theta0": a + math.pi},
            "operator": {"type": "scripted", "v_ref": 0.5, "omega_ref": 0.1},
        })
    # tests of the plots: the paper variant, under which the circle's robots move through the run
    # (the safe variant slows the close-packed circle alike, to symmetric poses: tied nearest pairs)
    return {"name": f"circle{n}", "h": H, "t_end": T_END, "start_delay": 0.2,
            "filter": {"tau": 2.0, "variant": "paper"}, "robots": robots}


@pytest.fixture(scope="module")
def run20(tmp_path_factory):
    out = tmp_path_factory.mktemp("plots") / "circle20"
    result, summary = run_to_folder(load_scenario(circle_scenario(N)), out)
    assert result.error is None
    return out


@pytest.fixture(scope="module")
def figures(run20):
    """plot_run's paths and its figures, left open."""
    close = plt.close
    before = set(plt.get_fignums())
    plt.close = lambda *a, **k: None
    try:
        paths = plot_run(run20)
    finally:
        plt.close = close
    figs = [plt.figure(k) for k in sorted(set(plt.get_fignums()) - before)]
    yield paths, figs
    for f in figs:
        plt.close(f)


def test_colours_are_distinct_for_any_number_of_robots():
    for n in range(1, 61):
        c = robot_colors(n)
        assert c.shape == (n, 3) and ((0 <= c) & (c <= 1)).all()
        if n > 1:
            assert pdist(c).min() > 0.09, n  # tab20's closest pair is 0.098 apart
    # robot i keeps its colour whatever the number of robots, and the first ten are tab10
    assert np.array_equal(robot_colors(60)[:7], robot_colors(7))
    assert np.allclose(robot_colors(10), plt.get_cmap("tab10").colors)


def _robot_artists(fig):
    """(name, rgb) of every artist a figure tags as a robot's (gid "robot:<name>")."""
    out = []
    for a in fig.findobj(lambda a: str(a.get_gid() or "").startswith("robot:")):
        name = a.get_gid().split(":", 1)[1]
        if hasattr(a, "get_markerfacecolor") and a.get_marker() not in (None, "None", ""):
            rgb = a.get_markeredgecolor() if a.get_markerfacecolor() == "none" else a.get_markerfacecolor()
        elif hasattr(a, "get_facecolor") and not hasattr(a, "get_text"):
            face = a.get_facecolor()
            rgb = face if a.get_fill() and face[3] > 0 else a.get_edgecolor()  # a spine has no face
        else:
            rgb = a.get_color()
        out.append((name, to_rgb(rgb)))
    return out


def test_every_figure_gives_a_robot_the_same_colour(run20, figures, tmp_path):
    paths, figs = figures
    colours = color_map([f"robot{i + 1}" for i in range(N)])
    seen = {}
    for fig in figs:
        for name, rgb in _robot_artists(fig):
            assert rgb == pytest.approx(colours[name]), (fig.get_label(), name)
            seen.setdefault(name, set()).add(fig.number)
    # every robot appears in its Fig. 9 page, its Fig. 10 page, Fig. 11 and the separation figure
    assert set(seen) == set(colours) and all(len(f) == 4 for f in seen.values())
    # the comparison figure too
    for m in ("lvca", "none"):
        shutil.copytree(run20, tmp_path / m)
    close = plt.close
    plt.close = lambda *a, **k: None
    try:
        plot_comparison(tmp_path, ["lvca", "none"])
        fig = plt.gcf()
    finally:
        plt.close = close
    tagged = _robot_artists(fig)
    plt.close(fig)
    assert {n for n, _ in tagged} == set(colours)
    assert all(rgb == pytest.approx(colours[n]) for n, rgb in tagged)


def test_twenty_robots_are_paged(run20, figures):
    paths, figs = figures
    n_pages = math.ceil(N / PER_PAGE)
    names = sorted(p.name for p in paths)
    expected = ["fig10_force.png", *(f"fig10_force_p{k}.png" for k in range(2, n_pages + 1)),
                "fig11_trajectories.png", "fig9_velocities.png",
                *(f"fig9_velocities_p{k}.png" for k in range(2, n_pages + 1)), "fig_min_separation.png"]
    assert names == sorted(expected)
    assert all(p.exists() and p.stat().st_size > 0 for p in paths)
    panels = [sum(ax.get_visible() for ax in f.axes) for f in figs[:2 * n_pages]]
    per_page = [len(g) for g in pages(N)]
    assert per_page == [8, 8, 4]
    assert panels == per_page * 2  # Fig. 9's pages, then Fig. 10's


def test_pages_keep_the_papers_layout_up_to_four_robots():
    assert pages(4) == [range(4)] and pages(1) == [range(1)]
    assert [list(g) for g in pages(9)] == [list(range(8)), [8]]


def test_min_separation_is_the_brute_force(run20):
    sig = read_signals(run20)
    names = [f"robot{i + 1}" for i in range(N)]
    sc = circle_scenario(N)["robots"]
    rf = [r["footprint_radius"] for r in sc]
    rs = [r["safety_radius"] for r in sc]
    pos = np.stack([np.column_stack([sig[f"{n}.x"], sig[f"{n}.y"]]) for n in names], axis=1)
    sep = min_separation(pos, rf, rs)
    for k in range(0, len(pos), 7):
        best_f, best_s, pair = math.inf, math.inf, None
        nearest = [math.inf] * N
        for i, j in itertools.combinations(range(N), 2):
            d = math.dist(pos[k, i], pos[k, j])
            if d - rf[i] - rf[j] < best_f:
                best_f, pair = d - rf[i] - rf[j], (i, j)
            best_s = min(best_s, d - rs[i] - rs[j])
            nearest[i] = min(nearest[i], d - rf[i] - rf[j])
            nearest[j] = min(nearest[j], d - rf[i] - rf[j])
        assert sep.footprint[k] == pytest.approx(best_f, abs=1e-12)
        assert sep.safety[k] == pytest.approx(best_s, abs=1e-12)
        assert tuple(sep.pair[k]) == pair
        assert sep.nearest[k] == pytest.approx(nearest, abs=1e-12)
    assert min_separation(pos[:, :1], rf[:1], rs[:1]) is None
    # the run's own summary saw the same minimum (it sees every step, as recorded here)
    import json
    summary = json.loads((run20 / "summary.json").read_text())
    assert sep.footprint.min() == pytest.approx(summary["min_separation"], abs=1e-12)


def test_gif_frames_and_size(run20):
    rows = len(read_signals(run20)["time"])
    assert rows == round(T_END / H) + 1
    gif = animate_run(run20, fps=10, max_duration=10)  # 2 s plays in real time: 21 frames
    with Image.open(gif["path"]) as im:
        assert (im.n_frames, im.size) == (21, (480, 480))
        assert im.info["duration"] == 100
    assert gif["frames"] == 21 and gif["speed"] == pytest.approx(1.0)
    short = animate_run(run20, fps=5, max_duration=1.0, path=run20 / "short.gif")  # 5 frames, 2 s in 1 s
    with Image.open(short["path"]) as im:
        assert im.n_frames == 5
    assert short["speed"] == pytest.approx(T_END * 5 / 4)


def test_frame_rows():
    t = np.arange(401) * 0.1  # 40 s every 0.1 s
    k = frame_rows(t, 10, 10)
    assert len(k) == 100 and k[0] == 0 and k[-1] == 400 and (np.diff(k) > 0).all()
    coarse = np.arange(5) * 1.0  # rows sparser than frames: each row once
    assert list(frame_rows(coarse, 10, 10)) == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="fps"):
        frame_rows(t, 0, 10)


def test_plot_cli(capsys, tmp_path):
    run2 = tmp_path / "circle2"
    assert run_to_folder(load_scenario({**circle_scenario(2), "t_end": 3.0}), run2)[0].error is None
    assert main(["plot", str(run2), "--animate", "--fps", "4", "--duration", "1.5"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[:4] == [f"wrote {run2}/{f}" for f in ("fig9_velocities.png", "fig10_force.png",
                                                     "fig11_trajectories.png", "fig_min_separation.png")]
    # 3 s at 4 frames per second would be 13 frames: at most 1.5 s of GIF is 6, 2.4x real time
    assert out[4:] == [f"wrote {run2}/animation.gif (6 frames at 4 fps, 480x480 px, 2.4x real time)"]
    with Image.open(run2 / "animation.gif") as im:
        assert im.n_frames == 6
    assert main(["plot", str(run2), "--fps", "0"]) == 2
    assert "--fps 0 must be a positive number" in capsys.readouterr().err
    assert main(["plot", str(tmp_path)]) == 2
    assert "signals.csv (or signals.parquet) not found" in capsys.readouterr().err


# ---- Fig. 11: each path in its robot's colour, readable at 5, 10 and 30 robots -------------------

def _open_figures(call):
    """Run ``call()`` with plt.close disabled; return the figures it left open."""
    close = plt.close
    before = set(plt.get_fignums())
    plt.close = lambda *a, **k: None
    try:
        call()
    finally:
        plt.close = close
    return [plt.figure(k) for k in sorted(set(plt.get_fignums()) - before)]


def _on_white_ramp(colors, rgb):
    """Per row of ``colors``, the share a of ``rgb`` with colors = (1 - a) white + a rgb, checked
    for every channel (a colour off that line is another robot's or a colormap's)."""
    colors, rgb = np.asarray(colors)[:, :3], np.asarray(rgb)
    j = int(np.argmax(1.0 - rgb))  # the channel farthest from white carries a
    a = (1.0 - colors[:, j]) / (1.0 - rgb[j])
    assert np.allclose(colors, (1.0 - a[:, None]) + a[:, None] * rgb[None, :], atol=1e-9)
    return a


@pytest.mark.parametrize("n", [5, 10, 30])
def test_fig11_draws_each_path_in_its_robots_colour(n, tmp_path):
    from orchestrator.plots import plot_trajectories
    from orchestrator.plots._base import Run
    from orchestrator.scenario.toml import dumps

    sc = circle_scenario(n)
    sc["t_end"] = 2.0
    path = tmp_path / f"circle{n}.toml"
    path.write_text(dumps(sc), encoding="utf-8")
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    # Fig. 11 alone, as lvca plot draws it (plot_run; its other figures of 30 robots take four times
    # as long): that lvca plot writes it is test_plot_cli's
    figs = _open_figures(lambda: plot_trajectories(Run(out)))
    assert (out / "fig11_trajectories.png").stat().st_size > 0
    [fig] = [f for f in figs if f.axes[0].get_title().startswith("Fig. 11")]
    _check_fig11(fig, out, n)


def _check_fig11(fig, out, n):
    """Fig. 11 of the run folder ``out`` of ``n`` robots, read back from its artists."""
    from orchestrator.plots.trajectories import START_SHADE, dot_interval

    figs = [fig]
    ax = fig.axes[0]
    names = [f"robot{i + 1}" for i in range(n)]
    colours = color_map(names)
    sig = read_signals(out)
    t = sig["time"]
    try:
        paths = {c.get_gid().split(":", 1)[1]: c for c in ax.collections if str(c.get_gid()).startswith("path:")}
        assert list(paths) == names
        for name, lc in paths.items():
            # the path is the robot's, segment by segment
            xy = np.column_stack([sig[f"{name}.x"], sig[f"{name}.y"]])
            segs = lc.get_segments()
            assert np.array_equal(np.array([s[0] for s in segs]), xy[:-1])
            assert np.array_equal(np.array([s[1] for s in segs]), xy[1:])
            # its colour is the robot's, mixed with white: light at the start, full at the end
            a = _on_white_ramp(lc.get_colors(), colours[name])
            assert len(a) == len(segs) and (np.diff(a) >= -1e-12).all()
            assert a[0] == pytest.approx(START_SHADE, abs=0.02) and a[-1] == pytest.approx(1.0)
            own = np.array(lc.get_colors()[-1][:3])
            nearest = min(names, key=lambda m: np.sum((np.array(colours[m]) - own) ** 2))
            assert nearest == name
        # a dot every `every` s, in the robot's colour, at the robot's position then
        every = dot_interval(t[-1] - t[0])
        for name in names:
            dots = [ln for ln in ax.lines if ln.get_gid() == f"robot:{name}" and ln.get_markersize() == 3]
            assert len(dots) == 1 and to_rgb(dots[0].get_markerfacecolor()) == pytest.approx(colours[name])
            times = np.arange(1, int(round((t[-1] - t[0]) / every)) + 1) * every
            rows = [int(np.argmin(np.abs(t - s))) for s in times]
            assert np.array_equal(dots[0].get_xdata(), sig[f"{name}.x"][rows])
        # the legend names every robot in its colour, beside the axes, its entries apart
        legend = ax.get_legend()
        assert [x.get_text() for x in legend.get_texts()] == names
        assert [to_rgb(h.get_color()) for h in legend.legend_handles] == [pytest.approx(colours[m]) for m in names]
        renderer = fig.canvas.get_renderer()
        boxes = [x.get_window_extent(renderer) for x in legend.get_texts()]
        assert not any(b.overlaps(c) for b, c in itertools.combinations(boxes, 2))
        assert not legend.get_window_extent(renderer).overlaps(ax.get_window_extent(renderer))
        assert legend.get_window_extent(renderer).x1 <= fig.bbox.x1  # inside the figure
        # the start labels that are left do not pile up; five robots 3.5 m apart keep all theirs
        labels = [x for x in ax.texts if str(x.get_gid()).startswith("label:")]
        label_boxes = [x.get_window_extent(renderer) for x in labels]
        assert not any(b.overlaps(c) for b, c in itertools.combinations(label_boxes, 2))
        assert len(labels) == n if n == 5 else 0 < len(labels) <= n
    finally:
        for f in figs:
            plt.close(f)


def test_time_dots_are_a_1_2_5_step():
    from orchestrator.plots.trajectories import MAX_TIME_DOTS, dot_interval

    steps = sorted(b * 10.0 ** k for b in (1, 2, 5) for k in range(-3, 5))
    for duration in (0.05, 0.3, 1.0, 2.0, 6.0, 12.0, 13.0, 40.0, 59.7, 100.0, 3600.0):
        every = dot_interval(duration)
        assert any(every == pytest.approx(s) for s in steps), duration
        assert duration / every <= MAX_TIME_DOTS + 1e-9
        smaller = [s for s in steps if s < every * (1 - 1e-9)]
        assert duration / max(smaller) > MAX_TIME_DOTS, duration  # the finest such step
