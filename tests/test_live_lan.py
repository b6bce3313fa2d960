"""Stations on other machines: `lvca live --host 0.0.0.0` says where the LAN reaches it, and a
station connecting through that address drives its robot; by default only this machine gets in.

The LAN is made by the tests: two network namespaces, the server's and a station's, joined by
a veth pair on a private subnet that exists only inside them. Nothing here reaches this
machine's own network.
"""
import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import urllib.parse
from pathlib import Path

import pytest

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "scripted_head_on.toml"
#: the test LAN: the server's and the station's addresses, on a subnet only the namespaces have
SERVER_IP, STATION_IP, PREFIX = "10.213.7.1", "10.213.7.2", 24


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


@pytest.fixture(scope="module")
def lan():
    """(server namespace, station namespace): two hosts on a veth LAN of their own."""
    if shutil.which("ip") is None or os.geteuid() != 0:
        pytest.skip("the LAN tests make network namespaces: they need iproute2's `ip` and root")
    tag = f"{os.getpid() % 100000}"
    server, station = f"lvca-srv-{tag}", f"lvca-sta-{tag}"
    made: list[str] = []
    try:
        for ns in (server, station):
            _ip("netns", "add", ns)
            made.append(ns)
        _ip("link", "add", f"lvs{tag}", "type", "veth", "peer", "name", f"lvt{tag}")
        _ip("link", "set", f"lvs{tag}", "netns", server)
        _ip("link", "set", f"lvt{tag}", "netns", station)
        for ns, dev, ip in ((server, f"lvs{tag}", SERVER_IP), (station, f"lvt{tag}", STATION_IP)):
            _ip("-n", ns, "addr", "add", f"{ip}/{PREFIX}", "dev", dev)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", dev, "up")
        # a default route, as a machine on a LAN has: lan_address() follows it
        _ip("-n", server, "route", "add", "default", "via", STATION_IP)
    except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
        for ns in made:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
        err = getattr(exc, "stderr", "") or ""
        pytest.skip(f"cannot make the test LAN's network namespaces here: {err.strip() or exc}")
    try:
        yield server, station
    finally:
        for ns in made:  # the veth pair goes with its namespaces
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def _in(ns: str, *argv: str) -> list[str]:
    return ["ip", "netns", "exec", ns, *argv]


#: a station on another host: connects to URL (argv[1]) as robot "left", drives it to the end of
#: the run and prints the last message; or prints "refused" if nothing answers there
STATION = r"""
import json, sys
from websockets.sync.client import connect
try:
    ws = connect(sys.argv[1], open_timeout=10)
except OSError as exc:
    print(json.dumps({"refused": str(exc)}))
    raise SystemExit(0)
with ws:
    welcome = json.loads(ws.recv(timeout=10))
    if sys.argv[2] == "watch":
        print(json.dumps(welcome))
        ws.send(json.dumps({"type": "start"}))
        raise SystemExit(0)
    assert welcome["type"] == "welcome" and welcome["robot"] == "left", welcome
    ws.send(json.dumps({"type": "start"}))
    for seq in range(2000):  # until the run ends (t_end = 0.5 s)
        ws.send(json.dumps({"v_ref": 0.2, "omega_ref": 0.0, "seq": seq}))
        message = json.loads(ws.recv(timeout=10))
        if message["type"] == "ended":
            print(json.dumps(message))
            break
"""


def _station(ns: str, url: str, route: str) -> dict:
    """Run :data:`STATION` in namespace ``ns``; its last message."""
    done = subprocess.run(_in(ns, sys.executable, "-c", STATION, url, route), capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def _ws_url(printed: str, host: str, route: str) -> str:
    """The WebSocket URL of ``route`` at ``host``, with the query (a token) of the printed page URL."""
    parts = urllib.parse.urlsplit(printed)
    return urllib.parse.urlunsplit(("ws", f"{host}:{parts.port}", route, parts.query, ""))


@contextlib.contextmanager
def _live(tmp_path, ns: str, host: str):
    """`lvca live` in namespace ``ns`` on ``host``, as (process, printed URL); it must end with status 0."""
    proc = subprocess.Popen(_in(ns, sys.executable, "-m", "orchestrator.cli", "live", str(SCENARIO), "--live", "left",
                                "--host", host, "--port", "0", "--t-end", "0.5", "--out", str(tmp_path / "run"),
                                "--quiet"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        found = re.fullmatch(r"lvca: stations at (http://[0-9.]+:\d+/\S*)\n", line)
        assert found, (line, proc.stderr.read() if proc.poll() is not None else "")
        yield proc, found.group(1)
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, proc.stderr


def test_lan_address_is_the_default_routes_address(lan):
    server, _ = lan
    code = "from orchestrator.cli.live import lan_address; print(lan_address())"
    done = subprocess.run(_in(server, sys.executable, "-c", code), capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == SERVER_IP, done.stderr


def test_a_station_from_the_lan_drives_its_robot(tmp_path, lan):
    server, station = lan
    with _live(tmp_path, server, "0.0.0.0") as (proc, url):
        lan_line = next((line for line in (proc.stdout.readline() for _ in range(5)) if "from the LAN" in line), "")
        found = re.fullmatch(r"lvca: from the LAN: (http://[0-9.]+:\d+/\S*)\n", lan_line)
        assert found and urllib.parse.urlsplit(found.group(1)).hostname == SERVER_IP, lan_line
        ended = _station(station, _ws_url(found.group(1), SERVER_IP, "/operator/left"), "operator")
        assert ended["type"] == "ended" and ended["reason"] == "t_end"
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["live"]["host"] == "0.0.0.0" and summary["live"]["stations"]["left"]["applied"] > 0


def test_by_default_the_lan_cannot_get_in(tmp_path, lan):
    server, station = lan
    with _live(tmp_path, server, "127.0.0.1") as (proc, url):
        # nothing listens on the LAN address: the other host's connection is refused
        assert "refused" in _station(station, _ws_url(url, SERVER_IP, "/watch"), "watch")
        # the server's own host does get in
        assert _station(server, _ws_url(url, "127.0.0.1", "/watch"), "watch")["type"] == "welcome"
