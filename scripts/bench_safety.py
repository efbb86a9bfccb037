"""Benchmark the safety filter (`hsi.swarm.safety`): what it prevents, what it costs.

    python scripts/bench_safety.py [--seeds 20] [--big-seeds 4] [--jobs 2] [--json runs/bench_safety.json]
                                   [--sections fuzz,right,cost]

``fuzz``: ``--plan fuzz:SEED`` (random gestures at random times) for seeds 0..S-1 in testbeds
1-3, and for ``--big-seeds`` seeds in the gate (64 robots) and the field at N = 100 (both with
``--agents vector``), and in testbed3 with every message 0.5 s late (the default profile and
burger-slow-network): collisions with the filter on and off, runs with any collision.

``right``: every world's own plan (the right gestures) and the negative controls
(``0:Peace``), filter on against off: success, time to the goal, mean path length per robot,
the filter's interventions per robot per minute. Targets: success unchanged, path +5 % and
time +10 % at most.

``cost``: per robot and tick, the decisions with and without the filter: one agent (the
coroutine path, a robot's own process: scan at 5 Hz, odometry at 10 Hz) and the kernel at
N = 1000 (its batches); and whole 20 s runs of the field at N = 1000 with the kernel, filter
on and off, as times real time (target >= 10x).

Every run is on the memory transport with label eyes (no classifier), in a process of its own,
``--jobs`` at a time. A table is printed; the JSON holds every run.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsi.config import AgentParams, TransportConfig, load_world, with_safety  # noqa: E402
from hsi.messages import Odom, OdomBatch, Scan, ScanBatch  # noqa: E402


def one_run(world: str, plan: str, safety: bool, seed: int, robots: int | None, agents: str, robot: str | None,
            delay_s: float) -> dict:
    from hsi.nodes.run import RunOptions, run

    cfg = with_safety(load_world(world, robots=robots, plan=plan, robot=robot), safety)
    s = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory", delay_s=delay_s), seed=seed, agents=agents)))
    keep = ("success", "collisions", "collisions_by_kind", "min_clearance_m", "sim_time_s", "path_length_m", "safety", "wall_time_s")
    return {"world": world, "robots": robots or cfg.swarm.count, "plan": plan, "filter": safety, "seed": seed, "agents": agents,
            "robot": robot or "burger", "delay_s": delay_s} | {k: s[k] for k in keep}


def run_all(cases: list[tuple], jobs: int) -> list[dict]:
    with ProcessPoolExecutor(jobs) as pool:
        return list(pool.map(one_run, *zip(*cases)))


# -- fuzz -------------------------------------------------------------------------------------
def fuzz(seeds: int, big_seeds: int, jobs: int) -> tuple[list[dict], list[dict]]:
    groups = [("testbed1", None, "coroutine", None, 0.0, seeds), ("testbed2", None, "coroutine", None, 0.0, seeds),
              ("testbed3", None, "coroutine", None, 0.0, seeds), ("gate", None, "vector", None, 0.0, big_seeds),
              ("field", 100, "vector", None, 0.0, big_seeds), ("testbed3", None, "coroutine", None, 0.5, big_seeds),
              ("testbed3", None, "coroutine", "burger-slow-network", 0.5, big_seeds)]
    cases = [(w, f"fuzz:{s}", on, s, n, a, r, d) for w, n, a, r, d, k in groups for s in range(k) for on in (True, False)]
    runs = run_all(cases, jobs)
    rows = []
    for w, n, a, r, d, k in groups:
        mine = [x for x in runs if (x["world"], x["agents"], x["robot"], x["delay_s"]) == (w, a, r or "burger", d)
                and (n is None or x["robots"] == n)]
        row = {"world": w, "robots": mine[0]["robots"], "agents": a, "robot": r or "burger", "delay_s": d, "seeds": k}
        for on in (True, False):
            part = [x for x in mine if x["filter"] == on]
            tag = "on" if on else "off"
            row[f"collisions_{tag}"] = sum(x["collisions"] for x in part)
            row[f"runs_colliding_{tag}"] = sum(x["collisions"] > 0 for x in part)
            row[f"min_clearance_{tag}"] = min(x["min_clearance_m"] for x in part)
        row["interventions_per_robot_per_min"] = statistics.median(x["safety"]["interventions_per_robot_per_min"] for x in mine if x["filter"])
        rows.append(row)
    return rows, runs


# -- the right gestures -------------------------------------------------------------------------
def right(jobs: int) -> tuple[list[dict], list[dict]]:
    worlds = [("testbed1", None, "coroutine"), ("testbed2", None, "coroutine"), ("testbed3", None, "coroutine"),
              ("gate", None, "vector"), ("field", 100, "vector")]
    cases = []
    for w, n, a in worlds:
        for plan in (load_world(w).plan, "0:Peace"):
            if plan == "0:Peace" and w == "field":
                continue  # (the field has no walls: Peace alone is its plan without cohesion)
            for on in (True, False):
                cases.append((w, plan, on, 0, n, a, None, 0.0))
    runs = run_all(cases, jobs)
    rows = []
    for w, n, a in worlds:
        for plan in dict.fromkeys(x["plan"] for x in runs if x["world"] == w):
            on, off = ([x for x in runs if x["world"] == w and x["plan"] == plan and x["filter"] == s][0] for s in (True, False))
            rows.append({"world": w, "robots": on["robots"], "plan": "negative control (0:Peace)" if plan == "0:Peace" else "its own",
                         "success_on": on["success"], "success_off": off["success"],
                         "collisions_on": on["collisions"], "collisions_off": off["collisions"],
                         "time_on_s": on["sim_time_s"], "time_off_s": off["sim_time_s"],
                         "time_ratio": round(on["sim_time_s"] / off["sim_time_s"], 4),
                         "path_on_m": on["path_length_m"], "path_off_m": off["path_length_m"],
                         "path_ratio": round(on["path_length_m"] / off["path_length_m"], 4) if off["path_length_m"] else None,
                         "interventions_per_robot_per_min": on["safety"]["interventions_per_robot_per_min"]})
    return rows, runs


# -- what it costs -------------------------------------------------------------------------------
def tick_cost(repeats: int = 2000) -> dict:
    """µs per robot and tick: an agent's scan (every other tick) and odometry, filter on and off;
    the kernel's batches at N = 1000."""
    from hsi.swarm.core import SwarmCore
    from hsi.swarm.kernel import RowOf, take_scans
    from hsi.swarm.rows import ONE

    rng = np.random.default_rng(0)
    out = {}
    cfg = load_world("testbed3")
    ranges = np.where(rng.random(360) < 0.5, rng.uniform(0.15, 3.4, 360), 0.0).astype("<f4")
    for on in (True, False):
        a = SwarmCore([AgentParams.from_world(with_safety(cfg, on), 1)], xp=ONE)  # (one robot's core, as its agent holds it)
        a.on_gesture("Peace", 0.0)
        times = []
        for k in range(repeats):
            t0 = time.perf_counter()
            if k % 2 == 0:
                s = Scan(robot=1, stamp=k * 0.1, ranges=ranges.tobytes())
                a.on_scan(True, s.array, s.stamp, s.angle_min, s.angle_increment, s.range_min, s.range_max)
            o = Odom(robot=1, stamp=k * 0.1, x=0.5 + 1e-5 * k, y=1.25, theta=0.0)
            a.on_odom(True, o.x, o.y, o.theta, o.stamp, k * 0.1)
            a.on_tick(k * 0.1)
            times.append(time.perf_counter() - t0)
        out[f"agent_us_{'on' if on else 'off'}"] = round(statistics.median(times) * 1e6, 2)
    big = load_world("field", robots=1000)
    n = 1000
    ranges = np.where(rng.random((n, 360)) < 0.3, rng.uniform(0.15, 1.2, (n, 360)), 0.0).astype("<f4")
    for on in (True, False):
        params = [AgentParams.from_world(with_safety(big, on), i) for i in range(n)]
        core = SwarmCore(params)
        row_of, ids = RowOf(core.robots), np.arange(n)
        core.on_gesture("Peace", 0.0)
        x = np.array([p.own_start_x for p in params])
        y = np.array([big.start_y(i) for i in range(n)])
        times = []
        for k in range(40):
            t0 = time.perf_counter()
            if on and k % 2 == 0:
                take_scans(core, row_of, ScanBatch(robot=ids.tolist(), stamp=k * 0.1, beams=360, ranges=ranges.tobytes()))
            core.on_odom_batch(ids, x + 1e-5 * k, y, np.zeros(n), np.full(n, k * 0.1), k * 0.1)
            core.on_tick(k * 0.1)
            times.append(time.perf_counter() - t0)
        out[f"kernel_1000_us_per_robot_{'on' if on else 'off'}"] = round(statistics.median(times) / n * 1e6, 3)
    return out


