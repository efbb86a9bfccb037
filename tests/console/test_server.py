"""The console's server on 127.0.0.1 (ephemeral port) with a memory bus: it shows what is on the
bus, publishes only its emergency stop and Resume (on hsi/estop and hsi/resume), which stop and
restart robots whatever their grammar, and a browser that does not read never holds anything up."""

import asyncio
import json

import aiohttp
import pytest

from hsi.clock import WallClock
from hsi.config import TransportConfig
from hsi.console.server import Client, Console, ConsoleOptions, run_console
from hsi.messages import GestureEvent, Mode, Odom, Override, RobotState
from hsi.operator.feedback import EyesFeed
from hsi.transport import Keys, local_network
from hsi.vision.eyes import LabelEyes
from tests.waiting import stopped, until

KEYS = Keys()


@pytest.fixture
async def console_on_bus():
    async with local_network(TransportConfig(kind="memory")) as open_bus:
        console = Console(ConsoleOptions(port=0), KEYS)
        urls = []
        task = asyncio.create_task(run_console(open_bus(), KEYS, WallClock(), console, announce=urls.append))
        await until(lambda: urls, 5, "the console's URL", poll_s=0.02)
        try:
            yield console, urls[0], open_bus
        finally:
            await stopped(task)


async def test_the_page_and_its_files_are_served_from_the_package(console_on_bus):
    _, url, _ = console_on_bus
    async with aiohttp.ClientSession() as http:
        for path, kind in [("", "text/html"), ("static/console.js", "application/javascript"), ("static/console.css", "text/css")]:
            async with http.get(url + path) as r:
                assert r.status == 200 and r.content_type == kind
                text = await r.text()
                assert "http://" not in text and "https://" not in text  # nothing fetched from elsewhere
        async with http.get(url + "static/../server.py") as r:
            assert r.status == 404


async def test_the_state_follows_the_bus_and_the_stop_and_resume_are_overrides_from_the_console(console_on_bus):
    console, url, open_bus = console_on_bus
    bus = open_bus()
    heard = bus.subscribe({KEYS.gesture: GestureEvent, KEYS.estop: Override, KEYS.resume: Override})
    bus.put(KEYS.odom(0), Odom(robot=0, stamp=3.0, x=1.0, y=2.0, theta=0.5))
    bus.put(KEYS.state(0), RobotState(robot=0, stamp=3.0, mode=Mode.MOVING, cohesion_step=0, spacing=0.6, waypoint=1, x=1, y=2))
    async with aiohttp.ClientSession() as http:
        await until(lambda: console.view.robots.get(0) and console.view.robots[0].state, 5, "robot 0's state on the console", poll_s=0.02)
        async with http.get(url + "api/state") as r:
            snap = await r.json()
        assert snap["robots"][0]["pose"] == [1.0, 2.0, 0.5] and snap["robots"][0]["state"]["mode"] == "moving"
        assert snap["t"] == 3.0 and snap["live"] is True
        async with http.post(url + "api/stop") as r:
            assert r.status == 200
        async with http.ws_connect(url + "ws") as ws:
            first = json.loads((await ws.receive(timeout=5)).data)
            assert first["type"] == "state"
            await ws.send_str(json.dumps({"type": "resume"}))
            events = []
            async with asyncio.timeout(5):
                while len({e.seq for _, e in events}) < 2:
                    events.append(await heard.get())
    (stop_key, stop), (resume_key, resume) = events[0], next(e for e in events if e[1].seq == 1)
    assert (stop_key, resume_key) == (KEYS.estop, KEYS.resume)  # no gesture: nothing on the operator's key
    assert {key for key, _ in events} == {KEYS.estop, KEYS.resume}
    assert stop.source.startswith("console-") and stop.source == resume.source
    assert stop.stamp == 3.0  # on the run's clock as the console heard it
    await until(lambda: console.view.counts["estop"] == console.view.counts["resume"] == 3, 5, "the e-stop, the Resume and their repeats")  # each and its two repeats heard
    assert [g["gesture"] for g in console.view.gestures] == ["estop", "resume"]  # listed once each


@pytest.mark.parametrize("perception", ["central", "onboard"])
async def test_the_consoles_buttons_stop_and_restart_robots_whatever_their_grammar(console_on_bus, perception):
    """Three agents whose grammar stops on Ok and resumes on L (`tests.swarm.test_estop`): the
    page's Resume sets them moving and its EMERGENCY STOP stops them, with central perception
    and with onboard, where the robots hear no operator."""
    from tests.swarm.test_estop import Drivers, Watch, params

    console, url, open_bus = console_on_bus
    watch = Watch(open_bus(), 3)
    robots = Drivers(open_bus, WallClock(), params(perception), False)
    try:
        await watch.all(Mode.STOPPED, None, "every robot up, stopped")
        async with aiohttp.ClientSession() as http:
            async with http.post(url + "api/resume") as r:
                assert r.status == 200 and (await r.json())["command"] == "resume"
            await watch.all(Mode.MOVING, "resume", "the console's Resume")
            async with http.ws_connect(url + "ws") as ws:  # the page's button: a message on its websocket
                await ws.send_str(json.dumps({"type": "stop"}))
                await watch.all(Mode.STOPPED, "estop", "the console's emergency stop")
        assert {st.perception for st in watch.states.values()} == {perception}
    finally:
        await robots.stop()


