"""The swarm in Foxglove's schemas: pure functions from what the bus carries (the world's map,
poses, scans, states, the operator's JPEG, events) to `foxglove.messages`, and the topics they go on.

| topic                        | schema                     | what                                                      |
|------------------------------|----------------------------|-----------------------------------------------------------|
| ``/<prefix>/scene``          | `foxglove.SceneUpdate`     | the arena, walls and blocks, the goal; each robot (a body with its heading, its id as text up to `LABELS` robots) and its planned place |
| ``/<prefix>/robot/<id>/laser`` | `foxglove.LaserScan`     | the robot's laser scan, in frame ``robot_<id>``           |
| ``/<prefix>/tf``             | `foxglove.FrameTransforms` | ``world`` -> ``robot_<id>`` of the robots whose scans are shown |
| ``/<prefix>/operator/image`` | `foxglove.CompressedImage` | what the operator's camera saw (frame and silhouette, or the landmarks drawn) |
| ``/<prefix>/log``            | `foxglove.Log`             | gesture events, commands applied, e-stops and resumes, safety interventions, collisions |

Frames: ``world`` is the arena's (x along its length, y across, z up, metres, origin at a corner);
``robot_<id>`` is a robot's body frame (x ahead).
"""

from __future__ import annotations

import math

import numpy as np
from foxglove.messages import (ArrowPrimitive, Color, CompressedImage, CubePrimitive, CylinderPrimitive, FrameTransform,
                               FrameTransforms, LaserScan, Log, LogLevel, Pose,
                               Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector3)

WORLD = "world"
LABELS = 50
"""Robots drawn with their id as text (more would hide the swarm; every robot's entity id is ``robot/<id>``)."""

RGBA = {"wall": (0.45, 0.45, 0.5, 1.0), "floor": (0.2, 0.2, 0.25, 1.0), "goal": (0.1, 0.8, 0.3, 0.35),
        "body": (0.15, 0.45, 0.95, 1.0), "done": (0.1, 0.75, 0.35, 1.0), "heading": (1.0, 0.85, 0.2, 1.0),
        "place": (1.0, 0.4, 0.8, 0.8), "text": (1.0, 1.0, 1.0, 1.0)}
"""Colours, red-green-blue-alpha 0..1 (`hsi.foxglove.wire` encodes the same)."""
WALL, FLOOR, GOAL, BODY, DONE, HEADING, PLACE, TEXT = (Color(r=r, g=g, b=b, a=a) for r, g, b, a in RGBA.values())
IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def stamp(t: float) -> Timestamp:
    ns = max(0, int(round(t * 1e9)))
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def yaw(theta: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * theta), w=math.cos(0.5 * theta))


def pose(x: float, y: float, z: float = 0.0, theta: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=yaw(theta) if theta else IDENTITY)


def world_entities(world_map: dict, t: float) -> list[SceneEntity]:
    """The arena's floor and outline, every wall box and block, and the goal (a region, or a line
    across the arena), from the world's map (`hsi.world.loop.map_config`)."""
    length, width = float(world_map.get("length", 0.0)), float(world_map.get("width", 0.0))
    ts = stamp(t)
    floor = SceneEntity(timestamp=ts, frame_id=WORLD, id="arena", cubes=[
        CubePrimitive(pose=pose(length / 2, width / 2, -0.005), size=Vector3(x=length, y=width, z=0.01), color=FLOOR)])
    walls = SceneEntity(timestamp=ts, frame_id=WORLD, id="walls", cubes=[
        CubePrimitive(pose=pose((x0 + x1) / 2, (y0 + y1) / 2, 0.1), size=Vector3(x=x1 - x0, y=y1 - y0, z=0.2), color=WALL)
        for x0, y0, x1, y1 in world_map.get("walls", [])])
    goal = world_map.get("goal")
    if goal is not None:
        (gx0, gx1), (gy0, gy1) = goal["x"], goal["y"]
    else:
        gx = float(world_map.get("goal_x", length))
        gx0, gx1, gy0, gy1 = gx - 0.01, gx + 0.01, 0.0, width
    region = SceneEntity(timestamp=ts, frame_id=WORLD, id="goal", cubes=[
        CubePrimitive(pose=pose((gx0 + gx1) / 2, (gy0 + gy1) / 2, 0.001), size=Vector3(x=gx1 - gx0, y=gy1 - gy0, z=0.002),
                      color=GOAL)])
    return [floor, walls, region]


