"""The world's lockstep on the simulated clock: exact where nothing can be lost (every tick
waits for every answer, however late in wall time), bounded where messages can be lost (a tick
without every answer is counted late), and a hung agent an error rather than a different run."""

import asyncio

import pytest

from hsi.clock import SimClock
from hsi.config import load_world
from hsi.messages import CmdVel, Odom
from hsi.transport import Keys, MemoryHub
from hsi.world.loop import run_world
from hsi.world.sim import World
from tests.waiting import stopped

K = Keys()


def slow_robots(hub: MemoryHub, late_s: float, *, answer: bool = True):
    """Robots that answer every odometry ``late_s`` of wall time late (a loaded machine), or never."""
    bus = hub.bus()
    inbox = bus.subscribe({K.odom("*"): Odom}, maxsize=1 << 12)
    answered: list[float] = []

    async def run() -> None:
        async for _, odom in inbox:
            if not answer:
                continue
            await asyncio.sleep(late_s)  # wall time, while the simulated clock stands still
            bus.put(K.cmd_vel(odom.robot), CmdVel(robot=odom.robot, stamp=odom.stamp, v=0.1, omega=0.0))
            answered.append(odom.stamp)

    return run, answered


async def run_with(lockstep, *, late_s=0.05, answer=True, **kw):
    cfg = load_world("testbed3").model_copy(update={"time_limit_s": 0.5})
    hub = MemoryHub()
    robots, answered = slow_robots(hub, late_s, answer=answer)
    task = asyncio.create_task(robots())
    try:
        out = await run_world(World(cfg), hub.bus(), K, SimClock(), seed=0, lockstep=lockstep, **kw)
    finally:
        await stopped(task)
    return out, answered


async def test_exact_lockstep_waits_for_every_answer_however_late():
    out, answered = await run_with("exact", late_s=0.05, answer_wait_s=0.01)  # answers 5x later than the bound
    assert out.late_ticks == 0
    ticks = len(out.times) - 1  # the last tick ends the run: nobody answers it
    assert len(answered) >= 3 * ticks
    moved = out.trajectory[-1, :, 0] - out.trajectory[0, :, 0]
    assert (moved > 0.1 * 0.5 * 0.5).all()  # every tick's command applied: 0.1 m/s for most of 0.5 s


async def test_bounded_lockstep_counts_the_ticks_it_did_not_wait_for():
    """The negative control: the same late robots on a lockstep bounded in wall time."""
    out, _ = await run_with(True, late_s=0.05, answer_wait_s=0.01)
    assert out.late_ticks >= 1


async def test_an_agent_that_never_answers_is_an_error_under_exact_lockstep():
    with pytest.raises(RuntimeError, match="did not answer"):
        await run_with("exact", answer=False, hang_s=0.3)
