"""``python -m lvca``: the filter on the paper's four robots, twice.

The robots start in the corners of a 7 m x 7 m square, each heading to the
opposite corner (García, INAUT, §5), at 0.3 m/s with the operators asking
for 0.5 m/s; r = 0.5 m, v_max = 0.5 m/s, tau = 5 s, k_v = 25 N*s/m. The
second snapshot has them 1.5 m from the centre, still on their diagonals.
"""
from __future__ import annotations

import math

import numpy as np

from . import Situation, lvca_filter, lvca_filter_diagnostics

CORNERS = np.array([(3.5, 3.5), (-3.5, 3.5), (-3.5, -3.5), (3.5, -3.5)])
SPEED, V_REF, RADIUS, V_MAX, TAU, K_V = 0.3, 0.5, 0.5, 0.5, 5.0, 25.0

_SHORT = {
    Situation.SELF: "-",
    Situation.OUT_OUT: "out-out",
    Situation.IN_OUT: "in-out",
    Situation.OUT_IN: "out-in",
    Situation.IN_IN: "in-in",
    Situation.OVERLAP: "overlap",
}


def snapshot(distance_from_centre: float | None = None):
    """Positions (m), headings (rad) of the four robots, on their diagonals."""
    headings = np.arctan2(-CORNERS[:, 1], -CORNERS[:, 0])
    if distance_from_centre is None:
        return CORNERS.copy(), headings
    unit = CORNERS / np.linalg.norm(CORNERS, axis=1, keepdims=True)
    return unit * distance_from_centre, headings


def report(title: str, positions, headings) -> str:
    n = len(positions)
    speeds = np.full(n, SPEED)
    v_ref = np.full(n, V_REF)
    d = lvca_filter_diagnostics(positions, headings, speeds, v_ref, RADIUS, V_MAX, TAU, k_v=K_V)
    assert np.array_equal(d.v_new, lvca_filter(positions, headings, speeds, v_ref, RADIUS, V_MAX, TAU))
    lines = [title, "robot   x (m)   y (m)  theta (deg)  v_ref  v_new (m/s)  force (N)  bound by"]
    for i in range(n):
        by = f"robot {d.binding[i] + 1}" if d.binding[i] >= 0 else "-"
        lines.append(
            f"{i + 1:5d} {positions[i, 0]:7.2f} {positions[i, 1]:7.2f} {math.degrees(headings[i]):12.1f}"
            f" {v_ref[i]:6.2f} {d.v_new[i]:12.4f} {d.force[i] + 0.0:10.3f}  {by}"
        )
    lines.append("situations (row i, column j, seen from i):")
    lines.append("       " + "".join(f"{'robot ' + str(j + 1):>10s}" for j in range(n)))
    for i in range(n):
        lines.append(f"robot {i + 1}" + "".join(f"{_SHORT[Situation(c)]:>10s}" for c in d.situation[i]))
    return "\n".join(lines)


def main() -> None:
    print(f"LVCA on the paper's four robots: v = {SPEED} m/s, v_ref = {V_REF} m/s, "
          f"r = {RADIUS} m, v_max = {V_MAX} m/s, tau = {TAU} s, k_v = {K_V} N*s/m\n")
    print(report("At the corners of the 7 m square:", *snapshot()))
    print()
    print(report("1.5 m from the centre:", *snapshot(1.5)))


if __name__ == "__main__":
    main()
