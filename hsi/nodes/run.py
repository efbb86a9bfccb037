"""``hsi run``: the whole loop in one process, one asyncio event loop, one TaskGroup.

    operator ──hsi/gesture──> agent 0..N-1 ──cmd_vel──> world ──odom──> agents, operator

Every component gets its own bus (its own zenoh session with ``--transport zenoh``) and meets
the others only on the key space, exactly as it would as a separate process.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Awaitable, Callable

from hsi.clock import Clock, SimClock, WallClock
from hsi.config import AgentParams, TransportConfig, WorldConfig
from hsi.nodes.report import Recorder, summarise, write_outputs
from hsi.operator.live import run_live_operator
from hsi.operator.plan import format_plan, parse_plan
from hsi.operator.scripted import run_scripted_operator
from hsi.sources import FrameSource
from hsi.swarm.agent import run_agent
from hsi.transport import Bus, Keys, local_network
from hsi.transport.base import Faults
from hsi.vision.eyes import Eyes, FrameEyes, LabelEyes
from hsi.world.node import run_world
from hsi.world.sim import World

log = logging.getLogger("hsi.run")


@dataclass(frozen=True)
class LiveOperator:
    """A real hand instead of the plan: frames from a camera or a recording, and eyes for them."""

    frames: FrameSource
    eyes: FrameEyes


@dataclass(frozen=True)
class RunOptions:
    world: WorldConfig
    transport: TransportConfig = TransportConfig(kind="memory")  # also the run's injected delay and loss
    realtime: bool = False
    seed: int = 0
    out: Path | None = None  # where to write the picture and the logs; None: nowhere
    eyes: Callable[[], Eyes] = LabelEyes  # what turns the scripted hand into gesture events
    operator_label: str = "scripted labels"
    live: LiveOperator | None = None  # a camera or a video instead of the plan
    video: bool = True  # also write run.mp4 (swarms of up to 60 robots)
    components: tuple[Callable[[Bus, Keys, Clock], Awaitable[None]], ...] = ()
    """More coroutines to run beside the others, each on its own bus (a logger, a fault injector)."""


async def run(opts: RunOptions) -> dict:
    """Run one scenario to its end; returns the summary (also written to ``opts.out``)."""
    cfg, net = opts.world, opts.transport
    plan = parse_plan(cfg.plan)
    keys = Keys(net.prefix)
    clock = WallClock() if opts.realtime or opts.live is not None else SimClock()
    recorder = Recorder()
    started = time.perf_counter()
    faulty = net.delay_s > 0 or net.loss > 0
    async with local_network(net) as open_plain_bus:
        count = itertools.count()  # a seed per faulty bus

        def open_bus() -> Bus:
            bus = open_plain_bus()
            if faulty:
                bus.inject(Faults(clock, net.delay_s, net.loss, seed=opts.seed * 1000 + next(count)))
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
            await asyncio.sleep(0.05 if net.kind == "zenoh" else 0)  # let subscriptions propagate
            if opts.live is not None:
                operator = run_live_operator(op_bus, keys, opts.live.frames, opts.live.eyes)
            else:
                operator = run_scripted_operator(op_bus, keys, clock, plan, opts.eyes(), cfg.operator,
                                                 robots=cfg.swarm.count, source="scripted")
            helpers.append(tg.create_task(operator, name="operator"))
            # With delays or losses the world cannot wait for every answer: it runs on, as on a real network
            outcome = await tg.create_task(
                run_world(world, world_bus, keys, clock, seed=opts.seed, lockstep=False if faulty else None), name="world"
            )
            await asyncio.sleep(0.05 if net.kind == "zenoh" else 0)  # last states in flight
            for task in helpers:
                task.cancel()
        buses = [world_bus, op_bus, rec_bus, *agent_buses]  # (components' buses are theirs to count)
    summary = summarise(cfg, world, outcome, recorder, buses, started=started) | {
        "plan": format_plan(plan),
        "transport": net.kind,
        "realtime": clock.realtime,
        "seed": opts.seed,
        "operator": opts.operator_label,
        "delay_s": net.delay_s,
        "loss": net.loss,
    }
    if opts.out is not None:
        summary["out"] = str(opts.out)
        write_outputs(opts.out, cfg, outcome, recorder, world, summary, video=opts.video)
    return summary
