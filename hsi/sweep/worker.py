"""One run of a sweep, as a worker runs it: `run_spec` (top level, so that a worker process or a
Dask worker on another machine imports it by name) and the row it gives.

A run is ``hsi run --transport memory --eyes label --no-out`` on the simulated clock: it depends on
its `RunSpec` alone (the seed draws the start poses' noise, the injected faults and the faulty
robots), so the same spec gives the same row on any worker, except ``wall_time_s``.
"""

from __future__ import annotations

import asyncio
import gc
import statistics

from hsi.sweep.grid import RunSpec

COLUMNS = ["seed", "success", "reached", "robots", "collisions", "robot_wall", "robot_robot", "boundary",
           "min_clearance_m", "sim_time_s", "wall_time_s", "late_ticks", "interventions", "gestures",
           "spread_m", "polarization", "formation_error_m", "response_s", "decision_latency_s"]
"""A run's columns in ``runs.csv`` (after the varied parameters'). The swarm metrics are the
run's medians over its ticks (`hsi.nodes.summary`); ``response_s`` is the mean time the swarm took
to respond to a gesture; ``decision_latency_s`` is onboard perception's (empty otherwise)."""

TYPES = {"seed": int, "success": bool, "reached": int, "robots": int, "collisions": int, "robot_wall": int, "robot_robot": int,
         "boundary": int, "min_clearance_m": float, "sim_time_s": float, "wall_time_s": float, "late_ticks": int,
         "interventions": int, "gestures": str, "spread_m": float, "polarization": float, "formation_error_m": float,
         "response_s": float, "decision_latency_s": float}
"""How each column reads back from the CSV (`hsi.sweep.table`)."""


def _median_of(metrics: dict, name: str) -> float | None:
    m = metrics.get(name)
    return None if not isinstance(m, dict) else m.get("median")


def row_of(spec: RunSpec, s: dict) -> dict:
    """The run's row: its varied parameters' values, then `COLUMNS` from its summary ``s``."""
    kinds = s["collisions_by_kind"]
    metrics = s.get("swarm_metrics") or {}
    responses = [r["response_s"] for r in metrics.get("responses", []) if r.get("response_s") is not None]
    latency = s.get("decision_latency_s")
    return dict(spec.point) | {
        "seed": spec.seed, "success": s["success"], "reached": sum(s["reached"]), "robots": s["robots"],
        "collisions": s["collisions"], "robot_wall": kinds["robot_wall"], "robot_robot": kinds["robot_robot"],
        "boundary": kinds["boundary"], "min_clearance_m": s["min_clearance_m"], "sim_time_s": s["sim_time_s"],
        "wall_time_s": s["wall_time_s"], "late_ticks": s["late_ticks"], "gestures": " ".join(s["gestures"]),
        "interventions": s["safety"]["interventions"],  # commands the robots' safety filters changed (0 with --safety off)
        "spread_m": _median_of(metrics, "spread_m"), "polarization": _median_of(metrics, "polarization"),
        "formation_error_m": _median_of(metrics, "formation_error_m"),
        "response_s": round(statistics.fmean(responses), 4) if responses else None,
        "decision_latency_s": latency.get("median") if isinstance(latency, dict) else latency,
    }


def one_thread() -> None:
    """A sweep's run takes one core, its worker's slot: the compiled scan (numba,
    `hsi.world.cast`) runs on one thread, not on every core against the other workers' runs."""
    from hsi.world import lidar

    lidar.THREADS = 1


def run_spec(spec: RunSpec) -> dict:
    """Run ``spec`` to its end in this process: its row (`row_of`)."""
    one_thread()
    from hsi.config import TransportConfig
    from hsi.nodes.run import RunOptions, run

    onboard = None
    if spec.world.perception.mode == "onboard":
        from hsi.nodes.onboard import onboard_options

        onboard = onboard_options(spec.world, faulty=spec.faulty, seed=spec.seed)
    net = TransportConfig(kind="memory", delay_s=spec.delay_s, loss=spec.loss)
    summary = asyncio.run(run(RunOptions(world=spec.world, transport=net, seed=spec.seed, agents=spec.agents, onboard=onboard)))
    return row_of(spec, summary)


def run_on_worker(spec: RunSpec) -> dict:
    """`run_spec` on a Dask worker: the worker's own objects (its task states, logs, the event
    loop's) frozen out of the garbage collector first. A run allocates enough to trigger full
    collections, and each would walk the worker's whole heap: runs took 15-20 % longer on a worker
    than in a bare process on this machine, and as long once frozen (docs/results.md). What the
    previous run left is collected first, so nothing of it is frozen."""
    gc.collect()
    gc.freeze()
    return run_spec(spec)
