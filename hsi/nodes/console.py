"""``hsi console`` and ``hsi replay``: the operator's console as a process of its own.

The live console is one more client on the zenoh network (read-mostly: it publishes only the
emergency stop and the resume on ``hsi/gesture``), so it works beside ``hsi run``, beside the
deployment's processes, and on a real testbed; with ``record`` it also writes an MCAP file.
The replay serves the same page from a recording, with no network at all.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Callable

from hsi.clock import WallClock
from hsi.config import TransportConfig
from hsi.console.recording import McapRecorder, read_recording
from hsi.console.replay import Player, feed, replay_into
from hsi.console.server import Console, ConsoleOptions, run_console
from hsi.grammar_file import Grammar
from hsi.nodes.common import node_bus
from hsi.transport import Keys


async def console_node(net: TransportConfig, opts: ConsoleOptions, *, record: Path | None = None,
                       announce: Callable[[str], None] | None = None, grammar: Grammar | None = None) -> None:
    """The console on the testbed until cancelled (and, with ``record``, an MCAP recording of it);
    ``grammar``: the swarm's (``--grammar``), whose rules the page shows."""
    clock, keys = WallClock(), Keys(net.prefix)
    bus = await node_bus(net, hub=False, clock=clock, wait_s=10.0, role="console")
    rec_bus = await node_bus(net, hub=False, clock=clock, wait_s=10.0, role="console") if record is not None else None
    try:
        async with asyncio.TaskGroup() as tg:
            tg.create_task(run_console(bus, keys, clock, Console(opts, keys, grammar), announce=announce), name="console")
            if rec_bus is not None:
                tg.create_task(McapRecorder(record).run(rec_bus, keys, clock), name="mcap-recorder")
    finally:
        await bus.close()
        if rec_bus is not None:
            await rec_bus.close()


async def replay_node(path: Path, opts: ConsoleOptions, *, speed: float = 1.0, prefix: str = "hsi",
                      announce: Callable[[str], None] | None = None) -> None:
    """The console playing ``path`` until cancelled."""
    keys = Keys(prefix)
    records = read_recording(path)
    console = Console(opts, keys)
    player = Player(records, speed=speed)
    feed(console, [r for r in records if r.topic == "/" + keys.world_config])  # the map first
    async with console.serving() as url:
        if announce is not None:
            announce(url)
        await replay_into(console, player)
