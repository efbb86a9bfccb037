"""What every standalone process shares: clean shutdown on a signal, waiting for the robots."""

from __future__ import annotations

import asyncio
import logging
import signal
from typing import Awaitable, TypeVar

from hsi.config import Ros2Config
from hsi.transport import Bus, Keys
from hsi.transport.wire import Wire

log = logging.getLogger("hsi.nodes")
T = TypeVar("T")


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


async def wait_for_robots(bus: Bus, keys: Keys, count: int, timeout_s: float) -> set[int]:
    """The robot agents that are up, waiting at most ``timeout_s`` for all ``count`` of them."""
    seen: set[int] = set()
    inbox = bus.watch_presence(keys.alive("robot", "*"))
    try:
        async with asyncio.timeout(timeout_s):
            while len(seen) < count:
                key, p = await inbox.get()
                robot = keys.robot_of_token(key)
                if robot is not None:
                    (seen.add if p.alive else seen.discard)(robot)
    except TimeoutError:
        log.warning("only robots %s are up after %.0f s; starting anyway", sorted(seen), timeout_s)
    finally:
        inbox.close()
    return seen


def ros2_wire(ros2: Ros2Config) -> Wire:
    from hsi.transport.ros2 import Ros2Wire  # needs the 'ros2' extra

    return Ros2Wire.for_distro(ros2.distro, namespace=ros2.namespace)
