"""``lvca view``: /api/run against the folder's own signals and summary, the HTTP routes, the CLI."""
from __future__ import annotations

import gzip
import json
import math
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.parse
import urllib.request

import numpy as np
import pytest

from orchestrator.live.info import run_info
from orchestrator.live.view import (DIGITS, FIELDS, FRAME_RATE, SOCKET_TIMEOUT, ViewServer, decimals, frame_rows,
                                    read_run)
from orchestrator.output import read_signals, read_summary
from orchestrator.run import run_to_folder
from orchestrator import load_scenario

SCENARIO = """
name = "view_small"
h = 0.01
t_end = 3.0
start_delay = 0.5
arena = { x = [-3.0, 3.0], y = [-2.0, 2.0], walls = true }
[filter]
tau = 5.0
[[obstacles]]
name = "block"
points = [[-0.3, 1.0], [0.3, 1.0], [0.0, 1.5]]
[[obstacles]]
name = "bar"
a = [-1.0, -1.5]
b = [1.0, -1.5]
[defaults]
fmu = "{fmus}/2.0/Unicycle.fmu"
[defaults.operator]
type = "human"
[[robots]]
name = "left"
goal = [2.0, 0.0]
[robots.parameters]
x0 = -2.0
y0 = 0.0
theta0 = 0.0
[[robots]]
name = "right"
goal = [-2.0, 0.1]
v_max = 0.4
[robots.parameters]
x0 = 2.0
y0 = 0.1
theta0 = 3.141592653589793
"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    base = tmp_path_factory.mktemp("view")
    path = base / "view_small.toml"
    path.write_text(SCENARIO)
    out = base / "run"
    result, _ = run_to_folder(load_scenario(path), out)
    assert result.error is None
    return out


def _lvca(*args, **kw):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=60, **kw)


def test_api_run_is_the_folder_decimated(run_dir):
    data = read_run(run_dir)
    sig = read_signals(run_dir)
    t = sig["time"]
    assert len(t) == 301  # every step of 3 s at h = 0.01 s
    # 50 frames per s at rows 0.01 s apart: every 2nd row, and the last one (row 300 is even)
    expect = np.arange(0, 301, 2)
    assert data["times"] == t[expect].tolist()
    steps = np.diff(data["times"])
    assert np.all(steps >= 1 / FRAME_RATE - 1e-9)
    assert len(data["times"]) <= FRAME_RATE * (t[-1] - t[0]) + 2
    assert set(data["robots"]) == {"left", "right"}
    for name, d in data["robots"].items():
        assert set(d) == set(FIELDS)
        for f in FIELDS:
            want = sig[f"{name}.{f}"][expect]
            top = np.abs(want).max()
            # DIGITS significant digits of the column's largest magnitude: half a unit of the last one
            tol = 0.5 * 10.0 ** (np.floor(np.log10(top)) - DIGITS + 1) if top > 0 else 0.0
            assert np.abs(np.array(d[f]) - want).max() <= tol * (1 + 1e-9), (name, f)
    assert max(data["robots"]["left"]["v"]) > 0.1  # the robots moved: the values are not all zero
    assert data["summary"] == read_summary(run_dir)
    assert data["info"] == run_info(load_scenario(run_dir / "scenario.toml", check_fmus=False))
    kinds = sorted(s["kind"] for s in data["info"]["world"]["shapes"])
    assert kinds == ["polygon", "segment", "wall", "wall", "wall", "wall"]
    json.dumps(data, allow_nan=False)  # what the server sends: JSON without NaN


@pytest.mark.parametrize("values, want", [([0.5, -0.2], 6), ([6.0, 1.0], 5), ([-12.5], 4), ([0.0, 0.0], 0),
                                          ([float("nan"), 3e-3], 8), ([123456.0], 0), ([9.99e6], 0)])
def test_decimals_keep_six_significant_digits_of_the_largest(values, want):
    assert DIGITS == 6
    assert decimals(np.array(values)) == want


@pytest.mark.parametrize("dt, n", [(0.001, 1001), (0.01, 7), (0.007, 500), (0.02, 40), (0.03, 11), (0.5, 3),
                                   (0.01, 1), (0.01, 2)])
def test_frame_rows_is_the_smallest_stride_of_at_least_a_frame(dt, n):
    times = np.arange(n) * dt
    rows = frame_rows(times)
    stride = next(s for s in range(1, 10_000) if s * dt >= 1 / FRAME_RATE - 1e-12)  # brute force
    want = list(range(0, n, stride))
    if want[-1] != n - 1:
        want.append(n - 1)
    assert rows.tolist() == want


def test_a_non_finite_value_is_sent_as_null(run_dir, tmp_path):
    folder = tmp_path / "copy"
    folder.mkdir()
    for name in ("scenario.toml", "summary.json"):
        (folder / name).write_text((run_dir / name).read_text())
    lines = (run_dir / "signals.csv").read_text().splitlines()
    head = lines[0].split(",")
    row = lines[4].split(",")  # row 3, t = 0.03 s
    row[head.index("left.force")] = "nan"
    lines[4] = ",".join(row)
    (folder / "signals.csv").write_text("\n".join(lines[:5]) + "\n")
    data = read_run(folder)
    assert data["times"] == [0.0, 0.02, 0.03]  # rows 0, 2 and the last (3)
    assert data["robots"]["left"]["force"][2] is None
    json.dumps(data, allow_nan=False)


def test_a_scenario_this_installation_cannot_load_still_plays(run_dir, tmp_path):
    """An operator type the loader does not know: robots and world from scenario.toml's plain keys."""
    folder = tmp_path / "odd"
    folder.mkdir()
    text = (run_dir / "scenario.toml").read_text().replace('type = "human"', 'type = "telepathy"')
    (folder / "scenario.toml").write_text(text)
    (folder / "signals.csv").write_text((run_dir / "signals.csv").read_text())
    good = read_run(run_dir)["info"]
    info = read_run(folder)["info"]
    keys = ("name", "footprint_radius", "safety_radius", "v_max", "goal", "color")
    assert [{k: r[k] for k in keys} for r in info["robots"]] == [{k: r[k] for k in keys} for r in good["robots"]]
    assert info["world"] == good["world"]
    assert (info["h"], info["t_end"], info["filter"]["tau"]) == (good["h"], good["t_end"], good["filter"]["tau"])


