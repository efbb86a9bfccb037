"""Onboard perception's moving parts: each robot's own eyes, and in simulation the cameras.

    operator ──hsi/operator/hand (what the hand shows)──> cameras ──hsi/robot/<i>/camera──> eyes i
    eyes i (classifier + filter) ──sightings──> agent i ──hsi/robot/<i>/vote──> every agent

- `run_cameras`, simulation only: every robot's camera. It knows where the robots are (their
  odometry), where the operator stands and what the hand shows; at the cameras' frame rate it
  draws the hand once (rendered, or real silhouettes) and each robot's view of it
  (`hsi.vision.view`: range, field of view, occlusion by other robots, foreshortening, its own
  seeded noise), a JPEG per robot, or an empty frame when the hand is not in sight.
- `run_eyes`: one robot's eyes, in its own process on a Raspberry Pi (a camera) or beside its
  agent in simulation (the frames above): the exported classifier on onnxruntime (no torch)
  and the temporal filter; each gesture the filter emits is a sighting for the agent
  (`hsi.swarm.agent.Eyesight`).
- `run_stuck_eyes`: a broken camera (``--faulty``): it says Fist, again and again.
"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass, field
from typing import Callable

import cv2
import numpy as np

from hsi.clock import Clock
from hsi.config import Place, WorldConfig
from hsi.messages import CameraFrame, HandShown, Odom
from hsi.sources import FrameSource
from hsi.swarm.agent import Eyesight
from hsi.swarm.faults import STUCK_EVERY_S, STUCK_GESTURE
from hsi.transport import Bus, Keys
from hsi.vision.config import FilterConfig, ViewConfig
from hsi.vision.eyes import VisionEyes
from hsi.vision.view import ROBOT_CAMERA, seen_frame, sights

log = logging.getLogger("hsi.onboard")

Drawing = Callable[[str, float], np.ndarray]
"""What the hand looks like: (gesture shown, t) -> the canonical greyscale silhouette frame."""


@dataclass(frozen=True)
class OnboardOptions:
    """What a simulated run with ``--perception onboard`` needs beyond the world's config."""

    hand: Callable[[int], Drawing]
    """The hand's drawing for a seed: rendered (`hsi.vision.render.Hand`) or real silhouettes (`FrameBank`)."""
    eyes: Callable[[int], VisionEyes]
    """A robot's eyes, by robot id (the classifier may be shared: each has its own filter)."""
    faulty: dict[int, str] = field(default_factory=dict)
    """Robot id -> injected fault (`hsi.swarm.faults`)."""
    view: ViewConfig = ROBOT_CAMERA
    label: str = "rendered frames"


def view_config(cfg: WorldConfig, base: ViewConfig = ROBOT_CAMERA) -> ViewConfig:
    """The robots' camera for a world: ``base`` with the robots' radius as the occluders' and
    the world's camera noise (`PerceptionConfig.camera_noise`, ``camera_roll_deg``)."""
    p = cfg.perception
    return base.model_copy(update={"occluder_radius_m": cfg.robot.radius, "noise": p.camera_noise,
                                   "roll_deg": p.camera_roll_deg, "hand_height_m": cfg.operator_place.hand_height_m})


def encode(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])
    return buf.tobytes() if ok else b""


def decode(frame: CameraFrame) -> np.ndarray:
    """A camera frame's pixels (black for an empty one, or one that does not decode)."""
    if frame.jpeg:
        img = cv2.imdecode(np.frombuffer(frame.jpeg, np.uint8), cv2.IMREAD_GRAYSCALE)
        if img is not None:
            return img
    return np.zeros((frame.height, frame.width), np.uint8)


async def run_cameras(bus: Bus, keys: Keys, clock: Clock, cfg: WorldConfig, draw: Drawing, *, view: ViewConfig,
                      seed: int = 0) -> None:
    """Every simulated robot's camera, until cancelled (see the module docstring)."""
    n = cfg.swarm.count
    inbox = bus.subscribe({keys.odom("*"): Odom, keys.hand: HandShown}, maxsize=8 * n + 64)
    poses = np.full((n, 3), np.nan)
    rngs = [np.random.default_rng((seed, 7, i)) for i in range(n)]
    place: Place = cfg.operator_place
    shown, hand_xy, facing = "None", (place.x, place.y), math.radians(place.facing_deg)
    period, k, t0 = 1.0 / cfg.perception.camera_fps, 0, clock.now()
    try:
        while True:
            t = t0 + k * period
            await clock.sleep_until(t)
            k += 1
            while (item := inbox.get_nowait()) is not None:
                key, msg = item
                if isinstance(msg, HandShown):
                    shown, hand_xy, facing = msg.gesture, (msg.x, msg.y), msg.facing
                elif 0 <= msg.robot < n and keys.robot_of(key) == msg.robot:
                    poses[msg.robot] = (msg.x, msg.y, msg.theta)
            known = np.flatnonzero(~np.isnan(poses[:, 0]))
            if not len(known):
                continue
            canonical = draw(shown, t)
            for i, s in zip(known.tolist(), sights(hand_xy, facing, poses[known], view)):
                img = seen_frame(canonical, s, rngs[i], view)
                bus.put(keys.camera(i), CameraFrame(robot=i, stamp=t, width=view.width, height=view.height,
                                                    jpeg=encode(img) if s.visible else b"", seen=s.reason))
    finally:
        inbox.close()


