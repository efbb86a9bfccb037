"""Onboard perception's moving parts: each robot's own eyes, and in simulation the cameras.

    operator ──hsi/operator/hand (what the hand shows)──> cameras ──hsi/robot/<i>/camera──> eyes i
    eyes i (classifier + filter) ──sightings──> agent i ──hsi/robot/<i>/vote──> every agent

- `run_cameras`, simulation only: every robot's camera. It knows where the robots are (their
  odometry), where the operator stands and what the hand shows; at the cameras' frame rate it
  draws the hand once (rendered, or real silhouettes) and each robot's view of it
  (`hsi.vision.view`: range, field of view, occlusion by other robots, foreshortening, its own
  seeded noise), a JPEG per robot, or an empty frame when the hand is not in sight.
- `run_eyes`: one robot's eyes (`robot_eyes`), in its own process on a Raspberry Pi (a camera)
  or beside its agent in simulation (the frames above): the exported silhouette classifier, or
  on a real camera the hand-landmark recognizer, on onnxruntime (no torch), and the temporal
  filter scaled to the camera's frame rate; each gesture the filter emits is a sighting for the
  agent (`hsi.swarm.agent.Eyesight`).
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
from hsi.config import OperatorPlace, Recognizer, WorldConfig
from hsi.messages import CameraFrame, HandShown, Odom
from hsi.sources import FrameSource
from hsi.swarm.agent import Eyesight
from hsi.swarm.faults import STUCK_EVERY_S, STUCK_GESTURE
from hsi.transport import Bus, Keys
from hsi.vision.config import ViewConfig
from hsi.vision.eyes import VisionEyes
from hsi.vision.view import ROBOT_CAMERA, seen_frame, sights

log = logging.getLogger("hsi.onboard")

Drawing = Callable[[str, float], np.ndarray]
"""What the hand looks like: (gesture shown, t) -> the canonical greyscale silhouette frame."""


@dataclass(frozen=True)
class OnboardOptions:
    """What a simulated run with ``--perception onboard`` needs beyond the world's config."""

    hand: Callable[[int], Drawing]
    """The hand's drawing for a seed: rendered (`hsi.vision.render.HandRenderer`) or real silhouettes (`FrameBank`)."""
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
    place: OperatorPlace = cfg.operator_place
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
    or from ``source`` (a real camera, or a recording played at its own speed), each through the
    recognizer and the filter; every gesture emitted goes to the agent (``sight``)."""
    if source is not None:
        await _see_source(robot, eyes, sight, source, clock)
        return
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


async def _see_source(robot: int, eyes: VisionEyes, sight: Eyesight, source: FrameSource, clock: Clock | None) -> None:
    """A real camera's frames, read and recognised on a worker thread (a blocking read and tens of
    milliseconds of models must not stall the agent's loop), stamped on the robot's clock when
    read; a recording's stamped at its own time from the start and paced to it."""
    it = iter(source)
    start = clock.now() if clock is not None else 0.0

    def next_events():  # on the worker thread
        frame = next(it, None)
        if frame is None:
            return None
        t = clock.now() if clock is not None and source.is_camera else start + frame.t
        return t, [] if frame.image is None else eyes.see_frame(frame.image, t)  # (no image: a camera hiccup)

    while (item := await asyncio.to_thread(next_events)) is not None:
        t, seen = item
        if clock is not None and not source.is_camera:
            await clock.sleep_until(t)
        for d in seen:
            sight.seen(d.gesture, d.t, d.confidence)
    log.warning("robot %d: the camera ended", robot)


async def run_stuck_eyes(clock: Clock, sight: Eyesight) -> None:
    """A broken camera: it says `STUCK_GESTURE` every `STUCK_EVERY_S`, whatever the hand shows."""
    while True:
        sight.seen(STUCK_GESTURE, clock.now(), 1.0)
        await clock.sleep_until(clock.now() + STUCK_EVERY_S)


def onboard_weights():
    """What a robot recognises silhouettes with: the shipped classifier exported for onnxruntime (`hsi export`)."""
    from hsi.vision.weights_path import DEFAULT_ONNX

    return DEFAULT_ONNX


def robot_eyes(fps: float, *, recognizer: Recognizer = Recognizer.SILHOUETTE, weights: str | None = None, seed: int = 0,
               classifier: object | None = None, tracking: bool = True) -> VisionEyes:
    """One robot's eyes, for a camera of ``fps`` frames/s (`hsi.vision.eyes.make_eyes`: its filter
    scaled to that rate), in ``hsi robot`` and in a simulated onboard run alike: the silhouette
    classifier on onnxruntime (``weights``, default the shipped ``.onnx``; or ``classifier``, one
    already loaded and shared), or the landmark recognizer (``weights``: its classifier, default
    the shipped one). No torch either way."""
    from hsi.vision.eyes import make_eyes

    if recognizer is Recognizer.SILHOUETTE and classifier is None:
        weights = weights or onboard_weights()
        if not str(weights).lower().endswith(".onnx"):
            raise ValueError(f"--weights: a robot reads its silhouette classifier as an .onnx file (hsi export), not {weights}")
    return make_eyes("live", recognizer=recognizer, weights=weights, classifier=classifier, fps=fps, seed=seed,
                     threads=1, tracking=tracking)


def onboard_options(cfg: WorldConfig, *, frames: str | None = None, weights: str | None = None, faulty: int = 0,
                    seed: int = 0) -> OnboardOptions:
    """The options of a simulated onboard run: the hand rendered, or real silhouettes from
    ``frames``; every robot's eyes on one shared ONNX classifier (``weights``, default the shipped
    one; each robot its own filter); ``faulty`` robots drawn by the seed (`hsi.swarm.faults`).
    `ValueError` (one line) on a bad folder, weights file or count."""
    from hsi.swarm.faults import faulty_robots
    from hsi.vision.frame_bank import FrameBank
    from hsi.vision.loader import load_classifier
    from hsi.vision.render import HandRenderer

    clf = load_classifier(weights or onboard_weights(), threads=1)
    fps = cfg.perception.camera_fps
    if frames is not None:
        bank_of = lambda s: FrameBank.from_folder(frames, seed=s, pre=clf.preprocess_cfg).frame  # noqa: E731
        bank_of(seed)  # a bad folder fails here, before anything runs
        hand, label = bank_of, f"real frames from {frames}"
    else:
        hand, label = (lambda s: HandRenderer(s).frame), "rendered frames"
    return OnboardOptions(hand=hand, eyes=lambda i: robot_eyes(fps, classifier=clf, seed=seed * 1000 + i),
                          faulty=faulty_robots(cfg.swarm.count, faulty, seed), label=f"onboard, {label}")
