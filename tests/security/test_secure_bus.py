"""The secure hub over real zenoh sessions on 127.0.0.1, with certificates made by ``hsi keys``:
who may connect, what is delivered, what is denied and counted."""

import asyncio
import json

import pytest
import zenoh

from hsi.messages import CameraFrame, CmdVel, Decision, GestureEvent, Gossip, Odom, Override, RobotState
from hsi.security.hub import DenialCounter, SecureHub, serve_denials
from hsi.security.tls import client_config
from hsi.swarm.override_log import OverrideLog
from hsi.transport.keys import Keys
from hsi.transport.zenoh_bus import ZenohBus, free_port
from tests.waiting import reached, until

K = Keys()


@pytest.fixture
async def hub(key_folders):
    endpoint = f"tls/127.0.0.1:{free_port()}"
    async with SecureHub(key_folders[0], [endpoint]) as h:
        h.endpoint = endpoint
        yield h


def session(folder, role, hub) -> ZenohBus:
    return ZenohBus(client_config(folder, role, [hub.endpoint]))


PROBE = -1.0  # the stamp of the probes below: no message of a test has it


def probe(cls, **fields) -> bytes:
    return cls(stamp=PROBE, **fields).encode()


class Heard:
    """What an inbox has received so far, the probes left out."""

    def __init__(self, inbox) -> None:
        self.inbox, self.items = inbox, []

    def __call__(self) -> list:
        while (item := self.inbox.get_nowait()) is not None:
            msg = item[1]
            if not (getattr(msg, "stamp", None) == PROBE or isinstance(msg, bytes) and f'"stamp":{PROBE}'.encode() in msg):
                self.items.append(item)
        return self.items


async def test_a_robot_cannot_speak_for_another_robot_or_the_operator(key_folders, hub):
    """Authenticated robot 1 publishes a gesture, robot 0's cmd_vel and robot 0's odometry:
    nobody receives them, the hub counts each one against robot-1; its own cmd_vel gets through."""
    tb = key_folders[0]
    world, robot0, console, robot1 = (session(tb, r, hub) for r in ("world", "robot-0", "console", "robot-1"))
    try:
        at_world = Heard(world.subscribe({K.cmd_vel("*"): CmdVel}))
        at_robot0 = Heard(robot0.subscribe({K.gesture: GestureEvent, K.odom(0): Odom}))
        at_console = Heard(console.subscribe({"hsi/**": lambda key, payload: payload}))
        # every subscription at the hub: robot 0's hears the world's odometry, the world's and the
        # console's hear robot 1's own commands (allowed probes, left out of what is judged)
        await reached(world, robot0, key=K.odom(0), payload=probe(Odom, robot=0, x=0.5, y=0.5, theta=0.0))
        for there in (world, console):
            await reached(robot1, there, key=K.cmd_vel(1), payload=probe(CmdVel, robot=1, v=0.0, omega=0.0))
        for i in range(5):
            robot1.put(K.gesture, GestureEvent(gesture="Peace", stamp=i, seq=i, source="rogue"))
            robot1.put(K.cmd_vel(0), CmdVel(robot=0, stamp=i, v=0.2, omega=0.0))
            robot1.put(K.odom(0), Odom(robot=0, stamp=i, x=1e308, y=0.0, theta=0.0))
            robot1.put(K.cmd_vel(1), CmdVel(robot=1, stamp=i, v=0.1, omega=0.0))  # its own: allowed
        # the allowed ones arrive; the hub has decided on (and counted) the 15 others: none can come later
        await until(lambda: len(at_world()) >= 5 and len(at_console()) >= 5 and hub.denials.total >= 15, 10,
                    "robot 1's own commands delivered and the rest denied")
        assert [key for key, _ in at_world()] == [K.cmd_vel(1)] * 5
        assert at_robot0() == []
        assert sorted({key for key, _ in at_console()}) == [K.cmd_vel(1)]
        snap = hub.denials.snapshot()
        assert snap["total"] == 15 and snap["by_role"] == {"robot-1": 15}
        kinds = {(d["message"], d["flow"], d["key"]): d["count"] for d in snap["top"]}
        assert kinds == {("Put", "ingress", K.gesture): 5, ("Put", "ingress", K.cmd_vel(0)): 5, ("Put", "ingress", K.odom(0)): 5}
    finally:
        for b in (world, robot0, console, robot1):
            await b.close()



