"""``hsi sweep``: many seeded runs of one world in parallel processes, one table.

Every run is ``hsi run --transport memory --eyes label --no-out`` with its own seed (the start
poses' noise), in a worker process of its own (``jobs`` at a time). The table has one row per
seed (``runs.csv``); ``summary.json`` says what they add up to: success rate, collisions,
the distribution of each run's minimum clearance, and the completion time of the runs that
succeeded (`aggregate`). A run's own outcome and its success rule are `hsi.outcome`'s.
"""

from __future__ import annotations

import asyncio
import csv
import json
import math
import re
import statistics
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Callable, Literal

from hsi.config import ConfigError, TransportConfig, WorldConfig

COLUMNS = ["seed", "success", "reached", "robots", "collisions", "robot_wall", "robot_robot", "boundary",
           "min_clearance_m", "sim_time_s", "wall_time_s", "late_ticks", "interventions", "gestures"]


def parse_seeds(text: str) -> list[int]:
    """``0..99`` (inclusive), ``7``, ``1,2,5`` or a mix (``0..9,20``); raises ConfigError (one line)."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)\s*\.\.\s*(\d+)|(\d+)", part)
        if m is None:
            raise ConfigError(f"--seeds: cannot read {part!r}; use e.g. 0..99, 7 or 1,2,5")
        lo, hi = (int(m[1]), int(m[2])) if m[3] is None else (int(m[3]), int(m[3]))
        if hi < lo:
            raise ConfigError(f"--seeds: {part!r} is an empty range")
        seeds.extend(range(lo, hi + 1))
    if len(set(seeds)) != len(seeds):
        raise ConfigError("--seeds: a seed is listed twice")
    return seeds


@dataclass(frozen=True)
class SweepOptions:
    world: WorldConfig
    seeds: tuple[int, ...]
    jobs: int = 1  # worker processes; 1 runs in this process
    agents: Literal["coroutine", "vector"] = "coroutine"  # `hsi.nodes.run.RunOptions.agents`


def run_one(world: WorldConfig, seed: int, agents: str = "coroutine") -> dict:
    """One run with ``seed``: its row of the table. (Top level, so worker processes can run it.)"""
    from hsi.nodes.run import RunOptions, run

    s = asyncio.run(run(RunOptions(world=world, transport=TransportConfig(kind="memory"), seed=seed, agents=agents)))
    kinds = s["collisions_by_kind"]
    return {
        "seed": seed, "success": s["success"], "reached": sum(s["reached"]), "robots": s["robots"],
        "collisions": s["collisions"], "robot_wall": kinds["robot_wall"], "robot_robot": kinds["robot_robot"],
        "boundary": kinds["boundary"], "min_clearance_m": s["min_clearance_m"], "sim_time_s": s["sim_time_s"],
        "wall_time_s": s["wall_time_s"], "late_ticks": s["late_ticks"], "gestures": " ".join(s["gestures"]),
        "interventions": s["safety"]["interventions"],  # commands the robots' safety filters changed (0 with --safety off)
    }


def sweep(opts: SweepOptions, on_done: Callable[[dict], None] = lambda row: None) -> list[dict]:
    """Every seed's row, in seed order; ``on_done`` is called as each run finishes."""
    rows = []
    if opts.jobs <= 1:
        for seed in opts.seeds:
            rows.append(run_one(opts.world, seed, opts.agents))
            on_done(rows[-1])
    else:
        # spawn: a fresh interpreter per worker, nothing inherited from this process's event loop or threads
        with ProcessPoolExecutor(max_workers=opts.jobs, mp_context=get_context("spawn")) as pool:
            for future in as_completed([pool.submit(run_one, opts.world, seed, opts.agents) for seed in opts.seeds]):
                rows.append(future.result())
                on_done(rows[-1])
    return sorted(rows, key=lambda r: r["seed"])


def percentile(values: list[float], q: float) -> float:
    """The ``q`` quantile (0..1) with linear interpolation between closest ranks."""
    v = sorted(values)
    k = (len(v) - 1) * q
    lo, hi = math.floor(k), math.ceil(k)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def aggregate(world: WorldConfig, rows: list[dict]) -> dict:
    """What the runs add up to (``summary.json`` of a sweep): success rate, collisions, the
    distribution of clearance and of completion time. Each run's success is its own summary's
    (`hsi.outcome.succeeded`), never judged again here."""
    clear = [r["min_clearance_m"] for r in rows]
    done = [r["sim_time_s"] for r in rows if r["success"]]
    return {
        "world": world.name, "robots": world.swarm.count, "plan": world.plan, "runs": len(rows),
        "seeds": [r["seed"] for r in rows],
        "success_rate": sum(r["success"] for r in rows) / len(rows),
        "runs_with_collisions": sum(r["collisions"] > 0 for r in rows),
        "collisions": {"total": sum(r["collisions"] for r in rows), "mean": statistics.fmean(r["collisions"] for r in rows)},
        "min_clearance_m": {"min": min(clear), "p05": percentile(clear, 0.05), "p50": percentile(clear, 0.5),
                            "p95": percentile(clear, 0.95), "max": max(clear)},
        "completion_time_s": ({"min": min(done), "p50": percentile(done, 0.5), "p95": percentile(done, 0.95), "max": max(done)}
                              if done else None),
        "wall_time_s": {"sum": round(sum(r["wall_time_s"] for r in rows), 3), "p50": percentile([r["wall_time_s"] for r in rows], 0.5)},
    }


def write_table(out: Path, rows: list[dict], summary: dict) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with (out / "runs.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
