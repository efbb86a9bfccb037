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
import random
from collections import Counter, deque
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, AsyncIterator, Callable, Union

from hsi.messages import Message

if TYPE_CHECKING:
    from hsi.clock import Clock

Decoder = Callable[[str, bytes], Message]
"""Turns (key, payload) into a message; raises (anything) when the payload is malformed."""
Encoder = Callable[[Message], bytes]


def decoder_for(spec: Union[type[Message], Decoder]) -> Decoder:
    """A message class means JSON (validated by pydantic, strictly: a number must be a JSON
    number, not ``true`` or ``"0.5"``); anything else is a decoder already."""
    if isinstance(spec, type) and issubclass(spec, Message):
        validate = spec.model_validate_json

        def decode(_key: str, payload: bytes) -> Message:
            return validate(payload, strict=True)

        decode.message_class = spec  # what a transport may hand over already validated (memory)
        return decode
    return spec


READY: Decoder = lambda _key, msg: msg  # noqa: E731  the payload is a validated message already


class Presence(Message):
    """A liveliness change seen by `Bus.watch_presence` (local, never on the wire as such)."""

    key: str
    alive: bool


@dataclass
class Faults:
    """Fault injection on receive: every message is delayed by ``delay_s`` (on the given clock)
    and dropped with probability ``loss`` (seeded)."""

    clock: "Clock"
    delay_s: float = 0.0
    loss: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        self.rng = random.Random(self.seed)


log = logging.getLogger("hsi.transport")

MAX_PAYLOAD = 64 * 1024
"""Bytes: a payload larger than this is dropped unread and counted as invalid (ours are under
1 KiB, a ROS 2 Odometry under 1 KiB too); zenoh itself would carry up to 1 GiB."""
MAX_COUNTED_KEYS = 1024
"""Distinct keys counted one by one in `BusStats` counters; beyond, under ``"(other keys)"``, so
a flood on random keys under a wildcard cannot grow the counters without bound."""


def count(counter: Counter[str], key: str, n: int = 1) -> None:
    """``counter[key] += n``, with at most `MAX_COUNTED_KEYS` distinct keys."""
    if key not in counter and len(counter) >= MAX_COUNTED_KEYS:
        key = "(other keys)"
    counter[key] += n


@dataclass
class BusStats:
    published: int = 0
    delivered: int = 0
    invalid: Counter[str] = field(default_factory=Counter)  # key -> payloads that did not validate
    overflow: Counter[str] = field(default_factory=Counter)  # key -> messages dropped by a full inbox
    lost: int = 0  # dropped on purpose by fault injection


class Inbox:
    """Validated messages from one or more key expressions, in arrival order.

    ``async for key, msg in inbox`` yields ``(key, message)``; the inbox holds at most
    ``maxsize`` undelivered payloads and drops the oldest when full.
    """

    def __init__(self, stats: BusStats, maxsize: int) -> None:
        self._stats = stats
        self._items: deque[tuple[str, bytes | Message, Decoder]] = deque()
        self._maxsize = maxsize
        self._ready = asyncio.Event()
        self._closers: list = []
        self._timer: asyncio.TimerHandle | None = None
        self._deadline = 0.0  # loop time of the latest get()'s timeout
        self.closed = False

    def offer(self, key: str, payload: bytes | Message, decode: Decoder) -> None:
        """Called on the event loop's thread by a backend (``decode`` `READY`: ``payload`` is a
        validated message)."""
        if self.closed:
            return
        if decode is not READY and len(payload) > MAX_PAYLOAD:
            if not self._stats.invalid[key]:
                log.warning("dropped a %d-byte message on %s (more than %d); counting the rest", len(payload), key, MAX_PAYLOAD)
            count(self._stats.invalid, key)
            return
        if len(self._items) >= self._maxsize:
            old_key, _, _ = self._items.popleft()
            count(self._stats.overflow, old_key)
        self._items.append((key, payload, decode))
        self._ready.set()

    def get_nowait(self) -> tuple[str, Message] | None:
        """The next valid message, or None when the inbox is empty."""
        while self._items:
            key, payload, decode = self._items.popleft()
            try:
                msg = decode(key, payload)
            except Exception as e:  # a malformed message is dropped and counted, never fatal
                if not self._stats.invalid[key]:
                    log.warning("dropped a malformed message on %s (%s); counting the rest", key, (str(e).splitlines() or [type(e).__name__])[0])
                count(self._stats.invalid, key)
                continue
            self._stats.delivered += 1
            return key, msg
        return None

    async def get(self, timeout_s: float | None = None) -> tuple[str, Message]:
        """The next valid message; with ``timeout_s``, `TimeoutError` when none comes in time
        (wall time). Cheaper than wrapping the call in ``asyncio.timeout``: one timer handle, which
        matters for a thousand agents waiting ten times a second."""
        if timeout_s is None:
            while True:
                item = self.get_nowait()
                if item is not None:
                    return item
                self._ready.clear()
                await self._ready.wait()
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while True:
            item = self.get_nowait()
            if item is not None:
                return item
            if deadline - loop.time() <= 0:
                raise TimeoutError
            self._ready.clear()
            # One timer per inbox, moved on lazily: an agent that hears from the world ten times a
            # (simulated) second does not make and cancel a timer for every message. A timer that
            # fires before the latest deadline re-arms itself for it and wakes nobody.
            self._deadline = deadline
            if self._timer is None or self._timer.when() > deadline:
                if self._timer is not None:
                    self._timer.cancel()
                self._timer = loop.call_at(deadline, self._wake)
            await self._ready.wait()

    def _wake(self) -> None:
        loop = asyncio.get_running_loop()
        if loop.time() < self._deadline:
            self._timer = loop.call_at(self._deadline, self._wake)
            return
        self._timer = None
        self._ready.set()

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
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        for close in self._closers:
            close()
        self._closers.clear()


