"""Who may use lvca live and lvca view: pages of other sites (Origin), DNS rebinding (Host),
other users without the session token, and floods (the rate limit, the connection caps).

Every check goes through a real client: the ``websockets`` client with a hostile Origin, raw
``http.client`` requests with a hostile Host, roslibpy for rosbridge, the ``lvca`` CLI.
"""
from __future__ import annotations

import asyncio
import http.client
import json
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest
import roslibpy
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from test_live_protocol import H, OMEGA_MAX, V_MAX, at, info, live, run  # noqa: F401 (fixtures)
from test_live_view import run_dir  # noqa: F401 (fixture)
from orchestrator.live import server as server_module
from orchestrator.live import view as view_module
from orchestrator.live.board import Board, LiveLimits
from orchestrator.live.client import Station
from orchestrator.live.server import BURST_MIN, MAX_CONNECTIONS, MAX_PENDING_PER_IP, MAX_PER_IP, LiveServer
from orchestrator.live.view import ViewServer

EVIL = "http://evil.example"


def _get(address, path: str, host: str | None = None, **headers) -> tuple[int, bytes]:
    """(status, body) of GET ``path`` at ``address`` with the given Host (default: the address)."""
    conn = http.client.HTTPConnection(*address, timeout=10)
    try:
        conn.putrequest("GET", path, skip_host=True, skip_accept_encoding=True)
        conn.putheader("Host", host or f"{address[0]}:{address[1]}")
        for k, v in headers.items():
            conn.putheader(k.replace("_", "-"), v)
        conn.endheaders()
        r = conn.getresponse()
        return r.status, r.read()
    finally:
        conn.close()


def _upgrade(address, path: str, host: str | None = None) -> tuple[int, bytes]:
    """(status, body) of a WebSocket upgrade request for ``path`` (raw, so that Host can lie)."""
    return _get(address, path, host, Upgrade="websocket", Connection="Upgrade", Sec_WebSocket_Version="13",
                Sec_WebSocket_Key="dGhlIHNhbXBsZSBub25jZQ==")


async def _refused(uri: str, **kw):
    with pytest.raises(InvalidStatus) as e:
        async with connect(uri, **kw):
            pass
    return e.value.response


# -- Origin: pages of other sites in the user's browser ----------------------------------------

def test_a_page_of_another_site_can_neither_drive_nor_watch_nor_read_the_session(live):
    board, url, server = live
    port = server.address[1]

    async def go():
        refusals = [await _refused(at(url, route, "ws"), origin=origin)
                    for route in ("/operator/robot1", "/watch", "/rosbridge", "/")
                    for origin in (EVIL, "null", f"http://127.0.0.1:{port + 1}")]
        taken_by_evil = board.holder("robot1")
        own = []
        for robot, origin in (("robot1", f"http://127.0.0.1:{port}"), ("robot2", f"http://localhost:{port}")):
            async with connect(at(url, f"/operator/{robot}", "ws"), origin=origin) as ws:  # its own pages
                own.append(json.loads(await ws.recv())["type"])
        return refusals, taken_by_evil, own
    refusals, taken_by_evil, own = run(go())
    assert all(r.status_code == 403 and b"Origin" in r.body for r in refusals), refusals[0].body
    assert taken_by_evil is None and own == ["welcome", "welcome"]
    status, body = _get(server.address, f"/api/session?token={server.token}", Origin=EVIL)
    assert status == 403 and b"Origin 'http://evil.example'" in body


