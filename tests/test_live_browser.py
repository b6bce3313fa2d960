"""The station page in a real browser (Debian's chromium through Playwright).

(1) Playback (``lvca view``'s server) of a small run folder: the page loads, the arena is
drawn, the slider and play move the time. (2) A live run through the real ``lvca live`` (run
in the test's process): the page takes the one live robot, holds the up arrow for 2 s, lets
go, says done; signals.csv shows the robot's v_ref rising along the keyboard's ramp to v_max,
and falling back to 0 by the dead-man rule. (3) Two live robots, ``lvca live`` in a process of
its own: the page holds the command at 0 while the run waits, Enter on the focused Done does
nothing, Done (confirmed) stops the sending and the latency figure, a refused take shows the
server's error until a take succeeds, and killing the server shows "disconnected". A
screenshot of each page is saved in the test's tmp_path and, if set, in the folder named by
LVCA_TEST_ARTIFACTS.
"""
from __future__ import annotations

import contextlib
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from _browser import (browser, keep as _keep, lvca_live, lvca_live_here,  # noqa: F401 (browser: a fixture)
                      new_page as _page)
from orchestrator.live.view import ViewServer
from orchestrator.output import read_signals
from orchestrator.run import run_to_folder
from orchestrator import load_scenario

#: m/s and m/s^2 of the station's keyboard (station.js RAMP_V)
V_MAX, RAMP_V = 0.4, 0.5

ROBOTS = """
[[robots]]
name = "me"
goal = [2.0, 0.0]
v_max = {v_max}
[robots.parameters]
x0 = -2.0
y0 = 0.0
theta0 = 0.0
[robots.operator]
type = "{me}"

[[robots]]
name = "other"
goal = [-2.0, 1.5]
[robots.parameters]
x0 = 2.0
y0 = 1.5
theta0 = 3.141592653589793
[robots.operator]
type = "human"
"""
HEAD = """
name = "{name}"
h = 0.01
t_end = {t_end}
start_delay = 0.5
arena = {{ x = [-3.0, 3.0], y = [-2.5, 2.5], walls = true }}
[[obstacles]]
name = "block"
points = [[-0.4, -1.0], [0.4, -1.0], [0.0, -0.4]]
[[obstacles]]
name = "post"
center = [0.0, 1.6]
radius = 0.3
[defaults]
fmu = "{{fmus}}/2.0/Unicycle.fmu"
"""


def _scenario(path: Path, name: str, t_end: float, me: str) -> Path:
    path.write_text(HEAD.format(name=name, t_end=t_end) + ROBOTS.format(v_max=V_MAX, me=me))
    return path


#: JS: pixels of the arena canvas whose colour is within 40 of rgb(r, g, b) (per channel)
_COUNT = """([r, g, b]) => {
  const c = document.getElementById("arena");
  const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
  let n = 0;
  for (let i = 0; i < d.length; i += 4)
    if (Math.abs(d[i] - r) < 40 && Math.abs(d[i + 1] - g) < 40 && Math.abs(d[i + 2] - b) < 40) n++;
  return n;
}"""


def _rgb(color: str) -> list[int]:
    return [int(color[i:i + 2], 16) for i in (1, 3, 5)]


def test_playback_draws_the_arena_and_moves_in_time(browser, tmp_path):
    run = tmp_path / "run"
    result, _ = run_to_folder(load_scenario(_scenario(tmp_path / "small.toml", "small", 4.0, "human")), run)
    assert result.error is None
    server = ViewServer(run, port=0)
    host, port = server.start()
    errors: list[str] = []
    page = _page(browser, errors)
    try:
        page.goto(server.url + "&robot=me")  # the page carries its ?token= into /api/session and /api/run
        page.wait_for_function("document.getElementById('time').max > 0")
        page.wait_for_timeout(200)  # a frame of the draw loop
        info = json.loads(page.evaluate("JSON.stringify(S.info)"))
        me = next(r for r in info["robots"] if r["name"] == "me")
        hatch = page.evaluate(_COUNT, [138, 109, 69])  # the hatch lines of the obstacles (arena.js)
        blue = page.evaluate(_COUNT, _rgb(me["color"]))
        assert hatch > 200 and blue > 100, (hatch, blue)
        assert page.locator("#robots li").count() == 2
        before = page.evaluate("document.getElementById('arena').toDataURL()")
        last = page.evaluate("S.run.times.length - 1")
        page.locator("#time").evaluate(f"e => {{ e.value = {last}; e.dispatchEvent(new Event('input')); }}")
        assert page.locator("#time-label").inner_text() == "4.00 s"
        assert "t = 4.00 s of 4.00 s" in page.locator("#status").inner_text()
        page.wait_for_timeout(200)
        assert page.evaluate("document.getElementById('arena').toDataURL()") != before
        v_end = read_signals(run)["me.v"][-1]
        assert page.locator("#bar-v .value").inner_text() == f"{v_end:.2f} m/s"
        page.locator("#time").evaluate("e => { e.value = 0; e.dispatchEvent(new Event('input')); }")
        page.wait_for_timeout(100)
        # back at t = 0 the trails start again: the same picture as at first
        assert page.evaluate("document.getElementById('arena').toDataURL()") == before
        page.select_option("#speed", "4")
        page.focus("#speed")  # the keys work with the focus on the select too
        page.keyboard.press("]")
        assert page.evaluate("S.speed") == 8 and page.locator("#speed").input_value() == "8"
        page.keyboard.press("p")
        page.wait_for_function("S.frame > 10", timeout=10_000)  # playing moves the frame on
        page.click("#play")
        _keep(page, tmp_path, "live_view.png")
    finally:
        page.close()
        server.stop()
    assert errors == []