@pytest.mark.parametrize("perception", ["central", "onboard"])
async def test_a_robot_restarted_during_an_estop_holds_still_until_the_resume(console_on_bus, perception):
    """A robot that restarts (its Pi rebooted) never heard the e-stop given before: it asks the
    console's override log when it starts and replays it with the gestures, in time order. Here
    the swarm was set moving (the grammar's resume gesture, L, or with onboard perception the
    console's Resume), then e-stopped; robot 0 restarts and holds still with the others, and the
    console's Resume after that sets it moving (not taken for a repeat of one it replayed); restarted
    once more, it rejoins moving."""
    from hsi.swarm.agent import run_agent
    from hsi.swarm.gesture_log import GestureLog
    from tests.swarm.test_estop import Drivers, Watch, params

    console, url, open_bus = console_on_bus
    clock, ps = WallClock(), params(perception)
    watch, operator = Watch(open_bus(), 3), open_bus()
    shown = GestureLog()
    operator.serve(KEYS.gesture_log, lambda: shown.encode())
    robots = Drivers(open_bus, clock, ps, False)
    restarted = None
    try:
        await watch.all(Mode.STOPPED, None, "every robot up, stopped")
        async with aiohttp.ClientSession() as http:
            if perception == "central":
                await robots.hear(operator)
                shown.add(go := GestureEvent(gesture="L", stamp=clock.now(), seq=0, source="op"))
                operator.put(KEYS.gesture, go)
            else:
                async with http.post(url + "api/resume") as r:
                    assert r.status == 200
            await watch.all(Mode.MOVING, None, "the swarm moving")
            async with http.post(url + "api/stop") as r:
                assert r.status == 200
            await watch.all(Mode.STOPPED, "estop", "the e-stop")
            await stopped(robots.tasks[0])  # robot 0 goes down, and comes back
            watch.states.pop(0)
            restarted = asyncio.create_task(run_agent(open_bus(), KEYS, ps[0], clock, join_timeout_s=0.5), name="agent-0-again")
            await until(lambda: watch.poll() or (0 in watch.states and watch.states[0].cause == "joined"), 15, "robot 0 up again")
            assert watch.states[0].mode is Mode.STOPPED  # (without the override log: moving, as the replayed gestures say)
            async with http.post(url + "api/resume") as r:
                assert r.status == 200
            await watch.all(Mode.MOVING, "resume", "the console's Resume, robot 0 too")
        await stopped(restarted)  # and once more: now it rejoins moving (onboard too, where no gesture says so)
        watch.states.pop(0)
        restarted = asyncio.create_task(run_agent(open_bus(), KEYS, ps[0], clock, join_timeout_s=0.5), name="agent-0-once-more")
        await until(lambda: watch.poll() or (0 in watch.states and watch.states[0].cause == "joined"), 15, "robot 0 up once more")
        assert watch.states[0].mode is Mode.MOVING
    finally:
        await robots.stop()
        if restarted is not None:
            await stopped(restarted)


async def test_a_replay_console_publishes_nothing():
    console = Console(ConsoleOptions(port=0), KEYS)
    async with console.serving() as url, aiohttp.ClientSession() as http:
        async with http.post(url + "api/stop") as r:
            assert r.status == 409


async def test_a_browser_that_does_not_read_loses_its_oldest_items_and_blocks_nobody():
    class StuckSocket:
        closed = False

        async def send_str(self, _):
            await asyncio.Event().wait()  # never returns: a browser that stopped reading

    c = Client(StuckSocket(), maxsize=3)
    pump = asyncio.create_task(c.pump({"states_sent": 0}))
    for i in range(10):
        c.offer(f"state {i}")  # returns at once: the offer never awaits
        await asyncio.sleep(0)
    assert len(c.items) <= 3 and list(c.items)[-1] == "state 9"
    assert c.dropped >= 6
    await stopped(pump)


async def test_the_operator_shows_its_eyes_only_while_a_console_is_up():
    async with local_network(TransportConfig(kind="memory")) as open_bus:
        op_bus, watcher, console_bus = open_bus(), open_bus(), open_bus()
        seen = watcher.subscribe({KEYS.operator_eyes: lambda _k, p: p})
        feed, eyes = EyesFeed(op_bus, KEYS), LabelEyes()
        for k in range(5):
            eyes.see("Fist", k * 0.1)
            feed.tick(eyes, k * 0.1, "Fist")
        assert seen.pending() == 0 and feed.published == 0  # (the in-process bus delivers as it is put)
        console_bus.declare_presence(KEYS.alive("console"))
        await until(lambda: feed._watch.pending(), 5, "the feed hearing of the console", poll_s=0.02)  # the feed has heard of the console
        feed.tick(eyes, 1.0, "Fist")
        assert seen.pending() == 1
        feed.tick(eyes, 1.01, "Fist")  # within 1/15 s of the previous one: not published
        assert feed.published == 1
        feed.close()