def test_allow_origin_lets_a_page_served_elsewhere_use_the_server(info):
    names = [r["name"] for r in info["robots"]]
    board = Board(names, {names[0]: LiveLimits(V_MAX, OMEGA_MAX)})
    server = LiveServer(board, info, port=0, allow_origins=["http://192.168.1.20:8000"])
    server.start()
    try:
        async def go():
            async with connect(at(server.url, "/rosbridge", "ws"), origin="http://192.168.1.20:8000") as ws:
                await ws.send(json.dumps({"op": "advertise", "topic": "/robot1/cmd_vel",
                                          "type": "geometry_msgs/Twist"}))
                await ws.send(json.dumps({"op": "call_service", "service": "/x"}))  # its answer: advertise is done
                first = json.loads(await ws.recv())
                holder = board.holder("robot1")
            other = await _refused(at(server.url, "/rosbridge", "ws"), origin="http://192.168.1.20:8001")
            return first, holder, other
        first, holder, other = run(go())
    finally:
        server.stop("test over")
        board.finish("test over")
    assert first["op"] == "service_response" and "not offered" in first["values"] and holder.startswith("rosbridge")
    assert other.status_code == 403


# -- Host: DNS rebinding ------------------------------------------------------------------------

def test_a_rebound_host_name_gets_neither_the_session_nor_a_connection(live):
    board, url, server = live
    token, address = server.token, server.address
    port = address[1]
    for path in (f"/api/session?token={token}", "/", "/station.js"):
        status, body = _get(address, path, host=f"evil.example:{port}")
        assert status == 421 and b"Host 'evil.example:" in body and b"DNS rebinding" in body, (path, body)
    for route in ("/watch", "/operator/robot1", "/rosbridge"):
        status, body = _upgrade(address, f"{route}?token={token}", host=f"evil.example:{port}")
        assert status == 421, (route, body)
    assert board.holder("robot1") is None
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", "localhost", f"127.0.0.1:{port + 7}"):  # a tunnel's port
        status, body = _get(address, f"/api/session?token={token}", host=host)
        assert status == 200 and json.loads(body)["mode"] == "live", host
    status, _ = _upgrade(address, f"/watch?token={token}")
    assert status == 101
    conn = http.client.HTTPConnection(*address, timeout=10)  # a second Host, to slip past the check
    conn.putrequest("GET", f"/api/session?token={token}", skip_host=True)
    conn.putheader("Host", f"127.0.0.1:{port}")
    conn.putheader("Host", f"evil.example:{port}")
    conn.endheaders()
    r = conn.getresponse()
    assert r.status == 400 and b"more than one Host" in r.read()
    conn.close()


def test_on_every_interface_the_host_check_takes_this_machines_addresses_only():
    from orchestrator.live.access import Access
    access = Access("0.0.0.0", "t")
    assert access.check_host("127.0.0.1:1") is None and access.check_host("localhost") is None
    assert access.check_host(f"{socket.gethostname()}:8765") is None
    assert access.check_host("evil.example:8765") is not None
    assert access.check_host("192.0.2.77:8765") is not None  # TEST-NET-1: no machine here has it
    assert access.check_host(None) is not None and access.check_host("a b") is not None
    loop = Access("127.0.0.1", None)
    assert loop.check_host("[::1]:8765") is None and loop.check_host("127.0.0.1") is None
    assert loop.check_host("192.0.2.77") is not None and loop.check_host("evil.example") is not None


# -- the session token ----------------------------------------------------------------------------

def test_without_the_token_no_robot_is_taken_and_nothing_is_seen(live):
    board, url, server = live
    bare = f"http://127.0.0.1:{server.address[1]}/"

    async def go():
        refusals = []
        for token in (None, "", "wrong", server.token + "x", server.token[:-1]):
            for robot in ("robot1", None):
                with pytest.raises(InvalidStatus) as e:
                    async with Station(bare, robot, token=token):
                        pass
                refusals.append(e.value.response)
        taken = board.holder("robot1")
        async with Station(bare, "robot1", token=server.token) as s:
            welcome = s.welcome
        return refusals, taken, welcome
    refusals, taken, welcome = run(go())
    assert all(r.status_code == 403 and b"session token" in r.body for r in refusals)
    assert taken is None and welcome["robot"] == "robot1"
    assert len(server.token) >= 32 and url.endswith(f"/?token={server.token}")
    assert _get(server.address, "/api/session")[0] == 403
    assert _get(server.address, "/api/session?token=nope")[0] == 403
    assert _get(server.address, "/")[0] == 200  # the page itself is no secret; the session is
    assert _get(server.address, f"/api/session?token={server.token}")[0] == 200


