"""What every process shares: its buses (plain or in the secure profile), clean shutdown on a
signal, waiting for the robots."""

from __future__ import annotations

import asyncio
import logging
import signal
from typing import AsyncContextManager, Awaitable, Callable, TypeVar

from hsi.clock import Clock
from hsi.config import Ros2Config, TransportConfig
from hsi.transport import Bus, Keys, local_network, open_node_bus
from hsi.transport.base import Faults
from hsi.transport.wire import Wire

log = logging.getLogger("hsi.nodes")
T = TypeVar("T")


def network(net: TransportConfig) -> AsyncContextManager[Callable[..., Bus]]:
    """A bus per component of one process (``open_bus(role)``): `hsi.transport.local_network`, or
    with ``net.secure`` the secure profile's (`hsi.security.session.SecureNetwork`: a hub on an
    ephemeral loopback port enforcing access control, every bus over mutual TLS with its role's
    certificate; its ``hub`` counts denials)."""
    if net.secure is None:
        return local_network(net)
    from hsi.security.session import SecureNetwork

    return SecureNetwork(net.secure, Keys(net.prefix))


async def node_bus(net: TransportConfig, *, hub: bool, clock: Clock, role: str, wait_s: float = 30.0, seed: int = 0) -> Bus:
    """This process's session: `hsi.transport.open_node_bus`, or with ``net.secure`` the session
    of ``role`` (a name of `hsi.security.keys`: its certificate from the key folder, mutual TLS,
    client mode; a hub process also runs the secure hub). Delay and loss are injected on receive."""
    if net.secure is None:
        return await open_node_bus(net, hub=hub, clock=clock, wait_s=wait_s, seed=seed)
    from hsi.security.keys import check_role
    from hsi.security.session import open_secure_node_bus

    bus = await open_secure_node_bus(net.secure, Keys(net.prefix), role=check_role(role), hub=hub, listen=net.listen,
                                     connect=net.connect, wait_s=wait_s)
    if net.delay_s or net.loss:
        bus.inject(Faults(clock, net.delay_s, net.loss, seed=seed))
    return bus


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
