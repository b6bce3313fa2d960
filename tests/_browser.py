"""What the browser tests share: Debian's Chromium through Playwright, one per test module.

``browser`` is a module-scoped fixture (import it into a test module to use it); ``watch``
collects a page's errors, ``new_page`` opens one at a viewport, ``keep`` saves a screenshot
into the test's tmp_path and, if set, into the folder named by LVCA_TEST_ARTIFACTS; ``lvca_live``
runs ``lvca live`` for a page to drive.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

CHROMIUM = os.environ.get("LVCA_CHROMIUM", "/usr/bin/chromium")
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def browser():
    if not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)):
        pytest.fail(f"no chromium at {CHROMIUM}: install Debian's chromium (`apt-get install chromium`), "
                    "or set LVCA_CHROMIUM to a Chromium executable")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def watch(page, errors: list):
    """``page``, its uncaught exceptions and console errors appended to ``errors``."""
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    return page


def new_page(browser, errors: list, width: int = 1280, height: int = 800):
    """A watched page of ``width`` x ``height`` CSS pixels."""
    return watch(browser.new_page(viewport={"width": width, "height": height}), errors)


def keep(page, tmp_path: Path, name: str) -> Path:
    """Save a screenshot of ``page`` as ``name``; return where it is."""
    shot = tmp_path / name
    page.screenshot(path=str(shot))
    where = os.environ.get("LVCA_TEST_ARTIFACTS")
    if where:
        Path(where).mkdir(parents=True, exist_ok=True)
        shot = Path(shutil.copy(shot, Path(where) / name))
    print(f"screenshot: {shot}")
    return shot


def _pump(stream, lines: list, ready: threading.Event):
    for line in stream:
        lines.append(line)
        if line.startswith("lvca: stations at "):
            ready.set()
    ready.set()


@contextlib.contextmanager
def lvca_live(scenario: Path, out: Path, *extra: str):
    """``lvca live SCENARIO --port 0 --out OUT --quiet EXTRA`` in a subprocess: yields (the stations'
    URL as printed, out, the process), the URL read from stdout (no wait on a clock); killed at the end."""
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "live", str(scenario), "--port", "0",
                             "--out", str(out), "--quiet", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    lines: list[str] = []
    ready = threading.Event()
    threading.Thread(target=_pump, args=(proc.stdout, lines, ready), daemon=True).start()
    try:
        assert ready.wait(60), "lvca live printed no address"
        head = [ln for ln in lines if ln.startswith("lvca: stations at ")]
        assert head, f"lvca live printed {lines!r}; stderr: {proc.stderr.read() if proc.poll() is not None else ''}"
        yield head[0].split(" at ", 1)[1].strip(), out, proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
