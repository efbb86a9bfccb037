"""One function per standalone process, as in the paper's deployment: each robot runs its own
controller, the gesture node and the overhead tracker run elsewhere, all over zenoh.

    hsi world     the simulator (router hub, listens on tcp/127.0.0.1:7447 by default)
    hsi robot     one robot agent: the process for a Raspberry Pi
    hsi operator  the gesture node (scripted plan, or a camera/video through the classifier)
    hsi track     the overhead ArUco tracker (hsi.tracker)

The default topology: ``hsi world`` is a zenoh *router* listening on ``tcp/127.0.0.1:7447``,
every other process a *client* connecting to it (peers in a star with gossip off would not
route between the leaves). On a real testbed give the world (or a ``zenohd`` router) a LAN
address with ``--listen`` and point the others at it with ``--connect``. Every process runs on
the wall clock; SIGINT or SIGTERM stops it cleanly (tokens withdrawn, sessions closed).
"""

from __future__ import annotations

import asyncio
import json
import logging
import signal
import time
from typing import Awaitable, TypeVar

from hsi.app import Recorder, summarise, write_outputs
from hsi.clock import Clock, WallClock
from hsi.config import AgentParams, TransportConfig, WorldConfig
from hsi.messages import RobotState
from hsi.operator.eyes import Eyes
from hsi.operator.plan import parse_plan
from hsi.operator.scripted import run_scripted_operator
from hsi.swarm.agent import run_agent
from hsi.transport import Bus, Keys
from hsi.transport.base import Faults
from hsi.transport.wire import NativeWire, Wire
from hsi.world.node import run_world
from hsi.world.sim import World

log = logging.getLogger("hsi.processes")
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
T = TypeVar("T")


async def open_node_bus(net: TransportConfig, *, hub: bool, clock: Clock, wait_s: float = 30.0, seed: int = 0) -> Bus:
    """This process's zenoh session: the hub listens, the others connect (retrying for at most
    ``wait_s`` while the hub is not up yet). ``net.delay_s``/``net.loss`` are injected on receive."""
    from hsi.transport.zenoh_bus import ZenohBus, zenoh_config

    mode = net.mode or (None if net.zenoh_config else "router" if hub else "client")  # a file says its own mode
    listen = net.listen if net.listen is not None else ([DEFAULT_ENDPOINT] if hub and not net.zenoh_config else None)
    connect = net.connect if net.connect is not None else (None if hub or net.zenoh_config else [DEFAULT_ENDPOINT])
    deadline = time.monotonic() + wait_s
    while True:
        try:
            bus = ZenohBus(zenoh_config(mode, listen=listen, connect=connect, file=net.zenoh_config))
            break
        except ConnectionError as e:
            if time.monotonic() >= deadline:
                raise ConnectionError(f"{e} (gave up after {wait_s:g} s; is `hsi world` or a router running?)") from None
            await asyncio.sleep(0.5)
    if net.delay_s or net.loss:
        bus.inject(Faults(clock, net.delay_s, net.loss, seed=seed))
    return bus


async def wait_for_robots(bus: Bus, keys: Keys, count: int, timeout_s: float) -> set[int]:
    """The robot agents that are up, waiting at most ``timeout_s`` for all ``count`` of them."""
    seen: set[int] = set()
    inbox = bus.watch_presence(keys.alive("robot", "*"))
    try:
        async with asyncio.timeout(timeout_s):
            while len(seen) < count:
                key, p = await inbox.get()
                robot = keys.robot_of(key.replace("/alive/", "/"))
                if robot is not None:
                    (seen.add if p.alive else seen.discard)(robot)
    except TimeoutError:
        log.warning("only robots %s are up after %.0f s; starting anyway", sorted(seen), timeout_s)
    finally:
        inbox.close()
    return seen


async def world_node(
    cfg: WorldConfig, net: TransportConfig, *, seed: int = 0, wire: Wire | None = None, also_odom: Wire | None = None,
    wait_for_robots_s: float = 60.0, out=None,
) -> dict:
    """The simulator alone: robots' commands in, odometry out, until all reach the goal or the
    time limit (counted from when every robot is up). Returns the same summary as ``hsi run``."""
    clock, keys = WallClock(), Keys(net.prefix)
    started = time.perf_counter()
    bus = await open_node_bus(net, hub=True, clock=clock, seed=seed)
    recorder = Recorder()
    try:
        bus.declare_presence(keys.alive("world"))  # up while it waits for the robots, too
        recording = asyncio.create_task(recorder.run(bus, keys), name="recorder")
        await wait_for_robots(bus, keys, cfg.swarm.count, wait_for_robots_s)
        world = World(cfg)
        outcome = await run_world(world, bus, keys, clock, seed=seed, lockstep=False, wire=wire, also_odom=also_odom)
        await asyncio.sleep(0.2)  # the last states in flight
        recording.cancel()
        await asyncio.gather(recording, return_exceptions=True)
        summary = summarise(cfg, world, outcome, recorder, [bus], started=started) | {
            "transport": "zenoh", "realtime": True, "seed": seed, "delay_s": net.delay_s, "loss": net.loss,
            "presence": [p | {"t": round(p["t"] - outcome.t0, 3)} for p in outcome.extra.get("presence", [])],
        }
        if out is not None:
            summary["out"] = str(out)
            write_outputs(out, cfg, outcome, recorder, world, summary)
        return summary
    finally:
        await bus.close()


