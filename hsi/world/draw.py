"""Top-down picture and video of a run, drawn with OpenCV: arena, walls, paths, collisions, and
the places where each gesture command took effect."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from hsi.config import WorldConfig

_COLOURS = [(230, 120, 40), (60, 170, 60), (40, 60, 220), (180, 60, 180), (30, 160, 200), (120, 120, 120)]


class Canvas:
    """The arena drawn once (walls, start and goal lines), and the world-to-pixel map."""

    def __init__(self, cfg: WorldConfig, max_px: int = 900) -> None:
        self.L, self.W = cfg.length, cfg.width
        self.scale = max_px / max(self.L, self.W)
        self.margin = 20
        w_px = int(self.L * self.scale) + 2 * self.margin
        h_px = int(self.W * self.scale) + 2 * self.margin + 30
        w_px, h_px = w_px + w_px % 2, h_px + h_px % 2  # even sizes, which video codecs want
        self.background = np.full((h_px, w_px, 3), 255, np.uint8)
        img = self.background
        cv2.rectangle(img, self.px(0, self.W), self.px(self.L, 0), (0, 0, 0), 2)
        for x in (cfg.swarm.start_x, cfg.swarm.goal_x) if cfg.goal is None else (cfg.swarm.start_x,):
            cv2.line(img, self.px(x, 0), self.px(x, self.W), (160, 160, 160), 1, cv2.LINE_AA)
        if (g := cfg.goal) is not None:  # a goal region: shaded, outlined and named
            p0, p1 = self.px(g.x[0], g.y[1]), self.px(g.x[1], g.y[0])
            cv2.rectangle(img, p0, p1, (215, 240, 215), -1)
            cv2.rectangle(img, p0, p1, (60, 160, 60), 1, cv2.LINE_AA)
            cv2.putText(img, "goal", (p0[0] + 3, p0[1] + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (60, 160, 60), 1, cv2.LINE_AA)
        for x0, y0, x1, y1 in cfg.wall_boxes():
            cv2.rectangle(img, self.px(x0, y1), self.px(x1, y0), (40, 40, 40), -1)
        self.r_px = max(2, int(cfg.robot.radius * self.scale))

    def px(self, x: float, y: float) -> tuple[int, int]:  # y up in the world, down in the image
        return int(self.margin + x * self.scale), int(self.margin + (self.W - y) * self.scale)


def draw_run(
    cfg: WorldConfig, trajectory: np.ndarray, effects: list[dict], collisions: list[dict], *, max_px: int = 900,
    goal: dict | None = None,
) -> np.ndarray:
    """``trajectory`` is ``(T, N, 3)``; ``effects`` are state changes with x, y, robot, cause;
    ``goal``: the goal the run was judged by (the summary's ``goal``): a goal line the swarm's
    commands moved is drawn light green, its lanes (where the robots are to arrive) green, named."""
    canvas = Canvas(cfg, max_px)
    img, px, r_px, margin = canvas.background.copy(), canvas.px, canvas.r_px, canvas.margin
    if goal is not None and goal.get("kind") == "line" and goal.get("moved"):
        psi = np.radians(goal["heading_deg"])
        along = np.array([-np.sin(psi), np.cos(psi)])  # (the line's direction)
        centre, half = np.array(goal["centre"]), goal["half_width_m"]
        far = 2 * (cfg.length + cfg.width)  # (both ends outside the arena: the line is clipped to it)
        arena = (*px(0, cfg.width), int(cfg.length * canvas.scale), int(cfg.width * canvas.scale))  # (x, y, w, h) in pixels
        inside, a, b = cv2.clipLine(arena, px(*(centre - far * along)), px(*(centre + far * along)))
        if inside:
            cv2.line(img, a, b, (170, 215, 170), 1, cv2.LINE_AA)
        a, b = px(*(centre - half * along)), px(*(centre + half * along))  # the lanes: where the robots are to arrive
        cv2.line(img, a, b, (60, 160, 60), 3, cv2.LINE_AA)
        cv2.putText(img, "goal", (max(a[0], b[0]) + 4, min(a[1], b[1]) + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (60, 160, 60), 1,
                    cv2.LINE_AA)
    h_px = img.shape[0]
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


def write_video(
    path: Path, cfg: WorldConfig, trajectory: np.ndarray, times: np.ndarray, gestures: list[dict], collisions: list[dict],
    *, speed: float = 2.0, max_px: int = 720,
) -> None:
    """An MP4 of the run seen from above at ``speed`` times real time: robots with their
    headings and trails, the gesture last shown, collisions as they happen. ``gestures`` and
    ``collisions`` carry ``t`` in seconds since the world started, like ``times``."""
    canvas = Canvas(cfg, max_px)
    h, w = canvas.background.shape[:2]
    period = float(np.median(np.diff(times))) if len(times) > 1 else 0.1
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), speed / period, (w, h))
    if not writer.isOpened():
        raise OSError(f"could not write {path}")
    n = trajectory.shape[1]
    trails = [np.array([canvas.px(x, y) for x, y in trajectory[:, i, :2]], np.int32) for i in range(n)]
    try:
        for k, t in enumerate(times):
            img = canvas.background.copy()
            for i in range(n):
                colour = _COLOURS[i % len(_COLOURS)]
                if k > 0:
                    cv2.polylines(img, [trails[i][: k + 1]], False, colour, 1, cv2.LINE_AA)
                x, y, th = trajectory[k, i]
                centre = canvas.px(x, y)
                cv2.circle(img, centre, canvas.r_px, colour, -1, cv2.LINE_AA)
                tip = canvas.px(x + cfg.robot.radius * np.cos(th), y + cfg.robot.radius * np.sin(th))
                cv2.line(img, centre, tip, (255, 255, 255), 2, cv2.LINE_AA)
            for c in collisions:
                if c["t"] <= t:
                    cv2.circle(img, canvas.px(c["x"], c["y"]), 6, (0, 0, 255), 2, cv2.LINE_AA)
            shown = [g["gesture"] for g in gestures if g["t"] <= t]
            caption = f"t = {t:5.1f} s   gestures: {' '.join(shown[-6:]) or '-'}"
            cv2.putText(img, caption, (canvas.margin, h - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
            writer.write(img)
    finally:
        writer.release()


PANELS = (("spread_m", "spread (m)"), ("centroid_speed_mps", "centroid speed (m/s)"), ("polarization", "polarization"),
          ("formation_error_m", "formation error (m)"))
"""The four panels of `draw_metrics`: series name, label."""


def draw_metrics(series: dict[str, list[float]], marks: list[tuple[float, str]], *, title: str = "",
                 width: int = 900, panel_h: int = 150) -> np.ndarray:
    """The swarm metrics over time (`hsi.world.metrics`), one panel each (`PANELS`), with a
    vertical line and the gesture at each command. ``series`` holds ``t`` (s since the world
    started) and each panel's values; ``marks`` are ``(t, gesture)``."""
    left, right, top, gap = 70, 20, 30, 28
    h = top + len(PANELS) * (panel_h + gap) + 10
    img = np.full((h + h % 2, width, 3), 255, np.uint8)
    t = np.asarray(series["t"], float)
    t_lo, t_hi = (float(t[0]), float(t[-1])) if len(t) else (0.0, 1.0)
    t_hi = t_hi if t_hi > t_lo else t_lo + 1.0
    font, black, grey = cv2.FONT_HERSHEY_SIMPLEX, (0, 0, 0), (170, 170, 170)
    cv2.putText(img, title, (left, 20), font, 0.5, black, 1, cv2.LINE_AA)

    def x_px(v: float) -> int:
        return int(left + (v - t_lo) / (t_hi - t_lo) * (width - left - right))

    for k, (name, label) in enumerate(PANELS):
        y0 = top + k * (panel_h + gap) + gap - 10
        v = np.asarray(series[name], float)
        lo, hi = (0.0, max(float(v.max()) if len(v) else 1.0, 1e-6))
        if name == "polarization":
            hi = 1.0
        hi *= 1.05

        def y_px(u: float) -> int:
            return int(y0 + panel_h - (u - lo) / (hi - lo) * panel_h)

        cv2.rectangle(img, (left, y0), (width - right, y0 + panel_h), black, 1)
        cv2.putText(img, label, (left + 4, y0 - 4), font, 0.45, black, 1, cv2.LINE_AA)
        for u in (lo, hi / 1.05):
            cv2.putText(img, f"{u:.2f}", (4, y_px(u) + 4), font, 0.4, black, 1, cv2.LINE_AA)
        for tm, gesture in marks:
            if t_lo <= tm <= t_hi:
                cv2.line(img, (x_px(tm), y0), (x_px(tm), y0 + panel_h), grey, 1, cv2.LINE_AA)
                if k == 0:
                    cv2.putText(img, gesture, (x_px(tm) + 2, y0 + 12), font, 0.35, black, 1, cv2.LINE_AA)
        if len(t) > 1:
            pts = np.array([(x_px(a), y_px(b)) for a, b in zip(t, v)], np.int32)
            cv2.polylines(img, [pts], False, _COLOURS[k % len(_COLOURS)], 1, cv2.LINE_AA)
    ticks = np.linspace(t_lo, t_hi, 6)
    for tm in ticks:
        cv2.putText(img, f"{tm:.0f} s", (x_px(tm) - 10, h - 4), font, 0.4, black, 1, cv2.LINE_AA)
    return img


def save_png(path: Path, img: np.ndarray) -> None:
    if not cv2.imwrite(str(path), img):
        raise OSError(f"could not write {path}")
