"""``lvca live`` end to end: two robots driven by Python stations among two modelled ones."""
from __future__ import annotations

import asyncio
import csv
import json
import math
import re
import subprocess
import sys
import urllib.request

import numpy as np
import pytest

from test_live_protocol import BAD
from orchestrator.live.client import Station, StationRefused, drive_to_goal

H = 0.01  # s
DEAD_MAN = 0.5  # s
RADIUS = 0.2  # m, every robot's footprint
PLANT = """[robots.parameters]
m = 30.0
I_c = 0.45
d = 0.05
L = 0.2
r_w = 0.1
tau_max = 0.55
Kp_v = 60.0
Ki_v = 1.0
Kd_v = 0.0
Kp_w = 10.0
Ki_w = 4.0
Kd_w = 0.3
T_f = 0.01
h_int = 0.001
"""
#: name, start (x, y, theta), goal, operator table; live1 and live2 cross at the origin
ROBOTS = [
    ("live1", (-1.2, 0.0, 0.0), (1.2, 0.0), f'type = "live"\ndead_man = {DEAD_MAN}'),
    ("live2", (0.0, -1.4, math.pi / 2), (0.0, 1.2), f'type = "live"\ndead_man = {DEAD_MAN}'),
    ("model1", (-1.6, 1.4, 0.0), (-1.0, 1.4), 'type = "human"\nseed = 1\npatience = inf'),
    ("model2", (1.6, -1.4, math.pi), (1.0, -1.4), 'type = "human"\nseed = 2\npatience = inf'),
]


def _scenario(path):
    # a test of lvca live's plumbing: the paper variant (under the safe variant's harder cuts the run
    # reached t_end before both stations, which only drive at their goals, were done)
    text = (f'name = "live_cli"\nh = {H}\nt_end = 20.0\nstart_delay = 3.0\n\n[filter]\nvariant = "paper"\n'
            'enabled = true\ntau = 2.0\nk_v = 25.0\n')
    for name, (x, y, theta), goal, operator in ROBOTS:
        text += (f'\n[[robots]]\nname = "{name}"\nfmu = "{{fmus}}/2.0/Unicycle.fmu"\nsafety_radius = 0.3\n'
                 f'footprint_radius = {RADIUS}\nv_max = 0.5\ngoal = [{goal[0]}, {goal[1]}]\n{PLANT}'
                 f'x0 = {x}\ny0 = {y}\ntheta0 = {theta}\n[robots.operator]\n{operator}\n')
    path.write_text(text)
    return path


async def _running(station: Station) -> None:
    while station.state is None or station.state["status"] != "running":
        assert await station.recv() is not None, "the server closed before the run started"


async def _stations(url: str) -> dict:
    """The stations' side of the run; returns what they saw."""
    seen = {}
    async with Station(url) as watch:
        await watch.command(0.1, 0.0)
        while not watch.errors:
            assert await watch.recv() is not None
        with pytest.raises(StationRefused) as e:
            async with Station(url, "model1"):
                pass
        seen["modelled"] = e.value.error
        driver1 = asyncio.create_task(drive_to_goal(url, "live1"))
        async with Station(url, "live2") as leaver:  # live2 taken too: the run starts
            await _running(leaver)
            for i in range(50):  # 1 s at 50 Hz, the bad messages among the commands
                await leaver.command(0.3, 0.0)
                if i < len(BAD):
                    await leaver.send(BAD[i][0])
                await asyncio.sleep(0.02)
            while len(leaver.errors) < len(BAD):
                assert await leaver.recv() is not None
            seen["errors"] = leaver.errors
        seen["left_live2"] = True
        await asyncio.sleep(DEAD_MAN + 0.1)  # let go: stopped at once, and past the dead-man time anyway
        seen["live2"] = await drive_to_goal(url, "live2")
        seen["live1"] = await driver1
        seen["watch_errors"] = watch.errors
    return seen


