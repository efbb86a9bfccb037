"""Benchmark one robot agent's cost per odometry tick, N = 1: what a Raspberry Pi pays.

    python scripts/bench_agent_tick.py [--ticks 3000] [--repeats 5] [--baseline DIR]
                                       [--json runs/bench_agent_tick.json]

The input is one robot of testbed3 driving its plan: Peace, then at 100 ticks Palm, Fist, C,
Peace and at 200 ticks Palm, Fist, L, Peace, its odometry at 10 Hz following its own commands
(unicycle steps of 0.1 s) until it reaches the goal, then again from the start with a new
agent. It is recorded once, by the code measured, and replayed for timing. Three rows:

- ``decide``: the decisions of one tick, as the agent's loop takes them for an odometry
  message: the plausibility gate and the command (``SwarmCore.on_odom``), ``on_tick`` (arm
  timeout, staleness) and the publish-on-change rule (``due``), on the core of one robot
  (`Decider`: older code's `RobotAgent` too, for ``--baseline``);
- ``decide, predict``: the same with ``predict_latency`` (the robot profile of a slow network),
  its odometry 0.3 s old when it arrives;
- ``loop``: the whole agent coroutine (`run_agent`) on the in-process bus, wall clock: the
  world's bus puts an `Odom`, the agent decodes it, decides, publishes its `CmdVel`, the world
  receives it. Microseconds per round trip; it includes the bus and the messages.

Each measurement is a fresh interpreter importing hsi from the code measured; the figure is
the median over ``--repeats`` interpreters of the best of three passes in each. With
``--baseline DIR`` (a checkout of older code, e.g. ``git archive HEAD~1 | tar -x -C DIR``)
every row is also measured there, interleaved with ours, and the commands of both are checked
to be the same (a checksum of every v and omega). Prints a table; writes JSON.
"""

from __future__ import annotations

import argparse
import asyncio
import hashlib
import json
import os
import platform
import statistics
import struct
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ROWS = ("decide", "decide, predict", "loop")


def params(predict: bool):
    from hsi.config import AgentParams, load_world

    p = AgentParams.from_world(load_world("testbed3"), 0)
    return p.model_copy(update={"controller": p.controller.model_copy(update={"predict_latency": predict})}) if predict else p


def limits():
    from hsi.config import load_world
    from hsi.swarm.plausible import Limits

    return Limits.from_world(load_world("testbed3"))


PLAN = {0: ("Peace",), 100: ("Palm", "Fist", "C", "Peace"), 200: ("Palm", "Fist", "L", "Peace")}
LAG_S = 0.3  # how old the odometry is when it arrives, with predict_latency


class Decider:
    """One robot's decisions as the code measured holds them: the core of one robot, or in older
    code (``--baseline``) its `RobotAgent`; ``odom`` answers (0, 0) for odometry the gate refused."""

    def __init__(self, p, lim) -> None:
        try:
            from hsi.swarm.agent import RobotAgent  # (older code)
        except ImportError:
            from hsi.swarm.core import SwarmCore
            from hsi.swarm.rows import ONE

            core = SwarmCore([p], lim, ONE)
            self.gesture, self.tick, self.due = core.on_gesture, core.on_tick, core.due
            self.done = lambda: core.done

            def odom(o, now):
                ok, v, w = core.on_odom(True, o.x, o.y, o.theta, o.stamp, now)
                return (float(v), float(w)) if ok else (0.0, 0.0)

            self.odom = odom
            return
        a = RobotAgent(p, lim)
        self.gesture, self.tick, self.due = a.on_gesture, a.on_tick, getattr(a, "due", None)
        self.done = lambda: a.done
        self.odom = lambda o, now: a.on_odom(o, now) if a.admit(o, now) else (0.0, 0.0)


def record(ticks: int, predict: bool) -> list:
    """The inputs of ``ticks`` ticks: per tick the gestures shown, then the odometry message."""
    import math

    from hsi.messages import Odom

    p, lim = params(predict), limits()
    agent, pose, k, inputs = Decider(p, lim), None, 0, []
    for t in range(ticks):
        stamp = 10.0 + 0.1 * t
        now = stamp + (LAG_S if predict else 0.0)
        if pose is None:
            agent, pose, k = Decider(p, lim), [p.own_start_x, p.centre_y + p.rank * p.spacing, 0.0], 0
        gestures = PLAN.get(k, ())
        for g in gestures:
            agent.gesture(g, now)
        odom = Odom(robot=p.robot, stamp=stamp, x=pose[0], y=pose[1], theta=pose[2])
        v, w = agent.odom(odom, now)
        agent.tick(now)
        inputs.append((gestures, odom, now, k == 0))
        pose[0] += v * math.cos(pose[2]) * 0.1
        pose[1] += v * math.sin(pose[2]) * 0.1
        pose[2] += w * 0.1
        k += 1
        if agent.done():
            pose = None
    return inputs


