"""What the browser tests share: Debian's Chromium through Playwright, one per test module.

``browser`` is a module-scoped fixture (import it into a test module to use it); ``watch``
collects a page's errors, ``new_page`` opens one at a viewport, ``keep`` saves a screenshot
into the test's tmp_path and, if set, into the folder named by LVCA_TEST_ARTIFACTS; ``lvca_live``
runs ``lvca live`` for a page to drive, ``lvca_live_here`` the same in this process (a thread).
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


class _Scan:
    """sys.stdout while an in-process ``lvca live`` runs: passes every write on, and notes the stations'
    address line (``announce`` prints it from the run's own threads)."""

    def __init__(self, inner):
        self.inner, self.lines, self.ready, self._part = inner, [], threading.Event(), ""

    def write(self, text: str) -> int:
        self._part += text
        *whole, self._part = self._part.split("\n")
        for line in whole:
            self.lines.append(line)
            if line.startswith("lvca: stations at "):
                self.ready.set()
        return self.inner.write(text)

    def flush(self) -> None:
        self.inner.flush()

    def __getattr__(self, name):
        return getattr(self.inner, name)


class _Run:
    """An in-process ``lvca live``: ``wait(timeout)`` returns its exit status as the process's would be
    (``subprocess.TimeoutExpired`` if it is still running); ``stderr.read()`` points at pytest's capture."""

    def __init__(self, argv: list[str]):
        self.argv, self.code, self.error = argv, None, None
        self.thread = threading.Thread(target=self._main, name="lvca-live-in-process", daemon=True)
        self.stderr = self

    def _main(self) -> None:
        from orchestrator.cli import main

        try:
            self.code = main(self.argv)
        except BaseException as exc:  # re-raised by wait()
            self.error = exc

    def poll(self):
        return None if self.thread.is_alive() else self.code

    def wait(self, timeout: float | None = None) -> int:
        self.thread.join(timeout)
        if self.thread.is_alive():
            raise subprocess.TimeoutExpired(self.argv, timeout)
        if self.error is not None:
            raise self.error
        return self.code

    def read(self) -> str:
        return "(in process: its stderr is in pytest's captured stderr)"


def _end_run(url: str) -> None:
    """Say done for every live robot of the run at ``url`` (a test that failed midway): the run ends
    instead of going on to its t_end in the test process."""
    import asyncio
    import json
    import urllib.parse
    import urllib.request

    from orchestrator.live.client import Station

    parts = urllib.parse.urlsplit(url)
    session = json.load(urllib.request.urlopen(urllib.parse.urlunsplit(
        (parts.scheme, parts.netloc, "/api/session", parts.query, "")), timeout=10))

    async def go():
        for robot in session["free"]:
            async with Station(url, robot) as station:
                await station.start()
                await station.done()

    asyncio.run(asyncio.wait_for(go(), 20))


@contextlib.contextmanager
def lvca_live_here(scenario: Path, out: Path, *extra: str):
    """:func:`lvca_live` run in this process (``orchestrator.cli.main`` in a thread), for the tests
    about what a page shows rather than about the process: no interpreter to start, nothing to import
    again. Yields (the stations' URL as printed, out, the run: ``wait()`` and ``poll()`` as a process's)."""
    argv = ["live", str(scenario), "--port", "0", "--out", str(out), "--quiet", *extra]
    run = _Run(argv)
    scan = _Scan(sys.stdout)
    sys.stdout = scan
    url = None
    try:
        run.thread.start()
        import time

        deadline = time.monotonic() + 60
        while not scan.ready.wait(0.1):  # or the run's thread ended: it printed why
            assert run.thread.is_alive(), f"lvca live ended before it printed an address: {scan.lines!r}"
            assert time.monotonic() < deadline, "lvca live printed no address"
        url = next(ln for ln in scan.lines if ln.startswith("lvca: stations at ")).split(" at ", 1)[1].strip()
        yield url, out, run
    finally:
        try:
            if run.thread.is_alive() and url is not None:
                with contextlib.suppress(Exception):
                    _end_run(url)
                run.thread.join(30)
        finally:
            if sys.stdout is scan:
                sys.stdout = scan.inner