def _read_csv(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_lvca_live_runs_two_python_stations_among_two_modelled_operators(tmp_path):
    scenario, out = _scenario(tmp_path / "live_cli.toml"), tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "live", str(scenario), "--port", "0",
                             "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        found = re.fullmatch(r"lvca: stations at (http://127\.0\.0\.1:\d+/)\?token=([\w-]{32})\n", line)
        assert found, (line, proc.stderr.read() if proc.poll() is not None else "")
        url = found.group(1) + "?token=" + found.group(2)
        session = json.load(urllib.request.urlopen(found.group(1) + "api/session?token=" + found.group(2)))
        assert session["free"] == ["live1", "live2"] and session["status"] == "waiting"
        seen = asyncio.run(asyncio.wait_for(_stations(url), 60))
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, stderr

    # the stations: errors named the fields, the run went on, both robots arrived
    assert [e["field"] for e in seen["errors"]] == [field for _, field in BAD]
    assert [e["field"] for e in seen["watch_errors"]] == ["robot"]
    assert seen["modelled"]["field"] == "robot" and "not live" in seen["modelled"]["message"]
    for robot in ("live1", "live2"):
        assert seen[robot]["arrived"] and seen[robot]["ended"]["reason"] == "every live operator done", seen[robot]
        assert seen[robot]["ended"]["folder"] == str(out)

    summary = json.loads((out / "summary.json").read_text())
    live = summary["live"]
    assert live["started_by"] == "every live robot taken" and live["ended_by"] == "every live operator done"
    lateness = live["pacing"]["lateness_ms"]
    assert all(math.isfinite(lateness[q]) for q in ("median", "p99", "max"))
    for robot, connects in (("live1", 1), ("live2", 2)):
        station = live["stations"][robot]
        assert station["connects"] == connects
        for metric in ("command_to_step_ms", "state_to_send_ms", "round_trip_ms"):
            figures = station[metric]
            assert figures["n"] > 0 and all(math.isfinite(figures[q]) for q in ("median", "p99", "max")), metric
    assert live["stations"]["live2"]["errors"] == len(BAD)

    # no footprint overlap, from signals.csv
    rows = _read_csv(out / "signals.csv")
    names = [r[0] for r in ROBOTS]
    xy = np.array([[[float(row[f"{n}.x"]), float(row[f"{n}.y"])] for n in names] for row in rows])
    gaps = [np.linalg.norm(xy[:, i] - xy[:, j], axis=1).min() for i in range(4) for j in range(i + 1, 4)]
    assert min(gaps) >= 2 * RADIUS

    # every live command applied at the step after its arrival, with its value
    commands = _read_csv(out / "live" / "commands.csv")
    late = lateness["max"] / 1000
    v_ref = {n: [float(row[f"{n}.v_ref"]) for row in rows] for n in ("live1", "live2")}
    applied = [c for c in commands if c["applied_step"] != ""]
    assert len(applied) == sum(live["stations"][r]["applied"] for r in ("live1", "live2")) > 100
    for c in applied:
        k, arrival = int(c["applied_step"]), float(c["arrival"])
        assert (k - 1) * H < arrival <= k * H + late + 1e-9, c
        assert v_ref[c["robot"]][k] == float(c["v_ref"]), c

    # live2's first station left: its v_ref fell to 0 within the dead-man time, then the second one drove
    stations = list(dict.fromkeys(c["station"] for c in commands if c["robot"] == "live2"))
    assert len(stations) == 2
    first = [c for c in applied if c["station"] == stations[0]]
    last_arrival, last_step = float(first[-1]["arrival"]), int(first[-1]["applied_step"])
    assert float(first[-1]["v_ref"]) == 0.3
    zero = next(k for k in range(last_step, len(rows)) if v_ref["live2"][k] == 0.0)
    assert zero * H - last_arrival <= DEAD_MAN + H
    second = min(int(c["applied_step"]) for c in applied if c["station"] == stations[1])
    assert zero < second and all(v == 0.0 for v in v_ref["live2"][zero:second])

    # the replay is bit-identical
    replay = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(out / "replay.toml"),
                             "--out", str(tmp_path / "replay"), "--quiet"], capture_output=True, text=True)
    assert replay.returncode == 0, replay.stderr
    assert (tmp_path / "replay" / "signals.csv").read_bytes() == (out / "signals.csv").read_bytes()


def _lvca_live(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", "live", *map(str, args), "--quiet"],
                          capture_output=True, text=True, timeout=timeout)


def test_lvca_live_refuses_a_port_out_of_range_at_once(tmp_path, capsys):
    from orchestrator.cli import main

    out = tmp_path / "out"
    p = _lvca_live(_scenario(tmp_path / "s.toml"), "--port", 99999, "--out", out)  # the process's exit status
    assert p.returncode == 2 and "--port 99999" in p.stderr and "0 to pick a free one" in p.stderr
    assert not out.exists()
    capsys.readouterr()
    assert main(["live", str(tmp_path / "s.toml"), "--port", "-1", "--out", str(out), "--quiet"]) == 2  # in process
    err = capsys.readouterr().err
    assert "--port -1" in err and "0 to pick a free one" in err
    assert not out.exists()


def test_lvca_live_on_a_busy_port_says_so_once_and_leaves_no_replay(tmp_path):
    import socket
    out = tmp_path / "out"
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        p = _lvca_live(_scenario(tmp_path / "s.toml"), "--port", port, "--out", out)
    assert p.returncode == 2, p.stderr
    assert p.stderr.count(f"cannot listen on 127.0.0.1:{port}") == 1 and "lvca live: lvca live" not in p.stderr
    assert f"the folder {out} holds no rows" in p.stderr
    assert not (out / "replay.toml").exists()  # nothing to replay
    assert json.loads((out / "summary.json").read_text())["rows_written"] == 0
