"""Synthetic overhead-camera frames of a world: floor, walls, robots and their ArUco markers.

A `Camera` is a distortion-free pinhole camera above the floor: ``height_m`` above the point
``target`` that its optical axis meets, turned by ``yaw_deg`` about the vertical and tilted
``tilt_deg`` away from it, so the floor reaches the image through a genuine perspective
homography (`Camera.pixel_from_floor`), not a pixel-aligned scale. The frame is the *marker
plane*: the markers, robot bodies and walls are drawn flat on it.

`render_world` draws every robot of a world at its true pose with its marker (DICT_4X4_50,
side 0.127 m, id = robot id; `hsi.tracker.marker` says how it is mounted), then models the
camera: the scene is drawn at ``supersample`` times the resolution and area-averaged down
(pixels integrate light), blurred (optics) and given Gaussian noise (sensor), from a seeded
generator. Output: a BGR uint8 ``(height, width, 3)`` frame, as `cv2.VideoCapture` gives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable, Sequence

import cv2
import numpy as np
from pydantic import Field

from hsi.config import Frozen, WorldConfig
from hsi.tracker.detect import aruco_dictionary
from hsi.tracker.calibration import Calibration, apply_homography
from hsi.tracker.marker import marker_corners


class Camera(Frozen):
    """A pinhole camera looking down at the floor (square pixels, no lens distortion)."""

    width: int = Field(1280, ge=16, description="px")
    height: int = Field(960, ge=16, description="px")
    focal_px: float = Field(gt=0, description="px, focal length")
    target: tuple[float, float] = Field(description="m, the floor point on the optical axis")
    height_m: float = Field(2.5, gt=0, description="m, camera height above the marker plane")
    yaw_deg: float = Field(0.0, description="deg, turn about the vertical (0: image right = floor +x)")
    tilt_deg: float = Field(0.0, ge=0, lt=60, description="deg, optical axis away from the vertical")

    def _pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World-from-camera rotation (columns: camera x, y, z axes in the floor frame) and centre."""
        psi, tau = math.radians(self.yaw_deg), math.radians(self.tilt_deg)
        # Straight down, yaw 0: image right = floor +x, image down = floor -y (the usual map view).
        x = np.array([math.cos(psi), math.sin(psi), 0.0])
        y = np.array([math.sin(psi), -math.cos(psi), 0.0])
        z = np.array([0.0, 0.0, -1.0])
        y, z = math.cos(tau) * y - math.sin(tau) * z, math.cos(tau) * z + math.sin(tau) * y  # tilt about camera x
        centre = np.array([*self.target, 0.0]) - (self.height_m / -z[2]) * z
        return np.stack([x, y, z], axis=1), centre

    def pixel_from_floor(self) -> np.ndarray:
        """3x3 homography: floor ``(x, y, 1)`` in m -> pixel ``(u, v, 1)`` (pixel centres at integers)."""
        rot, centre = self._pose()
        k = np.array([[self.focal_px, 0, (self.width - 1) / 2], [0, self.focal_px, (self.height - 1) / 2], [0, 0, 1]])
        r = rot.T  # camera-from-world
        h = k @ np.column_stack([r[:, 0], r[:, 1], -r @ centre])
        return h / h[2, 2]

    @classmethod
    def overlooking(
        cls, area: tuple[float, float, float, float], *, margin_px: float = 20.0, **fields: object
    ) -> "Camera":
        """A camera aimed at the centre of ``area = (x0, y0, x1, y1)`` (m) with the focal length
        that just fits the area in the image, ``margin_px`` from its edges."""
        x0, y0, x1, y1 = area
        probe = cls(focal_px=1.0, target=((x0 + x1) / 2, (y0 + y1) / 2), **fields)
        rot, centre = probe._pose()
        pts = np.array([(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)], dtype=float)
        cam = (pts - centre) @ rot  # camera coordinates
        if (cam[:, 2] <= 0).any():
            raise ValueError("part of the area is behind the camera: lower the tilt")
        nx, ny = np.abs(cam[:, 0] / cam[:, 2]).max(), np.abs(cam[:, 1] / cam[:, 2]).max()
        f = min(((probe.width - 1) / 2 - margin_px) / nx, ((probe.height - 1) / 2 - margin_px) / ny)
        return probe.model_copy(update={"focal_px": float(f)})


