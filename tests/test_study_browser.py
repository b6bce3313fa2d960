"""A live study in a real browser (Debian's chromium through Playwright), through the real CLI.

``lvca study PROTOCOL --out DIR --port 0 --no-token --auto-start`` runs a 1-seat protocol of two
conditions (two trials of 1 s) on a two-robot scenario (the seat and a modelled operator). One page
takes the seat's robot; the trial starts once the seat is taken, runs and ends; the page shows the
questionnaire below the trial's result, the test fills in the six TLX scales and the item and
submits; the page says "Thank you", finds the next trial on its own, takes the robot again, and
answers the second questionnaire. ``lvca study report DIR`` then puts both answers in
results.csv: each trial's tlx is the mean of the ratings given, item1 the choice.
"""
from __future__ import annotations

import csv
import queue
import re
import subprocess
import sys
import threading
import time

import pytest

from _browser import browser, keep as _keep, new_page as _page  # noqa: F401 (browser: a fixture)

SCENARIO = """name = "study_small"
h = 0.01
t_end = 1.0
arena = { x = [-3.0, 3.0], y = [-2.5, 2.5], walls = true }
[defaults]
fmu = "{fmus}/2.0/Unicycle.fmu"

[[robots]]
name = "me"
goal = [2.0, 0.0]
[robots.parameters]
x0 = -2.0
y0 = 0.0
theta0 = 0.0
[robots.operator]
type = "live"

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
PROTOCOL = """[study]
scenario = "small.toml"
participants = ["Ann"]
seats = 1
order = "fixed"
seed = 5
[[conditions]]
name = "lvca"
set = { "filter.method" = "lvca" }
[[conditions]]
name = "none"
set = { "filter.method" = "none" }
[questionnaire]
tlx = "raw"
items = ["The force helped me avoid the others (1-7)"]
"""
#: per trial: the six ratings (mental .. frustration) and the item's choice
ANSWERS = [((15, 40, 55, 20, 70, 5), 6), ((80, 10, 35, 60, 25, 90), 2)]
URL = re.compile(r"lvca study: stations at (http://127\.0\.0\.1:\d+/)\s*$")


def _pump(stream, lines: list, found: queue.Queue) -> None:
    for line in stream:
        lines.append(line)
        m = URL.match(line)
        if m:
            found.put(m.group(1))
    found.put(None)


def _wait(page, predicate: str, timeout: float = 60.0) -> None:
    """page.wait_for_function across the page's own reloads (it rejoins the next trial by reloading):
    a predicate whose page navigated away is asked again on the new page."""
    from playwright.sync_api import Error

    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        assert left > 0, f"timed out waiting for {predicate}"
        try:
            page.wait_for_function(predicate, timeout=left * 1000)
            return
        except Error as e:
            if "context was destroyed" not in str(e) and "navigat" not in str(e):
                raise


def _answer(page, trial: str, ratings, item: int) -> None:
    """Wait for the questionnaire of ``trial`` (its label), fill it in the way a person does, submit."""
    _wait(page, f"document.querySelector('#questionnaire h2') && "
                f"document.querySelector('#questionnaire h2').textContent.startsWith({trial.capitalize()!r})")
    assert page.locator("#questionnaire input[type=range]").count() == 6
    _keep(page, page.context.tmp_path, f"study_questionnaire_{trial[-1]}.png")
    keys = page.evaluate("S.questionnaire.scales.map((s) => s.key)")
    page.click("#q-submit")  # nothing set yet: the page asks for every answer and sends nothing
    assert "Please answer every question" in page.locator("#q-error").inner_text()
    for key, value in zip(keys, ratings):
        page.locator(f"#q-tlx-{key}").evaluate(
            f"e => {{ e.value = {value}; e.dispatchEvent(new Event('input', {{bubbles: true}})); }}")
    page.click(f"label:has(#q-item-0-{item})")
    page.click("#q-submit")
    page.locator("#q-thanks").wait_for(state="visible", timeout=20_000)
    assert page.locator("#q-thanks").inner_text() == "Thank you. Wait for the next trial."


def test_a_live_study_in_chromium_takes_the_tlx_after_each_trial_into_results_csv(browser, tmp_path):
    (tmp_path / "small.toml").write_text(SCENARIO)
    protocol = tmp_path / "protocol.toml"
    protocol.write_text(PROTOCOL)
    out = tmp_path / "study"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "study", str(protocol), "--out", str(out),
                             "--port", "0", "--no-token", "--auto-start", "--quiet"],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    found: queue.Queue = queue.Queue()
    threading.Thread(target=_pump, args=(proc.stderr, lines, found), daemon=True).start()
    errors: list[str] = []
    page = _page(browser, errors)
    page.context.tmp_path = tmp_path
    try:
        url = found.get(timeout=60)
        assert url is not None, "".join(lines)
        page.goto(url + "?robot=me")  # the seat's station: it takes its robot
        _wait(page, "window.S && S.study && S.study.id === 'g1-t1'")
        lobby = page.locator("#robots li[data-robot='me'] .robot-name").inner_text()
        assert lobby == "me — Ann"
        assert page.locator("#start").is_hidden()  # the experimenter starts a study's trial
        assert "trial 1" in page.locator("#study-trial").inner_text()
        # the status line says who starts a study's trial (with --auto-start it may have begun already)
        assert page.evaluate("S.status !== 'waiting' || "
                             "document.getElementById('status').textContent.includes('the experimenter starts')")
        _wait(page, "window.S && S.ended !== null")
        _answer(page, "trial 1", *ANSWERS[0])
        _keep(page, tmp_path, "study_thanks.png")
        # the page finds the next trial by itself, reloads and takes the seat's robot again
        _wait(page, "window.S && S.study && S.study.id === 'g1-t2' && S.own === 'me'")
        _wait(page, "window.S && S.ended !== null")
        _answer(page, "trial 2", *ANSWERS[1])
        assert proc.wait(timeout=60) == 0, "".join(lines)
    finally:
        page.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    # between two trials no server listens for a moment: the page's look for the next one fails, as it may
    assert [e for e in errors if "ERR_CONNECTION_REFUSED" not in e] == []

    from orchestrator.cli import main

    # in process: `lvca study report` as a process of its own is tests/test_study_pilot.py's
    assert main(["study", "report", str(out)]) == 0
    with open(out / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for trial, condition, (ratings, item) in zip(("g1-t1", "g1-t2"), ("lvca", "none"), ANSWERS):
        mine = {r["metric"]: r for r in rows if r["trial"] == trial}
        assert mine["tlx"]["participant"] == "Ann" and mine["tlx"]["condition"] == condition
        assert float(mine["tlx"]["value"]) == pytest.approx(sum(ratings) / 6, abs=1e-12)
        assert float(mine["item1"]["value"]) == item