def test_no_token_is_allowed_on_loopback_only(info):
    names = [r["name"] for r in info["robots"]]
    board = Board(names, {names[0]: LiveLimits(V_MAX, OMEGA_MAX)})
    for host in ("0.0.0.0", "192.168.1.20", "::"):
        with pytest.raises(ValueError, match="needs the session token"):
            LiveServer(board, info, host=host, port=0, token=None)
        with pytest.raises(ValueError, match="needs the session token"):
            ViewServer(".", host=host, port=0, token=None)
    server = LiveServer(board, info, port=0, token=None)
    server.start()
    try:
        async def go():
            async with Station(server.url, "robot1") as s:
                return s.welcome
        assert server.url.endswith("/") and run(go())["robot"] == "robot1"
    finally:
        server.stop("test over")
        board.finish("test over")


@pytest.mark.parametrize("command", ["live", "view"])
def test_the_cli_refuses_no_token_beyond_loopback(command, run_dir, tmp_path):
    target = [str(run_dir)] if command == "view" else []
    p = subprocess.run([sys.executable, "-m", "orchestrator.cli", command, *target, "--host", "0.0.0.0", "--port", "0",
                        "--no-token", "--out" if command == "live" else "--no-browser",
                        *([str(tmp_path / "out")] if command == "live" else [])],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--no-token with --host 0.0.0.0" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "out").exists()
    p = subprocess.run([sys.executable, "-m", "orchestrator.cli", command, *target, "--port", "0",
                        "--allow-origin", "evil.example", "--out" if command == "live" else "--no-browser",
                        *([str(tmp_path / "out")] if command == "live" else [])],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--allow-origin 'evil.example' is not an origin" in p.stderr


# -- rosbridge: the auth op ---------------------------------------------------------------------

def test_rosbridge_without_the_token_must_authenticate_first(live):
    board, url, server = live
    bare = f"ws://127.0.0.1:{server.address[1]}/"
    advertise = json.dumps({"op": "advertise", "topic": "/robot1/cmd_vel", "type": "geometry_msgs/Twist"})
    ask = json.dumps({"op": "call_service", "service": "/x"})  # its answer: what went before is done

    async def go():
        async with connect(bare) as ws:
            await ws.send(json.dumps({"op": "set_level", "level": "error"}))  # statuses, before auth too
            await ws.send(advertise)
            first = json.loads(await ws.recv())
            await ws.send(json.dumps({"op": "auth", "mac": "wrong"}))
            wrong = json.loads(await ws.recv())
            with pytest.raises(ConnectionClosed) as closed:
                await ws.recv()
            code = closed.value.rcvd.code
        after_wrong = board.holder("robot1")
        held = []
        for field in ("mac", "token"):  # roslibpy's and roslibjs's authenticate send mac
            async with connect(bare) as ws:
                await ws.send(json.dumps({"op": "auth", field: server.token, "client": "x", "level": "user"}))
                await ws.send(advertise)
                await ws.send(ask)
                assert "not offered" in json.loads(await ws.recv())["values"]
                held.append(board.holder("robot1"))
        url_status = await _refused(bare + "?token=wrong")
        return first, wrong, code, after_wrong, held, url_status
    first, wrong, code, after_wrong, held, url_status = run(go())
    assert first["op"] == "status" and "authenticate first" in first["msg"]
    assert "wrong token" in wrong["msg"] and code == 1008 and after_wrong is None
    assert all(h and h.startswith("rosbridge") for h in held)
    assert url_status.status_code == 403  # a wrong token in the URL is refused at once


def test_roslibpy_with_the_token_in_its_url_drives_and_with_a_wrong_auth_does_not(live):
    board, url, server = live
    port = server.address[1]
    ros = roslibpy.Ros(f"ws://127.0.0.1:{port}/?token={server.token}", transport="asyncio")
    ros.run()
    try:
        cmd_vel = roslibpy.Topic(ros, "/robot1/cmd_vel", "geometry_msgs/Twist")
        cmd_vel.advertise()
        end = time.monotonic() + 10
        while board.holder("robot1") is None:
            assert time.monotonic() < end, "roslibpy with ?token= did not take robot1"
            time.sleep(0.01)
    finally:
        ros.close()
    end = time.monotonic() + 10
    while board.holder("robot1") is not None:
        assert time.monotonic() < end
        time.sleep(0.01)
    # a wrong token in the auth op: the server closes before the advertise does anything
    ros = roslibpy.Ros("127.0.0.1", port, transport="asyncio")
    ros.authenticate("not the token", "127.0.0.1", "127.0.0.1", "", 0, "user", 0)
    ros.run()
    try:
        roslibpy.Topic(ros, "/robot1/cmd_vel", "geometry_msgs/Twist").advertise()
        end = time.monotonic() + 10
        while ros.is_connected:
            assert time.monotonic() < end, "the server kept a connection with a wrong token"
            time.sleep(0.01)
    finally:
        ros.close()
    assert board.holder("robot1") is None and board.seats["robot1"].connects == 1


def test_a_rosbridge_connection_that_never_authenticates_is_closed_and_capped(live, monkeypatch):
    monkeypatch.setattr(server_module, "AUTH_TIMEOUT", 0.5)
    board, url, server = live
    bare = f"ws://127.0.0.1:{server.address[1]}/"

    async def go():
        held = [await connect(bare) for _ in range(MAX_PENDING_PER_IP)]
        try:
            over = await _refused(bare)
            began = time.monotonic()
            codes = []
            for ws in held:
                with pytest.raises(ConnectionClosed) as closed:
                    await ws.recv()
                codes.append(closed.value.rcvd.code)
            return over, codes, time.monotonic() - began
        finally:
            await asyncio.gather(*(c.close() for c in held))
    over, codes, seconds = run(go())
    assert over.status_code == 503 and b"pending connections from 127.0.0.1" in over.body
    assert codes == [1008] * MAX_PENDING_PER_IP and seconds < 5


# -- floods ---------------------------------------------------------------------------------------

def _is_state(m):
    return m["type"] == "state"


def test_a_flood_of_frames_saying_done_is_rate_limited_and_costs_a_neighbour_nothing(live):
    board, url, server = live
    frames, normal_commands = 3000, 25

    async def flood(station, frame):
        for i in range(frames):
            await station.send(frame)
            if i % 100 == 0:
                await asyncio.sleep(0)

    async def normal(station):
        for _ in range(normal_commands):
            await station.command(0.3, 0.1)
            await asyncio.sleep(2 * H)

    async def replies(station, into):
        while (m := await station.recv()) is not None:
            if m["type"] == "error":
                into.append(m)

    async def go():
        async with Station(url) as watch, Station(url, "robot1") as one, Station(url, "robot2") as two:
            await one.start()
            while (two.state or {}).get("status") != "running":
                await two.recv()
            watch_errors, one_errors = [], []
            readers = [asyncio.create_task(replies(watch, watch_errors)),
                       asyncio.create_task(replies(one, one_errors))]
            began = time.monotonic()
            # /watch: a done on it is an error, every one of them; robot1: short frames that say
            # "done" but are no done, then its real done with the bucket empty
            await asyncio.gather(flood(watch, '{"type":"done"}'),
                                 flood(one, '{"v_ref":0.1,"omega_ref":0,"done":1}'), normal(two))
            await one.done()
            seconds = time.monotonic() - began
            for _ in range(500):  # states, 20 ms apart
                if board.seats["robot1"].done:
                    break
                await two.recv()
            end = time.monotonic() + 5
            while not (watch_errors and any("dropped" in e["message"] for e in watch_errors)):
                assert time.monotonic() < end, "no complaint on /watch"
                await asyncio.sleep(0.01)
            for r in readers:
                r.cancel()
            return seconds, watch_errors, one_errors
    seconds, watch_errors, one_errors = run(go())
    allowed = max(BURST_MIN, server.rate * 0.1) + server.rate * (seconds + 1)
    answered = [e for e in watch_errors if "drives no robot" in e["message"]]
    assert len(answered) <= allowed < frames, (len(answered), allowed)  # was every one of them
    one, two = board.seats["robot1"].counts, board.seats["robot2"].counts
    assert one["dropped"] > 0 and one["commands"] + one["errors"] <= allowed
    assert board.seats["robot1"].done  # its one done outside the rate still got through
    assert two["dropped"] == 0 and two["errors"] == 0 and two["commands"] == normal_commands


def test_idle_watch_connections_from_many_addresses_never_lock_out_a_station(live):
    board, url, server = live
    watch = at(url, "/watch", "ws")

    async def go():
        held = []
        try:
            for n in range(MAX_CONNECTIONS // MAX_PER_IP):  # 127.0.0.2, .3, ...: each at its cap
                held += [await connect(watch, local_addr=(f"127.0.0.{n + 2}", 0)) for _ in range(MAX_PER_IP)]
                if n == 0:
                    over_ip = await _refused(watch, local_addr=("127.0.0.2", 0))
            over_all = await _refused(watch, local_addr=("127.0.0.99", 0))
            async with Station(url, "robot1") as one, Station(url, "robot2") as two:
                return over_ip, over_all, one.welcome, two.welcome, len(held)
        finally:
            await asyncio.gather(*(c.close() for c in held))
    over_ip, over_all, one, two, n = run(go())
    assert n == MAX_CONNECTIONS
    assert over_ip.status_code == 503 and b"from 127.0.0.2" in over_ip.body
    assert over_all.status_code == 503 and f"holds {MAX_CONNECTIONS} viewer".encode() in over_all.body
    assert one["robot"] == "robot1" and two["robot"] == "robot2"


def test_a_watch_connection_that_answers_no_ping_is_reaped(live):
    from orchestrator.live.server import PING_INTERVAL, PING_TIMEOUT
    board, url, server = live

    async def go():
        frozen = await connect(at(url, "/watch", "ws"), ping_interval=None)
        assert json.loads(await frozen.recv())["type"] == "welcome"
        frozen.transport.pause_reading()  # answers no ping
        began = time.monotonic()
        end = began + 3 * (PING_INTERVAL + PING_TIMEOUT)
        while len(server._kinds):
            assert time.monotonic() < end, "the frozen /watch connection was never reaped"
            await asyncio.sleep(0.05)
        frozen.transport.abort()
        return time.monotonic() - began
    assert run(go()) <= 2 * (PING_INTERVAL + PING_TIMEOUT)


# -- lvca view ----------------------------------------------------------------------------------

def test_view_checks_host_origin_and_token(run_dir):
    server = ViewServer(run_dir, port=0)
    server.start()
    try:
        a, t = server.address, server.token
        assert _get(a, f"/api/run?token={t}")[0] == 200 and _get(a, f"/api/session?token={t}")[0] == 200
        for path in ("/api/run", "/api/session", "/api/run?token=wrong"):
            status, body = _get(a, path)
            assert status == 403 and b"session token" in body, path
        status, body = _get(a, f"/api/run?token={t}", host="evil.example")
        assert status == 421 and b"DNS rebinding" in body
        assert _get(a, "/", host=f"evil.example:{a[1]}")[0] == 421
        status, body = _get(a, f"/api/run?token={t}", Origin=EVIL)
        assert status == 403 and b"Origin" in body
        assert _get(a, f"/api/run?token={t}", Origin=f"http://localhost:{a[1]}")[0] == 200
        assert _get(a, "/")[0] == 200 and server.url.endswith(f"/?token={t}")
    finally:
        server.stop()


def test_view_slow_clients_are_timed_out_and_bounded_in_threads(run_dir, monkeypatch):
    monkeypatch.setattr(view_module, "SOCKET_TIMEOUT", 3.0)
    server = ViewServer(run_dir, port=0)
    server.start()
    before = threading.active_count()
    slow = []

    def stall(ip: str) -> socket.socket:  # connect, send half a request line, say no more
        s = socket.create_connection(server.address, timeout=10, source_address=(ip, 0))
        s.sendall(b"GET /api/run HTTP/1.1\r\n")
        slow.append(s)
        return s
    try:
        for _ in range(view_module.MAX_PER_IP):
            stall("127.0.0.2")
        one_more = stall("127.0.0.2").recv(4096)  # over its address's cap: 503 at once
        other_ip = _get(server.address, "/")[0]  # another address still gets in
        n = 0
        while len(slow) < view_module.MAX_THREADS + 40:
            stall(f"127.0.0.{3 + n // view_module.MAX_PER_IP}")
            n += 1
        status, body = _get(server.address, "/")  # one more, while they hold every slot
        most = threading.active_count() - before
        closed = 0
        for s in slow:  # each is closed by the server within its timeout (or answered 503)
            data = s.recv(4096)
            closed += data == b"" or data.startswith(b"HTTP/1.0 503")
    finally:
        for s in slow:
            s.close()
    try:
        assert one_more.startswith(b"HTTP/1.0 503") and other_ip == 200
        assert status == 503 and b"too many requests" in body
        assert most <= view_module.MAX_THREADS
        assert closed == len(slow)
        assert _get(server.address, f"/api/session?token={server.token}")[0] == 200  # the slots came back
    finally:
        server.stop()


def test_view_client_leaving_early_is_no_traceback(run_dir):
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "view", str(run_dir), "--port", "0",
                             "--no-browser"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        url = line.split(" at ", 1)[1].strip()
        hostport, query = url[len("http://"):].split("/", 1)
        host, port = hostport.rsplit(":", 1)
        for _ in range(30):  # ask for the whole run, then reset the connection (RST) unread
            s = socket.create_connection((host, int(port)), timeout=10)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1024)
            s.sendall(f"GET /api/run{query[query.index('?'):]} HTTP/1.1\r\nHost: {hostport}\r\n\r\n".encode())
            s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
            s.close()
        # still serving: a 503 says the reset requests still hold their slots (8 per address) on a
        # loaded machine, so retry as its Retry-After asks, for a bounded time
        deadline = time.monotonic() + 30
        while (status := _get((host, int(port)), "/" + query)[0]) == 503 and time.monotonic() < deadline:
            time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert status == 200 and proc.returncode == 0
    assert "Traceback" not in stderr and "Error" not in stderr, stderr


def test_the_python_station_takes_the_token_from_its_url_or_token(live, capsys):
    from orchestrator.live.client import main, station_url
    board, url, server = live
    bare = f"http://127.0.0.1:{server.address[1]}/"
    assert station_url(url, "robot1") == f"ws://127.0.0.1:{server.address[1]}/operator/robot1?token={server.token}"
    assert station_url(bare, None, token="a b") == f"ws://127.0.0.1:{server.address[1]}/watch?token=a+b"
    assert main([bare, "robot1", "--token", "wrong"]) == 2
    err = capsys.readouterr().err
    assert "refused 'robot1' (HTTP 403)" in err and "session token" in err and "Traceback" not in err

    async def go():
        async with Station(bare, "robot1", token=server.token) as s:
            return s.welcome
    assert run(go())["robot"] == "robot1"


def test_a_non_loopback_host_is_warned_about_and_keeps_its_token(capsys):
    from argparse import Namespace

    from orchestrator.cli.live import access_token
    token, status = access_token("lvca live", Namespace(host="0.0.0.0", no_token=False, allow_origin=[]))
    assert status is None and len(token) >= 32
    assert "warning: --host 0.0.0.0 listens beyond this machine" in capsys.readouterr().err
    token, status = access_token("lvca live", Namespace(host="127.0.0.1", no_token=True, allow_origin=[]))
    assert (token, status) == (None, None) and capsys.readouterr().err == ""