@contextlib.contextmanager
def _live(tmp_path: Path, name: str, *extra: str, process: bool = False):
    """``lvca live`` of a scenario with one live robot ``me`` (and ``extra`` arguments), in this
    process (``orchestrator.cli.main`` in a thread) or, with ``process``, in a subprocess: yields
    (url, run folder, the run or the process)."""
    scenario = _scenario(tmp_path / f"{name}.toml", name, 30.0, "live")
    with (lvca_live if process else lvca_live_here)(scenario, tmp_path / name, *extra) as live:
        yield live


def _take_me(page, url: str) -> None:
    page.goto(url)
    take = page.locator("#robots li[data-robot='me'] button")
    take.wait_for(state="visible")
    take.click()  # the only live robot: taking it starts the run
    page.wait_for_function("S.own === 'me' && S.status === 'running'", timeout=20_000)


def _say_done(page, proc) -> None:
    asked = []
    page.once("dialog", lambda d: (asked.append(d.message), d.accept()))
    page.click("#done")
    page.wait_for_function("S.ended !== null", timeout=20_000)
    assert "ended" in page.locator("#status").inner_text()
    assert proc.wait(timeout=30) == 0, proc.stderr.read()
    assert len(asked) == 1 and "ends the run for everyone" in asked[0]  # the only live robot
    assert page.locator("#input").inner_text() == "not sending (done)"


def _check_summary(out: Path) -> None:
    summary = json.loads((out / "summary.json").read_text())
    station = summary["live"]["stations"]["me"]
    assert station["clamped"] == 0 and station["errors"] == 0  # the page keeps to the limits itself
    assert summary["live"]["ended_by"] == "every live operator done"


