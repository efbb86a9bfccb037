"""The world on the bus: steps the physics, publishes odometry and laser scans, applies velocity commands.

With the robots' safety filter on (``[safety] enabled``, ``--safety``), each robot's laser
scan (`hsi.world.lidar`) goes out at the scanner's rate, just before that tick's odometry.

One loop serves both clocks. On the simulated clock the world runs in lockstep: after each
odometry tick it waits until every robot has answered with a command, so a run goes as fast as
the agents think and is repeatable. Where a message can be lost (zenoh) the wait is bounded in
wall time and a tick without every answer is counted late; where nothing can be lost (the
in-process bus without injected faults: ``lockstep="exact"``) a late answer is no answer that
will never come, so the world waits for it, however loaded the machine, and an agent that never
answers is an error, not a different run. On the wall clock it never waits: it steps at the
odometry rate and uses the latest command of each robot.
"""

from __future__ import annotations

import asyncio
import gc
import json
import logging
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, TypedDict

import numpy as np

from hsi.clock import Clock
from hsi.messages import CmdVelBatch, Odom, OdomBatch, WorldStatus
from hsi.transport import Bus, Keys
from hsi.transport.wire import NativeWire, Wire
from hsi.world.lidar import Lidar
from hsi.world.sim import World

if TYPE_CHECKING:
    from hsi.report import RunReport

log = logging.getLogger("hsi.world")

ABSURD = 10.0
"""A command beyond this many times the robot's actuator limits is no command a controller
meant (the world clips, and counts, anything between the limit and this): it is ignored."""


BATCH_REACH = 0.6
"""m: how far the kernel's scans reach (`ScanBatch.range_max`, and six standard deviations of
the range noise more). Its robots' filters then stop a robot whose loop lags more than
(0.6 - r - d) / (2 v_max), about 1 s, and need no point farther than r + d + 2 v_max / gamma
(0.38 m at the lockstep's 0.2 s): the same commands as full scans, at a fraction of the cost."""


class PresenceEvent(TypedDict):
    """A robot agent's liveliness token appearing (``alive``) or going, as the world saw it."""

    t: float  # s on the run's clock
    kind: Literal["presence"]
    robot: int | None
    alive: bool


@dataclass
class WorldResult:
    """What a run of the world produced."""

    reached: list[bool]
    sim_time_s: float
    trajectory: np.ndarray  # (T, N, 3) poses at every odometry tick
    times: np.ndarray  # (T,) s
    late_ticks: int = 0  # lockstep ticks where some robot did not answer in time
    refused_commands: int = 0  # commands beyond ABSURD times the robot's limits (or not finite): ignored
    t0: float = 0.0  # s on the run's clock when the world started (times above count from it)
    presence: list[PresenceEvent] = field(default_factory=list)  # robots coming and going, in order
    path_m: list[float] = field(default_factory=list)  # per robot: the length of its path, odometry tick to tick


def status(world: World, stamp: float, reached: np.ndarray, *, since: int = 0, final: bool = False) -> WorldStatus:
    """The world's counters now (`WorldStatus`), with the collisions after the first ``since``."""
    m = world.metrics
    points = [(round(float(e["x"]), 3), round(float(e["y"]), 3)) for e in m.events[since:] if "x" in e]
    return WorldStatus(new_collisions=points, stamp=stamp, sim_time_s=round(world.time, 6), collisions=m.collisions, robot_wall=m.robot_wall,
                       robot_robot=m.robot_robot, boundary=m.boundary,
                       min_clearance=round(m.min_clearance, 4) if math.isfinite(m.min_clearance) else None,
                       reached=[bool(r) for r in reached], final=final)