def big_runs() -> dict:
    """The field at N = 1000 with the kernel, 20 s simulated, filter on and off: x real time."""
    out = {}
    for on in ("on", "off"):
        cmd = [sys.executable, "-c", (
            "import asyncio,time,json;from hsi.config import load_world,with_safety,TransportConfig;"
            "from hsi.nodes.run import RunOptions,run;"
            f"cfg=with_safety(load_world('field',robots=1000),{on == 'on'}).model_copy(update={{'time_limit_s':20.0}});"
            "t=time.perf_counter();s=asyncio.run(run(RunOptions(world=cfg,transport=TransportConfig(kind='memory'),agents='vector')));"
            "print(json.dumps({'sim':s['sim_time_s'],'wall':time.perf_counter()-t,'collisions':s['collisions']}))")]
        r = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=ROOT).stdout.strip().splitlines()[-1])
        out[on] = {"x_real_time": round(r["sim"] / r["wall"], 2), "wall_s": round(r["wall"], 2), "collisions": r["collisions"]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--big-seeds", type=int, default=4)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--sections", default="fuzz,right,cost")
    ap.add_argument("--json", type=Path, default=ROOT / "runs/bench_safety.json")
    args = ap.parse_args()
    sections = set(args.sections.split(","))
    result: dict = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count()}}
    if "fuzz" in sections:
        rows, runs = fuzz(args.seeds, args.big_seeds, args.jobs)
        result["fuzz"], result["fuzz_runs"] = rows, runs
        print("\n| world | robots | agents | profile, delay | seeds | collisions on | off | runs colliding on | off | min clearance on | off | interventions /robot/min |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['world']} | {r['robots']} | {r['agents']} | {r['robot']}, {r['delay_s']:g} s | {r['seeds']} | **{r['collisions_on']}** | "
                  f"{r['collisions_off']} | {r['runs_colliding_on']} | {r['runs_colliding_off']} | {r['min_clearance_on']:.3f} m | "
                  f"{r['min_clearance_off']:.3f} m | {r['interventions_per_robot_per_min']:.1f} |")
    if "right" in sections:
        rows, runs = right(args.jobs)
        result["right"], result["right_runs"] = rows, runs
        print("\n| world | plan | success on / off | collisions on / off | time on / off (ratio) | path per robot on / off (ratio) | interventions /robot/min |")
        print("|---|---|---|---|---|---|---|")
        for r in rows:
            path = f"{r['path_on_m']:.2f} / {r['path_off_m']:.2f} m ({r['path_ratio']:.3f})" if r["path_ratio"] else "–"
            print(f"| {r['world']} ({r['robots']}) | {r['plan']} | {r['success_on']} / {r['success_off']} | {r['collisions_on']} / "
                  f"{r['collisions_off']} | {r['time_on_s']:.1f} / {r['time_off_s']:.1f} s ({r['time_ratio']:.3f}) | {path} | "
                  f"{r['interventions_per_robot_per_min']:.1f} |")
    if "cost" in sections:
        result["tick_cost"] = cost = tick_cost()
        result["field_1000"] = big = big_runs()
        print(f"\nper robot and tick: agent {cost['agent_us_on']} µs with the filter, {cost['agent_us_off']} µs without; "
              f"kernel at N = 1000: {cost['kernel_1000_us_per_robot_on']} µs, {cost['kernel_1000_us_per_robot_off']} µs")
        print(f"field N = 1000, kernel, 20 s: {big['on']['x_real_time']}x real time with the filter (scans included), "
              f"{big['off']['x_real_time']}x without")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=1) + "\n")
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
