"""A live study end to end (loopback): run_study serves each trial to a station (a Python client), the trial
starts once its seat is taken (--auto-start) or on the experimenter's Enter, each answer lands in
DIR/questionnaires/<trial>/<participant>.json, and the manifest marks the trials done."""
from __future__ import annotations

import asyncio
import json
import os
import queue
import threading
import urllib.request

from websockets.asyncio.client import connect

from orchestrator.live.client import Station
from orchestrator.study.protocol import read_protocol
from orchestrator.questionnaire import TLX_KEYS
from orchestrator.study.run import LiveOptions, run_study

H = 0.02  # s


def _protocol(tmp_path, tlx="raw"):
    """r0 is the one seat (live), r1 scripted and still; 2 participants, 2 conditions: 4 trials of 0.4 s."""
    scenario = tmp_path / "two.toml"
    scenario.write_text(f"""name = "two"
h = {H}
t_end = 0.4
[defaults]
fmu = "{{fmus}}/2.0/Unicycle.fmu"
[[robots]]
name = "r0"
goal = [0.05, 0.0]
parameters = {{ x0 = 0.0, y0 = 0.0, theta0 = 0.0 }}
operator = {{ type = "live" }}
[[robots]]
name = "r1"
goal = [3.0, 3.0]
parameters = {{ x0 = 0.0, y0 = 2.0, theta0 = 0.0 }}
operator = {{ type = "scripted", v_ref = 0.0, omega_ref = 0.0 }}
""")
    proto = tmp_path / "live.toml"
    proto.write_text(f"""[study]
scenario = "two.toml"
participants = ["Ann", "Bob"]
seats = 1
[[conditions]]
name = "force"
[[conditions]]
name = "no-force"
set = {{ "filter.k_v" = 0.0 }}
[questionnaire]
tlx = "{tlx}"
items = ["The force helped me (1-7)"]
""")
    return read_protocol(proto)


class _Log:
    """stderr of the study, kept."""

    def __init__(self):
        self.text = ""

    def write(self, s):
        self.text += s
        return len(s)

    def flush(self):
        pass


def _session(url: str) -> dict:
    return json.load(urllib.request.urlopen(url + "api/session", timeout=30))