class Bus:
    """One component's connection to the bus (a zenoh session, or a handle on a memory hub)."""

    def __init__(self) -> None:
        self.stats = BusStats()
        self.faults: Faults | None = None
        self._inboxes: list[Inbox] = []
        self._closers: list[Callable[[], None]] = []

    # -- what backends implement ---------------------------------------------------------
    def put_bytes(self, key: str, payload: bytes) -> None:
        raise NotImplementedError

    def _subscribe(self, key_expr: str, deliver: Callable[[str, bytes], None]) -> Callable[[], None]:
        """Call ``deliver(key, payload)`` on the loop's thread for every sample; return an undeclare function."""
        raise NotImplementedError

    def _declare_token(self, key: str) -> Callable[[], None]:
        raise NotImplementedError

    def _watch_tokens(self, key_expr: str, deliver: Callable[[str, bool], None]) -> Callable[[], None]:
        """Call ``deliver(key, alive)`` for every token present now and every later change."""
        raise NotImplementedError

    def _serve(self, key: str, reply: Callable[[], bytes]) -> Callable[[], None]:
        raise NotImplementedError

    async def _query(self, key_expr: str, timeout_s: float) -> list[bytes]:
        raise NotImplementedError

    async def _close(self) -> None:
        pass

    # -- the contract ---------------------------------------------------------------------
    def put(self, key: str, msg: Message, encode: Encoder | None = None) -> None:
        self.put_bytes(key, encode(msg) if encode else msg.encode())

    def subscribe(self, topics: dict[str, Union[type[Message], Decoder]], *, maxsize: int = 1024) -> Inbox:
        """One inbox for several key expressions, each with its message class (JSON) or decoder."""
        inbox = Inbox(self.stats, maxsize)
        for key_expr, spec in topics.items():
            decode = decoder_for(spec)
            inbox._closers.append(self._subscribe(key_expr, self._receiver(inbox, decode)))
        self._inboxes.append(inbox)
        return inbox

    def _receiver(self, inbox: Inbox, decode: Decoder) -> Callable[[str, bytes], None]:
        """``deliver(key, payload)`` for a backend; its ``message(key, msg)`` takes a validated
        message instead (the memory transport: decoded once, not once per subscriber)."""
        faults = self.faults
        message_class = getattr(decode, "message_class", None)
        if faults is None or (faults.delay_s == 0 and faults.loss == 0):
            def receive(key: str, payload: bytes) -> None:
                inbox.offer(key, payload, decode)

            def message(key: str, msg: Message) -> None:
                if type(msg) is message_class:
                    inbox.offer(key, msg, READY)
                else:
                    inbox.offer(key, msg.encode(), decode)
        else:
            def receive(key: str, payload: bytes, how: Decoder = decode) -> None:
                if faults.loss and faults.rng.random() < faults.loss:
                    self.stats.lost += 1
                    return
                if faults.delay_s:
                    faults.clock.call_at(faults.clock.now() + faults.delay_s, inbox.offer, key, payload, how)
                else:
                    inbox.offer(key, payload, how)

            def message(key: str, msg: Message) -> None:
                if type(msg) is message_class:
                    receive(key, msg, READY)
                else:
                    receive(key, msg.encode())

        receive.message = message
        return receive

    def inject(self, faults: Faults) -> None:
        """Delay and lose what this bus receives from now on (subscriptions made after this call)."""
        self.faults = faults

    def declare_presence(self, key: str) -> Callable[[], None]:
        """A liveliness token under ``key`` until the returned function is called or the bus closes."""
        undeclare = self._declare_token(key)
        self._closers.append(undeclare)
        return undeclare

    def watch_presence(self, key_expr: str, *, maxsize: int = 4096) -> Inbox:
        """An inbox of `Presence` messages: the tokens present now, then every join and leave."""
        inbox = Inbox(self.stats, maxsize)
        inbox._closers.append(self._watch_tokens(
            key_expr, lambda key, alive: inbox.offer(key, Presence(key=key, alive=alive), READY)  # (built validated: no JSON between)
        ))
        self._inboxes.append(inbox)
        return inbox

    def serve(self, key: str, reply: Callable[[], bytes | None]) -> None:
        """Answer queries on ``key`` with ``reply()`` (called on the loop's thread for memory,
        on a zenoh thread for zenoh: it must only read); None: no reply."""
        self._closers.append(self._serve(key, reply))

    async def query(self, key_expr: str, timeout_s: float = 1.0) -> list[bytes]:
        """Every reply to a query on ``key_expr`` within ``timeout_s`` (possibly none)."""
        return await self._query(key_expr, timeout_s)

    async def close(self) -> None:
        """Idempotent: undeclares every subscription, token and queryable, then closes the backend."""
        for inbox in self._inboxes:
            inbox.close()
        self._inboxes.clear()
        for close in reversed(self._closers):
            close()
        self._closers.clear()
        await self._close()

    async def __aenter__(self) -> "Bus":
        return self

    async def __aexit__(self, *exc) -> None:
        await self.close()
