"""The zenoh transport: one zenoh session per component, on explicit loopback endpoints.

zenoh-python has no asyncio API: a subscriber's callback runs on a zenoh-owned thread and
hands each sample to the event loop with ``call_soon_threadsafe``. Multicast scouting is off
in every configuration built here; a user who wants it turns it on in their own config file.
"""

from __future__ import annotations

import asyncio
import json
import logging
import re
import socket
import threading
from collections import Counter, deque
from pathlib import Path

import zenoh

from hsi.transport.base import Bus, count

log = logging.getLogger("hsi.transport")

BULK = ("/scan",)
"""Keys ending so carry bulk sensor data, laser scans (``hsi/robot/<id>/scan``, a ROS 2 robot's
``tb3_<id>/scan``, the kernel's ``hsi/swarm/scan``: some 2 kB each, a swarm's all at one tick):
they are published at zenoh's ``DATA_LOW`` priority, in a queue of their own, so that a burst
of a hundred scans never crowds out the odometry and the commands behind it (at the default
priority, zenoh drops what does not fit its queue: with the safety filter on, 100 robots over
zenoh lost a tick's odometry every few seconds and the lockstep waited for it)."""

HANDOFF = 4096
"""Samples of one subscription waiting for the event loop; beyond, the oldest is dropped (and
counted as overflow): what a flood can make a process hold is bounded."""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def zenoh_config(
    mode: str | None = "peer",
    *,
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    file: str | Path | None = None,
    connect_timeout_ms: int | None = 2000,
) -> zenoh.Config:
    """A zenoh config: from ``file`` when given (taken as the user wrote it; ``mode``, ``listen``
    and ``connect`` override it only when not None), else built here.

    A built config never scouts by multicast and never listens on every interface: a peer
    or router with no ``listen`` listens on an ephemeral port of 127.0.0.1 only.
    """
    if file is not None:
        try:
            conf = zenoh.Config.from_file(str(file))
        except Exception as e:  # zenoh's ZError: a Rust debug string, made one readable line here
            from hsi.config import ConfigError

            raise ConfigError(f"zenoh config {file}: {zenoh_error(e)}") from None
    else:
        conf = zenoh.Config()
        conf.insert_json5("scouting/multicast/enabled", "false")
        conf.insert_json5("scouting/delay", "0")
    if mode is not None:
        conf.insert_json5("mode", json.dumps(mode))
    elif file is None:
        raise ValueError("a zenoh mode is needed when no config file gives one")
    if listen is None and file is None:
        listen = [] if mode == "client" else ["tcp/127.0.0.1:0"]  # zenoh's own default is every interface
    if listen is not None:
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if connect is not None:
        conf.insert_json5("connect/endpoints", json.dumps(connect))
        if connect_timeout_ms is not None and mode != "client":
            conf.insert_json5("connect/timeout_ms", str(connect_timeout_ms))
    return conf


def zenoh_error(e: Exception) -> str:
    """One readable line from a zenoh config error: ``line L, column C: what`` where zenoh says
    where, without the Rust source location it appends."""
    text = str(e) or type(e).__name__
    if m := re.search(r'msg: "(.*?)", location: Some\(Location \{ line: (\d+), column: (\d+)', text, re.S):
        return " ".join(f"line {m[2]}, column {m[3]}: {m[1]}".split())
    where, what = re.search(r"-->\s*(\d+):(\d+)", text), re.findall(r"^\s*= (.+)$", text, re.M)
    if where and what:  # a JSON5 syntax error, drawn with arrows over several lines
        return " ".join(f"line {where[1]}, column {where[2]}: {_no_source(what[-1])}".split())
    return " ".join(_no_source(text.splitlines()[0]).split())


def session_error(e: Exception) -> str:
    """One line, in our words, for a session that did not open: nobody accepted the connection
    at the endpoints (nothing listens there, or a secure hub refused this session's
    certificate), or zenoh's own first line without the Rust source location it appends."""
    text = str(e)
    if "Unable to connect" in text:
        endpoints = re.findall(r"Single\(([^)]+)\)", text) or ["the endpoints given"]
        return f"cannot connect to {', '.join(endpoints)}: nothing there accepted the connection"
    return f"cannot open a zenoh session: {zenoh_error(e)}"


def _no_source(text: str) -> str:
    return re.sub(r" at /\S+\.rs:\d+\.?$", "", text).strip()