def time_decide(inputs: list, predict: bool) -> tuple[float, str]:
    """Microseconds per tick (best of three passes) and a checksum of the commands."""
    p, lim = params(predict), limits()
    best, digest = float("inf"), ""
    for _ in range(3):
        h, agent, total = hashlib.sha256(), None, 0.0
        for gestures, odom, now, fresh in inputs:
            if fresh:
                agent = Decider(p, lim)
            for g in gestures:  # (not timed: gestures come a few times a minute)
                agent.gesture(g, now)
            started = time.perf_counter()
            v, w = agent.odom(odom, now)
            agent.tick(now)
            if agent.due is not None:  # (the publish rule, where the code has one)
                agent.due(now)
            total += time.perf_counter() - started
            h.update(struct.pack("<dd", v, w))
        best, digest = min(best, total), h.hexdigest()[:16]
    return best / len(inputs) * 1e6, digest


def time_loop(ticks: int) -> float:
    """Microseconds per odometry round trip through `run_agent` on the memory bus."""
    from hsi.clock import WallClock
    from hsi.messages import CmdVel, GestureEvent, Odom, RobotState
    from hsi.swarm.agent import run_agent
    from hsi.transport import Keys, MemoryHub

    async def main() -> float:
        hub, keys, clock = MemoryHub(), Keys(), WallClock()
        p = params(False)
        world = hub.bus()
        out = world.subscribe({keys.cmd_vel(p.robot): CmdVel}, maxsize=1 << 16)
        states = world.subscribe({keys.state(p.robot): RobotState})
        task = asyncio.create_task(run_agent(hub.bus(), keys, p, clock, join_timeout_s=0.01, limits=limits()), name="agent-0")
        try:
            await states.get(timeout_s=5.0)  # its first state: it listens now
            world.put(keys.gesture, GestureEvent(gesture="Peace", stamp=clock.now(), seq=0))
            await states.get(timeout_s=5.0)  # moving
            best = float("inf")
            for _ in range(3):
                started = time.perf_counter()
                for t in range(ticks):
                    # a robot standing at its start, slowly moving: always plausible, always answered
                    world.put(keys.odom(p.robot), Odom(robot=p.robot, stamp=clock.now(), x=0.5 + 1e-6 * t, y=0.65, theta=0.0))
                    await out.get(timeout_s=5.0)
                best = min(best, time.perf_counter() - started)
            return best / ticks * 1e6
        finally:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)

    return asyncio.run(main())


def one(ticks: int) -> dict:
    """Every row in this interpreter (the subprocess side)."""
    result = {}
    for row, predict in (("decide", False), ("decide, predict", True)):
        us, digest = time_decide(record(ticks, predict), predict)
        result[row] = {"us_per_tick": round(us, 2), "commands": digest}
    result["loop"] = {"us_per_tick": round(time_loop(ticks), 2)}
    return result


def measure(code: Path, ticks: int) -> dict:
    env = os.environ | {"PYTHONPATH": str(code)}
    out = subprocess.run([sys.executable, __file__, "--one", str(ticks)], env=env, cwd=code,
                         capture_output=True, text=True, timeout=1800)
    if out.returncode != 0:
        raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else str(out.returncode))
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline", type=Path, help="a checkout of older code, measured beside ours")
    ap.add_argument("--json", type=Path, default=Path("runs/bench_agent_tick.json"))
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(args.one)))
        return
    codes = {"ours": ROOT} | ({"baseline": args.baseline.resolve()} if args.baseline else {})
    runs: dict[str, list[dict]] = {name: [] for name in codes}
    for k in range(args.repeats):
        for name, code in codes.items():  # interleaved, so a busy spell hits both
            runs[name].append(measure(code, args.ticks))
        print(f"  repeat {k + 1}/{args.repeats}", flush=True)
    table = {}
    for name, rs in runs.items():
        table[name] = {row: {"us_per_tick": statistics.median(r[row]["us_per_tick"] for r in rs),
                             "all": [r[row]["us_per_tick"] for r in rs], "commands": rs[0][row].get("commands")}
                       for row in ROWS}
    base = table.get("baseline")
    print(f"\n{'row':<18}{'ours us/tick':>14}" + (f"{'before':>10}{'ratio':>8}  same commands" if base else ""))
    for row in ROWS:
        ours = table["ours"][row]
        line = f"{row:<18}{ours['us_per_tick']:>14.1f}"
        if base:
            b = base[row]
            same = "-" if ours["commands"] is None else ("yes" if ours["commands"] == b["commands"] else "NO")
            line += f"{b['us_per_tick']:>10.1f}{ours['us_per_tick'] / b['us_per_tick']:>7.2f}x  {same}"
        print(line)
    result = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version(),
              "ticks": args.ticks, "repeats": args.repeats, "baseline": str(args.baseline) if args.baseline else None,
              "note": "shared 2-core machine: other jobs ran beside these measurements", "rows": table}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
