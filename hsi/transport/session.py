"""Opening buses: every component of one process on its own bus (`local_network`), or this
process's one zenoh session on a testbed (`open_node_bus`).

The default topology of a testbed is a star around a zenoh *router*: the hub (``hsi world`` or
``hsi hub``) listens on ``tcp/127.0.0.1:7447``, every other process is a *client* connecting to
it (peers in a star with gossip off would not route between the leaves). On a real testbed give
the hub a LAN address and point the others at it; a zenoh config file says its own mode.
"""

from __future__ import annotations

import asyncio
import time
from contextlib import asynccontextmanager
from typing import AsyncIterator, Callable

from hsi.clock import Clock
from hsi.config import TransportConfig
from hsi.transport.base import Bus, Faults
from hsi.transport.memory import MemoryBus, MemoryHub

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


@asynccontextmanager
async def local_network(cfg: TransportConfig) -> AsyncIterator[Callable[..., Bus]]:
    """Everything one process needs to give each of its components its own bus.

    Yields a factory: each call ``open_bus(role)`` opens a new bus (memory: a handle on one hub;
    zenoh: a client session connected to a router hub that listens on an ephemeral loopback
    port). Every bus opened through it is closed on exit, the hub last. The secure profile
    (``cfg.secure``) is the caller's to open (`hsi.security.session.SecureNetwork`, through
    `hsi.nodes.common.network`): this layer knows nothing of keys and roles.
    """
    if cfg.secure is not None:
        raise ValueError("local_network opens plain buses; the secure profile is hsi.security.session.SecureNetwork")
    buses: list[Bus] = []
    hub_bus: Bus | None = None
    if cfg.kind == "memory":
        hub = MemoryHub()

        def open_bus(role: str | None = None) -> Bus:
            buses.append(MemoryBus(hub))
            return buses[-1]
    else:
        from hsi.transport.zenoh_bus import ZenohBus, free_port, zenoh_config

        endpoint = f"tcp/127.0.0.1:{free_port()}"
        hub_bus = ZenohBus(zenoh_config("router", listen=[endpoint], file=cfg.zenoh_config))

        def open_bus(role: str | None = None) -> Bus:
            buses.append(ZenohBus(zenoh_config("client", connect=[endpoint])))
            return buses[-1]

    try:
        yield open_bus
    finally:
        for bus in reversed(buses):
            await bus.close()
        if hub_bus is not None:
            await hub_bus.close()


async def open_node_bus(net: TransportConfig, *, hub: bool, clock: Clock, wait_s: float = 30.0, seed: int = 0) -> Bus:
    """This process's zenoh session: the hub listens, the others connect (retrying for at most
    ``wait_s`` while the hub is not up yet). ``net.delay_s``/``net.loss`` are injected on receive.
    The secure profile's session is the caller's to open (`hsi.nodes.common.node_bus`)."""
    from hsi.transport.zenoh_bus import ZenohBus, zenoh_config

    if net.secure is not None:
        raise ValueError("open_node_bus opens a plain session; the secure profile is hsi.nodes.common.node_bus")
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