def robot_entities(t: float, poses: dict[int, tuple[float, float, float]], radius: float, *, reached: list[bool] | None = None,
                   places: dict[int, tuple[float, float]] | None = None, labels: int = LABELS) -> list[SceneEntity]:
    """One entity per robot (``robot/<id>``): its body (a cylinder of the robot's radius), an arrow
    along its heading, its id as text (the first ``labels`` robots); and one (``places``) holding
    every robot's planned place (a small sphere where it is heading)."""
    ts = stamp(t)
    r = max(radius, 0.01)
    size = Vector3(x=2 * r, y=2 * r, z=0.1)
    ball = Vector3(x=0.5 * r, y=0.5 * r, z=0.5 * r)
    out = []
    for i, (x, y, th) in poses.items():
        done = reached is not None and i < len(reached) and reached[i]
        out.append(SceneEntity(
            timestamp=ts, frame_id=WORLD, id=f"robot/{i}",
            cylinders=[CylinderPrimitive(pose=pose(x, y, 0.05), size=size, bottom_scale=1.0, top_scale=1.0,
                                         color=DONE if done else BODY)],
            arrows=[ArrowPrimitive(pose=pose(x, y, 0.11, th), shaft_length=1.2 * r, shaft_diameter=0.25 * r, head_length=0.5 * r,
                                   head_diameter=0.6 * r, color=HEADING)],
            texts=[TextPrimitive(pose=pose(x, y, 0.25), billboard=True, font_size=14.0, scale_invariant=True, color=TEXT,
                                 text=str(i))] if i < labels else None))
    if places:
        out.append(SceneEntity(timestamp=ts, frame_id=WORLD, id="places", spheres=[
            SpherePrimitive(pose=pose(px, py, 0.02), size=ball, color=PLACE) for px, py in places.values()]))
    return out


def scene(entities: list[SceneEntity]) -> SceneUpdate:
    return SceneUpdate(entities=entities)


def laser(t: float, robot: int, angle_min: float, increment: float, ranges: np.ndarray) -> LaserScan:
    """A robot's scan in its body frame; a beam with no return (0.0 on our wire) is NaN (nothing drawn)."""
    r = np.where(ranges > 0, ranges, np.nan).astype(float)
    return LaserScan(timestamp=stamp(t), frame_id=f"robot_{robot}", pose=pose(0.0, 0.0, 0.15), start_angle=angle_min,
                     end_angle=angle_min + increment * (len(r) - 1), ranges=r.tolist())


def transforms(t: float, poses: dict[int, tuple[float, float, float]]) -> FrameTransforms:
    ts = stamp(t)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=ts, parent_frame_id=WORLD, child_frame_id=f"robot_{i}", translation=Vector3(x=x, y=y, z=0.0),
                       rotation=yaw(th)) for i, (x, y, th) in poses.items()])


FINGERS = [(0, 1, 2, 3, 4), (0, 5, 6, 7, 8), (0, 9, 10, 11, 12), (0, 13, 14, 15, 16), (0, 17, 18, 19, 20)]
"""The hand's landmarks as five chains from the wrist (`hsi.messages.HAND_LANDMARKS`' order)."""


def with_hand(jpeg: bytes, hand: dict) -> bytes:
    """The operator's picture with the hand the landmark eyes found drawn over it (its 21
    landmarks, as fractions of the frame, joined finger by finger, and the crop they were read in)."""
    import cv2

    img = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        return jpeg
    h, w = img.shape[:2]
    px = lambda p: (int(round(p[0] * w)), int(round(p[1] * h)))  # noqa: E731
    box = np.array([px(p) for p in hand["box"]], np.int32)
    cv2.polylines(img, [box], True, (255, 200, 0), 1, cv2.LINE_AA)
    points = [px(p) for p in hand["points"]]
    for chain in FINGERS:
        cv2.polylines(img, [np.array([points[k] for k in chain], np.int32)], False, (0, 255, 0), 2, cv2.LINE_AA)
    for p in points:
        cv2.circle(img, p, 3, (0, 0, 255), -1, cv2.LINE_AA)
    ok, out = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return out.tobytes() if ok else jpeg


def image(t: float, jpeg: bytes, hand: dict | None = None) -> CompressedImage:
    """What the operator's camera saw: the eyes' picture (the frame and its silhouette; a colour
    frame with ``hand``, the landmarks found in it, drawn over it)."""
    data = with_hand(jpeg, hand) if hand else jpeg
    return CompressedImage(timestamp=stamp(t), frame_id="operator", data=data, format="jpeg")


def log(t: float, text: str, *, name: str = "hsi", level: LogLevel = LogLevel.Info) -> Log:
    return Log(timestamp=stamp(t), level=level, message=text, name=name)

