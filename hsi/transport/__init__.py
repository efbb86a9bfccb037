"""Pub/sub transports behind one contract (`Bus`): in-process memory, and zenoh."""

from __future__ import annotations

from contextlib import asynccontextmanager
from typing import AsyncIterator, Callable

from hsi.config import TransportConfig
from hsi.transport.base import Bus, BusStats, Inbox
from hsi.transport.keys import Keys
from hsi.transport.memory import MemoryBus, MemoryHub

__all__ = ["Bus", "BusStats", "Inbox", "Keys", "MemoryBus", "MemoryHub", "local_network"]


@asynccontextmanager
async def local_network(cfg: TransportConfig) -> AsyncIterator[Callable[[], Bus]]:
    """Everything one process needs to give each of its components its own bus.

    Yields a factory: each call opens a new bus (memory: a handle on one hub; zenoh: a
    client session connected to a router hub that listens on an ephemeral loopback port).
    Every bus opened through it is closed on exit, the hub last.
    """
    buses: list[Bus] = []
    hub_bus: Bus | None = None
    if cfg.kind == "memory":
        hub = MemoryHub()

        def open_bus() -> Bus:
            buses.append(MemoryBus(hub))
            return buses[-1]
    else:
        from hsi.transport.zenoh_bus import ZenohBus, free_port, zenoh_config

        endpoint = f"tcp/127.0.0.1:{free_port()}"
        hub_bus = ZenohBus(zenoh_config("router", listen=[endpoint], file=cfg.zenoh_config))

        def open_bus() -> Bus:
            buses.append(ZenohBus(zenoh_config("client", connect=[endpoint])))
            return buses[-1]

    try:
        yield open_bus
    finally:
        for bus in reversed(buses):
            await bus.close()
        if hub_bus is not None:
            await hub_bus.close()