# -- onboard perception (issue 18) --------------------------------------------------------------
from hsi.console.server import THUMBNAILS  # noqa: E402
from hsi.messages import CameraFrame  # noqa: E402


def camera_frame(robot, stamp=1.0, jpeg=b"\xff\xd8\xff\xe0jpeg"):
    return CameraFrame(robot=robot, stamp=stamp, width=160, height=120, jpeg=jpeg)


class Socket:
    closed = False


def test_cameras_go_out_as_thumbnails_for_a_small_swarm_each_new_frame_once():
    import base64

    console = Console(ConsoleOptions(port=0), KEYS)
    a, b = Client(Socket(), 8), Client(Socket(), 8)
    console.clients |= {a, b}
    for i in range(3):
        console.set_camera(i, camera_frame(i).encode())  # as heard on the bus: JSON bytes
    sent = console.camera_messages()
    assert {c for c, _ in sent} == {a, b}
    msg = json.loads(sent[0][1])
    assert msg["type"] == "cameras" and [f["robot"] for f in msg["frames"]] == [0, 1, 2]
    assert base64.b64decode(msg["frames"][1]["jpeg"]) == b"\xff\xd8\xff\xe0jpeg"
    assert console.camera_messages() == []  # nothing new
    console.set_camera(1, camera_frame(1, stamp=2.0).encode())
    console.set_camera(2, b'{"robot": 2, "stamp": "not a number"}')  # malformed: never sent
    again = json.loads(console.camera_messages()[0][1])
    assert [(f["robot"], f["t"]) for f in again["frames"]] == [(1, 2.0)]
    assert console.stats["camera_frames_malformed"] == 1
    assert console.view.perception(1)["camera"]["t"] == 2.0  # the view learns of the frames sent


def test_a_big_swarm_sends_each_browser_only_the_camera_it_watches():
    console = Console(ConsoleOptions(port=0), KEYS)
    first, chooser = Client(Socket(), 8), Client(Socket(), 8)
    chooser.watch = 7
    console.clients |= {first, chooser}
    for i in range(THUMBNAILS + 1):
        console.set_camera(i, camera_frame(i).encode())
    sent = {c: [f["robot"] for f in json.loads(m)["frames"]] for c, m in console.camera_messages()}
    assert sent == {first: [0], chooser: [7]}  # the lowest id until a browser chooses
    assert console.view.robots[7].camera is not None and 8 not in console.view.robots  # only those sent are parsed
    assert json.loads(console.snapshot_json())["cameras"] == {"robots": list(range(THUMBNAILS + 1)), "thumbnails": False, "hz": 3.0}


async def test_a_browser_chooses_a_robot_to_watch_and_gets_its_camera_at_most_camera_hz(console_on_bus):
    console, url, open_bus = console_on_bus
    bus = open_bus()
    for i in range(THUMBNAILS + 2):
        bus.put(KEYS.camera(i), camera_frame(i))
    await until(lambda: len(console.cameras) == THUMBNAILS + 2, 5, "every camera on the console", poll_s=0.02)
    async with aiohttp.ClientSession() as http, http.ws_connect(url + "ws") as ws:
        await ws.send_str(json.dumps({"type": "watch", "robot": 9}))
        await until(lambda: any(c.watch == 9 for c in console.clients), 5, "the browser watching robot 9", poll_s=0.02)
        started = asyncio.get_running_loop().time()
        cameras = []
        async with asyncio.timeout(5):
            while len(cameras) < 2:
                msg = await ws.receive()
                if msg.type == aiohttp.WSMsgType.TEXT and (m := json.loads(msg.data))["type"] == "cameras":
                    cameras.append(m)
                    bus.put(KEYS.camera(9), camera_frame(9, stamp=2.0))  # a newer frame, sent at the next period
                    for _ in range(20):  # a flood of frames from the others: none is sent to this browser
                        bus.put(KEYS.camera(3), camera_frame(3, stamp=2.0))
        took = asyncio.get_running_loop().time() - started
    assert [[f["robot"] for f in m["frames"]] for m in cameras] == [[9], [9]]
    assert [m["frames"][0]["t"] for m in cameras] == [1.0, 2.0]
    assert took >= 1.0 / console.opts.camera_hz * 0.9  # two sends are a period apart, at least


async def test_a_robot_that_said_nothing_since_the_console_came_is_asked_its_state(console_on_bus):
    """Agents publish their state on change; a console that comes later asks for it."""
    console, _, open_bus = console_on_bus
    robot = open_bus()
    robot.serve(KEYS.state(5), lambda: RobotState(robot=5, stamp=2.0, mode=Mode.STOPPED, cohesion_step=0, spacing=0.6,
                                                  waypoint=0, x=0, y=0, perception="onboard", decided=1).encode())
    robot.declare_presence(KEYS.alive("robot", 5))
    await until(lambda: console.view.robots.get(5) and console.view.robots[5].state, 5, "robot 5's state on the console", poll_s=0.02)
    assert console.view.robots[5].state["decided"] == 1 and console.view.robots[5].state["perception"] == "onboard"
