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
from typing import TYPE_CHECKING, Awaitable, Callable, Literal

from hsi.clock import Clock, SimClock, WallClock
from hsi.config import AgentParams, TransportConfig, WorldConfig
from hsi.messages import RobotState
from hsi.nodes.common import network
from hsi.nodes.operator import grammar_of
from hsi.nodes.report import Recorder, final_states, run_report, summarise, write_outputs
from hsi.operator.live import run_live_operator
from hsi.operator.plan import format_plan, is_fuzz, parse_plan
from hsi.operator.scripted import run_scripted_operator
from hsi.sources import FrameSource
from hsi.swarm.agent import run_agent
from hsi.swarm.kernel import run_kernel
from hsi.swarm.plausible import Limits
from hsi.security.keys import robot_role
from hsi.transport import Bus, Keys
from hsi.transport.base import Faults
from hsi.vision.eyes import Eyes, FrameEyes, LabelEyes
from hsi.world.loop import run_world
from hsi.world.sim import World

if TYPE_CHECKING:
    from hsi.nodes.onboard import OnboardOptions

log = logging.getLogger("hsi.run")


@dataclass(frozen=True)
class LiveOperator:
    """A real hand instead of the plan: frames from a camera or a recording, and eyes for them."""

    frames: FrameSource
    eyes: FrameEyes


AGENTS = ("coroutine", "vector")


def check_agents(agents: str, net: TransportConfig, *, live: bool = False) -> None:
    """The one check of ``--agents`` (for `RunOptions`, and for the CLI before it opens anything):
    `ValueError`, one line, when ``agents`` is unknown or the vectorised kernel cannot run with
    ``net`` or a ``live`` operator (it runs every robot in one process on the in-process bus)."""
    if agents not in AGENTS:
        raise ValueError(f"unknown --agents {agents!r}; use coroutine or vector")
    if agents == "vector" and (net.kind != "memory" or net.secure is not None or net.delay_s > 0 or net.loss > 0 or live):
        raise ValueError("--agents vector runs every robot in one kernel on the in-process bus: it needs --transport memory "
                         "and takes no --source camera/video, --secure, --delay or --loss (use --agents coroutine)")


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
    record: bool = True  # also write run.mcap, every message of the run (`hsi.console.recording`)
    agents: Literal["coroutine", "vector"] = "coroutine"
    """One `run_agent` coroutine per robot on its own bus (what a deployment runs), or every
    robot in the vectorised kernel (`hsi.swarm.kernel`) on one bus, for big swarms."""
    onboard: "OnboardOptions | None" = None
    """With ``world.perception.mode == "onboard"``: how the hand looks, the robots' eyes, the faults."""
    components: tuple[Callable[[Bus, Keys, Clock], Awaitable[None]], ...] = ()
    """More coroutines to run beside the others, each on its own bus (a logger, a fault injector;
    with ``--secure``, a session of the console role: it reads everything, writes only the e-stop)."""

    def __post_init__(self) -> None:
        check_agents(self.agents, self.transport, live=self.live is not None)
        if self.world.perception.mode == "onboard":
            if self.agents == "vector" or self.live is not None:
                raise ValueError("--perception onboard gives every robot its own eyes: it needs --agents coroutine and the "
                                 "scripted operator (a webcam is one camera: use hsi robot --perception onboard --source camera:0)")
            if self.onboard is None:
                raise ValueError("--perception onboard needs the robots' eyes (RunOptions.onboard)")


async def _agents_up(bus: Bus, keys: Keys, robots: int, timeout_s: float) -> None:
    """Until ``bus`` (the world's) has seen every robot agent's presence. An agent declares its
    presence and subscribes in one step, so when its token has come through the hub, so has its
    subscription, all but always; the lockstep's bounded wait counts the rare tick it was not."""
    seen: set[int] = set()
    inbox = bus.watch_presence(keys.alive("robot", "*"), maxsize=2 * robots + 64)
    try:
        async with asyncio.timeout(timeout_s):
            while len(seen) < robots:
                key, p = await inbox.get()
                if (robot := keys.robot_of_token(key)) is not None and p.alive:
                    seen.add(robot)
    except TimeoutError:
        log.warning("only robots %s were up after %.0f s; starting anyway", sorted(seen), timeout_s)
    finally:
        inbox.close()