def _get(url, **headers):
    with urllib.request.urlopen(urllib.request.Request(url, headers=headers), timeout=10) as r:
        return r.status, r.headers["Content-Type"], r.read()


def test_api_run_is_gzipped_for_a_browser_and_built_again_when_the_run_grows(run_dir, tmp_path):
    folder = tmp_path / "growing"
    folder.mkdir()
    (folder / "scenario.toml").write_text((run_dir / "scenario.toml").read_text())
    lines = (run_dir / "signals.csv").read_text().splitlines(keepends=True)
    (folder / "signals.csv").write_text("".join(lines[:101]))  # rows 0..99, t <= 0.99 s
    server = ViewServer(folder, port=0)
    host, port = server.start()
    try:
        url = f"http://{host}:{port}/api/run?token={server.token}"
        with urllib.request.urlopen(urllib.request.Request(url, headers={"Accept-Encoding": "gzip, deflate"})) as r:
            assert r.headers["Content-Encoding"] == "gzip"
            first = json.loads(gzip.decompress(r.read()))
        assert first == json.loads(_get(url)[2])  # the same body, plain
        assert first["times"][-1] == 0.99
        with open(folder / "signals.csv", "a") as f:  # the run writes more rows
            f.write("".join(lines[101:]))
        grown = json.loads(gzip.decompress(_get(url, **{"Accept-Encoding": "gzip"})[2]))
        assert grown["times"][-1] == 3.0 and grown == json.loads(_get(url)[2])
        assert grown == json.loads(json.dumps(read_run(folder)))
    finally:
        server.stop()


