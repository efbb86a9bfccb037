"""The live operator: a camera or a recording, through the eyes, onto the bus.

Frames are read and classified on a worker thread (a blocking ``cv2.VideoCapture.read`` and
a few milliseconds of CNN must not stall the event loop); events are published from the loop.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
import uuid
from hsi.messages import GestureEvent
from hsi.operator.feedback import EyesFeed
from hsi.sources import FrameSource
from hsi.swarm.gesture_log import GestureLog
from hsi.transport import Bus, Keys
from hsi.vision.eyes import Detection, FrameEyes

log = logging.getLogger("hsi.operator")


async def run_live_operator(
    bus: Bus, keys: Keys, frames: FrameSource, eyes: FrameEyes, *, pace: bool | None = None, frame_timeout_s: float = 5.0,
    grammar: dict | None = None,
) -> int:
    """Publishes what the eyes see in ``frames`` (`hsi.sources`) until the source ends; returns
    the number of events. Frames that could not be read are skipped (and counted in the log).

    A recording (``pace``, default: any source that is not a camera) is played at its own speed,
    as if a person were in front of the camera. A source that yields nothing for
    ``frame_timeout_s`` is taken as ended. ``grammar`` (``{"digest", "name"}``): the grammar it
    commands with, served on ``hsi/grammar``.
    """
    source, seq, shown = uuid.uuid4().hex[:12], 0, GestureLog()
    bus.declare_presence(keys.alive("operator"))
    bus.serve(keys.gesture_log, shown.encode)
    if grammar is not None:
        bus.serve(keys.grammar, lambda: json.dumps(grammar).encode())
    pace = not frames.is_camera if pace is None else pace
    it = iter(frames)
    t0 = time.time()

    unreadable = 0
    feed = EyesFeed(bus, keys)  # what the eyes see, while a console is up

    def next_events() -> tuple[float, list[Detection]] | None:  # on a worker thread
        nonlocal unreadable
        frame = next(it, None)
        if frame is None:
            return None
        if frame.image is None:  # a camera hiccup or a broken file
            unreadable += 1
            return frame.t, []
        return frame.t, eyes.see_frame(frame.image, frame.t)

    while True:
        try:
            item = await asyncio.wait_for(asyncio.to_thread(next_events), frame_timeout_s)
        except TimeoutError:
            log.warning("no frame for %.0f s: stopping", frame_timeout_s)
            break
        if item is None:
            break
        t, dets = item
        if pace:
            await asyncio.sleep(max(0.0, t0 + t - time.time()))
        for det in dets:
            event = GestureEvent(gesture=det.gesture, stamp=t0 + det.t, seq=seq, confidence=det.confidence, source=source)
            shown.add(event)
            bus.put(keys.gesture, event)
            log.info("gesture %s (%.2f)", det.gesture, det.confidence)
            seq += 1
        feed.tick(eyes, t0 + t)
    feed.close()
    if unreadable:
        log.warning("skipped %d frames that could not be read", unreadable)
    return seq