class RenderStyle(Frozen):
    """How the synthetic frame looks and how imperfect the camera is."""

    supersample: int = Field(2, ge=1, le=8, description="drawing resolution / output resolution")
    blur_sigma_px: float = Field(0.7, ge=0, description="px, Gaussian blur of the optics (output pixels)")
    noise_std: float = Field(3.0, ge=0, description="grey levels (0..255), std of the sensor noise")
    quiet_zone_cells: float = Field(1.0, ge=0.5, description="white margin around a marker, in marker cells")
    background: int = Field(90, ge=0, le=255, description="grey level outside the arena")
    floor: int = Field(175, ge=0, le=255, description="grey level of the arena floor")
    wall: int = Field(70, ge=0, le=255)
    robot: int = Field(40, ge=0, le=255, description="grey level of a robot's body")


@dataclass(frozen=True)
class PlacedMarker:
    """A marker lying on the marker plane: centre (m), heading (rad, its top edge), id."""

    id: int
    x: float
    y: float
    theta: float


def robot_markers(poses: np.ndarray, *, ids: Sequence[int] | None = None, hidden: Iterable[int] = ()) -> list[PlacedMarker]:
    """One marker per robot at its pose ``(N, 3)``; ``ids`` default to the robot ids, robots in
    ``hidden`` get none (an occluded or missing marker)."""
    skip = set(hidden)
    ids = list(range(len(poses))) if ids is None else list(ids)
    return [PlacedMarker(ids[i], float(x), float(y), float(t)) for i, (x, y, t) in enumerate(poses) if i not in skip]


@lru_cache(maxsize=256)
def _marker_image(dictionary: str, marker: int, cell_px: int, quiet_cells: float) -> np.ndarray:
    bits = aruco_dictionary(dictionary).markerSize + 2  # data cells + the black border
    img = cv2.aruco.generateImageMarker(aruco_dictionary(dictionary), marker, bits * cell_px, borderBits=1)
    q = int(round(quiet_cells * cell_px))
    return cv2.copyMakeBorder(img, q, q, q, q, cv2.BORDER_CONSTANT, value=255)


def _fill(img: np.ndarray, h: np.ndarray, polygon: np.ndarray, grey: int) -> None:
    pts = np.round(apply_homography(h, polygon) * 16).astype(np.int32)  # 4 bits of sub-pixel precision
    cv2.fillPoly(img, [pts], int(grey), lineType=cv2.LINE_8, shift=4)


def _disk(x: float, y: float, r: float, n: int = 48) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.stack([x + r * np.cos(a), y + r * np.sin(a)], axis=1)


def _paste_marker(
    img: np.ndarray, h: np.ndarray, m: PlacedMarker, side: float, dictionary: str, quiet_cells: float
) -> None:
    bits = aruco_dictionary(dictionary).markerSize + 2
    outer = side * (bits + 2 * quiet_cells) / bits  # the white card, quiet zone included
    quad = apply_homography(h, marker_corners(m.x, m.y, m.theta, outer))
    edge = float(np.max(np.linalg.norm(quad - np.roll(quad, 1, axis=0), axis=1)))
    # Source resolution about twice the drawn size, so the warp's bilinear sampling does not alias.
    cell_px = 1 << max(2, math.ceil(math.log2(max(1.0, 2 * edge / (bits + 2 * quiet_cells)))))
    src = _marker_image(dictionary, m.id, cell_px, quiet_cells)
    n = src.shape[0]
    x0, y0 = np.floor(quad.min(axis=0)).astype(int) - 1
    x1, y1 = np.ceil(quad.max(axis=0)).astype(int) + 2
    x0, y0 = max(x0, 0), max(y0, 0)
    x1, y1 = min(x1, img.shape[1]), min(y1, img.shape[0])
    if x1 <= x0 or y1 <= y0:
        return  # off the picture
    # Source pixel (i, j) covers [i - 0.5, i + 0.5]: its edges map onto the card's corners.
    src_edges = np.array([(-0.5, -0.5), (n - 0.5, -0.5), (n - 0.5, n - 0.5), (-0.5, n - 0.5)], np.float64)
    to_roi = cv2.getPerspectiveTransform(src_edges.astype(np.float32), (quad - (x0, y0)).astype(np.float32))
    roi = img[y0:y1, x0:x1].copy()
    cv2.warpPerspective(src, to_roi, (x1 - x0, y1 - y0), dst=roi, flags=cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_TRANSPARENT)
    img[y0:y1, x0:x1] = roi


