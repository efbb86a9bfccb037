"""Benchmark the whole loop on the simulated clock: wall time and real-time factor.

    python scripts/bench_sim.py [--sizes 3 30 300 1000] [--sim-seconds 30] [--repeats 3] [--json FILE]

Runs testbed3 to its end and the obstacle-free ``field`` world for a fixed simulated time at
each swarm size, over the in-process memory transport (the deterministic fast path: every
agent, the operator and the world in one asyncio loop). Reports the median of ``--repeats``
runs; the real-time factor is simulated seconds per wall second (> 1 is faster than real
time). Then profiles one run of the largest size and says where the time goes.
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import json
import platform
import pstats
import statistics
import time
from pathlib import Path

from hsi.nodes.run import RunOptions, run
from hsi.config import TransportConfig, load_world


def one_run(world) -> dict:
    started = time.perf_counter()
    s = asyncio.run(run(RunOptions(world=world, transport=TransportConfig(kind="memory"))))
    s["wall_time_s"] = time.perf_counter() - started
    return s


def measure(name: str, world, repeats: int) -> dict:
    runs = [one_run(world) for _ in range(repeats)]
    wall = statistics.median(r["wall_time_s"] for r in runs)
    sim = runs[0]["sim_time_s"]
    return {
        "world": name, "robots": world.swarm.count, "sim_time_s": sim, "wall_time_s": round(wall, 3),
        "realtime_factor": round(sim / wall, 2), "robot_steps_per_s": round(world.swarm.count * sim / world.dt / wall),
        "success": runs[0]["success"], "collisions": runs[0]["collisions"], "repeats": repeats,
    }


GROUPS = [  # (label, substrings of a profiled function's file) — first match wins
    ("physics (pymunk step + velocity updates)", ("hsi/world/sim.py", "pymunk", "_chipmunk", "_cffi")),
    ("robot agents (grammar, controller)", ("hsi/swarm/",)),
    ("bus (routing, JSON encode/validate)", ("hsi/transport/", "hsi/messages.py", "pydantic")),
    ("world node (odometry, lockstep)", ("hsi/world/node.py",)),
    ("operator", ("hsi/operator/",)),
    ("asyncio scheduling", ("asyncio",)),
]


def profile(world) -> list[dict]:
    prof = cProfile.Profile()
    prof.enable()
    asyncio.run(run(RunOptions(world=world, transport=TransportConfig(kind="memory"))))
    prof.disable()
    stats = pstats.Stats(prof).stats
    totals: dict[str, float] = {}
    for (file, _, func), (_, _, tottime, _, _) in stats.items():
        label = next((g for g, keys in GROUPS if any(k in file or k in func for k in keys)), "other")
        totals[label] = totals.get(label, 0.0) + tottime
    whole = sum(totals.values())
    return [{"part": k, "seconds": round(v, 3), "share": round(v / whole, 3)} for k, v in sorted(totals.items(), key=lambda kv: -kv[1])]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[3, 30, 300, 1000])
    ap.add_argument("--sim-seconds", type=float, default=30.0, help="simulated time of each field run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path, default=Path("runs/bench_sim.json"))
    args = ap.parse_args()

    rows = [measure("testbed3", load_world("testbed3"), args.repeats)]
    for n in args.sizes:
        world = load_world("field", robots=n).model_copy(update={"time_limit_s": args.sim_seconds})
        rows.append(measure("field", world, args.repeats if n <= 300 else 1))
        print(f"  measured field N={n}", flush=True)
    biggest = load_world("field", robots=max(args.sizes)).model_copy(update={"time_limit_s": min(args.sim_seconds, 10.0)})
    parts = profile(biggest)

    print(f"\n{'world':<10}{'robots':>7}{'sim s':>8}{'wall s':>9}{'x real time':>13}{'robot-steps/s':>15}")
    for r in rows:
        print(f"{r['world']:<10}{r['robots']:>7}{r['sim_time_s']:>8.1f}{r['wall_time_s']:>9.2f}{r['realtime_factor']:>13.2f}{r['robot_steps_per_s']:>15,}")
    print(f"\nwhere the time goes (cProfile, field N={max(args.sizes)}, {biggest.time_limit_s:g} s simulated):")
    for p in parts:
        print(f"  {p['share']:6.1%}  {p['part']}")
    result = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
              "rows": rows, "profile": {"robots": max(args.sizes), "parts": parts}}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.json}")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
