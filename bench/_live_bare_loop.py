"""The baseline of bench_live.py: a bare pacing loop, no simulation, no server.

    python bench/_live_bare_loop.py H STEPS

Releases step k = 0 .. STEPS-1 at t0 + k*H (s of a monotonic clock) the way the live
run's Pacer does (sleep until SPIN s before the deadline, then spin), records how late
each step started, and prints the figures as summary.json's "pacing" (JSON), so that the
two are computed alike.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from orchestrator.live.pacing import SPIN, lateness_figures  # noqa: E402


def paced(h: float, steps: int) -> np.ndarray:
    """Lateness (s) of each of ``steps`` steps of ``h`` s released on the grid t0 + k*h."""
    clock = time.perf_counter
    late = np.empty(steps)
    t0 = clock()
    for k in range(steps):
        deadline = t0 + k * h
        left = deadline - clock()
        if left > SPIN:
            time.sleep(left - SPIN)
        while clock() < deadline:
            pass
        late[k] = clock() - deadline
    return late


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    h, steps = float(sys.argv[1]), int(sys.argv[2])
    print(json.dumps(lateness_figures(paced(h, steps), h)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
