"""Stations on other machines: `lvca live --host 0.0.0.0` says where the LAN reaches it, and a
station connecting through that address drives its robot; by default only this machine gets in."""
import contextlib
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
from websockets.sync.client import connect

from orchestrator.cli.live import lan_address

SCENARIO = Path(__file__).resolve().parent.parent / "scenarios" / "scripted_head_on.toml"


@contextlib.contextmanager
def _live(tmp_path, host: str):
    """`lvca live` on ``host``, as (process, port); the process must end by itself with status 0."""
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "live", str(SCENARIO), "--live", "left",
                             "--host", host, "--port", "0", "--t-end", "0.5", "--out", str(tmp_path / "run"),
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        found = re.fullmatch(r"lvca: stations at http://[0-9.]+:(\d+)/\n", line)
        assert found, (line, proc.stderr.read() if proc.poll() is not None else "")
        yield proc, int(found.group(1))
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0


def test_this_machine_has_a_lan_address():
    lan = lan_address()
    assert lan is not None and not lan.startswith("127."), \
        "the LAN tests need a network interface besides loopback (ip addr)"


def test_a_station_from_the_lan_drives_its_robot(tmp_path):
    lan = lan_address()
    with _live(tmp_path, "0.0.0.0") as (proc, port):
        assert proc.stdout.readline() == f"lvca: from the LAN: http://{lan}:{port}/\n"
        with connect(f"ws://{lan}:{port}/operator/left", open_timeout=10) as ws:
            welcome = json.loads(ws.recv(timeout=10))
            assert welcome["type"] == "welcome" and welcome["robot"] == "left"
            ws.send(json.dumps({"type": "start"}))
            ended = None
            for seq in range(2000):  # until the run ends (t_end = 0.5 s)
                ws.send(json.dumps({"v_ref": 0.2, "omega_ref": 0.0, "seq": seq}))
                message = json.loads(ws.recv(timeout=10))
                if message["type"] == "ended":
                    ended = message
                    break
            assert ended is not None and ended["reason"] == "t_end"
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["live"]["host"] == "0.0.0.0" and summary["live"]["stations"]["left"]["applied"] > 0


def test_by_default_the_lan_cannot_get_in(tmp_path):
    lan = lan_address()
    with _live(tmp_path, "127.0.0.1") as (proc, port):
        with pytest.raises(OSError):  # connection refused: nothing listens on the LAN address
            with connect(f"ws://{lan}:{port}/watch", open_timeout=5):
                pass
        with connect(f"ws://127.0.0.1:{port}/watch", open_timeout=5) as ws:  # this machine does
            assert json.loads(ws.recv(timeout=10))["type"] == "welcome"
            ws.send(json.dumps({"type": "start"}))
