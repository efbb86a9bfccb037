"""The bus contract, run against both transports."""

import asyncio

import pytest

from hsi.messages import CmdVel, GestureEvent, Odom
from hsi.transport import Keys
from tests.waiting import reached, until

K = Keys()


async def receive(inbox, n, timeout=3.0):
    out = []
    async with asyncio.timeout(timeout):
        while len(out) < n:
            out.append(await inbox.get())
    return out


def odom(i, x=1.0):
    return Odom(robot=i, stamp=0.5, x=x, y=2.0, theta=0.1)


async def test_a_message_crosses_between_two_components(network):
    async with network() as open_bus:
        a, b = open_bus(), open_bus()
        inbox = b.subscribe({K.odom(0): Odom})
        await reached(a, b)
        a.put(K.odom(0), odom(0))
        [(key, msg)] = await receive(inbox, 1)
        assert key == "hsi/robot/0/odom" and msg == odom(0)


async def test_wildcards_match_like_zenoh(network):
    async with network() as open_bus:
        a, b = open_bus(), open_bus()
        one = b.subscribe({"hsi/robot/*/odom": Odom})
        every = b.subscribe({"hsi/**": Odom})
        await reached(a, b)
        for i in (0, 7, 12):
            a.put(K.odom(i), odom(i))
        a.put("other/robot/1/odom", odom(1))
        a.put(K.odom(99), odom(99))  # last: once it is in, what came before it from `a` is in too
        got = await receive(one, 4)
        assert [m.robot for _, m in got] == [0, 7, 12, 99]
        got_all = await receive(every, 4)
        assert [m.robot for _, m in got_all] == [0, 7, 12, 99]  # nothing from outside the prefix
        assert one.pending() == 0 and every.pending() == 0


async def test_fan_out_to_every_subscriber(network):
    async with network() as open_bus:
        pub, subs = open_bus(), [open_bus() for _ in range(3)]
        inboxes = [sub.subscribe({K.gesture: GestureEvent}) for sub in subs]
        for sub in subs:
            await reached(pub, sub)
        pub.put(K.gesture, GestureEvent(gesture="Palm", stamp=1.0, seq=0))
        for inbox in inboxes:
            [(_, msg)] = await receive(inbox, 1)
            assert msg.gesture == "Palm"


@pytest.mark.parametrize(
    "payload",
    [b"not json", b'{"robot": 0}', b'{"robot": -1, "stamp": 0, "v": 0, "omega": 0}',
     b'{"robot": 0, "stamp": 0, "v": 0, "omega": 0, "extra": 1}', b'{"robot": 0, "stamp": 0, "v": "fast", "omega": 0}'],
)
async def test_a_malformed_payload_is_dropped_and_counted(network, payload):
    async with network() as open_bus:
        a, b = open_bus(), open_bus()
        inbox = b.subscribe({K.cmd_vel(0): CmdVel})
        await reached(a, b)
        a.put_bytes(K.cmd_vel(0), payload)
        good = CmdVel(robot=0, stamp=1.0, v=0.1, omega=0.0)
        a.put(K.cmd_vel(0), good)
        [(_, msg)] = await receive(inbox, 1)
        assert msg == good
        assert b.stats.invalid[K.cmd_vel(0)] == 1


async def test_a_full_inbox_drops_the_oldest(network):
    async with network() as open_bus:
        a, b = open_bus(), open_bus()
        inbox = b.subscribe({K.odom(0): Odom}, maxsize=3)
        await reached(a, b)
        for x in range(6):
            a.put(K.odom(0), odom(0, x=float(x)))
        # all six in: three kept, three dropped (and counted)
        await until(lambda: inbox.pending() + b.stats.overflow[K.odom(0)] >= 6, 10, "six odometry messages in")
        got = [m.x for _, m in await receive(inbox, 3)]
        assert got == [3.0, 4.0, 5.0]
        assert b.stats.overflow[K.odom(0)] == 3


def spy_on_backend(bus) -> list[str]:
    """Keys of every sample the bus's backend hands over, before any inbox sees it."""
    heard: list[str] = []
    real = bus._subscribe
    bus._subscribe = lambda key_expr, deliver: real(
        key_expr, lambda k, p: (heard.append(k) if k.startswith("hsi/") else None, deliver(k, p)))  # (not the probes)
    return heard


async def test_closing_an_inbox_unsubscribes_in_the_backend(network):
    async with network() as open_bus:
        a, b = open_bus(), open_bus()
        heard = spy_on_backend(b)
        closed, kept = b.subscribe({K.odom(0): Odom}), b.subscribe({K.odom(1): Odom})
        await reached(a, b)
        a.put(K.odom(0), odom(0))
        await receive(closed, 1)
        assert heard == [K.odom(0)]
        closed.close()
        await reached(a, b)  # (the closing is on its way too: declared before the probe)
        a.put(K.odom(0), odom(0))
        a.put(K.odom(1), odom(1))
        assert (await receive(kept, 1))[0][0] == K.odom(1)
        assert heard == [K.odom(0), K.odom(1)]  # the backend no longer delivers odom 0 at all