async def run_eyes(bus: Bus, keys: Keys, robot: int, eyes: VisionEyes, sight: Eyesight, *,
                   source: FrameSource | None = None, clock: Clock | None = None) -> None:
    """One robot's eyes, until cancelled: frames from its simulated camera (``hsi/robot/<id>/camera``)
    or from ``source`` (a real camera), each through the classifier and the filter; every
    gesture emitted goes to the agent (``sight``)."""
    if source is not None:  # a real camera: frames on a worker thread, stamped on the robot's clock
        it = iter(source)
        while True:
            frame = await asyncio.to_thread(next, it, None)
            if frame is None:
                log.warning("robot %d: the camera ended", robot)
                return
            if frame.image is None:
                continue  # a camera hiccup
            t = clock.now() if clock is not None else frame.t
            for d in eyes.see_frame(frame.image, t):
                sight.seen(d.gesture, d.t, d.confidence)
    inbox = bus.subscribe({keys.camera(robot): CameraFrame}, maxsize=32)
    try:
        async for key, frame in inbox:
            if frame.robot != robot:
                bus.stats.invalid[key] += 1
                continue
            for d in eyes.see_frame(decode(frame), frame.stamp):
                sight.seen(d.gesture, d.t, d.confidence)
    finally:
        inbox.close()


async def run_stuck_eyes(clock: Clock, sight: Eyesight) -> None:
    """A broken camera: it says `STUCK_GESTURE` every `STUCK_EVERY_S`, whatever the hand shows."""
    while True:
        sight.seen(STUCK_GESTURE, clock.now(), 1.0)
        await clock.sleep_until(clock.now() + STUCK_EVERY_S)


def robot_filter(fps: float, base: FilterConfig = FilterConfig()) -> FilterConfig:
    """The temporal filter for a camera of ``fps`` frames/s: ``base``'s windows (counted in
    frames, chosen at 30 frames/s) scaled to the same durations, each window at least 2 frames
    and its votes the same share of it."""
    k = fps / 30.0

    def frames(n: int) -> int:
        return max(2, math.ceil(n * k - 1e-9))

    def votes(v: int, n: int) -> int:
        return max(1, min(frames(n), round(v * frames(n) / n + 0.25)))

    return base.model_copy(update={
        "window": frames(base.window), "min_votes": votes(base.min_votes, base.window),
        "switch_window": frames(base.switch_window), "switch_votes": votes(base.switch_votes, base.switch_window),
        "release_window": frames(base.release_window), "release_votes": votes(base.release_votes, base.release_window)})


def onboard_weights():
    """What a robot recognises with: the shipped classifier exported for onnxruntime (`hsi export`)."""
    from hsi.vision.weights_path import DEFAULT_ONNX

    return DEFAULT_ONNX


def onboard_options(cfg: WorldConfig, *, frames: str | None = None, weights: str | None = None, faulty: int = 0,
                    seed: int = 0) -> OnboardOptions:
    """The options of a simulated onboard run: the hand rendered, or real silhouettes from
    ``frames``; every robot's eyes on one shared ONNX classifier (``weights``, default the shipped
    one; each robot its own filter); ``faulty`` robots drawn by the seed (`hsi.swarm.faults`).
    `ValueError` (one line) on a bad folder, weights file or count."""
    from hsi.swarm.faults import faulty_robots
    from hsi.vision.eyes import FrameBank
    from hsi.vision.loader import load_classifier
    from hsi.vision.render import Hand

    path = weights or onboard_weights()
    clf = load_classifier(path, threads=1)
    fps = cfg.perception.camera_fps
    if frames is not None:
        bank_of = lambda s: FrameBank.from_folder(frames, seed=s, pre=clf.preprocess_cfg).frame  # noqa: E731
        bank_of(seed)  # a bad folder fails here, before anything runs
        hand, label = bank_of, f"real frames from {frames}"
    else:
        hand, label = (lambda s: Hand(s).frame), "rendered frames"
    return OnboardOptions(hand=hand, eyes=lambda i: VisionEyes(clf, fps=fps, seed=seed * 1000 + i, filter_cfg=robot_filter(fps)),
                          faulty=faulty_robots(cfg.swarm.count, faulty, seed), label=f"onboard, {label}")
