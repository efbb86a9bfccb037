"""``hsi track``: the overhead ArUco tracker, publishing each robot's odometry."""

from __future__ import annotations

from hsi.clock import WallClock
from hsi.config import TransportConfig
from hsi.sources import FrameSource
from hsi.tracker.calibration import Calibration
from hsi.tracker.node import TrackerStats, run_tracker
from hsi.nodes.common import node_bus
from hsi.transport import Keys


async def tracker_node(frames: FrameSource, calib: Calibration, net: TransportConfig, **limits) -> TrackerStats:
    """The overhead-camera node (`hsi.tracker.node.run_tracker`) with its presence token; returns
    its counts when the source ends or a limit (``rate_hz``, ``max_frames``, ``duration_s``) is
    reached. Releases the source."""
    clock, keys = WallClock(), Keys(net.prefix)
    try:
        bus = await node_bus(net, hub=False, clock=clock, role="tracker")
        try:
            bus.declare_presence(keys.alive("tracker"))
            return await run_tracker(bus, keys, frames, calib, clock, **limits)
        finally:
            await bus.close()
    finally:
        try:
            frames.close()
        except ValueError:  # "generator already executing": a worker thread still blocks in a read,
            pass            # bounded by the read timeout; the capture is released when it returns