async def test_onboard_a_robot_cannot_vote_or_decide_as_another_robot_nor_see_through_its_camera(key_folders, hub):
    """Issue 18 at the hub: robot 1's gossip on its own vote key reaches robots 0 and 2 (every
    robot hears every vote key); on robot 0's vote key or decision key it is denied and counted
    against robot-1; it cannot subscribe to robot 0's camera, which the world draws."""
    tb = key_folders[0]
    robot0, robot1, robot2, world = (session(tb, r, hub) for r in ("robot-0", "robot-1", "robot-2", "world"))
    try:
        at_robot0 = Heard(robot0.subscribe({K.vote("*"): Gossip, K.camera(0): CameraFrame}))
        at_robot2 = Heard(robot2.subscribe({K.vote("*"): Gossip}))
        at_world = Heard(world.subscribe({K.decision("*"): Decision}))
        peek = Heard(robot1.subscribe({K.camera(0): CameraFrame}))  # denied at the hub: nothing will come
        for there in (robot0, robot2):  # robot 1's own (allowed) gossip reaches both subscriptions
            await reached(robot1, there, key=K.vote(1), payload=probe(Gossip, robot=1, height=0))
        await reached(world, robot0, key=K.camera(0), payload=probe(CameraFrame, robot=0, width=160, height=120))
        await reached(robot1, world, key=K.decision(1),
                      payload=probe(Decision, robot=1, height=0, gesture="Peace", seen=0.0))
        before = hub.denials.total
        for i in range(4):
            robot1.put(K.vote(0), Gossip(robot=0, stamp=i, height=0))  # robot 0's voice: denied
            robot1.put(K.decision(0), Decision(robot=0, stamp=i, height=i, gesture="L", seen=i))  # denied
            robot1.put(K.vote(1), Gossip(robot=1, stamp=i, height=i))  # its own: delivered
            world.put(K.camera(0), CameraFrame(robot=0, stamp=i, width=160, height=120))  # robot 0 sees it; robot 1 may not
        await until(lambda: len(at_robot0()) >= 8 and len(at_robot2()) >= 4 and hub.denials.total >= before + 8, 10,
                    "robot 1's own gossip and robot 0's frames delivered, the forged votes and decisions denied")
        assert sorted({key for key, _ in at_robot0()}) == [K.camera(0), K.vote(1)]
        assert [key for key, _ in at_robot2()] == [K.vote(1)] * 4
        assert [msg.height for _, msg in at_robot2()] == [0, 1, 2, 3]
        assert at_world() == [] and peek() == []
        snap = hub.denials.snapshot()
        kinds = {(d["message"], d["key"]): d["count"] for d in snap["top"]}
        assert kinds[("Put", K.vote(0))] == 4 and kinds[("Put", K.decision(0))] == 4, kinds
        assert set(snap["by_role"]) == {"robot-1"}, snap
    finally:
        for b in (robot0, robot1, robot2, world):
            await b.close()

async def reported(status, done, within_s=3.0) -> dict:
    """The hub's denial report as the status role reads it, once ``done(report)`` (the router
    process reports its counts a few times a second)."""
    deadline = asyncio.get_running_loop().time() + within_s
    while True:
        [reply] = await status.query(K.hub_denied, timeout_s=2.0)
        report = json.loads(reply)
        if done(report) or asyncio.get_running_loop().time() > deadline:
            return report
        await asyncio.sleep(0.1)


async def test_the_status_role_reads_the_denial_count_from_the_hub(key_folders, hub):
    tb = key_folders[0]
    own, status, tracker = session(tb, "hub", hub), session(tb, "status", hub), session(tb, "tracker", hub)
    console = session(tb, "console", hub)
    try:
        serve_denials(own, K, hub)
        # A publisher sends only while it knows of a subscriber; the console's hsi/** is one that
        # every role may know of (zenoh drops what nobody it may know of subscribes to locally,
        # and then nothing reaches the hub to be denied or counted).
        console.subscribe({"hsi/**": lambda key, payload: payload})
        # the console's subscription at the hub: the tracker's own (allowed) odometry reaches it
        await reached(tracker, console, key=K.odom(9), payload=probe(Odom, robot=9, x=0.0, y=0.0, theta=0.0))
        tracker.put(K.gesture, GestureEvent(gesture="Palm", stamp=0, seq=0))  # the tracker may only publish odometry
        report = await reported(status, lambda r: r["total"] >= 1)
        assert report["total"] == 1 and report["by_role"] == {"tracker": 1}
        status.put(K.state(0), RobotState(robot=0, stamp=0, mode="moving", cohesion_step=0, spacing=0.6, waypoint=0, x=0, y=0))
        report = await reported(status, lambda r: r["total"] >= 2)
        # status is read only: its put is denied, and so is telling it of the console's subscription
        # (an egress declare_subscriber: the hub withholds it from a role that may not publish)
        assert report["by_role"]["tracker"] == 1 and report["by_role"]["status"] >= 1, report
        assert report["last"]["role"] == "status"
    finally:
        for b in (own, status, tracker, console):
            await b.close()


