"""The world on the bus: steps the physics, publishes odometry, applies velocity commands.

One loop serves both clocks. On the simulated clock the world runs in lockstep: after each
odometry tick it waits (bounded in wall time) until every robot has answered with a command,
so a run goes as fast as the agents think and is repeatable. On the wall clock it never waits:
it steps at the odometry rate and uses the latest command of each robot.
"""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from hsi.clock import Clock
from hsi.messages import CmdVel, Odom
from hsi.transport import Bus, Keys
from hsi.world.sim import World

log = logging.getLogger("hsi.world")


@dataclass
class Outcome:
    """What a run of the world produced."""

    reached: list[bool]
    sim_time_s: float
    trajectory: np.ndarray  # (T, N, 3) poses at every odometry tick
    times: np.ndarray  # (T,) s
    late_ticks: int = 0  # lockstep ticks where some robot did not answer in time
    extra: dict = field(default_factory=dict)


async def run_world(
    world: World, bus: Bus, keys: Keys, clock: Clock, *, seed: int | None, cmd_timeout_s: float = 2.0,
    keep_trajectory: bool = True,
) -> Outcome:
    cfg, n = world.cfg, world.n
    lockstep = not getattr(clock, "realtime", False)
    commands = np.zeros((n, 2))
    answered = np.zeros(n, dtype=bool)
    all_answered = asyncio.Event()
    tick_stamp = [0.0]
    inbox = bus.subscribe({keys.cmd_vel("*"): CmdVel}, maxsize=8 * n + 64)

    async def listen() -> None:
        async for key, cmd in inbox:
            if keys.robot_of(key) != cmd.robot or cmd.robot >= n:
                bus.stats.invalid[key] += 1
                continue
            commands[cmd.robot] = (cmd.v, cmd.omega)
            if cmd.stamp == tick_stamp[0] and not answered[cmd.robot]:
                answered[cmd.robot] = True
                if answered.all():
                    all_answered.set()

    poses = world.reset(seed=seed)
    traj, times = [], []
    late = 0
    goal = cfg.swarm.goal_x - cfg.goal_tolerance
    period = cfg.control_steps * cfg.dt
    t0 = clock.now()
    listener = asyncio.create_task(listen(), name="world-cmd-listener")
    try:
        tick = 0
        while True:
            stamp = t0 + tick * period
            tick_stamp[0] = stamp
            answered[:] = False
            all_answered.clear()
            vel = world.velocities()
            for i in range(n):
                x, y, th = poses[i]
                bus.put(keys.odom(i), Odom(robot=i, stamp=stamp, x=x, y=y, theta=th, v=vel[i, 0], omega=vel[i, 1]))
            world.measure_clearance(poses)
            if keep_trajectory:
                traj.append(poses)
                times.append(world.time)
            if (poses[:, 0] >= goal).all() or world.time >= cfg.time_limit_s - 1e-9:
                break
            if lockstep:
                try:
                    async with asyncio.timeout(cmd_timeout_s):
                        await all_answered.wait()
                except TimeoutError:
                    late += 1
                    if late == 1:
                        log.warning("t=%.2f s: robots %s did not answer in %.1f s", stamp, np.flatnonzero(~answered).tolist(), cmd_timeout_s)
            for _ in range(cfg.control_steps):
                world.step(commands)
            poses = world.poses()
            tick += 1
            await clock.advance_to(t0 + tick * period)
    finally:
        listener.cancel()
        await asyncio.gather(listener, return_exceptions=True)  # re-raises if *we* are cancelled
        inbox.close()
    final = poses
    return Outcome(
        reached=[bool(x >= goal) for x in final[:, 0]],
        sim_time_s=round(world.time, 6),
        trajectory=np.array(traj) if traj else final[None],
        times=np.array(times),
        late_ticks=late,
    )
