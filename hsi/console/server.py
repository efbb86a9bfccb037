"""``hsi console``: a web page on localhost that shows what the swarm understood, live.

    browser <──websocket── Console ──subscribes── hsi/** (gesture, odom, state, world status, eyes, frame;
            │                                      onboard perception: decision, vote, hand, camera)
            ──stop/resume──> Console ──publishes── hsi/estop or hsi/resume (an Override), source "console-…"

The server is aiohttp (HTTP and websocket in one maintained asyncio library, no thread of its
own: it runs on the event loop of the process it watches). The page (``static/``) is plain
HTML, CSS and JS from the package; nothing is fetched from the internet.

It must not slow the loop it watches. The bus side never awaits a browser: messages update a
`SwarmView` (pure, in memory); a broadcaster offers the snapshot to every browser at most
``state_hz`` times a second and the operator's newest JPEG at most ``frame_hz`` times a
second; each browser has a bounded queue that drops its oldest item, and a sender task of its
own that may be as slow as the browser is.

The robots' own cameras (onboard perception, ``hsi/robot/<id>/camera``, 15 frames/s each) are
kept as heard, the newest per robot, unparsed; at most ``camera_hz`` times a second the new
ones go to the browsers in one message, ``{"type": "cameras", "frames": [...]}``: every robot's
while the swarm has at most `THUMBNAILS` cameras, else only the robot each browser watches
(``{"type": "watch", "robot": id}``; the lowest id until it chooses). A browser is sent at most
``camera_hz * THUMBNAILS`` frames a second however big the swarm, and only those are parsed.
"""

from __future__ import annotations

import asyncio
import base64
import json
import logging
import time
import uuid
from collections import Counter, deque
from contextlib import asynccontextmanager
from dataclasses import dataclass
from importlib.resources import files
from typing import AsyncIterator, Callable

from aiohttp import WSMsgType, web

from hsi.clock import Clock
from hsi.console.state import SwarmView
from hsi.grammar_file import Grammar
from hsi.messages import CameraFrame, Decision, GestureEvent, Override, RobotState
from hsi.swarm.override_log import OverrideLog
from hsi.transport import Bus, Keys

log = logging.getLogger("hsi.console")
STATIC = files("hsi.console") / "static"
CONSOLE_KINDS = ("gesture", "estop", "resume", "odom", "odom_batch", "state", "world_status", "eyes", "frame",
                 "decision", "vote", "hand", "camera")
"""The kinds of message (`hsi.transport.keys`) the console follows on the bus."""
RAW_KINDS = ("frame", "camera")
"""Kept as the bytes heard: the operator's JPEG, and the robots' camera frames (parsed only when sent)."""
THUMBNAILS = 12
"""Up to this many robot cameras, a browser is sent every one (thumbnails); beyond, the one it watches."""
MAX_CAMERAS = 10_000
"""Robots whose newest camera frame the console keeps (a swarm has at most 10 000 robots)."""
PAGES = {"index.html": "text/html", "console.css": "text/css", "console.js": "application/javascript"}


@dataclass(frozen=True)
class ConsoleOptions:
    """Where the page is served and how much it is sent."""

    host: str = "127.0.0.1"
    port: int = 8765  # 0: any free port (the URL says which)
    state_hz: float = 10.0  # snapshots per second to each browser, at most
    frame_hz: float = 15.0  # operator frames per second to each browser, at most
    camera_hz: float = 3.0  # robot camera frames per second and robot to each browser, at most
    queue: int = 8  # items waiting per browser before the oldest is dropped


class Client:
    """One browser: a bounded queue (drop-oldest) and a sender task that alone awaits the socket."""

    def __init__(self, ws: web.WebSocketResponse, maxsize: int) -> None:
        self.ws = ws
        self.items: deque[str | bytes] = deque()
        self.maxsize = maxsize
        self.ready = asyncio.Event()
        self.dropped = 0
        self.watch: int | None = None  # the robot whose camera it watches (a big swarm; None: the lowest id)

    def offer(self, item: str | bytes) -> None:
        if len(self.items) >= self.maxsize:
            self.items.popleft()
            self.dropped += 1
        self.items.append(item)
        self.ready.set()

    async def pump(self, stats: Counter) -> None:
        while not self.ws.closed:
            await self.ready.wait()
            self.ready.clear()
            while self.items and not self.ws.closed:
                item = self.items.popleft()
                if isinstance(item, bytes):
                    await self.ws.send_bytes(item)
                    stats["frames_sent"] += 1
                else:
                    await self.ws.send_str(item)
                    stats["states_sent"] += 1


