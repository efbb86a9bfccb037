"""The overhead-camera node: frames -> ArUco markers -> each robot's `Odom` on the bus.

`run_tracker` takes frames from a source at ``rate_hz`` (or as fast as a live camera delivers,
``rate_hz=None``), detects the robots' markers and publishes one `Odom` per robot seen on
``keys.odom(robot)``. ``stamp`` is the clock's time when the frame arrived; ``x``, ``y``
(m) and ``theta`` (rad) come from the marker; ``v`` (m/s) and ``omega`` (rad/s) are finite
differences against the same robot's previous sighting when that is at most ``max_gap_s``
old (0 otherwise). A robot not seen in a frame gets no message for it, so its agent's
odometry goes stale, which is what it should see.

A frame that cannot be read or is not an image is skipped and counted (`TrackerStats`), never
fatal. Reading and detection block (disk, USB, ~10 ms of OpenCV), so they run in a worker
thread; the event loop only paces and publishes.
"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

from hsi.clock import Clock
from hsi.messages import Odom
from hsi.tracker.aruco import DetectionStats, FrameError, MarkerPose, MarkerTracker
from hsi.tracker.calibration import Calibration
from hsi.sources import Frame
from hsi.geometry import wrap
from hsi.transport import Bus, Keys

log = logging.getLogger("hsi.tracker")

@dataclass
class TrackerStats:
    frames: int = 0  # frames taken from the source, readable or not
    skipped: int = 0  # unreadable or malformed frames
    published: int = 0  # Odom messages put on the bus
    late: int = 0  # frames whose reading and detection overran the period
    detection: DetectionStats = field(default_factory=DetectionStats)

    def as_dict(self) -> dict:
        return {"frames": self.frames, "skipped": self.skipped, "published": self.published,
                "late": self.late, **self.detection.as_dict()}


class _Motion:
    """Forward speed and turn rate from consecutive sightings of each robot."""

    def __init__(self, max_gap_s: float) -> None:
        self.max_gap_s = max_gap_s
        self._last: dict[int, tuple[float, MarkerPose]] = {}

    def odom(self, pose: MarkerPose, stamp: float) -> Odom:
        v = omega = 0.0
        prev = self._last.get(pose.robot)
        if prev is not None and 0 < stamp - prev[0] <= self.max_gap_s:
            dt, p = stamp - prev[0], prev[1]
            turn = wrap(pose.theta - p.theta)
            heading = p.theta + turn / 2  # the mean heading over the interval, across +-pi too
            v = ((pose.x - p.x) * math.cos(heading) + (pose.y - p.y) * math.sin(heading)) / dt
            omega = turn / dt
        self._last[pose.robot] = (stamp, pose)
        return pose.odom(stamp, v=v, omega=omega)


_END = Frame(None, float("nan"))  # the source has ended


async def run_tracker(
    bus: Bus,
    keys: Keys,
    source: Iterable[Frame],
    calib: Calibration,
    clock: Clock,
    *,
    rate_hz: float | None = 10.0,
    max_frames: int | None = None,
    duration_s: float | None = None,
    max_gap_s: float = 1.0,
) -> TrackerStats:
    """Track until the source ends, ``max_frames`` frames were taken or ``duration_s`` passed
    on ``clock``; returns the counts. ``source`` is an iterable of `hsi.sources.Frame`s (one
    with ``image=None`` could not be read: counted and skipped), e.g. `hsi.sources.open_source`."""
    if rate_hz is not None and not rate_hz > 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    tracker = MarkerTracker(calib)
    stats = TrackerStats(detection=tracker.stats)
    motion = _Motion(max_gap_s)
    frames = iter(source)
    period = None if rate_hz is None else 1.0 / rate_hz

    def work() -> tuple[Frame, float, dict[int, MarkerPose] | str]:  # in a worker thread
        frame = next(frames, _END)
        stamp = clock.now()
        if frame is _END:
            return _END, stamp, {}
        if frame.image is None:
            return frame, stamp, "unreadable frame"
        try:
            return frame, stamp, tracker.detect(frame.image)
        except FrameError as e:
            return frame, stamp, str(e)

    t0 = clock.now()
    tick = 0
    while max_frames is None or stats.frames < max_frames:
        if duration_s is not None and clock.now() - t0 >= duration_s:
            break
        frame, stamp, result = await asyncio.to_thread(work)
        if frame is _END:
            break
        stats.frames += 1
        if isinstance(result, str):
            if not stats.skipped:
                log.warning("skipped frame %d: %s (further skips are only counted)", stats.frames, result)
            stats.skipped += 1
        else:
            for _, pose in sorted(result.items()):
                bus.put(keys.odom(pose.robot), motion.odom(pose, stamp))
                stats.published += 1
        if period is None:
            await asyncio.sleep(0)
            continue
        tick += 1
        due = t0 + tick * period
        if clock.now() > due + period:  # overran by more than a period: drop the missed ticks
            stats.late += 1
            tick = math.ceil((clock.now() - t0) / period)
            due = t0 + tick * period
        await clock.sleep_until(due)
    return stats
