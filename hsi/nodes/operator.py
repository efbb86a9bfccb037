"""``hsi operator``: the gesture node, scripted or on a camera or a recording."""

from __future__ import annotations

from hsi.clock import WallClock
from hsi.config import Recognizer, TransportConfig, WorldConfig
from hsi.nodes.common import node_bus, wait_for_robots
from hsi.operator.live import run_live_operator
from hsi.operator.plan import parse_plan
from hsi.operator.scripted import run_scripted_operator
from hsi.sources import FrameSource
from hsi.swarm.plausible import Limits
from hsi.transport import Keys
from hsi.vision.eyes import Eyes, FrameEyes


async def operator_node(cfg: WorldConfig, net: TransportConfig, eyes: Eyes, *, seed: int = 0) -> None:
    """The scripted gesture node: watches the robots' odometry, runs the plan, then keeps
    serving its gesture log to robots that join late, until cancelled. With onboard perception
    it only shows the hand (``hsi/operator/hand``): the robots' cameras see it (`hsi world`)."""
    clock, keys = WallClock(), Keys(net.prefix)
    bus = await node_bus(net, hub=False, clock=clock, seed=seed, role="operator")
    try:
        await wait_for_robots(bus, keys, cfg.swarm.count, 60.0)
        await run_scripted_operator(bus, keys, clock, parse_plan(cfg.plan, horizon_s=cfg.time_limit_s, grammar=cfg.grammar), eyes, cfg.operator, robots=cfg.swarm.count,
                                    limits=Limits.from_world(cfg), hand_at=cfg.operator_place,
                                    recognise=cfg.perception.mode != "onboard", grammar=grammar_of(cfg))
    finally:
        await bus.close()


def grammar_of(cfg: WorldConfig) -> dict:
    """What an operator serves on ``hsi/grammar``: its grammar's digest and name."""
    return {"digest": cfg.grammar.digest, "name": cfg.grammar.name}


def live_eyes(frames: FrameSource, *, recognizer: Recognizer | None = None, weights: str | None = None,
              silhouette: str = "threshold", tracking: bool = True) -> FrameEyes:
    """The operator's eyes for a camera or a recording (`hsi.vision.eyes.make_eyes`, its filter at
    the source's frame rate): ``recognizer``, or by default landmarks for a live camera or colour
    pictures and silhouettes for greyscale ones (`hsi.vision.recognizer.default_recognizer`);
    background subtraction (``silhouette="background"``) makes silhouettes, so it picks those.
    One-line `ValueError` on a bad model file or combination."""
    from hsi.vision.eyes import make_eyes
    from hsi.vision.recognizer import default_recognizer

    if recognizer is None:
        recognizer = Recognizer.SILHOUETTE if silhouette == "background" else default_recognizer(frames)
    return make_eyes("live", recognizer=recognizer, weights=weights, fps=frames.fps, silhouette=silhouette, tracking=tracking)


async def live_operator_node(frames: FrameSource, eyes: FrameEyes, net: TransportConfig, *, grammar: dict | None = None) -> int:
    """The gesture node on a camera or a recording (`hsi.sources`); returns the number of events
    published when the source ends."""
    bus = await node_bus(net, hub=False, clock=WallClock(), role="operator")
    try:
        return await run_live_operator(bus, Keys(net.prefix), frames, eyes, grammar=grammar)
    finally:
        frames.close()
        await bus.close()