def test_the_server_routes(run_dir):
    server = ViewServer(run_dir, port=0)
    host, port = server.start()
    try:
        base = f"http://{host}:{port}"
        status, kind, body = _get(base + f"/api/session?token={server.token}")
        assert status == 200 and kind == "application/json"
        assert json.loads(body) == {"mode": "view", "folder": str(run_dir.resolve())}
        status, kind, body = _get(base + f"/api/run?token={server.token}")
        assert json.loads(body) == json.loads(json.dumps(read_run(run_dir)))
        status, kind, body = _get(base + "/?robot=left")
        assert kind.startswith("text/html") and b"station.js" in body
        for name in ("/station.js", "/station.css"):
            assert _get(base + name)[0] == 200
        with pytest.raises(urllib.error.HTTPError) as err:
            _get(base + "/secret.txt")
        assert err.value.code == 404
    finally:
        server.stop()


def test_cli_refuses_a_folder_that_is_not_a_run(tmp_path):
    p = _lvca("view", tmp_path, "--no-browser", "--port", 0)
    assert p.returncode == 2
    assert str(tmp_path) in p.stderr and "not a run folder" in p.stderr
    p = _lvca("view", tmp_path / "missing", "--no-browser", "--port", 0)
    assert p.returncode == 2 and "is not a folder" in p.stderr


def test_cli_refuses_a_run_without_rows_yet(run_dir, tmp_path):
    (tmp_path / "scenario.toml").write_text((run_dir / "scenario.toml").read_text())
    header = (run_dir / "signals.csv").read_text().splitlines()[0]
    (tmp_path / "signals.csv").write_text(header + "\n")
    p = _lvca("view", tmp_path, "--no-browser", "--port", 0)
    assert p.returncode == 2
    assert str(tmp_path) in p.stderr and "no rows yet" in p.stderr


def test_cli_serves_until_ctrl_c(run_dir):
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "view", str(run_dir), "--port", "0",
                             "--no-browser"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.startswith("lvca: viewer at http://127.0.0.1:"), line
        url = urllib.parse.urlsplit(line.split(" at ", 1)[1].strip())
        assert url.query.startswith("token=") and len(url.query) > 30  # the page's URL carries the token
        session = json.loads(_get(f"http://{url.netloc}/api/session?{url.query}")[2])
        assert session["mode"] == "view"
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _silent_clients(host: str, port: int, token: str) -> list[socket.socket]:
    """Two connections the server is serving and that say no more: one silent from the start, one
    in the middle of its request line. Once a later request is answered, both were accepted
    (the accept loop takes connections in order), so their threads are waiting on them."""
    silent = socket.create_connection((host, port), timeout=10)
    partial = socket.create_connection((host, port), timeout=10)
    partial.sendall(f"GET /api/run?token={token} HTTP/1.1\r\nHost: {host}:{port}\r\n".encode())  # no blank line
    assert _get(f"http://{host}:{port}/api/session?token={token}")[0] == 200
    return [silent, partial]


def test_stop_hangs_up_on_clients_that_stall_rather_than_waiting_for_them(run_dir, monkeypatch):
    from orchestrator.live import view
    monkeypatch.setattr(view, "SOCKET_TIMEOUT", 3600.0)  # only a hang-up can free their threads now
    server = ViewServer(run_dir, port=0)
    host, port = server.start()
    clients = _silent_clients(host, port, server.token)
    stopper = threading.Thread(target=server.stop)
    try:
        stopper.start()
        stopper.join(60)  # returns in well under a second; before, it waited out the socket timeout
        assert not stopper.is_alive(), "ViewServer.stop() waits for its stalled clients"
        assert server.httpd is None
        for c in clients:  # the server hung up on them
            assert c.recv(1024) == b""
    finally:
        for c in clients:
            c.close()
        if stopper.is_alive():
            stopper.join(60)


def _as_a_background_job(*args) -> list[str]:
    """``python ARGS`` started as a shell starts a background job: with SIGINT ignored, which a
    program inherits (Python then leaves it ignored) unless it takes SIGINT itself."""
    return [sys.executable, "-c", "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])", *args]