def map_config(world: World) -> bytes:
    """What a map of the world needs (JSON): arena, wall boxes, start and goal lines, robot radius;
    and the formation (shape, columns, initial spacing, row pitch), cruise speed, perception and
    safety filter, from which a recording's report is made again (`hsi.report.Setup.from_map`)."""
    cfg = world.cfg
    return json.dumps({
        "name": cfg.name, "length": cfg.length, "width": cfg.width, "robots": world.n,
        "walls": [list(map(float, b)) for b in world.boxes], "goal_x": cfg.swarm.goal_x,
        "start_x": cfg.swarm.start_x, "radius": cfg.robot.radius, "plan": cfg.plan,
        "perception": cfg.perception.mode, "safety": cfg.robot.safety.enabled,
        "formation": {"shape": cfg.swarm.formation, "columns": cfg.swarm.columns, "spacing": cfg.swarm.spacing,
                      "row_pitch": cfg.swarm.row_pitch, "v0": cfg.robot.v0},
    } | ({} if cfg.goal is None else {"goal": {"x": list(cfg.goal.x), "y": list(cfg.goal.y)}})).encode()


async def run_world(
    world: World, bus: Bus, keys: Keys, clock: Clock, *, seed: int | None, lockstep: bool | Literal["exact"] | None = None,
    wire: Wire | None = None, also_odom: Wire | None = None, answer_wait_s: float = 2.0, watchdog_s: float = 0.5,
    batch: bool = False, keep_trajectory: bool = True, hang_s: float = 120.0, report: "RunReport | None" = None,
) -> WorldResult:
    """Run the world until every robot has reached the goal or the time limit: the goal as
    ``report``'s judge says it (`hsi.swarm.goal`: the world's goal, moved by the commands the
    swarm applied), else the world's (`WorldConfig.reached`).

    ``lockstep`` (default: on the simulated clock) waits, at most ``answer_wait_s`` of wall
    time per tick, for every robot's answer. ``lockstep="exact"`` (a bus that loses nothing) waits
    for every answer without a deadline; after ``hang_s`` of wall time for one tick it raises
    `RuntimeError` (a hung agent, never a late tick). Without it, a robot that has sent no command for
    ``watchdog_s`` (on the run's clock) is stopped, as a real base's watchdog would.
    ``also_odom`` publishes the odometry a second time on another wire (a ROS 2 world also
    plays the overhead tracker, whose odometry is on our keys). ``batch`` publishes each tick's
    odometry as one `OdomBatch` instead (for the vectorised agent kernel, `hsi.swarm.kernel`)
    and also takes its `CmdVelBatch` answers. Without ``keep_trajectory`` (nothing will draw it)
    the outcome's trajectory holds the final poses only: 10 000 robots for 200 s would be 480 MB.
    ``report`` (`hsi.report.RunReport`) is fed every tick's poses, as its odometry says them (for
    the swarm's spread, speed, alignment and formation error, without keeping the trajectory),
    and every status the world publishes (the run's outcome).
    """
    cfg, n = world.cfg, world.n
    wire = wire or NativeWire(keys)
    if lockstep is None:
        lockstep = not clock.realtime
    commands = np.zeros((n, 2))
    last_command = np.full(n, -np.inf)  # when each robot's latest command arrived
    answered = np.zeros(n, dtype=bool)
    all_answered = asyncio.Event()
    tick_stamp = [0.0]
    presence_events: list[PresenceEvent] = []
    bus.declare_presence(keys.alive("world"))
    bus.serve(keys.world_config, lambda: map_config(world))  # for the console's map
    topics = {wire.cmd_vel_key("*"): wire.cmd_vel_decoder} | ({keys.cmd_vel_batch: CmdVelBatch} if batch else {})
    inbox = bus.subscribe(topics, maxsize=8 * n + 64)
    robots_alive = bus.watch_presence(keys.alive("robot", "*"), maxsize=2 * n + 64)  # every robot joins at once

    absurd_v, absurd_omega = ABSURD * cfg.robot.max_v, ABSURD * cfg.robot.max_omega
    refused = [0]

    def publish_odometry(stamp: float, poses: np.ndarray, robots: np.ndarray | range) -> None:
        vel = world.velocities()
        if batch:
            rows = np.asarray(robots, dtype=np.intp) if not isinstance(robots, range) else slice(robots.start, robots.stop)
            ids = list(robots) if isinstance(robots, range) else rows.tolist()
            if not np.isfinite(poses[rows]).all() or not np.isfinite(vel[rows]).all():
                raise RuntimeError(f"t={stamp:.2f} s: the world's poses are not finite")  # (never: commands are)
            # (the world's own columns, finite and one per robot: built as validated)
            bus.put(keys.odom_batch, OdomBatch.model_construct(
                robot=ids, stamp=float(stamp), x=poses[rows, 0].tolist(), y=poses[rows, 1].tolist(), theta=poses[rows, 2].tolist(),
                v=vel[rows, 0].tolist(), omega=vel[rows, 1].tolist()))
            return
        for i in robots:
            x, y, th = poses[i]
            odom = Odom(robot=int(i), stamp=stamp, x=x, y=y, theta=th, v=vel[i, 0], omega=vel[i, 1])
            bus.put(wire.odom_key(i), odom, wire.odom_encoder)
            if also_odom is not None:
                bus.put(also_odom.odom_key(i), odom, also_odom.odom_encoder)

    async def answers(stamp: float) -> bool:
        """Until every robot has answered the tick at ``stamp``; False when some did not in time."""
        if lockstep == "exact":
            try:
                async with asyncio.timeout(hang_s):
                    await all_answered.wait()
            except TimeoutError:
                raise RuntimeError(f"t={stamp:.2f} s: robots {np.flatnonzero(~answered).tolist()} did not answer in "
                                   f"{hang_s:g} s of wall time on a bus that loses nothing: an agent hangs") from None
            return True
        try:
            async with asyncio.timeout(answer_wait_s):
                await all_answered.wait()
        except TimeoutError:
            return False
        return True

    def take_batch(key: str, cmds: CmdVelBatch) -> None:
        """`listen`'s checks and effects for every entry of a batch, in order."""
        r, v, w, st = (np.asarray(c) for c in (cmds.robot, cmds.v, cmds.omega, cmds.stamp))
        if len(r) == 0:
            return
        ours = r < n
        if not ours.all():
            bus.stats.invalid[key] += int((~ours).sum())
        sane = ours & (np.abs(v) <= absurd_v) & (np.abs(w) <= absurd_omega)
        if (bad := int((ours & ~sane).sum())):
            refused[0] += bad
            if refused[0] == bad:
                log.warning("ignored %d absurd commands in a batch; counting the rest", bad)
        r, v, w, st = r[sane], v[sane], w[sane], st[sane]
        # a later entry for the same robot wins, as a later message would (numpy does not promise
        # which of repeated indices an assignment keeps: only each robot's last entry is assigned)
        _, from_end = np.unique(r[::-1], return_index=True)
        last = len(r) - 1 - from_end
        commands[r[last], 0], commands[r[last], 1] = v[last], w[last]
        last_command[r] = clock.now()
        answered[r[st == tick_stamp[0]]] = True
        if answered.all():
            all_answered.set()

    async def listen() -> None:
        async for key, cmd in inbox:
            if isinstance(cmd, CmdVelBatch):
                take_batch(key, cmd)
                continue
            if wire.robot_of(key) != cmd.robot or cmd.robot >= n:
                bus.stats.invalid[key] += 1
                continue
            if not (abs(cmd.v) <= absurd_v and abs(cmd.omega) <= absurd_omega):  # also False for NaN
                refused[0] += 1
                if refused[0] == 1:
                    log.warning("robot %d: ignored an absurd command (v %g m/s, omega %g rad/s); counting the rest",
                                cmd.robot, cmd.v, cmd.omega)
                continue
            commands[cmd.robot] = (cmd.v, cmd.omega)
            last_command[cmd.robot] = clock.now()
            if cmd.stamp == tick_stamp[0] and not answered[cmd.robot]:
                answered[cmd.robot] = True
                if answered.all():
                    all_answered.set()

    async def watch() -> None:
        async for key, p in robots_alive:
            robot = keys.robot_of_token(key)
            presence_events.append({"t": round(clock.now(), 4), "kind": "presence", "robot": robot, "alive": p.alive})
            log.info("robot %s %s", robot, "is up" if p.alive else "is gone")

    judge = report.goal.reached if report is not None and report.goal is not None else cfg.reached
    poses = world.reset(seed=seed)
    lidar = Lidar(world, cfg.robot.lidar, seed=None if seed is None else [seed, 1]) if cfg.robot.safety.enabled else None
    scan_every = lidar.period_ticks(cfg.odom_rate) if lidar is not None else 0
    # A scan is cast only as far as its one reader looks: the robot's safety filter, no farther
    # than its reach (the kernel's: `BATCH_REACH`); that far, and six standard deviations of the
    # range noise beyond (the same readings within reach; tested). Its range_max says so.
    lid = cfg.robot.lidar
    cast = min(BATCH_REACH if batch else math.inf, cfg.robot.safety.reach, lid.range_max)
    horizon = min(cast + 6 * max(lid.noise_m, lid.noise_fraction * cast * 1.2), lid.range_max)

    def publish_scans(stamp: float, poses: np.ndarray) -> None:
        """Every robot's laser scan at this tick (`hsi.world.lidar`), before its odometry."""
        if batch:  # the returns only: a robot with nothing within the horizon costs its id
            flat, r = lidar.returns(poses, horizon=horizon)
            bus.put(keys.scan_batch, lidar.to_sparse_batch(np.arange(n), stamp, flat, r, range_max=cast))
            return
        for i, scan in enumerate(lidar.to_scans(stamp, lidar.ranges(poses, horizon=horizon), range_max=cast)):
            bus.put(wire.scan_key(i), scan, wire.scan_encoder)
    traj, times = [], []
    late = 0
    travelled = np.zeros(n)
    reported = 0  # collision events already in a status
    period = cfg.control_steps * cfg.dt
    t0 = clock.now()
    listener = asyncio.create_task(listen(), name="world-cmd-listener")
    watcher = asyncio.create_task(watch(), name="world-presence")
    # What is built by now (the world's bodies, the agents' state, their parameters) lives to the
    # end: frozen out of the garbage collector's full passes, which would walk it every time
    # (0.16 s of a 1.1 s run of 1000 robots). Back in the collector's hands after the run.
    gc.freeze()
    try:
        tick = 0
        while True:
            stamp = t0 + tick * period
            tick_stamp[0] = stamp
            answered[:] = False
            all_answered.clear()
            if lidar is not None and tick % scan_every == 0:
                lidar.scans_left = math.ceil((cfg.time_limit_s - world.time) / (scan_every * period) + 1e-9) + 1  # (at most)
                publish_scans(stamp, poses)
            publish_odometry(stamp, poses, range(n))
            if report is not None:
                report.tick(stamp, poses)
            if keep_trajectory or not traj:
                traj.append(poses)
                times.append(world.time)
            else:
                traj[0], times[0] = poses, world.time
            reached = judge(poses)
            ended = bool(reached.all() or world.time >= cfg.time_limit_s - 1e-9)
            now = status(world, stamp, reached, since=reported, final=ended)
            bus.put(keys.world_status, now)
            if report is not None:
                report.feed(keys.world_status, now)
            reported = len(world.metrics.events)
            if ended:
                break
            if lockstep:
                if not await answers(stamp):
                    late += 1
                    if late == 1:
                        log.warning("t=%.2f s: robots %s did not answer in %.1f s", stamp, np.flatnonzero(~answered).tolist(), answer_wait_s)
            else:
                commands[clock.now() - last_command > watchdog_s] = 0.0  # the base's watchdog
            world.step(commands, cfg.control_steps)
            before, poses = poses, world.poses()
            travelled += np.hypot(poses[:, 0] - before[:, 0], poses[:, 1] - before[:, 1])
            tick += 1
            await clock.advance_to(t0 + tick * period)
    finally:
        gc.unfreeze()
        listener.cancel()
        watcher.cancel()
        await asyncio.gather(listener, watcher, return_exceptions=True)  # re-raises if *we* are cancelled
        inbox.close()
        robots_alive.close()
    final = poses  # (``report`` holds its last ticks back for the last states: its figures compute them)
    return WorldResult(
        reached=[bool(x) for x in reached],  # (the final status's)
        sim_time_s=round(world.time, 6),
        trajectory=np.array(traj) if traj else final[None],
        times=np.array(times),
        late_ticks=late,
        refused_commands=refused[0],
        t0=t0,
        presence=presence_events,
        path_m=travelled.tolist(),
    )