class Console:
    """The console's server: a `SwarmView`, the browsers, and what the page may ask for.

    ``on_command`` (set when on a bus) publishes the emergency stop (``"stop"``) and the Resume
    (``"resume"``); ``on_control`` (set by a replay) takes pause, play, speed and seek."""

    def __init__(self, opts: ConsoleOptions = ConsoleOptions(), keys: Keys = Keys(), grammar: Grammar | None = None) -> None:
        self.opts = opts
        self.keys = keys
        self.view = SwarmView(keys, grammar)  # (grammar: the swarm's, whose rules the page shows; None: the robots' majority)
        self.clients: set[Client] = set()
        self.frame: bytes | None = None  # the operator's newest JPEG
        self._frame_ready = asyncio.Event()
        self._urgent = asyncio.Event()
        self.stats: Counter[str] = Counter()
        self.url: str | None = None
        self.on_command: Callable[[str], Override] | None = None
        self.on_control: Callable[[dict], None] | None = None
        self.extra: Callable[[], dict] | None = None  # more for the snapshot (the replay's position)
        self.cameras: dict[int, bytes | CameraFrame] = {}  # each robot's newest camera frame, as heard
        self._camera_new: set[int] = set()  # robots whose newest frame no browser has been sent

    # -- what the bus or a replay feeds ----------------------------------------------------
    def set_frame(self, jpeg: bytes) -> None:
        self.frame = jpeg
        self._frame_ready.set()

    def set_camera(self, robot: int, frame: bytes | CameraFrame) -> None:
        """A robot's camera frame: its JSON as heard (parsed only if it is sent) or a `CameraFrame`."""
        if robot not in self.cameras and len(self.cameras) >= MAX_CAMERAS:
            self.stats["camera_frames_dropped"] += 1  # (a flood on made-up robot ids holds no memory)
            return
        self.cameras[robot] = frame
        self._camera_new.add(robot)
        self.stats["camera_frames_heard"] += 1

    def _camera(self, robot: int) -> dict | None:
        """The robot's newest frame for the page (and its description into the view), or None
        when it does not parse or is not the robot's."""
        frame = self.cameras.get(robot)
        if isinstance(frame, bytes):
            try:
                frame = CameraFrame.model_validate_json(frame)
            except ValueError:
                self.stats["camera_frames_malformed"] += 1
                return None
        if frame is None or frame.robot != robot:
            return None
        self.view.feed(self.keys.camera(robot), frame)
        return {"robot": robot, "t": frame.stamp, "seen": frame.seen, "width": frame.width, "height": frame.height,
                "jpeg": base64.b64encode(frame.jpeg).decode()}

    def camera_messages(self) -> list[tuple[Client, str]]:
        """What each browser is sent of the robots' new frames now (see the module docstring)."""
        if not self.clients or not self._camera_new:
            return []
        thumbs = len(self.cameras) <= THUMBNAILS
        first = min(self.cameras)
        wanted = set(self._camera_new) if thumbs else {first if c.watch is None else c.watch for c in self.clients} & self._camera_new
        frames = {}
        for robot in sorted(wanted):
            self._camera_new.discard(robot)
            if (f := self._camera(robot)) is not None:
                frames[robot] = f
        if not frames:
            return []
        if thumbs:
            one = json.dumps({"type": "cameras", "frames": list(frames.values())}, separators=(",", ":"))
            return [(c, one) for c in self.clients]
        out = []
        for c in self.clients:
            if (f := frames.get(first if c.watch is None else c.watch)) is not None:
                out.append((c, json.dumps({"type": "cameras", "frames": [f]}, separators=(",", ":"))))
        return out

    # -- the web side --------------------------------------------------------------------------
    def app(self) -> web.Application:
        app = web.Application()
        app.router.add_get("/", self._page)
        app.router.add_get("/static/{name}", self._static)
        app.router.add_get("/ws", self._ws)
        app.router.add_get("/api/state", self._state)
        app.router.add_post("/api/stop", self._stop)
        app.router.add_post("/api/resume", self._resume)
        return app

    async def _page(self, _request: web.Request) -> web.Response:
        return web.Response(text=(STATIC / "index.html").read_text(), content_type="text/html")

    async def _static(self, request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in PAGES:
            raise web.HTTPNotFound()
        return web.Response(text=(STATIC / name).read_text(), content_type=PAGES[name])

    async def _state(self, _request: web.Request) -> web.Response:
        return web.Response(text=self.snapshot_json(), content_type="application/json")

    async def _stop(self, _request: web.Request) -> web.Response:
        return await self._command_reply("stop")

    async def _resume(self, _request: web.Request) -> web.Response:
        return await self._command_reply("resume")

    async def _command_reply(self, command: str) -> web.Response:
        if self.on_command is None:
            return web.json_response({"error": "this console is a replay: it publishes nothing"}, status=409)
        return web.json_response({"published": self.on_command(command).model_dump(), "command": command})

    async def _ws(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=10.0)
        await ws.prepare(request)
        client = Client(ws, self.opts.queue)
        self.clients.add(client)
        client.offer(self.snapshot_json())
        sender = asyncio.create_task(client.pump(self.stats), name="console-sender")
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    cmd = json.loads(msg.data)
                    kind = cmd.get("type")
                except (ValueError, AttributeError):
                    continue
                if kind in ("stop", "resume") and self.on_command is not None:
                    self.on_command(kind)
                elif kind == "watch":
                    robot = cmd.get("robot")
                    if isinstance(robot, int) and not isinstance(robot, bool) and robot in self.cameras:
                        client.watch = robot
                        self._camera_new.add(robot)  # its newest frame at the next send
                elif kind in ("pause", "play", "speed", "seek") and self.on_control is not None:
                    self.on_control(cmd)
        finally:
            self.clients.discard(client)
            self.stats["dropped_by_browsers"] += client.dropped
            sender.cancel()
            await asyncio.gather(sender, return_exceptions=True)
        return ws

    def snapshot_json(self) -> str:
        snap = self.view.snapshot()
        snap["live"] = self.on_command is not None
        snap["console"] = {"browsers": len(self.clients), **self.stats}
        snap["cameras"] = {"robots": sorted(self.cameras), "thumbnails": len(self.cameras) <= THUMBNAILS,
                           "hz": self.opts.camera_hz}
        if self.extra is not None:
            snap["replay"] = self.extra()
        return json.dumps(snap, separators=(",", ":"))

    def urgent(self) -> None:
        """Something the operator waits to see (a gesture, a robot's change of mode): the next
        snapshot goes out as soon as the rate allows, not at the next tick."""
        self._urgent.set()

    async def broadcast_states(self) -> None:
        """The snapshot to every browser: every ``1/state_hz`` s, or sooner after `urgent`, never
        more often than ``state_hz`` (wall time)."""
        period, last = 1.0 / self.opts.state_hz, -1e9
        while True:
            try:
                await asyncio.wait_for(self._urgent.wait(), max(0.0, last + period - time.monotonic()))
            except TimeoutError:
                pass
            wait = last + period - time.monotonic()
            if wait > 0:  # urgent, but the previous snapshot was too recent
                await asyncio.sleep(wait)
            self._urgent.clear()
            last = time.monotonic()
            if self.clients:
                snap = self.snapshot_json()
                for c in list(self.clients):
                    c.offer(snap)

    async def broadcast_frames(self) -> None:
        """The operator's newest frame to every browser when one comes, at most ``frame_hz`` a second."""
        period, last = 1.0 / self.opts.frame_hz, -1e9
        while True:
            await self._frame_ready.wait()
            wait = last + period - time.monotonic()
            if wait > 0:
                await asyncio.sleep(wait)
            self._frame_ready.clear()
            last = time.monotonic()
            for c in list(self.clients):
                c.offer(self.frame)

    async def broadcast_cameras(self) -> None:
        """The robots' new camera frames to the browsers, ``camera_hz`` times a second at most."""
        period = 1.0 / self.opts.camera_hz
        while True:
            await asyncio.sleep(period)
            for client, message in self.camera_messages():
                client.offer(message)
                self.stats["camera_messages"] += 1

    @asynccontextmanager
    async def serving(self) -> AsyncIterator[str]:
        """The server up on ``host:port`` (and the broadcaster running) until exit; yields the URL."""
        runner = web.AppRunner(self.app(), access_log=None, handle_signals=False, shutdown_timeout=0.5)
        await runner.setup()
        site = web.TCPSite(runner, self.opts.host, self.opts.port)
        try:
            await site.start()
        except OSError as e:
            await runner.cleanup()
            raise ConnectionError(f"console: cannot listen on {self.opts.host}:{self.opts.port}: {e.strerror or e}") from None
        port = site._server.sockets[0].getsockname()[1]  # the real port when 0 was asked for
        self.url = f"http://{self.opts.host}:{port}/"
        broadcasters = [asyncio.create_task(self.broadcast_states(), name="console-states"),
                        asyncio.create_task(self.broadcast_frames(), name="console-frames"),
                        asyncio.create_task(self.broadcast_cameras(), name="console-cameras")]
        try:
            yield self.url
        finally:
            for b in broadcasters:
                b.cancel()
            await asyncio.gather(*broadcasters, return_exceptions=True)
            for c in list(self.clients):
                await c.ws.close()
            await runner.cleanup()


async def run_console(bus: Bus, keys: Keys, clock: Clock, console: Console,
                      *, announce: Callable[[str], None] | None = None) -> None:
    """The console on a bus until cancelled: serves the page, follows the swarm, and publishes
    its two commands, each an `Override` (no gesture: they act whatever the grammar's stop and
    resume gestures are, and with onboard perception as with central): the emergency stop on
    ``hsi/estop`` (every robot stops; in the secure profile the console's only right) and the
    Resume on ``hsi/resume`` (every robot not done goes; the secure hub denies it to the
    console, so there only the operator resumes)."""
    source = f"console-{uuid.uuid4().hex[:8]}"
    seq = [0]
    loop = asyncio.get_running_loop()
    # every e-stop and Resume given here or heard: served, for a robot that restarts to replay
    # (restarted during an e-stop, it holds still: `hsi.swarm.override_log`)
    overrides = OverrideLog()
    bus.serve(keys.override_log, lambda: overrides.served)

    def publish(command: str) -> Override:
        # stamped on the run's clock as the console sees it (the newest stamp heard)
        t = console.view.t if console.view.t is not None else clock.now()
        override = Override(stamp=t, seq=seq[0], source=source)
        seq[0] += 1
        key = keys.estop if command == "stop" else keys.resume
        overrides.add("stop" if command == "stop" else "resume", override)
        bus.put(key, override)
        for delay in (0.1, 0.3):  # repeats (robots drop a repeated Resume; a stop twice is a stop)
            loop.call_later(delay, bus.put, key, override)
        log.warning("console: published %s (%s #%d)", "the emergency stop" if command == "stop" else "Resume", source, override.seq)
        return override

    console.on_command = publish
    bus.declare_presence(keys.alive("console"))
    kinds = keys.kinds()  # what the page shows, each kind with its message class (the frames: as heard)
    raw = lambda _k, payload: payload  # noqa: E731
    inbox = bus.subscribe({kinds[name].expr: raw if name in RAW_KINDS else kinds[name].message for name in CONSOLE_KINDS},
                          maxsize=4096)
    camera = kinds["camera"]
    presence = bus.watch_presence(keys.alive("**"))
    stats = bus.stats

    async def fetch_map() -> None:
        while console.view.map is None:
            for payload in await bus.query(keys.world_config, timeout_s=1.0):
                try:
                    console.view.map = json.loads(payload)
                except ValueError:
                    log.warning("console: a malformed world config")
            await asyncio.sleep(0.5)

    async def fetch_states() -> None:
        """The current state of every robot that is up but has said nothing since the console
        came (agents publish their state on change; each serves it): asked once a second while
        one is missing."""
        while True:
            missing = [role for role, up in console.view.presence.items() if up and role.startswith("robot/")
                       and ((r := console.view.robots.get(keys.robot_of_token(keys.alive(role)))) is None or r.state is None)]
            if missing:
                for payload in await bus.query(keys.state("*"), timeout_s=1.0):
                    try:
                        st = RobotState.model_validate_json(payload)
                    except ValueError:
                        continue
                    r = console.view.robots.get(st.robot)
                    if r is None or r.state is None:  # (a state published meanwhile is newer: kept)
                        console.view.feed(keys.state(st.robot), st)
                        console.urgent()
            await asyncio.sleep(1.0)

    async def follow() -> None:
        while True:
            key, msg = await inbox.get()
            if isinstance(msg, bytes):
                if keys.kind(key) is camera:
                    if (robot := keys.robot_of(key)) is not None:
                        console.set_camera(robot, msg)
                else:
                    console.set_frame(msg)
                continue
            console.view.feed(key, msg)
            if isinstance(msg, Override) and key in (keys.estop, keys.resume):
                overrides.add("stop" if key == keys.estop else "resume", msg)
            if isinstance(msg, (GestureEvent, Override, RobotState, Decision)):
                console.urgent()
            console.view.dropped = sum(stats.overflow.values()) + sum(stats.invalid.values())

    async def follow_presence() -> None:
        async for key, p in presence:
            console.view.feed(key, p)

    try:
        async with console.serving() as url:
            if announce is not None:
                announce(url)
            async with asyncio.TaskGroup() as tg:
                tg.create_task(fetch_map(), name="console-map")
                tg.create_task(follow(), name="console-follow")
                tg.create_task(fetch_states(), name="console-states-asked")
                tg.create_task(follow_presence(), name="console-presence")
    finally:
        inbox.close()
        presence.close()


def console_component(opts: ConsoleOptions, *, announce: Callable[[str], None] | None = None, grammar: Grammar | None = None):
    """The console as a component of ``hsi run`` or ``hsi operator`` (a ``(bus, keys, clock)``
    coroutine); ``grammar``: the run's, whose rules the page shows."""

    async def component(bus: Bus, keys: Keys, clock: Clock) -> None:
        await run_console(bus, keys, clock, Console(opts, keys, grammar), announce=announce)

    return component