def plain_client(endpoint: str, tls: dict | None = None) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    if tls is not None:
        conf.insert_json5("transport/link/tls", json.dumps(tls))
    return conf


async def test_a_client_without_a_certificate_or_with_another_authority_cannot_connect(key_folders, hub):
    tb, outsider = key_folders
    with pytest.raises(ConnectionError, match="cannot connect to .*: nothing there accepted the connection"):
        ZenohBus(plain_client(hub.endpoint, {"root_ca_certificate": str(tb / "ca.crt")}))  # trusts the hub, shows nothing
    with pytest.raises(ConnectionError, match="cannot connect to .*: nothing there accepted the connection"):
        session(outsider, "robot-1", hub)  # a well-formed robot-1 certificate, of another authority
    ok = session(tb, "robot-1", hub)  # the control: the testbed's own robot-1 connects
    await ok.close()


async def test_plain_tcp_to_the_secure_hub_is_refused(hub):
    with pytest.raises(ConnectionError, match="cannot connect to .*: nothing there accepted the connection"):
        ZenohBus(plain_client(hub.endpoint.replace("tls/", "tcp/")))


async def test_a_rogue_peer_cannot_reach_the_robots_around_the_hub(key_folders, hub):
    """Trap 2: a peer links to other peers directly, around the hub. The robots are clients and
    listen nowhere, so a rogue peer (even one holding robot-1's key, listening on its own port)
    reaches them only through the hub, which denies it."""
    tb = key_folders[0]
    robot0 = session(tb, "robot-0", hub)
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "true")
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{free_port()}"]))
    conf.insert_json5("connect/endpoints", json.dumps([hub.endpoint]))
    conf.insert_json5("transport/link/tls", json.dumps({
        "root_ca_certificate": str(tb / "ca.crt"), "connect_private_key": str(tb / "robot-1.key"),
        "connect_certificate": str(tb / "robot-1.crt"), "enable_mtls": True}))
    rogue = ZenohBus(conf)
    try:
        inbox = Heard(robot0.subscribe({K.gesture: GestureEvent, K.odom(0): Odom, K.cmd_vel(0): CmdVel}))
        await until(rogue.session.info.routers_zid, 10, "the rogue peer at the hub")
        # robot 0's subscriptions at the hub: a world session's odometry reaches it
        world = session(tb, "world", hub)
        try:
            await reached(world, robot0, key=K.odom(0), payload=probe(Odom, robot=0, x=0.5, y=0.5, theta=0.0))
        finally:
            await world.close()
        for i in range(5):
            rogue.put(K.gesture, GestureEvent(gesture="Peace", stamp=i, seq=i))
            rogue.put(K.odom(0), Odom(robot=0, stamp=i, x=1.0, y=1.0, theta=0.0))
        # every put reached the hub and was denied there: none can come later
        await until(lambda: hub.denials.by_role["robot-1"] >= 10, 10, "the rogue's ten puts denied")
        assert inbox() == []
    finally:
        await rogue.close()
        await robot0.close()


# -- the counter on its own: lines as zenoh 1.10.2 writes them -----------------------------------
ZID_R1, ZID_W = "5bb638278b7a1a64926f1f909bddb4ee", "6b27bbafb35deab8132e8dd806e1d5b6"
PRE = "\x1b[2m2026-12-13T01:28:59.346787Z\x1b[0m \x1b[35mTRACE\x1b[0m rx-1 ThreadId(09) \x1b[2mzenoh::net::routing::interceptor::access_control\x1b[0m\x1b[2m:\x1b[0m "
SUBJ = f"{ZID_R1} on Interface(lo)+CertCommonName(robot-1)+Transport(Tls)+{ZID_R1}"
TABLE = [f"{SUBJ} is {v} to {m} on hsi/robot/0/cmd_vel" for v, m in [
    ("unauthorized", "Query (ingress)"), ("unauthorized", "Reply (ingress)"), ("unauthorized", "Put (ingress)"),
    ("unauthorized", "Delete (ingress)"), ("unauthorized", "Declare/Undeclare Subscriber (ingress)"),
    ("unauthorized", "Declare/Undeclare Queryable (ingress)"), ("unauthorized", "Declare/Undeclare Liveliness Token (ingress)"),
    ("unauthorized", "Liveliness Query (ingress)"), ("unauthorized", "Declare Liveliness Subscriber (ingress)")]]


