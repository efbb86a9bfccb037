"""``hsi robot``: one robot agent, the process for a Raspberry Pi (no torch; with onboard
perception its own camera, read on onnxruntime by the exported silhouette classifier or the
hand-landmark recognizer)."""

from __future__ import annotations

from hsi.clock import WallClock
from hsi.config import AgentParams, ConfigError, Recognizer, Ros2Config, TransportConfig
from hsi.nodes.common import node_bus, ros2_wire
from hsi.security.keys import robot_role
from hsi.swarm.agent import run_agent
from hsi.swarm.plausible import Limits
from hsi.transport import Keys
from hsi.transport.wire import NativeWire, SplitWire, Wire


async def robot_node(params: AgentParams, net: TransportConfig, *, ros2: Ros2Config | None = None,
                     ros2_odom: bool = False, seed: int = 0, limits: Limits | None = None, eyes: str = "bus",
                     weights: str | None = None, recognizer: Recognizer | None = None, tracking: bool = True) -> None:
    """One robot agent, until cancelled. With ``ros2`` its commands go to a ROS 2 base
    (``tb3_N/cmd_vel``); it steers by the overhead tracker's odometry on our keys, or with
    ``ros2_odom`` by the robot's own ``tb3_N/odom`` (wheel odometry in its own frame).
    ``limits``: what its odometry may plausibly say (`hsi.swarm.plausible.Limits.from_world`).

    With onboard perception (``params.perception``) it also runs its own eyes: ``eyes`` a frame
    source (``camera:0``, ``video:FILE``; `hsi.sources`) or ``bus`` (the frames of its simulated
    camera on ``hsi/robot/<id>/camera``), through ``recognizer`` (None: landmarks for a camera or a
    colour video, silhouettes otherwise; `hsi.vision.recognizer.default_recognizer`) and its
    ``weights`` (default: the shipped ones); ``tracking``: landmarks from frame to frame."""
    clock, keys = WallClock(), Keys(net.prefix)
    wire: Wire | None = None
    if ros2 is not None:
        ros = ros2_wire(ros2)
        wire = ros if ros2_odom else SplitWire(odom=NativeWire(keys), cmd_vel=ros)
    source, own = None, None
    if params.perception.mode == "onboard":  # a bad camera, video or model: one line, before any session opens
        from hsi.nodes.onboard import robot_eyes
        from hsi.vision.recognizer import default_recognizer

        if eyes != "bus":
            from hsi.sources import open_source

            source = open_source(eyes)
        fps = source.fps if source is not None and not source.is_camera else params.perception.camera_fps  # (a video: its own)
        try:
            own = robot_eyes(fps, recognizer=recognizer or default_recognizer(source), weights=weights, seed=seed, tracking=tracking)
        except ValueError as e:
            if source is not None:
                source.close()
            raise ConfigError(str(e).splitlines()[0]) from None
    bus = await node_bus(net, hub=False, clock=clock, seed=seed, role=robot_role(params.robot))
    try:
        if params.perception.mode != "onboard":
            await run_agent(bus, keys, params, clock, wire=wire or NativeWire(keys), limits=limits,
                            check_grammar=net.secure is not None)
            return
        import asyncio

        from hsi.nodes.onboard import run_eyes
        from hsi.swarm.agent import Eyesight

        sight = Eyesight()
        async with asyncio.TaskGroup() as tg:
            tg.create_task(run_agent(bus, keys, params, clock, wire=wire or NativeWire(keys), limits=limits, eyesight=sight,
                                     check_grammar=net.secure is not None),
                           name=f"agent-{params.robot}")
            tg.create_task(run_eyes(bus, keys, params.robot, own, sight, source=source, clock=clock), name=f"eyes-{params.robot}")
    finally:
        if source is not None:
            source.close()
        await bus.close()
