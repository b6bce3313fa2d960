"""The roslibjs example page (docs/examples/roslibjs, docs/roslibjs.md): bundled with npm and
esbuild into a copy of the folder, served on loopback, and driven in headless Chromium against
``lvca live`` of a foreign FMI 3.0 plant (km/h, deg/s, deg, its own start-parameter names).

What the run's own files must show: the page's cmd_vel drove the robot (its v_ref and omega_ref
in signals.csv and live/commands.csv), the odometry the page showed is the plant's state at that
step, rosapi's get_topics answered (the page lists the topics), and the page's done ended the run
long before t_end.
"""
from __future__ import annotations

import csv
import functools
import http.server
import json
import re
import shutil
import subprocess
import threading
import urllib.parse
from pathlib import Path

import numpy as np
import pytest

from _browser import browser, lvca_live_here, new_page  # noqa: F401 (browser: a fixture)
from test_live_rosbridge import _rover_fmu, _rover_scenario
from orchestrator.output import read_signals

EXAMPLE = Path(__file__).resolve().parent.parent / "docs" / "examples" / "roslibjs"
NPM = shutil.which("npm")
SPEED, TURN = 0.3, 0.5  # m/s, rad/s: the page's defaults (index.html)
H, T_END = 0.01, 60.0   # s, the rover scenario's step and end
#: the topics of the rover scenario in rosapi's order: the live rover's four, the scripted bot's three
TOPICS = [f"/{robot}/{kind} ({type_})" for robot, kinds in (("rover", 4), ("bot", 3)) for kind, type_ in [
    ("cmd_vel", "geometry_msgs/Twist"), ("odom", "nav_msgs/Odometry"), ("haptic_force", "std_msgs/Float64"),
    ("done", "std_msgs/Empty")][:kinds]]


def _npm(args: list[str], cwd: Path) -> None:
    if NPM is None:
        pytest.fail("npm is not on PATH: install Node 20 or later with npm (the example page is built with it)")
    done = subprocess.run([NPM, *args], cwd=cwd, capture_output=True, text=True, timeout=240)
    if done.returncode != 0:
        pytest.fail(f"`npm {' '.join(args)}` in a copy of {EXAMPLE} failed (exit {done.returncode}); it needs "
                    f"the npm registry (or these packages in npm's cache):\n{done.stdout[-1500:]}\n{done.stderr[-1500:]}")


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> Path:
    """A copy of the example folder with its packages installed and main.js bundled (the repo untouched)."""
    folder = tmp_path_factory.mktemp("roslibjs") / "roslibjs"
    shutil.copytree(EXAMPLE, folder, ignore=shutil.ignore_patterns("node_modules", "dist"))
    _npm(["ci", "--prefer-offline", "--no-audit", "--no-fund"], folder)  # the cache first, else the registry
    _npm(["run", "build"], folder)
    assert (folder / "dist" / "main.js").is_file(), "npm run build wrote no dist/main.js"
    return folder


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):  # no line per file on stderr
        pass


def _serve(folder: Path):
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_Quiet, directory=str(folder)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}"


def _shown(page, element: str) -> str:
    return page.locator(f"#{element}").inner_text()


def _number(element: str, name: str) -> str:
    """JS: the number after ``name = `` in the text of ``#element`` (NaN before there is one)."""
    return f"parseFloat((document.getElementById('{element}').textContent.split('{name} = ')[1] ?? 'x'))"


