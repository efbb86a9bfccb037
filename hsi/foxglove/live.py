"""The live view: a Foxglove SDK WebSocket server (subprotocol ``foxglove.sdk.v1``) that shows a
run as it goes, a component of ``hsi run`` and ``hsi world`` (``--foxglove HOST:PORT``).

    component = foxglove_component(FoxgloveOptions(port=8766))
    RunOptions(..., components=(component,))       # `hsi.nodes.run`: it gets (bus, keys, clock)
    live = LiveFoxglove(opts); ...; live.run            # the server up first (a client connects), then the run

It listens to the bus (it reads; it writes nothing), keeps a `FoxgloveView` and logs what is due
to the SDK's typed channels (`hsi.foxglove.scene` lists them), at most `RATE_HZ` times a second
of the run's clock and of the wall clock both (a simulated run at 50x real time is not drawn 50x
as often). Nothing is built while no client subscribes. It holds the console's liveliness token
(``hsi/alive/console``): the operator then sends what its camera sees, as it does for the console.

The server binds 127.0.0.1 unless told another host. The SDK has no asyncio API: it runs its
own threads; this component only calls ``log`` (thread-safe) from the event loop. Every channel
has the SDK's schema (`foxglove.messages`); the scene's bytes come from `hsi.foxglove.wire`.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from dataclasses import dataclass
from typing import Awaitable, Callable

from hsi.clock import Clock
from hsi.config import ConfigError
from hsi.config.listening import check_can_listen
from hsi.foxglove.view import RATE_HZ, SHOWN, FoxgloveView
from hsi.transport import Bus, Keys

log = logging.getLogger("hsi.foxglove")


@dataclass(frozen=True)
class FoxgloveOptions:
    host: str = "127.0.0.1"
    port: int = 8766  # (8765, Foxglove's default, is the console's)
    rate_hz: float = RATE_HZ


def foxglove_options(address: str) -> FoxgloveOptions:
    """``HOST:PORT``, ``:PORT`` or ``PORT`` (host 127.0.0.1) -> options, the port tried now (one
    line, `ConfigError`, when it is taken or the address is malformed)."""
    host, sep, port = address.rpartition(":")
    host = host.strip("[]") if sep else ""
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(f"--foxglove {address!r}: use HOST:PORT or PORT, e.g. 127.0.0.1:8766")
    host = host or "127.0.0.1"
    check_can_listen(host, int(port), "--foxglove")
    return FoxgloveOptions(host=host, port=int(port))


class LiveFoxglove:
    """The server, started at once (its scene, transforms, image and log channels advertised from
    the start; a robot's laser channel when its first scan comes), and `run`, the component that
    feeds it until cancelled. `close` stops the server (`run` does, when it ends)."""

    def __init__(self, opts: FoxgloveOptions, keys: Keys = Keys()) -> None:
        import foxglove
        from foxglove.messages import CompressedImage, FrameTransforms, Log, SceneUpdate

        self.opts = opts
        self.context = foxglove.Context()
        self.server = foxglove.start_server(name="hsi", host=opts.host, port=opts.port, context=self.context)
        self.view = FoxgloveView(keys, rate_hz=opts.rate_hz)
        self.channels: dict[str, object] = {}
        self._built = False  # (the first scene is built whoever watches: it makes the laser channels)
        for name, kind in (("scene", SceneUpdate), ("tf", FrameTransforms), ("image", CompressedImage), ("log", Log)):
            self._channel(self.view.topics[name], kind)

    @property
    def url(self) -> str:
        return f"ws://{self.opts.host}:{self.server.port}"

    def _channel(self, topic: str, kind) -> object:
        """The topic's channel, with the schema of ``kind`` (a message class of the SDK's, or a
        message: its ``get_schema()``); messages are logged as their protobuf bytes (the scene is
        encoded by `hsi.foxglove.wire`, the rest by the SDK)."""
        if topic not in self.channels:
            import foxglove

            self.channels[topic] = foxglove.Channel(topic, schema=kind.get_schema(), message_encoding="protobuf",
                                                    context=self.context)
        return self.channels[topic]

    async def run(self, bus: Bus, keys: Keys, clock: Clock) -> None:
        view, period = self.view, 1.0 / self.opts.rate_hz
        raw = lambda _key, payload: payload  # noqa: E731 (the operator's JPEG)
        # as messages (the in-process bus hands them over as they are: no size limit for a batch)
        inbox = bus.subscribe({k.expr: k.message or raw for k in keys.kinds().values() if k.name in SHOWN and k.name != "map"},
                              maxsize=1 << 16)
        latest: dict[str, tuple[str, object]] = {}  # a batch kind -> its latest (key, message): only that one is shown
        bus.declare_presence(keys.alive("console"))
        mapper = asyncio.create_task(_fetch_map(bus, keys, view), name="foxglove-map")
        last_wall = -1e18
        try:
            while True:
                await asyncio.sleep(min(0.02, period / 2))
                while inbox.pending():
                    item = inbox.get_nowait()
                    if item is None or (kind := keys.kind(item[0])) is None:
                        continue
                    if kind.name in ("odom_batch", "scan_batch"):
                        latest[kind.name] = item
                    else:
                        _feed(view, kind.name, *item)
                t, wall = clock.now(), time.monotonic()
                if not view.due(t):
                    continue
                out = view.take_logs()
                if t >= view.next_at and wall - last_wall >= period * 0.95:  # due on both clocks
                    for name, (key, msg) in latest.items():
                        _feed(view, name, key, msg)
                    latest.clear()
                    last_wall = wall
                    watched = not self._built or any(ch.has_sinks() for ch in self.channels.values())
                    out += view.take(t) if watched else view.skip(t)
                    self._built = self._built or watched
                for topic, message in out:
                    self._channel(topic, message).log(message.encode(), log_time=max(0, int(t * 1e9)))
        finally:
            mapper.cancel()
            inbox.close()
            self.close()

    def close(self) -> None:
        self.server.stop()


def foxglove_component(opts: FoxgloveOptions, *, announce: Callable[[str], None] = print) -> Callable[[Bus, Keys, Clock], Awaitable[None]]:
    """The live view as a component of a run (`LiveFoxglove`, started when the run starts it):
    serves until cancelled. ``announce`` gets the address a user opens (``foxglove: ws://127.0.0.1:8766``)."""

    async def component(bus: Bus, keys: Keys, clock: Clock) -> None:
        live = LiveFoxglove(opts, keys)
        announce(f"foxglove: {live.url}")
        await live.run(bus, keys, clock)

    return component


def _feed(view: FoxgloveView, kind: str, key: str, msg) -> None:
    """A message (or the operator's JPEG) into the view, as the JSON it is on the wire (a
    malformed one shows nothing)."""
    try:
        view.feed(kind, key, msg if isinstance(msg, bytes) else msg.model_dump(mode="json"))
    except (ValueError, KeyError, TypeError):
        return


async def _fetch_map(bus: Bus, keys: Keys, view: FoxgloveView) -> None:
    """The world's map (asked every 0.5 s until the world answers)."""
    while True:
        for payload in await bus.query(keys.world_config, timeout_s=1.0):
            try:
                view.feed("map", keys.world_config, json.loads(payload))
                return
            except ValueError:
                continue
        await asyncio.sleep(0.5)