async def robot_node(params: AgentParams, net: TransportConfig, *, wire: Wire | None = None, seed: int = 0) -> None:
    """One robot agent, until cancelled."""
    clock, keys = WallClock(), Keys(net.prefix)
    bus = await open_node_bus(net, hub=False, clock=clock, seed=seed)
    try:
        await run_agent(bus, keys, params, clock, wire=wire or NativeWire(keys))
    finally:
        await bus.close()


async def operator_node(cfg: WorldConfig, net: TransportConfig, eyes: Eyes, *, wire: Wire | None = None, seed: int = 0) -> None:
    """The scripted gesture node: watches the robots' odometry, runs the plan, then keeps
    serving its gesture log to robots that join late, until cancelled."""
    clock, keys = WallClock(), Keys(net.prefix)
    bus = await open_node_bus(net, hub=False, clock=clock, seed=seed)
    try:
        await wait_for_robots(bus, keys, cfg.swarm.count, 60.0)
        await run_scripted_operator(bus, keys, clock, parse_plan(cfg.plan), eyes, cfg.operator,
                                    robots=cfg.swarm.count, wire=wire)
    finally:
        await bus.close()


async def live_operator_node(frames, eyes, net: TransportConfig) -> int:
    """The gesture node on a camera or a recording (frames from `hsi.vision.sources`); returns
    the number of events published when the source ends."""
    from hsi.operator.live import run_live_operator

    bus = await open_node_bus(net, hub=False, clock=WallClock())
    try:
        return await run_live_operator(bus, Keys(net.prefix), frames, eyes)
    finally:
        frames.close()
        await bus.close()


async def tracker_node(source: str, calib, net: TransportConfig, **limits):
    """The overhead-camera node (`hsi.tracker.node.track`) with its presence token; returns its
    counts when the source ends or a limit (``rate_hz``, ``max_frames``, ``duration_s``) is reached."""
    from hsi.tracker.node import track

    clock, keys = WallClock(), Keys(net.prefix)
    bus = await open_node_bus(net, hub=False, clock=clock)
    try:
        bus.declare_presence(keys.alive("tracker"))
        return await track(source, calib, bus, keys, clock, **limits)
    finally:
        await bus.close()


async def hub_node(net: TransportConfig) -> None:
    """A zenoh router and nothing else, until cancelled: the hub of a real testbed, where no
    simulated world runs (``zenohd`` does the same job)."""
    clock, keys = WallClock(), Keys(net.prefix)
    bus = await open_node_bus(net, hub=True, clock=clock)
    try:
        bus.declare_presence(keys.alive("hub"))
        await asyncio.Event().wait()
    finally:
        await bus.close()


async def status_node(net: TransportConfig, *, duration_s: float = 2.0) -> dict:
    """Who is up and what each robot says: the liveliness tokens present, each agent's current
    state (asked for, then any change within ``duration_s``), and the operator's gesture log."""
    clock, keys = WallClock(), Keys(net.prefix)
    bus = await open_node_bus(net, hub=False, clock=clock, wait_s=5.0)
    try:
        alive: dict[str, bool] = {}
        states: dict[int, dict] = {}
        tokens = bus.watch_presence(keys.alive("**"))
        inbox = bus.subscribe({keys.state("*"): RobotState})
        log_replies = await bus.query(keys.gesture_log, timeout_s=1.0)
        for payload in await bus.query(keys.state("*"), timeout_s=1.0):  # every agent's current state
            try:
                st = RobotState.model_validate_json(payload)
                states[st.robot] = st.model_dump(mode="json")
            except ValueError:
                pass
        deadline = time.monotonic() + duration_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                async with asyncio.timeout(min(left, 0.1)):
                    await asyncio.sleep(0.05)
            except TimeoutError:
                pass
            while (item := tokens.get_nowait()) is not None:
                alive[item[1].key.removeprefix(keys.alive("")).strip("/")] = item[1].alive
            while (item := inbox.get_nowait()) is not None:
                states[item[1].robot] = item[1].model_dump(mode="json")
        gestures = []
        for payload in log_replies:
            try:
                gestures = [e["gesture"] for e in json.loads(payload)]
            except (ValueError, TypeError, KeyError):
                pass
        return {"alive": sorted(k for k, up in alive.items() if up), "states": states, "gestures": gestures}
    finally:
        await bus.close()


def run_until_signalled(main: Awaitable[T]) -> T | None:
    """``asyncio.run(main)``, cancelled cleanly by SIGINT or SIGTERM (then returns None)."""

    async def guarded() -> T | None:
        task = asyncio.ensure_future(main)
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, task.cancel)
        try:
            return await task
        except asyncio.CancelledError:
            if not task.cancelled():
                raise
            return None

    return asyncio.run(guarded())