def test_the_roslibjs_page_drives_a_foreign_plant_lists_the_topics_and_ends_the_run_on_done(browser, bundle,
                                                                                            tmp_path):
    scenario, out = tmp_path / "rover_ros.toml", tmp_path / "run"
    _rover_scenario(scenario, _rover_fmu(tmp_path / "Rover.fmu"))
    server, origin = _serve(bundle)
    errors: list[str] = []
    page = new_page(browser, errors)
    try:
        # in this process (orchestrator.cli.main in a thread): lvca live as a process of its own, with
        # a ROS client on this plant, is tests/test_live_rosbridge.py's
        with lvca_live_here(scenario, out, "--allow-origin", origin) as (url, _, proc):
            query = f"/index.html?address={urllib.parse.quote(url, safe='')}&robot=rover"
            # the same page from http://localhost:PORT, an origin not allowed: refused (403), and it says so
            other_errors: list[str] = []
            other = new_page(browser, other_errors)
            try:
                other.goto(origin.replace("127.0.0.1", "localhost") + query)
                other.click("#go")
                other.wait_for_function("document.getElementById('status').textContent.startsWith('could not')")
                refused = _shown(other, "status")
            finally:
                other.close()
            page.goto(origin + query)
            assert page.locator("#address").input_value() == url
            page.click("#go")
            page.wait_for_function("document.getElementById('status').textContent === 'connected; driving rover'")
            page.wait_for_function("document.querySelectorAll('#topics li').length > 1")
            topics = page.locator("#topics li").all_inner_texts()
            # the start pose from init_x, init_y, init_yaw = 90 deg, before the page drives
            page.wait_for_function(f"{_number('pose', 'x')} === 1")
            start = _shown(page, "pose")
            page.keyboard.down("ArrowUp")
            page.wait_for_function(f"{_number('twist', 'v')} >= {SPEED - 0.02}", timeout=20_000)
            page.keyboard.up("ArrowUp")
            page.hover("#left")
            page.mouse.down()  # held on the button: turning on the spot
            page.wait_for_function(f"{_number('pose', 'theta')} >= 110", timeout=20_000)
            page.mouse.up()
            page.click("#done")
            assert proc.wait(timeout=30) == 0, proc.stderr.read()
            page.wait_for_function("document.getElementById('status').textContent.startsWith('closed')")
            status, pose, at = _shown(page, "status"), _shown(page, "pose"), _shown(page, "time")
            log = page.locator("#log li").all_inner_texts()
    finally:
        page.close()
        server.shutdown()
    assert refused == f"could not connect: is lvca live running, with --allow-origin {origin.replace('127.0.0.1', 'localhost')}, and is the token right?"
    assert any("403" in e for e in other_errors), other_errors
    assert topics == TOPICS
    assert start == "x = 1.00 m, y = -1.00 m, theta = 90.0 deg"
    assert status == "closed: the run has ended" and log == [] and errors == []

    summary = json.loads((out / "summary.json").read_text())
    assert summary["live"]["ended_by"] == "every live operator done"
    assert summary["live"]["stations"]["rover"]["errors"] == 0
    sig = read_signals(out)
    steps = len(sig["time"]) - 1
    assert steps < 0.5 * T_END / H  # ended by the page's done, not by t_end = 60 s
    v_ref, omega_ref = sig["rover.v_ref"], sig["rover.omega_ref"]
    assert v_ref.max() == SPEED and omega_ref.max() == TURN and v_ref.min() == 0.0  # the page's commands, exactly
    assert not np.any((v_ref != 0) & (omega_ref != 0))  # one key or button at a time
    assert sig["rover.y"][-1] > -1.0 + 0.2  # it drove north, as it faced
    # the odometry the page showed last is the plant's state at the step its header named
    k = int(re.fullmatch(r"t = [\d.]+ s \(step (\d+)\)", at).group(1))
    assert 0 < k <= steps and sig["time"][k] == pytest.approx(k * H)
    theta = np.degrees(sig["rover.theta"][k])
    assert pose == f"x = {sig['rover.x'][k]:.2f} m, y = {sig['rover.y'][k]:.2f} m, theta = {theta:.1f} deg"
    with open(out / "live" / "commands.csv", newline="") as f:
        commands = [row for row in csv.DictReader(f) if row["robot"] == "rover"]
    assert len(commands) > 20 and all(row["station"].startswith("rosbridge") for row in commands)
    assert {float(row["v_ref"]) for row in commands} == {0.0, SPEED}
    assert {float(row["omega_ref"]) for row in commands} == {0.0, TURN}
