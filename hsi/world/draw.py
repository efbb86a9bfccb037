"""Top-down picture of a run, drawn with OpenCV: arena, walls, paths, collisions, and the
places where each gesture command took effect."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from hsi.config import WorldConfig
from hsi.world.sim import wall_boxes

_COLOURS = [(230, 120, 40), (60, 170, 60), (40, 60, 220), (180, 60, 180), (30, 160, 200), (120, 120, 120)]


def draw_run(
    cfg: WorldConfig, trajectory: np.ndarray, effects: list[dict], collisions: list[dict], *, max_px: int = 900
) -> np.ndarray:
    """``trajectory`` is ``(T, N, 3)``; ``effects`` are state changes with x, y, robot, cause."""
    L, W = cfg.arena.length, cfg.width
    scale = max_px / max(L, W)
    margin = 20
    w_px, h_px = int(L * scale) + 2 * margin, int(W * scale) + 2 * margin + 30

    def px(x: float, y: float) -> tuple[int, int]:  # y up in the world, down in the image
        return int(margin + x * scale), int(margin + (W - y) * scale)

    img = np.full((h_px, w_px, 3), 255, np.uint8)
    cv2.rectangle(img, px(0, W), px(L, 0), (0, 0, 0), 2)
    for x in (cfg.swarm.start_x, cfg.swarm.goal_x):
        cv2.line(img, px(x, 0), px(x, W), (160, 160, 160), 1, cv2.LINE_AA)
    for x0, y0, x1, y1 in wall_boxes(cfg):
        cv2.rectangle(img, px(x0, y1), px(x1, y0), (40, 40, 40), -1)
    r_px = max(2, int(cfg.robot.radius * scale))
    n = trajectory.shape[1]
    stride = max(1, n // 60)  # a legible picture for a big swarm: draw at most ~60 paths
    for i in range(0, n, stride):
        colour = _COLOURS[i % len(_COLOURS)]
        pts = np.array([px(x, y) for x, y in trajectory[:, i, :2]], np.int32)
        cv2.polylines(img, [pts], False, colour, 1, cv2.LINE_AA)
        cv2.circle(img, tuple(pts[0]), r_px, colour, 1, cv2.LINE_AA)
        cv2.circle(img, tuple(pts[-1]), r_px, colour, -1, cv2.LINE_AA)
    labels: list[tuple[tuple[int, int], list[str]]] = []  # robot 0's causes, grouped by place
    for e in effects:
        if e["robot"] % stride or e["cause"] in ("start", "goal"):
            continue
        p = px(e["x"], e["y"])
        cv2.drawMarker(img, p, (0, 0, 0), cv2.MARKER_TILTED_CROSS, 8, 1)
        if e["robot"] == 0:
            if labels and abs(labels[-1][0][0] - p[0]) + abs(labels[-1][0][1] - p[1]) < 6:
                labels[-1][1].append(e["cause"])
            else:
                labels.append((p, [e["cause"]]))
    for p, causes in labels:
        cv2.putText(img, " ".join(causes), (p[0] + 4, p[1] + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    for c in collisions:
        cv2.circle(img, px(c["x"], c["y"]), 6, (0, 0, 255), 2, cv2.LINE_AA)
    title = f"{cfg.name}: {n} robots, {len(collisions)} collisions"
    cv2.putText(img, title, (margin, h_px - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def save_png(path: Path, img: np.ndarray) -> None:
    if not cv2.imwrite(str(path), img):
        raise OSError(f"could not write {path}")
