"""``hsi run``: the whole loop in one process, one asyncio event loop, one TaskGroup.

    operator ──hsi/gesture──> agent 0..N-1 ──cmd_vel──> world ──odom──> agents, operator

Every component gets its own bus (its own zenoh session with ``--transport zenoh``) and meets
the others only on the key space, exactly as it would as a separate process.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import logging
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Awaitable, Callable

from hsi.clock import Clock, SimClock, WallClock
from hsi.config import AgentParams, TransportConfig, WorldConfig
from hsi.messages import GestureEvent, RobotState
from hsi.operator.eyes import Eyes, LabelEyes
from hsi.operator.plan import format_plan, parse_plan
from hsi.operator.live import run_live_operator
from hsi.operator.scripted import run_scripted_operator
from hsi.swarm.agent import run_agent
from hsi.transport import Bus, Keys, local_network
from hsi.transport.base import Faults
from hsi.world.node import run_world
from hsi.world.sim import World

log = logging.getLogger("hsi.app")


@dataclass(frozen=True)
class RunOptions:
    world: WorldConfig
    transport: TransportConfig = TransportConfig(kind="memory")
    realtime: bool = False
    seed: int = 0
    out: Path | None = None  # where to write the picture and the logs; None: nowhere
    eyes: Callable[[], Eyes] = LabelEyes  # what turns the hand into gesture events
    operator_label: str = "scripted labels"
    live: tuple | None = None  # (frames, eyes with see_frame): a camera or a video instead of the plan
    video: bool = True  # also write run.mp4 (swarms of up to 60 robots)
    delay_s: float = 0.0  # added to every message each component receives (fault injection)
    loss: float = 0.0  # fraction of received messages dropped (fault injection)
    components: tuple[Callable[[Bus, Keys, Clock], Awaitable[None]], ...] = ()
    """More coroutines to run beside the others, each on its own bus (a logger, a fault injector)."""


@dataclass
class Recorder:
    """Keeps what the run's gesture and state messages said, for the summary and the logs."""

    gestures: list[dict] = field(default_factory=list)
    states: list[dict] = field(default_factory=list)

    async def run(self, bus: Bus, keys: Keys) -> None:
        inbox = bus.subscribe({keys.gesture: GestureEvent, keys.state("*"): RobotState}, maxsize=1 << 16)
        seen: set[tuple[str, int]] = set()
        try:
            async for _, msg in inbox:
                if isinstance(msg, GestureEvent):
                    if (msg.source, msg.seq) in seen:
                        continue  # a repeat
                    seen.add((msg.source, msg.seq))
                    self.gestures.append({"t": msg.stamp, "kind": "gesture", **msg.model_dump(exclude={"stamp"})})
                else:
                    self.states.append({"t": msg.stamp, "kind": "state", **msg.model_dump(mode="json", exclude={"stamp"})})
        finally:
            inbox.close()