def test_ctrl_c_stops_a_viewer_started_in_the_background_with_stalled_clients(run_dir):
    """SIGINT ends `lvca view` with status 0, though it inherited SIGINT ignored and two clients
    stall, before their socket timeout (SOCKET_TIMEOUT s) could have freed it."""
    proc = subprocess.Popen(_as_a_background_job("-m", "orchestrator.cli", "view", str(run_dir), "--port", "0",
                                                 "--no-browser"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    clients = []
    try:
        url = urllib.parse.urlsplit(proc.stdout.readline().split(" at ", 1)[1].strip())
        clients = _silent_clients(url.hostname, url.port, url.query.removeprefix("token="))
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        _, stderr = proc.communicate(timeout=20)
        elapsed = time.monotonic() - t0
    finally:
        for c in clients:
            c.close()
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr
    assert elapsed < SOCKET_TIMEOUT, f"{elapsed:.1f} s after SIGINT"
    assert "Traceback" not in stderr and "Error" not in stderr, stderr


def test_cli_says_when_the_port_is_taken(run_dir):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        p = _lvca("view", run_dir, "--no-browser", "--port", port)
    assert p.returncode == 2
    assert f"cannot listen on 127.0.0.1:{port}" in p.stderr and "--port" in p.stderr


# -- live robots and the timeline's marks (issue 21) -----------------------------------------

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


@pytest.fixture(scope="module")
def crossing(tmp_path_factory):
    """Two robots driven straight through each other, with no filter; right grazes the post."""
    base = tmp_path_factory.mktemp("crossing")
    (base / "crossing.toml").write_text(CROSSING)
    out = base / "run"
    result, _ = run_to_folder(load_scenario(base / "crossing.toml"), out)
    assert result.error is None
    return out


def _brute_stretches(times, on):
    out, start = [], None
    for i, flag in enumerate(on):
        if flag and start is None:
            start = i
        if not flag and start is not None:
            out.append((float(times[start]), float(times[i - 1])))
            start = None
    if start is not None:
        out.append((float(times[start]), float(times[-1])))
    return out


def test_marks_are_every_overlap_and_contact_of_the_rows_and_the_summary_stalls(crossing, tmp_path):
    import shutil

    folder = tmp_path / "run"
    shutil.copytree(crossing, folder)
    summary = json.loads((folder / "summary.json").read_text())
    summary["robots"]["left"]["stall"] = {"start": 1.0, "duration": 0.5, "binding": "post", "binding_kind": "obstacle",
                                          "distance": 0.4}
    (folder / "summary.json").write_text(json.dumps(summary))
    sig = read_signals(folder)
    t = sig["time"]
    # brute force, row by row: footprints 0.3 m (the default) each
    pair = [math.hypot(sig["left.x"][i] - sig["right.x"][i], sig["left.y"][i] - sig["right.y"][i]) < 0.6
            for i in range(len(t))]
    post = {name: [math.hypot(sig[f"{name}.x"][i], sig[f"{name}.y"][i] - 0.6) - 0.25 < 0.3 for i in range(len(t))]
            for name in ("left", "right")}
    want = [{"kind": "overlap", "robots": ["left", "right"], "t0": a, "t1": b} for a, b in _brute_stretches(t, pair)]
    for name in ("left", "right"):
        want += [{"kind": "contact", "robots": [name], "obstacle": "post", "t0": a, "t1": b}
                 for a, b in _brute_stretches(t, post[name])]
    want.append({"kind": "stall", "robots": ["left"], "t0": 1.0, "t1": 1.5, "binding": "post"})
    got = read_run(folder)["marks"]
    assert sorted(map(json.dumps, got)) == sorted(map(json.dumps, want))
    assert [m["t0"] for m in got] == sorted(m["t0"] for m in got)
    kinds = {m["kind"] for m in got}
    assert kinds == {"overlap", "contact", "stall"}, got  # the run does cross, and right grazes the post
    assert read_summary(folder)["footprint_overlaps"]["events"] == sum(m["kind"] == "overlap" for m in got)


def test_a_live_run_labels_its_live_robots_from_its_summary(run_dir, tmp_path):
    import shutil

    folder = tmp_path / "run"
    shutil.copytree(run_dir, folder)
    # `lvca live --live right`: scenario.toml keeps right's modelled operator, summary.json says live
    summary = json.loads((folder / "summary.json").read_text())
    summary["live"] = {"robots": ["right"]}
    (folder / "summary.json").write_text(json.dumps(summary))
    assert {r["name"]: r["live"] for r in read_run(folder)["info"]["robots"]} == {"left": False, "right": True}
    assert {r["name"]: r["live"] for r in read_run(run_dir)["info"]["robots"]} == {"left": False, "right": False}