def feed(counter, lines):
    return [counter.feed((PRE + line + "\n").encode()) for line in lines]


def test_a_permission_table_is_not_a_denial_but_each_cached_refusal_is():
    c = DenialCounter()
    got = feed(c, ["ACL (ingress): caching permissions for `hsi/robot/0/cmd_vel` ...", *TABLE,
                   f"Using cached result: {ZID_R1} is unauthorized to Put (ingress) on hsi/robot/0/cmd_vel",
                   f"Using cached result: {ZID_R1} is authorized to Put (ingress) on hsi/robot/1/cmd_vel",
                   f"Using cached result: {ZID_R1} is unauthorized to Put (ingress) on hsi/robot/0/cmd_vel",
                   f"{ZID_W} on Interface(lo)+CertCommonName(world)+Transport(Tls)+{ZID_W} is unauthorized to Declare Subscriber (ingress) on hsi/**"])
    assert c.total == 3 and c.by_role == {"robot-1": 2, "world": 1}
    assert [d.key for d in got if d] == ["hsi/robot/0/cmd_vel", "hsi/robot/0/cmd_vel", "hsi/**"]


def test_denials_are_logged_at_a_bounded_rate(caplog):
    now = [0.0]
    c = DenialCounter(log_every_s=2.0, clock=lambda: now[0])
    with caplog.at_level("WARNING", logger="hsi.hub"):
        feed(c, [SUBJ + " is unauthorized to Declare Subscriber (ingress) on hsi/x"])
        for k in range(100):
            now[0] = k * 0.05  # 100 denials over 5 s
            feed(c, [f"Using cached result: {ZID_R1} is unauthorized to Put (ingress) on hsi/gesture"])
    lines = [r.getMessage() for r in caplog.records]
    assert c.total == 101 and len(lines) == 3  # at 0, 2 and 4 s
    assert all("robot-1" in line for line in lines) and "40 more" in lines[1]


def test_the_counter_stays_bounded_under_random_keys():
    c = DenialCounter()
    feed(c, [SUBJ + " is unauthorized to Declare Subscriber (ingress) on hsi/x"])
    feed(c, [f"Using cached result: {ZID_R1} is unauthorized to Put (ingress) on hsi/junk/{k}" for k in range(5000)])
    assert c.total == 5001 and len(c.kinds) == DenialCounter.MAX_KINDS


async def test_the_console_may_stop_the_robots_but_not_start_them(key_folders, hub):
    """The console's one right: ``hsi/estop``, on which every robot stops; its Resume
    (``hsi/resume``) and any gesture are denied."""
    tb = key_folders[0]
    robot0, console = session(tb, "robot-0", hub), session(tb, "console", hub)
    try:
        at_robot = Heard(robot0.subscribe({K.gesture: GestureEvent, K.estop: Override, K.resume: Override}))
        console.subscribe({"hsi/**": lambda key, payload: payload})
        await reached(console, robot0, key=K.estop, payload=probe(Override, seq=0, source="probe"))
        console.put(K.estop, Override(stamp=1.0, seq=0, source="console"))
        console.put(K.resume, Override(stamp=1.0, seq=1, source="console"))
        console.put(K.gesture, GestureEvent(gesture="Peace", stamp=1.0, seq=2, source="console"))
        # the estop arrives; the Resume and the Peace were denied at the hub (counted): they cannot come later
        await until(lambda: at_robot() and hub.denials.by_role["console"] >= 2, 10, "the estop delivered, the Resume and the Peace denied")
        assert [key for key, _ in at_robot()] == [K.estop]
        assert hub.denials.by_role["console"] >= 2 and hub.denials.snapshot()["last"]["key"] == K.gesture
        # and it serves what it gave, which a robot that restarts asks for (`hsi.swarm.override_log`)
        console.serve(K.override_log, OverrideLog([("stop", Override(stamp=1.0, seq=0, source="console"))]).encode)
        replies = []
        async with asyncio.timeout(10):
            while not replies:  # (until the queryable has reached the hub)
                replies = await robot0.query(K.override_log, timeout_s=1.0)
        told, bad = OverrideLog.from_replies(replies)
        assert bad == 0 and [(kind, o.source) for kind, o in told.in_order()] == [("stop", "console")]
    finally:
        await robot0.close()
        await console.close()