class ZenohBus(Bus):
    """A `Bus` over one zenoh session (opened here, closed by `close`)."""

    def __init__(self, conf: zenoh.Config) -> None:
        super().__init__()
        self._loop = asyncio.get_running_loop()
        try:
            self.session = zenoh.open(conf)
        except Exception as e:
            raise ConnectionError(session_error(e)) from None
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._subscribers: list[zenoh.Subscriber] = []

    def put_bytes(self, key: str, payload: bytes) -> None:
        pub = self._publishers.get(key)
        if pub is None:
            low = key.endswith(BULK)
            pub = self._publishers[key] = (self.session.declare_publisher(key, priority=zenoh.Priority.DATA_LOW) if low
                                           else self.session.declare_publisher(key))
        self.stats.published += 1
        pub.put(payload)

    def _subscribe(self, key_expr: str, deliver) -> callable:
        # Samples wait for the loop in a bounded hand-off, drained in batches: one loop callback
        # per batch, not per sample. A flood faster than the loop drains loses its oldest
        # samples here (counted as overflow) instead of growing the loop's queue without bound.
        loop, stats = self._loop, self.stats
        pending: deque[tuple[str, bytes]] = deque()
        lock = threading.Lock()
        state = {"scheduled": False, "dropped": Counter()}

        def drain() -> None:  # on the loop's thread
            with lock:
                items = list(pending)
                pending.clear()
                state["scheduled"] = False
                dropped, state["dropped"] = state["dropped"], Counter()
            for key, n in dropped.items():
                count(stats.overflow, key, n)
            for key, payload in items:
                deliver(key, payload)

        def on_sample(sample: zenoh.Sample) -> None:  # on a zenoh thread
            item = (str(sample.key_expr), sample.payload.to_bytes())
            with lock:
                if len(pending) >= HANDOFF:
                    state["dropped"][pending.popleft()[0]] += 1
                pending.append(item)
                if state["scheduled"]:
                    return
                state["scheduled"] = True
            try:
                loop.call_soon_threadsafe(drain)
            except RuntimeError:  # the loop closed under us: the sample has nowhere to go
                pass

        sub = self.session.declare_subscriber(key_expr, on_sample)
        self._subscribers.append(sub)

        def undeclare() -> None:
            if sub in self._subscribers:
                self._subscribers.remove(sub)
                sub.undeclare()

        return undeclare

    def _declare_token(self, key: str) -> callable:
        token = self.session.liveliness().declare_token(key)
        done = [False]

        def undeclare() -> None:
            if not done[0]:
                done[0] = True
                token.undeclare()

        return undeclare

    def _watch_tokens(self, key_expr: str, deliver) -> callable:
        loop = self._loop

        def on_sample(sample: zenoh.Sample) -> None:  # on a zenoh thread
            alive = sample.kind == zenoh.SampleKind.PUT
            try:
                loop.call_soon_threadsafe(deliver, str(sample.key_expr), alive)
            except RuntimeError:
                pass

        sub = self.session.liveliness().declare_subscriber(key_expr, on_sample, history=True)
        self._subscribers.append(sub)
        return lambda: (self._subscribers.remove(sub), sub.undeclare()) if sub in self._subscribers else None

    def _serve(self, key: str, reply) -> callable:
        def on_query(query: zenoh.Query) -> None:  # on a zenoh thread
            try:
                if (payload := reply()) is not None:  # (None: nothing to say)
                    query.reply(key, payload)
            except Exception as e:  # a failing reply must not take the session down
                log.warning("query on %s failed: %s", key, e)

        queryable = self.session.declare_queryable(key, on_query)
        return queryable.undeclare

    async def _query(self, key_expr: str, timeout_s: float) -> list[bytes]:
        loop = self._loop
        replies: list[bytes] = []
        finished = loop.create_future()

        def on_reply(reply: zenoh.Reply) -> None:  # on a zenoh thread
            if reply.ok is not None:
                payload = reply.ok.payload.to_bytes()
                loop.call_soon_threadsafe(replies.append, payload)

        def on_done() -> None:
            loop.call_soon_threadsafe(lambda: finished.done() or finished.set_result(None))

        self.session.get(key_expr, zenoh.handlers.Callback(on_reply, on_done), timeout=timeout_s)
        try:
            async with asyncio.timeout(timeout_s + 0.5):
                await finished
        except TimeoutError:
            pass
        await asyncio.sleep(0)  # replies queued just before the end
        return replies

    async def _close(self) -> None:
        for sub in list(self._subscribers):
            sub.undeclare()
        self._subscribers.clear()
        for pub in self._publishers.values():
            pub.undeclare()
        self._publishers.clear()
        if not self.session.is_closed():
            self.session.close()