async def test_close_is_idempotent_and_unsubscribes_in_the_backend(network):
    async with network() as open_bus:
        a, b, c = open_bus(), open_bus(), open_bus()
        heard = spy_on_backend(b)
        inbox = b.subscribe({K.odom(0): Odom})
        witness = c.subscribe({K.odom(0): Odom})  # still open: when it has the message, b would have had it
        await reached(a, b)
        await reached(a, c)
        await b.close()
        await b.close()
        a.put(K.odom(0), odom(0))
        await receive(witness, 1)
        assert heard == [] and inbox.closed and inbox.pending() == 0


async def test_presence_sees_joins_and_leaves(network):
    async with network() as open_bus:
        a, b, watcher = open_bus(), open_bus(), open_bus()
        a.declare_presence("hsi/alive/robot/0")
        seen = watcher.watch_presence("hsi/alive/robot/*")
        [(_, first)] = await receive(seen, 1)  # already there: reported on watching
        assert first.key == "hsi/alive/robot/0" and first.alive
        undeclare = b.declare_presence("hsi/alive/robot/1")
        [(_, joined)] = await receive(seen, 1)
        assert joined.key == "hsi/alive/robot/1" and joined.alive
        undeclare()
        [(_, left)] = await receive(seen, 1)
        assert left.key == "hsi/alive/robot/1" and not left.alive
        await a.close()  # closing the bus withdraws its tokens
        [(_, gone)] = await receive(seen, 1)
        assert gone.key == "hsi/alive/robot/0" and not gone.alive


async def test_queries_reach_the_queryable(network):
    async with network() as open_bus:
        server, client = open_bus(), open_bus()
        log = [b"first"]
        server.serve("hsi/gesture/log", lambda: b"|".join(log))
        replies = []
        async with asyncio.timeout(10):
            while not replies:  # until the queryable has reached the router
                replies = await client.query("hsi/gesture/log", timeout_s=1.0)
        assert replies == [b"first"]
        log.append(b"second")  # the answer is made when asked
        assert await client.query("hsi/gesture/log", timeout_s=1.0) == [b"first|second"]
        assert await client.query("hsi/nobody/home", timeout_s=0.3) == []
        server.serve("hsi/gesture/quiet", lambda: None)  # a queryable with nothing to say answers nothing
        assert await client.query("hsi/gesture/*", timeout_s=1.0) == [b"first|second"]


async def test_injected_delay_and_loss(network):
    from hsi.clock import WallClock
    from hsi.transport.base import Faults

    async with network() as open_bus:
        a, slow, lossy = open_bus(), open_bus(), open_bus()
        slow.inject(Faults(WallClock(), delay_s=0.3))
        lossy.inject(Faults(WallClock(), loss=0.5, seed=1))
        late = slow.subscribe({K.odom(0): Odom})
        some = lossy.subscribe({K.odom(0): Odom}, maxsize=1000)
        # the probes go through a subscription made without faults: a probe put before its route
        # exists is dropped by zenoh unseen, so a lossy probe could be neither lost nor kept
        lossy.inject(Faults(WallClock()))
        await reached(a, slow)
        await reached(a, lossy)
        loop = asyncio.get_running_loop()
        sent = loop.time()
        for i in range(200):  # in bursts of 20: zenoh drops what overflows its queue at once (its
            a.put(K.odom(0), odom(0, x=float(i)))  # congestion control), which no count here would see
            if i % 20 == 19:
                await asyncio.sleep(0.005)
        await receive(late, 1, timeout=2.0)
        assert loop.time() - sent >= 0.29
        await until(lambda: lossy.stats.lost + some.pending() >= 200, 10,
                    "every message through the lossy bus, lost or kept")
        got = some.pending()
        assert lossy.stats.lost + got == 200 and 60 < got < 140


async def test_get_with_a_timeout(network):
    async with network() as open_bus:
        a, b = open_bus(), open_bus()
        inbox = b.subscribe({K.odom(0): Odom})
        await reached(a, b)
        loop = asyncio.get_running_loop()
        t = loop.time()
        with pytest.raises(TimeoutError):
            await inbox.get(timeout_s=0.2)
        assert 0.19 <= loop.time() - t < 1.0
        a.put(K.odom(0), odom(0))
        _, msg = await inbox.get(timeout_s=2.0)
        assert msg == odom(0)
