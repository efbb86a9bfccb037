"""The bus contract shared by every transport.

A bus moves bytes under hierarchical keys (zenoh's key expressions: ``*`` matches one chunk,
``**`` any number). This module adds what every backend needs on top: JSON encoding of the
frozen messages, and subscriptions that deliver *validated* messages into one bounded asyncio
inbox. A payload that does not validate is dropped, logged once per key and counted in
``bus.stats``; an inbox that overflows drops its oldest message (and counts it), so a slow
consumer never blocks the network thread or the publisher.
"""

from __future__ import annotations

import asyncio
import logging
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import AsyncIterator

from pydantic import ValidationError

from hsi.messages import Message

log = logging.getLogger("hsi.transport")


@dataclass
class BusStats:
    published: int = 0
    delivered: int = 0
    invalid: Counter[str] = field(default_factory=Counter)  # key -> payloads that did not validate
    overflow: Counter[str] = field(default_factory=Counter)  # key -> messages dropped by a full inbox
    lost: int = 0  # dropped on purpose by fault injection

    def as_dict(self) -> dict:
        return {
            "published": self.published,
            "delivered": self.delivered,
            "invalid": sum(self.invalid.values()),
            "overflow": sum(self.overflow.values()),
            "lost": self.lost,
        }


class Inbox:
    """Validated messages from one or more key expressions, in arrival order.

    ``async for key, msg in inbox`` yields ``(key, message)``; the inbox holds at most
    ``maxsize`` undelivered payloads and drops the oldest when full.
    """

    def __init__(self, stats: BusStats, maxsize: int) -> None:
        self._stats = stats
        self._items: deque[tuple[str, bytes, type[Message]]] = deque()
        self._maxsize = maxsize
        self._ready = asyncio.Event()
        self._closers: list = []
        self.closed = False

    def offer(self, key: str, payload: bytes, model: type[Message]) -> None:
        """Called on the event loop's thread by a backend."""
        if self.closed:
            return
        if len(self._items) >= self._maxsize:
            old_key, _, _ = self._items.popleft()
            self._stats.overflow[old_key] += 1
        self._items.append((key, payload, model))
        self._ready.set()

    def get_nowait(self) -> tuple[str, Message] | None:
        """The next valid message, or None when the inbox is empty."""
        while self._items:
            key, payload, model = self._items.popleft()
            try:
                msg = model.model_validate_json(payload)
            except ValidationError as e:
                if not self._stats.invalid[key]:
                    log.warning("dropped invalid %s on %s: %s", model.__name__, key, e.errors()[0]["msg"])
                self._stats.invalid[key] += 1
                continue
            self._stats.delivered += 1
            return key, msg
        return None

    async def get(self) -> tuple[str, Message]:
        while True:
            item = self.get_nowait()
            if item is not None:
                return item
            self._ready.clear()
            await self._ready.wait()

    def __aiter__(self) -> AsyncIterator[tuple[str, Message]]:
        return self._iter()

    async def _iter(self) -> AsyncIterator[tuple[str, Message]]:
        while True:
            yield await self.get()

    def pending(self) -> int:
        return len(self._items)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for close in self._closers:
            close()
        self._closers.clear()


class Bus:
    """One component's connection to the bus (a zenoh session, or a handle on a memory hub)."""

    def __init__(self) -> None:
        self.stats = BusStats()
        self._inboxes: list[Inbox] = []

    # -- what backends implement ---------------------------------------------------------
    def put_bytes(self, key: str, payload: bytes) -> None:
        raise NotImplementedError

    def _subscribe(self, key_expr: str, deliver) -> callable:
        """Call ``deliver(key, payload)`` on the loop's thread for every sample; return an undeclare function."""
        raise NotImplementedError

    async def _close(self) -> None:
        pass

    # -- the contract ---------------------------------------------------------------------
    def put(self, key: str, msg: Message) -> None:
        self.put_bytes(key, msg.encode())

    def subscribe(self, topics: dict[str, type[Message]], *, maxsize: int = 1024) -> Inbox:
        """One inbox for several key expressions, each decoded as its message type."""
        inbox = Inbox(self.stats, maxsize)
        for key_expr, model in topics.items():
            inbox._closers.append(
                self._subscribe(key_expr, lambda key, payload, m=model: inbox.offer(key, payload, m))
            )
        self._inboxes.append(inbox)
        return inbox

    async def close(self) -> None:
        """Idempotent: undeclares every subscription, then closes the backend."""
        for inbox in self._inboxes:
            inbox.close()
        self._inboxes.clear()
        await self._close()

    async def __aenter__(self) -> "Bus":
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()
