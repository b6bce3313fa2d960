"""What an operator sees at the station (issue 21, "a station an operator understands"), in a
real browser (Debian's chromium through Playwright) on the real ``lvca live``, run in the test's
process (``orchestrator.cli.main`` in a thread): the status never says driving while the robot
is held at 0; a "slowed by" banner with the thing highlighted and the free side; a contact
alarm, "arrived", the goal distance and the result screen; the note that explains an actual
speed above the allowed one; the labels kept clear of each other with 4 robots within 1 m; the
key help inside a 1280x800 window; touch controls that drive a robot from a phone (390x844,
touch); the "sending late" warning on a page blocked past half the dead-man time. Screenshots
go to the test's tmp_path and, if set, LVCA_TEST_ARTIFACTS.
"""
from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np
import pytest

from _browser import (browser, keep as _keep, lvca_live_here, new_page as _page,  # noqa: F401 (a fixture)
                      watch as _watch)
from orchestrator.live.view import ViewServer
from orchestrator.output import read_signals
from orchestrator.run import run_to_folder
from orchestrator import load_scenario

V_MAX = 0.4  # m/s of the live robots

HEAD = """
name = "{name}"
h = 0.01
t_end = 60.0
start_delay = 0.5
goal_tolerance = 0.2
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
ROBOT = """
[[robots]]
name = "{name}"
goal = {goal}
v_max = {v_max}
[robots.parameters]
x0 = {x}
y0 = {y}
theta0 = {theta}
[robots.operator]
type = "{operator}"
"""
#: me (live) crosses west to east past the block; other (modelled) crosses east to west above
TWO = [dict(name="me", goal="[2.0, 0.0]", x=-2.0, y=0.0, theta=0.0, operator="live"),
       dict(name="other", goal="[-2.0, 1.5]", x=2.0, y=1.5, theta=3.141592653589793, operator="human")]


def _write(path: Path, robots: list[dict], name: str) -> Path:
    path.write_text(HEAD.format(name=name) + "".join(ROBOT.format(v_max=V_MAX, **r) for r in robots))
    return path


@contextlib.contextmanager
def _live(tmp_path: Path, name: str, robots: list[dict] = TWO, *extra: str):
    """``lvca live`` of a scenario of ``robots``, in this process (what the page shows is what these tests
    are about; tests/test_live_browser.py runs it as a process): yields (url, run folder, the run)."""
    with lvca_live_here(_write(tmp_path / f"{name}.toml", robots, name), tmp_path / name, *extra) as live:
        yield live


def _take(page, url: str, robot: str = "me", running: bool = True) -> None:
    page.goto(url)
    take = page.locator(f"#robots li[data-robot='{robot}'] button")
    take.wait_for(state="visible")
    take.click()
    page.wait_for_function(f"S.own === '{robot}'" + (" && S.status === 'running'" if running else ""),
                           timeout=20_000)


def _done(page, proc=None) -> None:
    page.once("dialog", lambda d: d.accept())
    page.click("#done")
    if proc is not None:
        page.wait_for_function("S.ended !== null", timeout=20_000)
        assert proc.wait(timeout=30) == 0, proc.stderr.read()


def _status(page) -> str:
    return page.locator("#status").inner_text()


def test_slowed_by_names_highlights_and_points_to_the_free_side(browser, tmp_path):
    errors: list[str] = []
    page = _page(browser, errors)
    with _live(tmp_path, "slowed") as (url, out, proc):
        try:
            _take(page, url)
            page.keyboard.down("ArrowUp")  # east, past the block on the right: LVCA cuts
            page.wait_for_function("S.you && S.you.slowed_by !== null && S.you.free_side !== null",
                                   timeout=20_000)
            page.wait_for_timeout(100)  # a frame of the draw loop
            got = json.loads(page.evaluate(
                "JSON.stringify({you: S.you, cue: document.getElementById('cue').innerText,"
                " hidden: document.getElementById('cue').hidden, highlight: S.highlight, arrow: S.freeArrow})"))
            _keep(page, tmp_path, "station_slowed.png")
            page.keyboard.up("ArrowUp")
            _done(page, proc)
        finally:
            page.close()
    assert errors == []
    you = got["you"]
    slowed = you["slowed_by"]
    who = slowed["name"] if slowed["kind"] == "robot" else (
        f"the arena's {slowed['name'][6:]} wall" if slowed["name"].startswith("arena.") else f"the obstacle '{slowed['name']}'")
    assert not got["hidden"] and got["cue"].startswith(f"Slowed by {who}")
    assert f"turn {you['free_side']} to get past" in got["cue"]
    assert got["highlight"] == slowed["name"] and got["arrow"]["side"] == you["free_side"]


def test_contact_alarm_arrived_goal_distance_the_result_screen_and_the_key_help_inside_1280_by_800(
        browser, tmp_path):
    # me starts with its footprint overlapping other's; mate starts on its own goal; three more
    # (modelled) robots stand on their goals far off, for a robot list as long as a crowded run's
    robots = [dict(name="me", goal="[2.0, 0.0]", x=-2.0, y=0.0, theta=0.0, operator="live"),
              dict(name="other", goal="[-2.4, 0.0]", x=-2.4, y=0.0, theta=0.0, operator="human"),
              dict(name="mate", goal="[2.0, -2.0]", x=2.0, y=-2.0, theta=0.0, operator="live")]
    robots += [dict(name=f"extra{i}", goal=f"[{x}, 2.1]", x=x, y=2.1, theta=0.0, operator="human")
               for i, x in enumerate((-2.2, -1.2, 1.6))]
    errors: list[str] = []
    page, mate = _page(browser, errors), _page(browser, errors)
    with _live(tmp_path, "contact", robots) as (url, out, proc):
        try:
            _take(page, url, "me", running=False)
            _take(mate, url, "mate")  # every live robot taken: the run starts
            page.wait_for_function("S.status === 'running'", timeout=20_000)
            # the key help, inside a 1280x800 window beside a list of 6 robots
            help_box = page.locator("#help").bounding_box()
            assert page.locator("#help").is_visible() and "let go for 0.5 s and the robot stops" in \
                page.locator("#help").inner_text()
            _keep(page, tmp_path, "station_help.png")
            page.wait_for_function("S.status === 'running' && S.you && S.you.overlap.length > 0", timeout=20_000)
            page.wait_for_timeout(100)
            assert page.locator("#cue").inner_text() == "Contact with other"
            assert page.evaluate("document.body.classList.contains('alarm')")
            assert page.locator("#goal").inner_text() == "Goal: 4.0 m away"
            mate.wait_for_function("S.you && S.you.arrived", timeout=10_000)
            mate.wait_for_timeout(100)
            assert mate.locator("#cue").inner_text() == "Arrived at your goal"
            assert mate.locator("#goal").inner_text().startswith("Arrived (within 0.20 m of your goal)")
            mate.wait_for_function("S.labelRects.some(r => r.name === 'mate (you) ✓')")  # robots[].arrived
            _keep(page, tmp_path, "station_contact.png")
            _done(mate)
            mate.wait_for_function("S.you && S.you.status === 'done'", timeout=10_000)
            _done(page, proc)
            for p in (page, mate):
                p.locator("#result").wait_for(state="visible", timeout=10_000)
            _keep(page, tmp_path, "station_result.png")
            mine, theirs = page.locator("#result").inner_text(), mate.locator("#result").inner_text()
        finally:
            page.close()
            mate.close()
    assert errors == []
    assert "You did not reach your goal" in mine and "Contacts" in mine, mine
    assert "You arrived" in theirs, theirs
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robots"]["mate"]["completion_time"] is not None
    assert help_box["y"] >= 0 and help_box["y"] + help_box["height"] <= 800 and help_box["x"] >= 0 and \
        help_box["x"] + help_box["width"] <= 1280, help_box


def test_the_note_says_why_the_actual_speed_reads_more_than_the_allowed(browser, tmp_path):
    errors: list[str] = []
    page = _page(browser, errors)
    with _live(tmp_path, "brake") as (url, out, proc):
        try:
            _take(page, url)
            assert page.locator("#note").is_hidden()
            page.keyboard.down("ArrowUp")
            page.wait_for_function("S.you && S.robots.find(r => r.name === 'me').v > 0.25", timeout=20_000)
            page.keyboard.up("ArrowUp")
            page.keyboard.press("Space")  # stop: allowed 0 at once, the robot brakes at its motors' limit
            page.wait_for_function("S.robots.find(r => r.name === 'me').v_ref === 0", timeout=5_000)
            # the note, the bar and the robot's state read in one turn of the page's loop: read one by
            # one, a loaded machine let the robot come to rest between them
            seen = page.wait_for_function(
                "!document.getElementById('note').hidden && {note: document.getElementById('note').innerText,"
                " shown: document.querySelector('#bar-v_new .value').innerText,"
                " me: S.robots.find(r => r.name === 'me')}", timeout=5_000).json_value()
            braking, shown, me = seen["note"], seen["shown"], seen["me"]
            _done(page, proc)  # the run ends at once: its last state is mid-brake
            page.wait_for_timeout(200)
            ended = page.locator("#note").inner_text()
            last = page.evaluate("S.robots.find(r => r.name === 'me')")
        finally:
            page.close()
    assert errors == []
    # the safe variant's hold brakes with a reverse command (v_new < 0) while the robot still rolls
    # forward: the allowed bar says 0, not -0.40 m/s
    assert me["v"] > 0.05 and me["v_new"] <= 0.0 and shown == "0.00 m/s", (me, shown)
    assert braking.startswith("Still slowing down: allowed 0.00 m/s, actual"), braking
    assert ended.startswith("The run has ended: the bars show its last state"), ended
    if abs(last["v"]) > 0.05:
        assert "still braking" in ended
    sig = read_signals(out)
    # the cause, in the run's own rows: at the stop v_new leaves [0, v_ref] to brake while v
    # decays over many steps
    stop = np.flatnonzero((sig["me.v_ref"] == 0.0) & (sig["time"] > 1.0) & (sig["me.v"] > 0.2))[0]
    assert sig["me.v_new"][stop] < 0.0 and np.all(sig["me.v"][stop:stop + 20] > 0.05)


def test_labels_stay_clear_of_each_other_with_four_robots_within_a_metre(browser, tmp_path):
    arena = 'arena = { x = [-10.0, 10.0], y = [-7.0, 7.0], walls = true }'
    text = "\n".join(["name = \"crowd\"", "h = 0.01", "t_end = 0.5", arena, "[filter]", "tau = 5.0",
                      "[defaults]", 'fmu = "{fmus}/2.0/Unicycle.fmu"', "footprint_radius = 0.2",
                      "safety_radius = 0.3"])
    for i, (x, y) in enumerate([(0.0, 0.0), (0.5, 0.0), (0.0, 0.5), (0.5, 0.5)]):
        text += (f'\n[[robots]]\nname = "robot{i + 1}"\ngoal = [{x}, {y}]\n[robots.parameters]\n'
                 f"x0 = {x}\ny0 = {y}\ntheta0 = 0.0\n[robots.operator]\ntype = \"scripted\"\nv_ref = 0.0\n"
                 "omega_ref = 0.0\n")
    (tmp_path / "crowd.toml").write_text(text)
    run = tmp_path / "run"
    result, _ = run_to_folder(load_scenario(tmp_path / "crowd.toml"), run)
    assert result.error is None
    server = ViewServer(run, port=0)
    server.start()
    errors: list[str] = []
    page = _page(browser, errors)
    try:
        page.goto(server.url)
        page.wait_for_function("S.labelRects.length === 4", timeout=10_000)
        rects = page.evaluate("S.labelRects")
        size = page.evaluate("[document.getElementById('arena').clientWidth, document.getElementById('arena').clientHeight]")
        at = page.evaluate("S.arenaAt")
        _keep(page, tmp_path, "station_crowd.png")
    finally:
        page.close()
        server.stop()
    assert errors == []
    assert sorted(r["name"] for r in rects) == ["robot1", "robot2", "robot3", "robot4"]
    for i, a in enumerate(rects):
        assert 0 <= a["x"] and a["x"] + a["w"] <= size[0] and 0 <= a["y"] and a["y"] + a["h"] <= size[1]
        for b in rects[i + 1:]:
            apart = (a["x"] + a["w"] <= b["x"] or b["x"] + b["w"] <= a["x"] or
                     a["y"] + a["h"] <= b["y"] or b["y"] + b["h"] <= a["y"])
            assert apart, (a, b)
        # and near its robot: the box's centre within 80 px of the robot's centre
        robot = at[a["name"]]
        assert np.hypot(a["x"] + a["w"] / 2 - robot[0], a["y"] + a["h"] / 2 - robot[1]) < 80, (a, robot)


def _centre(page, selector: str) -> dict:
    b = page.locator(selector).bounding_box()
    return {"x": b["x"] + b["width"] / 2, "y": b["y"] + b["height"] / 2}


def test_a_phone_drives_the_robot_with_the_touch_buttons(browser, tmp_path):
    context = browser.new_context(viewport={"width": 390, "height": 844}, has_touch=True, is_mobile=True,
                                  device_scale_factor=2)
    errors: list[str] = []
    page = _watch(context.new_page(), errors)
    cdp = context.new_cdp_session(page)
    with _live(tmp_path, "touch") as (url, out, proc):
        try:
            _take(page, url)
            assert page.locator("#touch").is_visible()
            up, left = _centre(page, "#touch [data-key='up']"), _centre(page, "#touch [data-key='left']")
            for b in (up, left):
                assert 0 <= b["y"] <= 844  # on the screen without scrolling
            # one finger holds forward; a second one joins on left (multi-touch); then both let go
            cdp.send("Input.dispatchTouchEvent", {"type": "touchStart", "touchPoints": [{**up, "id": 1}]})
            page.wait_for_function("S.cmd.v > 0.3", timeout=10_000)
            cdp.send("Input.dispatchTouchEvent", {"type": "touchStart",
                                                  "touchPoints": [{**up, "id": 1}, {**left, "id": 2}]})
            page.wait_for_function("S.cmd.omega > 0.5", timeout=10_000)
            assert "(touch)" in page.locator("#input").inner_text()
            _keep(page, tmp_path, "station_phone.png")
            cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": [{**up, "id": 1}]})
            cdp.send("Input.dispatchTouchEvent", {"type": "touchEnd", "touchPoints": []})
            page.wait_for_function("S.cmd.v === 0 && S.you && S.you.status === 'stopped'", timeout=10_000)
            page.wait_for_timeout(200)
            assert "driving" not in _status(page)
            _done(page, proc)
        finally:
            page.close()
            context.close()
    assert errors == []
    sig = read_signals(out)
    assert sig["me.v_ref"].max() == pytest.approx(V_MAX, abs=1e-12)  # forward held past the ramp's 0.8 s
    assert sig["me.omega_ref"].max() > 0.5  # and the turn, with both fingers down
    assert sig["me.v_ref"][-1] == 0.0 and sig["me.v"].max() > 0.2


#: JS: the document turns hidden (then visible), with its visibilitychange event
HIDE = """() => { Object.defineProperty(document, "visibilityState", {value: "hidden", configurable: true});
  document.dispatchEvent(new Event("visibilitychange")); }"""
SHOW = """() => { Object.defineProperty(document, "visibilityState", {value: "visible", configurable: true});
  document.dispatchEvent(new Event("visibilitychange")); }"""


#: JS: the page's thread busy for 400 ms: no command for 400 ms > 250 ms, half the dead-man time
BUSY = "() => { const t0 = performance.now(); while (performance.now() - t0 < 400) {} }"


def test_the_status_says_driving_only_on_your_command_a_blocked_page_says_it_sends_late_and_the_log_holds_it(
        browser, tmp_path):
    """One drive serves three checks of the station (one ``lvca live`` run instead of three): the status
    never says driving while the robot is held at 0; a page blocked past half the dead-man time says it
    sends late; the research log holds the keys, the visibility, the send rate, the latency and the late
    sending."""
    import csv

    errors: list[str] = []
    page = _page(browser, errors)
    with _live(tmp_path, "status") as (url, out, proc):
        try:
            _take(page, url)
            # nothing held: the page sends zeros, the robot is held at 0
            page.wait_for_function("S.you && S.you.status === 'stopped'", timeout=10_000)
            page.wait_for_timeout(200)
            assert "driving" not in _status(page) and "stopped" in _status(page), _status(page)
            page.keyboard.down("ArrowUp")
            page.wait_for_function("document.getElementById('status').innerText.includes('driving')",
                                   timeout=10_000)
            page.keyboard.up("ArrowUp")
            # the dead-man: 0.5 s after the key the command is 0, and the status says so
            page.wait_for_function("S.cmd.v === 0 && S.you && S.you.status === 'stopped'", timeout=10_000)
            page.wait_for_timeout(200)
            assert "driving" not in _status(page), _status(page)
            assert "nothing held: the robot stops" in page.locator("#input").inner_text()
            # the tab hidden, then shown again: headless Chromium never hides a tab (another tab in
            # front, a minimised window), so the document says so itself, as the browser would
            page.evaluate(HIDE)
            page.evaluate(SHOW)
            page.evaluate(BUSY)
            page.wait_for_function("S.late !== null && S.late.gap_ms >= 400", timeout=5_000)
            late = page.locator("#late")
            assert late.is_visible() and "Your browser is sending late" in late.inner_text()
            gap = page.evaluate("S.late.gap_ms")
            _keep(page, tmp_path, "station_late.png")
            # every key and visibility event sent, and a second's send rate and latency
            page.wait_for_function("S.late !== null && !S.logQueue.some(e => e.kind === 'key' || "
                                   "e.kind === 'visibility' || e.kind === 'late_sending') && S.logSent !== null",
                                   timeout=10_000)
            page.wait_for_timeout(1200)
            page.wait_for_function("!S.logQueue.some(e => e.kind === 'send_rate')", timeout=5_000)
            _done(page, proc)
        finally:
            page.close()
    assert errors == []
    assert gap >= 400
    with open(out / "live" / "events" / "me.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    kinds = {r["kind"] for r in rows}
    assert {"key", "visibility", "send_rate", "latency", "late_sending"} <= kinds, kinds
    assert max(json.loads(r["detail"])["gap_ms"] for r in rows if r["kind"] == "late_sending") >= 400
    keys = [json.loads(r["detail"]) for r in rows if r["kind"] == "key"]
    assert {"code": "ArrowUp", "action": "down"} in keys and {"code": "ArrowUp", "action": "up"} in keys
    states = [json.loads(r["detail"])["state"] for r in rows if r["kind"] == "visibility"]
    assert "hidden" in states and "visible" in states, states
    rates = [json.loads(r["detail"]) for r in rows if r["kind"] == "send_rate"]
    assert all(r["hz"] > 0 and r["max_gap_ms"] >= 0 for r in rates)
    assert all(float(r["t"]) > 0 for r in rows)
