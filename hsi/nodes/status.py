"""``hsi status``: who is up, what each robot last said, and the gestures so far."""

from __future__ import annotations

import asyncio
import json
import time

from hsi.clock import WallClock
from hsi.config import TransportConfig
from hsi.messages import RobotState
from hsi.swarm.gesture_log import GestureLog
from hsi.nodes.common import node_bus
from hsi.transport import Keys


async def status_node(net: TransportConfig, *, duration_s: float = 2.0) -> dict:
    """Who is up and what each robot says: the liveliness tokens present, each agent's current
    state (asked for, then any change within ``duration_s``), the operator's gesture log, and
    with a secure hub how many attempts its access control denied, by role."""
    clock, keys = WallClock(), Keys(net.prefix)
    bus = await node_bus(net, hub=False, clock=clock, wait_s=5.0, role="status")
    try:
        alive: dict[str, bool] = {}
        states: dict[int, dict] = {}
        tokens = bus.watch_presence(keys.alive("**"))
        inbox = bus.subscribe({keys.state("*"): RobotState})
        log_replies = await bus.query(keys.gesture_log, timeout_s=1.0)
        denied = None  # a secure hub's count of what its access control denied (None: no secure hub)
        for payload in await bus.query(keys.hub_denied, timeout_s=1.0):
            try:
                report = json.loads(payload)
            except ValueError:
                continue
            if isinstance(report, dict) and isinstance(report.get("total"), int) and isinstance(report.get("by_role"), dict):
                denied = {"total": report["total"], "by_role": report["by_role"], "last": report.get("last")}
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
        gestures = [e.gesture for e in GestureLog.from_replies(log_replies)[0].in_order()]
        return {"alive": sorted(k for k, up in alive.items() if up), "states": states, "gestures": gestures,
                "denied": denied}
    finally:
        await bus.close()
