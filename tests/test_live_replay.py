"""`lvca run DIR/replay.toml` reproduces a live run bit for bit: two robots driven by fake
stations (threads calling the board) with commands that change every step, among two
human-operator models, with the LVCA filter cutting and the haptic force non-zero."""
from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.live.session import run_live
from orchestrator.output import read_signals
from orchestrator import load_scenario

from test_live_engine import FakeStations, follow

H = 0.02


def head_on(tmp_path, t_end: float):
    """r0 and r1 (live) face each other 2 m apart; r2 and r3 are modelled, far away."""
    def robot(name, x, y, theta, operator):
        return {"name": name, "goal": [-x, y], "operator": operator,
                "parameters": {"x0": x, "y0": y, "theta0": theta}}

    human = {"type": "human", "patience": math.inf}
    robots = [robot("r0", -1.0, 0.0, 0.0, {"type": "live"}), robot("r1", 1.0, 0.0, math.pi, {"type": "live"}),
              robot("r2", -3.0, 6.0, 0.0, {**human, "seed": 1}), robot("r3", 3.0, -6.0, math.pi, {**human, "seed": 2})]
    return load_scenario({"name": "live_replay", "h": H, "t_end": t_end, "start_delay": 0.2,
                          "filter": {"tau": 5.0, "k_v": 25.0},
                          "defaults": {"fmu": "{fmus}/2.0/Unicycle.fmu"}, "robots": robots}, base_dir=tmp_path)


@pytest.mark.parametrize("done_after", [None, 30], ids=["t_end", "every operator done"])
def test_the_replay_of_a_live_run_is_bit_identical(tmp_path, capfd, done_after):
    sc = head_on(tmp_path, t_end=1.2)
    live = tmp_path / "live"
    result, summary = run_live(sc, live, serve=FakeStations(follow(done_after=done_after)))
    assert result.error is None
    assert summary["live"]["ended_by"] == ("t_end" if done_after is None else "every live operator done")
    assert main(["run", str(live / "replay.toml"), "--out", str(tmp_path / "replay"), "--quiet"]) == 0
    capfd.readouterr()
    a, b = read_signals(live), read_signals(tmp_path / "replay")
    assert list(a) == list(b) and len(a["time"]) == result.rows
    for column in a:
        assert np.array_equal(a[column], b[column]), column
    assert (live / "signals.csv").read_bytes() == (tmp_path / "replay" / "signals.csv").read_bytes()
    # a test that can fail: the people varied their commands, the filter cut, the force was felt
    for name in ("r0", "r1"):
        assert len(np.unique(a[f"{name}.v_ref"])) > 5 and len(np.unique(a[f"{name}.omega_ref"])) > 3
    assert np.any(a["r0.force"] != 0.0) and np.any(a["r1.v_new"] < a["r1.v_ref"])
    k0 = round(sc.start_delay / H)
    assert np.any(a["r0.v_ref"][:k0] != 0.0) and np.all(a["r2.v_ref"][:k0] == 0.0)
    assert np.any(a["r2.v_ref"][k0:] != 0.0)