async def _trial(url: str, rating: int) -> dict:
    """Take r0, wait for the end, answer; the ended frame."""
    async with Station(url, "r0") as st:
        while await st.recv() is not None:
            pass
        ended = st.ended
    trial = _session(url)["study"]["id"]
    answer = {"tlx": dict.fromkeys(TLX_KEYS, rating), "items": [rating // 20 + 1]}
    async with connect(url.replace("http://", "ws://") + "answer", close_timeout=1.0) as ws:
        await ws.send(json.dumps({"type": "answer", "trial": trial, "robot": "r0", "answer": answer}))
        reply = json.loads(await ws.recv())
    assert reply["type"] == "answered", reply
    return ended


def _drive(listening: queue.Queue, n: int, failures: list, keys=None) -> threading.Thread:
    def go():
        try:
            for i in range(n):
                host, port = listening.get(timeout=120)
                if keys is not None:
                    os.write(keys, b"\n")  # the experimenter's Enter
                asyncio.run(asyncio.wait_for(_trial(f"http://127.0.0.1:{port}/", 10 * (i + 1)), 60))
        except BaseException as exc:  # reported by the test
            failures.append(exc)
    thread = threading.Thread(target=go, daemon=True)
    thread.start()
    return thread


def test_a_live_study_runs_each_trial_and_stores_each_answer(tmp_path):
    protocol, out = _protocol(tmp_path), tmp_path / "study"
    listening, failures, log = queue.Queue(), [], _Log()
    driver = _drive(listening, 4, failures)
    live = LiveOptions(port=0, token=None, auto_start=True, on_listen=lambda h, p: listening.put((h, p)))
    read, write = os.pipe()  # the experimenter's keyboard, untouched: Enter would skip the answers
    with os.fdopen(read) as stdin:
        code = run_study(protocol, out, pilot=False, live=live, log=log, stdin=stdin, quiet=True)
        os.close(write)
        driver.join(60)
    assert not failures, failures
    assert code == 0, log.text
    m = json.loads((out / "study.json").read_text())
    assert m["pilot"] is False and m["status"] == "done"
    assert [g["participants"] for g in m["groups"]] == [["Ann"], ["Bob"]]
    assert log.text.count("lvca study: stations at ") == 1  # one address for the whole study
    for i, t in enumerate(m["trials"]):
        assert t["status"] == "done" and t["questionnaire"] == "every seat answered"
        summary = json.loads((out / t["folder"] / "summary.json").read_text())
        assert summary["study"]["seats"] == {"r0": t["participants"]["r0"]}
        (answer_file,) = (out / "questionnaires" / t["id"]).iterdir()
        answer = json.loads(answer_file.read_text())
        assert answer_file.name == f"{t['participants']['r0']}.json"
        assert (answer["participant"], answer["trial"], answer["robot"], answer["condition"]) == \
            (t["participants"]["r0"], t["id"], "r0", t["condition"])
        assert answer["tlx_score"] == 10.0 * (i + 1)  # the trials ran in the manifest's order
        assert answer["items"] == [{"text": "The force helped me (1-7)", "value": (10 * (i + 1)) // 20 + 1}]
    assert "trial 1 of 4 (g1-t1): group 1, condition " in log.text and "  r0 — Ann" in log.text


def test_without_auto_start_the_trial_waits_for_enter(tmp_path):
    protocol, out = _protocol(tmp_path, tlx="none"), tmp_path / "study"
    listening, failures, log = queue.Queue(), [], _Log()
    read, write = os.pipe()
    driver = _drive(listening, 4, failures, keys=write)
    live = LiveOptions(port=0, token=None, auto_start=False, on_listen=lambda h, p: listening.put((h, p)))
    with os.fdopen(read) as stdin:
        code = run_study(protocol, out, pilot=False, live=live, log=log, stdin=stdin, quiet=True)
        os.close(write)  # EOF: the study's reader of Enter returns, and the pipe can close
        driver.join(60)
    driver.join(60)
    assert not failures, failures
    assert code == 0, log.text
    assert log.text.count("press Enter to start") == 4
    for t in json.loads((out / "study.json").read_text())["trials"]:
        summary = json.loads((out / t["folder"] / "summary.json").read_text())
        assert summary["live"]["started_by"] == "the experimenter"


def test_the_cli_runs_a_live_study_with_auto_start(tmp_path):
    """lvca study PROTOCOL --auto-start --port 0 --no-token: one trial, one seat, nothing asked."""
    import subprocess
    import sys

    protocol = _protocol(tmp_path, tlx="none")
    text = protocol.path.read_text().replace('participants = ["Ann", "Bob"]', 'participants = ["Ann"]')
    text = text.replace('items = ["The force helped me (1-7)"]', "items = []")
    text = text[:text.index('[[conditions]]\nname = "no-force"')] + text[text.index("[questionnaire]"):]
    protocol.path.write_text(text)
    out = tmp_path / "study"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "study", str(protocol.path), "--out", str(out),
                             "--auto-start", "--port", "0", "--no-token", "--quiet"],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen = []
        for line in proc.stderr:  # blocks until the server listens: no sleep
            seen.append(line)
            if line.startswith("lvca study: stations at "):
                url = line.split(" at ", 1)[1].strip()
                break
        else:
            raise AssertionError("".join(seen))

        async def drive():
            async with Station(url, "r0") as st:
                while await st.recv() is not None:
                    pass
                return st.ended
        ended = asyncio.run(asyncio.wait_for(drive(), 60))
        rest = proc.stderr.read()
        assert proc.wait(60) == 0, "".join(seen) + rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = "".join(seen) + rest
    assert ended["result"]["robot"] == "r0"
    assert "trial 1 of 1 (g1-t1): group 1, condition force" in text and "  r0 — Ann" in text
    assert "starting once every seat is taken" in text and "done, " in text
    m = json.loads((out / "study.json").read_text())
    assert m["status"] == "done" and m["trials"][0]["status"] == "done"
    assert not (out / "questionnaires").exists()


def test_a_port_in_use_stops_the_study_with_exit_2(tmp_path):
    import socket

    protocol, out = _protocol(tmp_path), tmp_path / "study"
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        log = _Log()
        live = LiveOptions(port=taken.getsockname()[1], token=None, auto_start=True)
        read, write = os.pipe()
        with os.fdopen(read) as stdin:
            code = run_study(protocol, out, pilot=False, live=live, log=log, stdin=stdin, quiet=True)
            os.close(write)
    assert code == 2, log.text
    m = json.loads((out / "study.json").read_text())
    assert m["trials"][0]["status"] == "failed" and m["status"] == "failed"
    assert "g1-t1 failed" in log.text