async def _states_recorded(bus: Bus, keys: Keys, recorder: Recorder, robots: int, timeout_s: float) -> bool:
    """Until the recorder holds what every agent says its state is now (each agent serves its
    state; it publishes every change, so once the two agree nothing of it is in flight). False
    when some agent's last change had not arrived in ``timeout_s`` of wall time."""
    deadline = time.monotonic() + timeout_s
    while True:
        latest = {st["robot"]: (st["mode"], st["cohesion_step"], st["spacing"]) for st in recorder.states}
        now: dict[int, tuple] = {}
        for payload in await bus.query(keys.state("*"), timeout_s=max(0.05, min(1.0, deadline - time.monotonic()))):
            try:
                st = RobotState.model_validate_json(payload)
            except ValueError:
                continue
            now[st.robot] = (st.mode.value, st.cohesion_step, st.spacing)
        if len(now) >= robots and all(latest.get(r) == held for r, held in now.items()):
            return True
        if time.monotonic() >= deadline:
            return False
        await asyncio.sleep(0.01)  # (a poll interval, not a guess at how long delivery takes)


async def run(opts: RunOptions) -> dict:
    """Run one scenario to its end; returns the summary (also written to ``opts.out``)."""
    cfg, net = opts.world, opts.transport
    vector = opts.agents == "vector"
    onboard = opts.onboard if cfg.perception.mode == "onboard" else None
    plan = parse_plan(cfg.plan, horizon_s=cfg.time_limit_s, grammar=cfg.grammar)
    keys = Keys(net.prefix)
    clock = WallClock() if opts.realtime or opts.live is not None else SimClock()
    recorder = Recorder(run_report(cfg, keys))
    limits, refusals = Limits.from_world(cfg), {}  # what odometry may say; the operator's refusals of it
    started = time.perf_counter()
    faulty = net.delay_s > 0 or net.loss > 0
    async with network(net) as open_plain_bus:
        count = itertools.count()  # a seed per faulty bus

        def open_bus(role: str) -> Bus:
            bus = open_plain_bus(role)
            if faulty:
                bus.inject(Faults(clock, net.delay_s, net.loss, seed=opts.seed * 1000 + next(count)))
            return bus

        # with --secure each component connects with its own role's certificate
        world_bus, op_bus = open_bus("world"), open_bus("operator")
        rec_bus = open_plain_bus("world")  # the recorder watches (for the world); it is not on the faulty network
        agent_buses = [open_bus(robot_role(0))] if vector else [open_bus(robot_role(i)) for i in range(cfg.swarm.count)]
        # zenoh: asks the agents what their state is at the end (the status role reads states)
        ask_bus = open_plain_bus("status")  # (no part of the run: its messages are not counted)
        world = World(cfg)
        async with asyncio.TaskGroup() as tg:
            helpers = [tg.create_task(recorder.run(rec_bus, keys), name="recorder")]
            if opts.out is not None and opts.record:
                from hsi.console.recording import McapRecorder

                mcap = McapRecorder(opts.out / "run.mcap")
                # it records everything: with --secure, the console's role (reads all, writes only the e-stop)
                helpers.append(tg.create_task(mcap.run(open_plain_bus("console"), keys, clock), name="mcap-recorder"))
            if vector:
                params = [AgentParams.from_world(cfg, i) for i in range(cfg.swarm.count)]
                helpers.append(tg.create_task(run_kernel(agent_buses[0], keys, params, clock, limits=limits), name="kernel"))
            elif onboard is not None:  # every robot its own eyes (on its own bus: the camera is on board)
                from hsi.nodes.onboard import run_cameras, run_eyes, run_stuck_eyes, view_config
                from hsi.swarm.agent import Eyesight
                from hsi.swarm.faults import STUCK

                for i, bus in enumerate(agent_buses):
                    sight = Eyesight(onboard.faulty.get(i, ""))
                    helpers.append(tg.create_task(run_agent(bus, keys, AgentParams.from_world(cfg, i), clock, limits=limits,
                                                            eyesight=sight, seed=opts.seed, check_grammar=net.secure is not None),
                                                  name=f"agent-{i}"))
                    eyes = (run_stuck_eyes(clock, sight) if sight.fault == STUCK else
                            run_eyes(open_plain_bus(robot_role(i)), keys, i, onboard.eyes(i), sight))
                    helpers.append(tg.create_task(eyes, name=f"eyes-{i}"))
                helpers.append(tg.create_task(run_cameras(open_plain_bus("world"), keys, clock, cfg, onboard.hand(opts.seed),
                                                          view=view_config(cfg, onboard.view), seed=opts.seed), name="cameras"))
            else:
                for i, bus in enumerate(agent_buses):
                    helpers.append(tg.create_task(run_agent(bus, keys, AgentParams.from_world(cfg, i), clock, limits=limits,
                                                            check_grammar=net.secure is not None),
                                                  name=f"agent-{i}"))
            for j, component in enumerate(opts.components):
                helpers.append(tg.create_task(component(open_bus("console"), keys, clock), name=f"component-{j}"))
            await asyncio.sleep(0)  # every task started above subscribes before anything is published
            if net.kind == "zenoh":  # ... and its subscriptions are on their way to the hub
                await _agents_up(world_bus, keys, cfg.swarm.count, timeout_s=10.0 + cfg.swarm.count / 100)
            if opts.live is not None:
                operator = run_live_operator(op_bus, keys, opts.live.frames, opts.live.eyes, grammar=grammar_of(cfg))
            else:
                eyes = opts.eyes() if onboard is None else LabelEyes(cfg.operator.fps)  # (onboard: it only shows the hand)
                operator = run_scripted_operator(op_bus, keys, clock, plan, eyes, cfg.operator,
                                                 robots=cfg.swarm.count, source="scripted", limits=limits, refusals=refusals,
                                                 batch=opts.agents == "vector",
                                                 hand_at=cfg.operator_place if cfg.perception.decisions_on_bus else None,
                                                 recognise=onboard is None, grammar=grammar_of(cfg))
            helpers.append(tg.create_task(operator, name="operator"))
            # With delays or losses the world cannot wait for every answer: it runs on, as on a real
            # network; on the in-process bus without faults nothing can be lost: it waits for every answer
            lockstep = False if faulty else "exact" if net.kind == "memory" and not clock.realtime else None
            outcome = await tg.create_task(
                run_world(world, world_bus, keys, clock, seed=opts.seed, lockstep=lockstep,
                          answer_wait_s=2.0 + cfg.swarm.count / 500, batch=vector,
                          keep_trajectory=opts.out is not None, report=recorder.report), name="world"  # 10 000 agents need more than 2 s of wall time per tick
            )
            if net.kind == "zenoh" and not vector:  # the agents' last states, in flight on zenoh
                if not await _states_recorded(ask_bus, keys, recorder, cfg.swarm.count, timeout_s=5.0):
                    log.warning("the last state of some robot had not reached the recorder after 5 s")
            else:
                await asyncio.sleep(0)  # in process: the agents answer the last odometry
            final = await final_states(ask_bus, keys)  # what every robot says it applied
            for task in helpers:
                task.cancel()
        buses = [world_bus, op_bus, rec_bus, *agent_buses]  # (components' buses are theirs to count; ask_bus is no part of the run)
        hub = getattr(open_plain_bus, "hub", None)  # the secure hub, when there is one
        denied = hub.denials.snapshot() if hub is not None else None
    summary = summarise(cfg, world, outcome, recorder, buses, started=started, final=final) | {
        "plan": cfg.plan.strip() if is_fuzz(cfg.plan) else format_plan(plan),
        "transport": net.kind,
        "realtime": clock.realtime,
        "seed": opts.seed,
        "operator": opts.operator_label,
        "delay_s": net.delay_s,
        "loss": net.loss,
        "secure": net.secure is not None,
        "agents": opts.agents,
    }
    summary["refused_odometry_by_operator"] = {str(r): n for r, n in sorted(refusals.items()) if n}
    if denied is not None:
        summary["denied"] = denied
    if opts.out is not None:
        summary["out"] = str(opts.out)
        write_outputs(opts.out, cfg, outcome, recorder, world, summary, video=opts.video)
    return summary
