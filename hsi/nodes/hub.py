"""``hsi hub``: a zenoh router and nothing else, the hub of a real testbed."""

from __future__ import annotations

import asyncio

from hsi.clock import WallClock
from hsi.config import TransportConfig
from hsi.nodes.common import node_bus
from hsi.transport import Keys


async def hub_node(net: TransportConfig) -> None:
    """A zenoh router and nothing else, until cancelled: the hub of a real testbed, where no
    simulated world runs (``zenohd`` does the same job)."""
    clock, keys = WallClock(), Keys(net.prefix)
    bus = await node_bus(net, hub=True, clock=clock, role="hub")
    try:
        bus.declare_presence(keys.alive("hub"))
        await asyncio.Event().wait()
    finally:
        await bus.close()