async def run(opts: RunOptions) -> dict:
    """Run one scenario to its end; returns the summary (also written to ``opts.out``)."""
    cfg = opts.world
    plan = parse_plan(cfg.plan)
    keys = Keys(opts.transport.prefix)
    clock = WallClock() if opts.realtime or opts.live is not None else SimClock()
    recorder = Recorder()
    started = time.perf_counter()
    faulty = opts.delay_s > 0 or opts.loss > 0
    async with local_network(opts.transport) as open_plain_bus:
        count = itertools.count()  # a seed per faulty bus

        def open_bus() -> Bus:
            bus = open_plain_bus()
            if faulty:
                bus.inject(Faults(clock, opts.delay_s, opts.loss, seed=opts.seed * 1000 + next(count)))
            return bus

        world_bus, op_bus = open_bus(), open_bus()
        rec_bus = open_plain_bus()  # the recorder watches; it is not on the faulty network
        agent_buses = [open_bus() for _ in range(cfg.swarm.count)]
        world = World(cfg)
        async with asyncio.TaskGroup() as tg:
            helpers = [tg.create_task(recorder.run(rec_bus, keys), name="recorder")]
            for i, bus in enumerate(agent_buses):
                helpers.append(tg.create_task(run_agent(bus, keys, AgentParams.from_world(cfg, i), clock), name=f"agent-{i}"))
            for j, component in enumerate(opts.components):
                helpers.append(tg.create_task(component(open_bus(), keys, clock), name=f"component-{j}"))
            await asyncio.sleep(0.05 if opts.transport.kind == "zenoh" else 0)  # let subscriptions propagate
            if opts.live is not None:
                frames, eyes = opts.live
                operator = run_live_operator(op_bus, keys, frames, eyes)
            else:
                operator = run_scripted_operator(op_bus, keys, clock, plan, opts.eyes(), cfg.operator,
                                                 robots=cfg.swarm.count, source="scripted")
            helpers.append(tg.create_task(operator, name="operator"))
            # With delays or losses the world cannot wait for every answer: it runs on, as on a real network
            outcome = await tg.create_task(
                run_world(world, world_bus, keys, clock, seed=opts.seed, lockstep=False if faulty else None), name="world"
            )
            await asyncio.sleep(0.05 if opts.transport.kind == "zenoh" else 0)  # last states in flight
            for task in helpers:
                task.cancel()
        buses = [world_bus, op_bus, rec_bus, *agent_buses]  # (components' buses are theirs to count)
    summary = summarise(cfg, world, outcome, recorder, buses, started=started) | {
        "plan": format_plan(plan),
        "transport": opts.transport.kind,
        "realtime": clock.realtime,
        "seed": opts.seed,
        "operator": opts.operator_label,
        "delay_s": opts.delay_s,
        "loss": opts.loss,
    }
    if opts.out is not None:
        summary["out"] = str(opts.out)
        write_outputs(opts.out, cfg, outcome, recorder, world, summary, video=opts.video)
    return summary


def summarise(cfg: WorldConfig, world: World, outcome, recorder: Recorder, buses: list[Bus], *, started: float) -> dict:
    """The run's summary: what the JSON line of ``hsi run`` and ``hsi world`` holds."""
    m = world.metrics
    return {
        "world": cfg.name,
        "success": all(outcome.reached) and m.collisions == 0,
        "reached": outcome.reached,
        "collisions": m.collisions,
        "collisions_by_kind": {"robot_wall": m.robot_wall, "robot_robot": m.robot_robot, "boundary": m.boundary},
        "actuator_violations": m.actuator,
        "min_clearance_m": round(m.min_clearance, 4),
        "sim_time_s": round(outcome.sim_time_s, 3),
        "wall_time_s": round(time.perf_counter() - started, 3),
        "gestures": [g["gesture"] for g in recorder.gestures],
        "robots": cfg.swarm.count,
        "dropped_messages": {"invalid": sum(sum(b.stats.invalid.values()) for b in buses),
                             "overflow": sum(sum(b.stats.overflow.values()) for b in buses)},
        "lost_messages": sum(b.stats.lost for b in buses),
        "late_ticks": outcome.late_ticks,
    }


def write_outputs(out: Path, cfg: WorldConfig, outcome, recorder: Recorder, world: World, summary: dict,
                  *, video: bool = False) -> None:
    """``trajectory.png``, ``events.jsonl``, ``summary.json``, and with ``video`` (and at most 60
    robots) ``run.mp4``."""
    from hsi.world.draw import draw_run, save_png, write_video

    out.mkdir(parents=True, exist_ok=True)
    # messages carry stamps on the run's clock (Unix time on the wall clock); the world counts
    # from its start: one time axis, seconds since the world started
    on_clock = recorder.gestures + recorder.states + outcome.extra.get("presence", [])
    events = [e | {"t": round(e["t"] - outcome.t0, 4)} for e in on_clock] + world.metrics.events
    events.sort(key=lambda e: e["t"])
    with (out / "events.jsonl").open("w") as f:
        for e in events:
            f.write(json.dumps(e) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    save_png(out / "trajectory.png", draw_run(cfg, outcome.trajectory, recorder.states, world.metrics.events))
    if video and cfg.swarm.count <= 60 and len(outcome.times) > 1:
        gestures = [e for e in events if e["kind"] == "gesture"]
        write_video(out / "run.mp4", cfg, outcome.trajectory, outcome.times, gestures, world.metrics.events)


def default_out(world: str) -> Path:
    return Path("runs") / f"{world}-{datetime.now():%Y%m%d-%H%M%S}"
