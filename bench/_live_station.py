"""Live stations for bench_live.py: each drives its robot toward its goal at a steady rate.

    python bench/_live_station.py URL ROBOT [ROBOT ...] [--rate HZ]

One asyncio station (``orchestrator.live.client.Station``) per robot in this process,
steering with the client's go-to-goal law and its unblocker. Commands go out on a fixed
grid of 1/rate s (a late one does not shift the next), from the run's start to its end,
and the station never says done, so that the run lasts its t_end. At the end it prints
one JSON line per robot: ``{"robot", "commands", "errors", "ended", "cpu_s", "cpu_run_s"}``:
this process's CPU time (user + system, s) in all, and from the first running state any of
its stations saw to the end (start-up and the lobby left out); the same on every line.

Exit status: 0 once every station got ``ended``; 2 if one cannot connect or was refused;
1 if a connection closed before the run's ``ended``.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from websockets.exceptions import ConnectionClosed  # noqa: E402

from orchestrator.live.client import Station, StationRefused, Unblocker, go_to_goal  # noqa: E402


async def _receive(station: Station) -> None:
    while await station.recv() is not None:
        pass


async def drive(url: str, robot: str, rate: float) -> dict:
    """Drive ``robot`` at ``rate`` Hz until the server ends the run; the station's counts."""
    async with Station(url, robot) as station:
        goal = next(r for r in station.welcome["info"]["robots"] if r["name"] == robot)["goal"]
        limits = station.welcome["limits"]
        if goal is None:
            raise ValueError(f"robot {robot!r} has no goal in the scenario; give it goal = [x, y]")
        loop, period = asyncio.get_running_loop(), 1.0 / rate
        receiver = asyncio.create_task(_receive(station))
        unblocker, commands, deadline, started = Unblocker(), 0, loop.time(), None
        while not receiver.done():
            deadline += period
            if deadline < loop.time():  # fell behind by more than a period: skip, do not burst
                deadline = loop.time()
            await asyncio.sleep(deadline - loop.time())
            state = station.state
            if state is None or state["status"] != "running":
                continue
            if started is None:
                started = time.process_time()
            pose = next(r for r in state["robots"] if r["name"] == robot)
            detour = unblocker.update(state["you"]["force"] or 0.0, period)
            try:
                await station.command(*go_to_goal(pose["x"], pose["y"], pose["theta"], goal,
                                                  limits["v_max"], limits["omega_max"], detour))
            except ConnectionClosed:
                break
            commands += 1
        await receiver
        return {"robot": robot, "commands": commands, "errors": len(station.errors), "ended": station.ended,
                "started_cpu": started}


async def drive_all(url: str, robots: list[str], rate: float) -> list[dict]:
    return await asyncio.gather(*(drive(url, r, rate) for r in robots))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("url", help="the server's address, as lvca live prints it")
    p.add_argument("robots", nargs="+", help="the live robots to drive, one station each")
    p.add_argument("--rate", type=float, default=50.0, help="commands per second per station (Hz)")
    args = p.parse_args(argv)
    if not (args.rate > 0 and math.isfinite(args.rate)):
        p.error(f"--rate {args.rate!r}: give a positive number of commands per second (Hz)")
    try:
        results = asyncio.run(drive_all(args.url, args.robots, args.rate))
    except StationRefused as e:
        print(f"bench station: refused: {e}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as e:
        print(f"bench station: cannot drive {args.robots} at {args.url}: {e}", file=sys.stderr)
        return 2
    starts, cpu = [r.pop("started_cpu") for r in results], time.process_time()
    run = cpu - min((s for s in starts if s is not None), default=cpu)
    for r in results:
        print(json.dumps({**r, "cpu_s": cpu, "cpu_run_s": run}))
    lost = [r["robot"] for r in results if r["ended"] is None]
    if lost:
        print(f"bench station: the connection of {lost} closed before the run ended", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