def render(
    camera: Camera,
    markers: Iterable[PlacedMarker],
    *,
    world: WorldConfig | None = None,
    bodies: np.ndarray | None = None,
    style: RenderStyle = RenderStyle(),
    rng: np.random.Generator | None = None,
    marker_size_m: float = 0.127,
    dictionary: str = "DICT_4X4_50",
) -> np.ndarray:
    """One BGR frame: the world's floor and walls (if given), robot bodies at ``bodies``
    ``(N, 2+)`` (m, if given; radius from the world, else 0.105 m), then ``markers`` on top."""
    ss = style.supersample
    # Output pixel centre u sits at supersampled coordinate ss * u + (ss - 1) / 2: area
    # averaging an ss x ss block then lands exactly on it.
    to_ss = np.array([[ss, 0, (ss - 1) / 2], [0, ss, (ss - 1) / 2], [0, 0, 1]])
    h = to_ss @ camera.pixel_from_floor()
    img = np.full((camera.height * ss, camera.width * ss), style.background, np.uint8)
    radius = 0.105
    if world is not None:
        L, W = world.length, world.width
        _fill(img, h, np.array([(0, 0), (L, 0), (L, W), (0, W)], float), style.floor)
        for x0, y0, x1, y1 in world.wall_boxes():
            _fill(img, h, np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)]), style.wall)
        radius = world.robot.radius
    if bodies is not None:
        for x, y, *_ in np.asarray(bodies, dtype=float):
            _fill(img, h, _disk(x, y, radius), style.robot)
    for m in markers:
        _paste_marker(img, h, m, marker_size_m, dictionary, style.quiet_zone_cells)
    if ss > 1:
        img = cv2.resize(img, (camera.width, camera.height), interpolation=cv2.INTER_AREA)
    out = img.astype(np.float32)
    if style.blur_sigma_px > 0:
        out = cv2.GaussianBlur(out, (0, 0), style.blur_sigma_px)
    if style.noise_std > 0:
        rng = rng if rng is not None else np.random.default_rng(0)
        # OpenCV's generator is ~3x faster than numpy's on a megapixel frame; seeding it from
        # ``rng`` keeps a frame a pure function of the caller's generator.
        noise = np.empty_like(out)
        cv2.setRNGSeed(int(rng.integers(2**31)))
        cv2.randn(noise, 0.0, style.noise_std)
        out += noise
    grey = np.clip(out + 0.5, 0, 255).astype(np.uint8)  # +0.5 then truncation: rounding
    return cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)


def render_world(
    world: WorldConfig,
    poses: np.ndarray,
    camera: Camera,
    *,
    style: RenderStyle = RenderStyle(),
    rng: np.random.Generator | None = None,
    hidden: Iterable[int] = (),
    extra: Iterable[PlacedMarker] = (),
) -> np.ndarray:
    """The world with every robot at ``poses`` ``(N, 3)`` (m, m, rad) carrying marker id = robot
    id, except those in ``hidden``; ``extra`` markers (e.g. calibration references) too."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    markers = [*robot_markers(poses, hidden=hidden), *extra]
    return render(camera, markers, world=world, bodies=poses, style=style, rng=rng)


def arena_camera(world: WorldConfig, **fields: object) -> Camera:
    """A camera that sees the whole arena of ``world`` (fields as in `Camera`)."""
    return Camera.overlooking((0.0, 0.0, world.length, world.width), **fields)


def true_calibration(camera: Camera, **fields: object) -> Calibration:
    """The exact calibration of a synthetic camera (the inverse of its homography): what a
    perfect calibration procedure would produce, so detection can be judged on its own."""
    h = np.linalg.inv(camera.pixel_from_floor())
    return Calibration(floor_from_pixel=tuple(map(tuple, (h / h[2, 2]).tolist())),
                       image_size=(camera.width, camera.height), **fields)


def random_poses(
    world: WorldConfig, n: int, rng: np.random.Generator, *, gap: float = 0.02, attempts: int = 10000
) -> np.ndarray:
    """``(n, 3)`` poses (m, m, rad) where ``n`` robots of the world fit: inside the arena, off
    the walls and each other by ``gap`` (m), headings uniform. Raises ValueError if ``attempts``
    tries do not place them all."""
    r = world.robot.radius
    L, W = world.length, world.width
    boxes = np.array(world.wall_boxes()).reshape(-1, 4)
    placed: list[tuple[float, float, float]] = []
    for _ in range(attempts):
        if len(placed) == n:
            break
        x, y = rng.uniform(r + gap, L - r - gap), rng.uniform(r + gap, W - r - gap)
        if len(boxes):
            dx = np.maximum.reduce([boxes[:, 0] - x, np.zeros(len(boxes)), x - boxes[:, 2]])
            dy = np.maximum.reduce([boxes[:, 1] - y, np.zeros(len(boxes)), y - boxes[:, 3]])
            if (np.hypot(dx, dy) < r + gap).any():
                continue
        if any(math.hypot(x - px, y - py) < 2 * r + gap for px, py, _ in placed):
            continue
        placed.append((x, y, float(rng.uniform(-math.pi, math.pi))))
    if len(placed) < n:
        raise ValueError(f"could not place {n} robots in {world.name} ({len(placed)} fit)")
    return np.array(placed)