def test_live_station_takes_the_robot_and_drives_it_from_the_keyboard(browser, tmp_path):
    errors: list[str] = []
    page = _page(browser, errors)
    with _live(tmp_path, "keys") as (url, out, proc):
        try:
            _take_me(page, url)
            page.keyboard.down("ArrowUp")
            page.wait_for_timeout(2000)
            page.keyboard.up("ArrowUp")
            page.wait_for_function("S.you && S.you.v_new > 0")
            _keep(page, tmp_path, "live_station.png")
            page.wait_for_function("S.cmd.v === 0", timeout=10_000)  # the dead-man, 0.5 s after the key
            page.wait_for_timeout(300)
            _say_done(page, proc)
        finally:
            page.close()
    assert errors == []
    sig = read_signals(out)
    v_ref = sig["me.v_ref"]
    assert v_ref.max() == pytest.approx(V_MAX, abs=1e-12)  # the keyboard's level: v_max (2 s at 0.5 m/s^2 > 0.4)
    ramp = v_ref[(v_ref > 0.05) & (v_ref < V_MAX - 0.05)]
    # a ramp, not a jump: at 0.5 m/s^2 and commands every 20 ms, 0.05 -> 0.35 m/s takes ~30 commands;
    # a page starved of CPU sends fewer, each a larger step, but a jump would leave at most one level
    levels = np.unique(ramp)
    assert len(levels) >= 5 and np.all(np.diff(levels) <= 0.5 * 0.2 + 1e-9), levels
    top = np.flatnonzero(v_ref == v_ref.max())
    assert v_ref[-1] == 0.0 and v_ref[top[-1]:].min() == 0.0  # back to 0 after the key, and it stays
    assert np.all(sig["me.omega_ref"] == 0.0)  # no turn key
    assert sig["me.v"].max() > 0.2  # the robot moved
    with open(out / "live" / "commands.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and {r["robot"] for r in rows} == {"me"}
    assert max(float(r["v_ref"]) for r in rows) == pytest.approx(V_MAX, abs=1e-12)
    _check_summary(out)


#: a gamepad (standard mapping) whose sticks the test sets through window.fakePad.axes; its
#: vibration actuator records every effect in window.rumbles
FAKE_PAD = """
window.rumbles = [];
window.fakePad = {
  id: "fake pad", index: 0, connected: true, mapping: "standard", axes: [0, 0, 0, 0], buttons: [],
  vibrationActuator: { playEffect(type, p) { window.rumbles.push([type, p.strongMagnitude, p.weakMagnitude]);
                                             return Promise.resolve("complete"); } },
};
navigator.getGamepads = () => [window.fakePad];
"""


def test_live_station_drives_from_the_gamepad_and_rumbles(browser, tmp_path):
    errors: list[str] = []
    page = _page(browser, errors)
    page.add_init_script(FAKE_PAD)
    with _live(tmp_path, "pad") as (url, out, proc):
        try:
            _take_me(page, url)
            # left stick 55 % forward: (0.55 - 0.1) / 0.9 = half of v_max; right stick inside the dead zone
            page.evaluate("window.fakePad.axes = [0.0, -0.55, 0.08, 0.0]")
            page.wait_for_function("S.you && Math.abs(S.you.force) > 0.5", timeout=15_000)  # the filter cuts
            page.wait_for_function("window.rumbles.some(r => r[1] > 0)")
            page.evaluate("window.fakePad.axes = [0.0, 0.0, 0.0, 0.0]")
            page.wait_for_function("S.cmd.v === 0", timeout=10_000)  # the dead-man, 0.5 s after the stick
            page.wait_for_timeout(300)
            rumbles = page.evaluate("window.rumbles")
            _say_done(page, proc)
        finally:
            page.close()
    assert errors == []
    assert {r[0] for r in rumbles} == {"dual-rumble"}
    assert all(0 <= r[1] <= 1 and r[1] == r[2] for r in rumbles)
    sig = read_signals(out)
    v_ref = sig["me.v_ref"]
    assert v_ref.max() == pytest.approx(V_MAX * 0.5, abs=1e-9)
    assert v_ref[-1] == 0.0
    assert np.all(sig["me.omega_ref"] == 0.0)  # the dead zone
    f_max = 25.0 * V_MAX  # k_v (the default) * v_max, N
    assert max(r[1] for r in rumbles) <= np.abs(sig["me.force"]).max() / f_max + 1e-9
    _check_summary(out)


def test_live_station_waits_at_zero_says_done_once_asked_and_shows_a_lost_server(browser, tmp_path):
    errors: list[str] = []
    page, other = _page(browser, errors), _page(browser, errors)
    asked = []  # every confirmation the page asks for, accepted
    page.on("dialog", lambda d: (asked.append(d.message), d.accept()))
    with _live(tmp_path, "two", "--live", "me,other", process=True) as (url, out, proc):  # killed below
        try:
            page.goto(url)
            page.locator("#robots li[data-robot='me'] button").click()
            page.wait_for_function("S.own === 'me' && S.status === 'waiting'", timeout=20_000)
            page.keyboard.down("ArrowUp")  # held while the run waits: no ramp yet
            page.wait_for_timeout(300)
            assert page.evaluate("S.cmd.v") == 0
            assert "held at 0 until the run starts" in page.locator("#input").inner_text()
            page.focus("#done")
            page.keyboard.press("Enter")  # not a click: Done stays unsaid, nothing asked
            other.goto(url + "&robot=me")  # taken: the server's error, over the page
            box = other.locator("#errors div")
            box.first.wait_for(timeout=10_000)
            assert "already driven" in box.first.inner_text()
            assert other.evaluate("getComputedStyle(document.getElementById('errors')).position") == "fixed"
            other.locator("#robots li[data-robot='other'] button").click()  # the run starts
            other.wait_for_function("S.own === 'other'", timeout=10_000)
            assert box.count() == 0  # a successful take clears the errors
            page.wait_for_function("S.status === 'running' && S.cmd.v > 0.05", timeout=20_000)
            page.keyboard.up("ArrowUp")
            page.wait_for_function("document.getElementById('status').innerText.includes('reply time')")
            assert page.evaluate("S.doneSent") is False and asked == []
            page.click("#done")
            page.wait_for_function("S.you && S.you.status === 'done'", timeout=10_000)
            assert len(asked) == 1 and "(other) are done too" in asked[0]
            page.wait_for_timeout(100)
            status = page.locator("#status").inner_text()
            assert status.startswith("running") and "reply time" not in status  # other still drives
            assert page.locator("#input").inner_text() == "not sending (done)"
            proc.kill()  # the server dies: both pages must say so
            for p in (page, other):
                p.wait_for_function("document.getElementById('status').innerText.startsWith('disconnected')",
                                    timeout=10_000)
                assert p.evaluate("S.own") is None
                assert "(yours)" not in p.locator("#own-title").inner_text()
            _keep(page, tmp_path, "live_lost.png")
        finally:
            page.close()
            other.close()
    assert [e for e in errors if "WebSocket" not in e] == []  # the reconnection attempts fail, as they should


CROSSING = """
name = "crossing"
h = 0.01
t_end = 9.0
[filter]
method = "none"
[[obstacles]]
name = "post"
center = [0.0, 0.6]
radius = 0.25
[defaults]
fmu = "{fmus}/2.0/Unicycle.fmu"
[[robots]]
name = "left"
goal = [3.0, 0.0]
[robots.parameters]
x0 = -2.0
y0 = 0.0
theta0 = 0.0
[robots.operator]
type = "scripted"
v_ref = 0.5
omega_ref = 0.0
[[robots]]
name = "right"
goal = [-3.0, 0.1]
[robots.parameters]
x0 = 2.0
y0 = 0.1
theta0 = 3.141592653589793
[robots.operator]
type = "scripted"
v_ref = 0.5
omega_ref = 0.0
"""


def test_playback_marks_overlaps_and_stalls_on_the_timeline_and_says_live(browser, tmp_path):
    (tmp_path / "crossing.toml").write_text(CROSSING)
    run = tmp_path / "run"
    result, _ = run_to_folder(load_scenario(tmp_path / "crossing.toml"), run)
    assert result.error is None
    summary = json.loads((run / "summary.json").read_text())
    summary["live"] = {"robots": ["right"]}  # as `lvca live --live right` writes it
    summary["robots"]["left"]["stall"] = {"start": 6.0, "duration": 2.0, "binding": "right"}
    (run / "summary.json").write_text(json.dumps(summary))
    server = ViewServer(run, port=0)
    server.start()
    errors: list[str] = []
    page = _page(browser, errors)
    try:
        page.goto(server.url)
        page.wait_for_function("document.querySelectorAll('#marks span').length > 0")
        marks = page.evaluate("S.run.marks")
        spans = page.evaluate("""[...document.querySelectorAll('#marks span')].map(e => ({kind: e.dataset.kind,
            left: parseFloat(e.style.left), width: parseFloat(e.style.width), title: e.title,
            cls: e.className}))""")
        slider = page.locator("#time").bounding_box()
        strip = page.locator("#marks").bounding_box()
        states = page.evaluate("[...document.querySelectorAll('#robots li')].map(li => li.querySelector('.state').textContent)")
        _keep(page, tmp_path, "view_marks.png")
        stall = [i for i, m in enumerate(marks) if m["kind"] == "stall"][0]
        page.locator("#marks span").nth(stall).click()
        frame_t = page.evaluate("S.run.times[S.frame]")
    finally:
        page.close()
        server.stop()
    assert errors == []
    assert states == ["modelled", "live"]
    assert {m["kind"] for m in marks} == {"overlap", "contact", "stall"}
    assert [s["kind"] for s in spans] == [m["kind"] for m in marks]
    t_end = 9.0
    for s, m in zip(spans, marks):
        assert s["left"] == pytest.approx(100 * m["t0"] / t_end, abs=1e-3)  # CSS keeps some 6 digits
        assert s["width"] == pytest.approx(100 * (m["t1"] - m["t0"]) / t_end, abs=1e-3)
        assert s["cls"] == ("stall" if m["kind"] == "stall" else "overlap")
    assert "left stalled (held back by right): 6.00–8.00 s" in spans[stall]["title"]
    assert abs(strip["x"] - slider["x"]) < 2 and abs(strip["width"] - slider["width"]) < 2  # under the slider
    assert frame_t == pytest.approx(6.0, abs=0.021)  # a click on a mark goes to its start
