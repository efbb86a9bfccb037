"""In-process transport: deterministic delivery through one hub shared by every component.

Each component opens its own `MemoryBus` on the hub (as it would open its own zenoh session),
so statistics stay per component. Delivery is synchronous and in subscription order, which,
on a single event loop, makes a run with a fixed seed repeat exactly. Key expressions are
matched with zenoh's own ``KeyExpr.intersects`` so both transports agree on wildcards.
"""

from __future__ import annotations

from collections import defaultdict
from functools import lru_cache

import zenoh

from hsi.transport.base import Bus


@lru_cache(maxsize=65536)
def _matches(key_expr: str, key: str) -> bool:
    return zenoh.KeyExpr(key_expr).intersects(zenoh.KeyExpr(key))


def _is_wild(key_expr: str) -> bool:
    return "*" in key_expr or "$" in key_expr


class MemoryHub:
    """Routes every put to the subscriptions whose key expression matches."""

    def __init__(self) -> None:
        self._exact: dict[str, list] = defaultdict(list)
        self._wild: list[tuple[str, object]] = []

    def bus(self) -> "MemoryBus":
        return MemoryBus(self)

    def route(self, key: str, payload: bytes) -> None:
        for deliver in self._exact.get(key, ()):
            deliver(key, payload)
        for key_expr, deliver in self._wild:
            if _matches(key_expr, key):
                deliver(key, payload)

    def add(self, key_expr: str, deliver) -> callable:
        zenoh.KeyExpr(key_expr)  # raises on a malformed expression, as zenoh would
        entry = (key_expr, deliver)
        if _is_wild(key_expr):
            self._wild.append(entry)
            return lambda: self._wild.remove(entry)
        self._exact[key_expr].append(deliver)
        return lambda: self._exact[key_expr].remove(deliver)


class MemoryBus(Bus):
    def __init__(self, hub: MemoryHub | None = None) -> None:
        super().__init__()
        self.hub = hub or MemoryHub()

    def put_bytes(self, key: str, payload: bytes) -> None:
        self.stats.published += 1
        self.hub.route(key, payload)

    def _subscribe(self, key_expr: str, deliver) -> callable:
        return self.hub.add(key_expr, deliver)
