"""A sweep's pictures: one PNG per metric against each varied parameter
(``plots/<metric>_vs_<parameter>.png``), the runs pooled over the other parameters' values.

Drawn with OpenCV (a dependency already) rather than a plotting library: a line through one
point per value, the success rate with its 95 % interval as error bars. Numeric values are placed
to scale; any other values (on/off, grammar names) side by side in the order given.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from hsi.sweep.summary import aggregate

METRICS = {
    "success_rate": ("success rate", lambda a: a["success_rate"], lambda a: a["success_ci95"]),
    "min_clearance_m": ("min clearance, median (m)", lambda a: a["min_clearance_m"]["p50"], None),
    "completion_time_s": ("completion time, median (s)", lambda a: (a["completion_time_s"] or {}).get("p50"), None),
    "interventions": ("safety interventions per run", lambda a: a["interventions"]["mean"], None),
    "spread_m": ("spread, median (m)", lambda a: a["swarm"]["spread_m"], None),
    "polarization": ("polarization, median", lambda a: a["swarm"]["polarization"], None),
    "formation_error_m": ("formation error, median (m)", lambda a: a["swarm"]["formation_error_m"], None),
    "response_s": ("response to a gesture (s)", lambda a: a["swarm"]["response_s"], None),
}
"""Metric name -> (axis label, its value in an `aggregate`, its interval or None)."""

W, H, LEFT, RIGHT, TOP, BOTTOM = 640, 400, 80, 20, 40, 60  # px
FONT = cv2.FONT_HERSHEY_SIMPLEX
INK, LINE, GRID = (40, 40, 40), (180, 90, 20), (225, 225, 225)  # BGR


def _numeric(values: list[str]) -> list[float] | None:
    try:
        return [float(v) for v in values]
    except ValueError:
        return None


def _fmt(y: float) -> str:
    return f"{y:.3g}"


def plot(path: Path, title: str, xlabel: str, xs: list[str], ys: list[float | None],
         bars: list[tuple[float, float] | None] | None = None) -> None:
    """One line plot (PNG) of ``ys`` against the values ``xs``; a None is a gap."""
    img = np.full((H, W, 3), 255, np.uint8)
    nums = _numeric(xs)
    pos = nums if nums is not None and len(set(nums)) == len(nums) else list(range(len(xs)))
    lo_x, hi_x = min(pos), max(pos)
    span_x = (hi_x - lo_x) or 1.0
    known = [y for y in ys if y is not None] + [v for b in (bars or []) if b for v in b]
    lo_y, hi_y = (min(known), max(known)) if known else (0.0, 1.0)
    if hi_y - lo_y < 1e-9:
        lo_y, hi_y = lo_y - 0.5 if lo_y else -0.5, hi_y + 0.5 if hi_y else 0.5
    pad = 0.08 * (hi_y - lo_y)
    lo_y, hi_y = lo_y - pad, hi_y + pad
    px = lambda x: int(LEFT + (0.5 if len(pos) == 1 else (x - lo_x) / span_x) * (W - LEFT - RIGHT))  # noqa: E731
    py = lambda y: int(H - BOTTOM - (y - lo_y) / (hi_y - lo_y) * (H - TOP - BOTTOM))  # noqa: E731
    for i in range(5):  # horizontal grid lines with their values
        y = lo_y + (hi_y - lo_y) * i / 4
        cv2.line(img, (LEFT, py(y)), (W - RIGHT, py(y)), GRID, 1)
        cv2.putText(img, _fmt(y), (8, py(y) + 4), FONT, 0.4, INK, 1, cv2.LINE_AA)
    cv2.rectangle(img, (LEFT, TOP), (W - RIGHT, H - BOTTOM), INK, 1)
    for x, label in zip(pos, xs):
        cv2.line(img, (px(x), H - BOTTOM), (px(x), H - BOTTOM + 5), INK, 1)
        size = cv2.getTextSize(label[:14], FONT, 0.4, 1)[0][0]
        cv2.putText(img, label[:14], (px(x) - size // 2, H - BOTTOM + 20), FONT, 0.4, INK, 1, cv2.LINE_AA)
    points = [(px(x), py(y)) for x, y in zip(pos, ys) if y is not None]
    for a, b in zip(points, points[1:]):
        cv2.line(img, a, b, LINE, 2, cv2.LINE_AA)
    for (x, _y), bar in zip(zip(pos, ys), bars or [None] * len(xs)):
        if bar is not None:
            cv2.line(img, (px(x), py(bar[0])), (px(x), py(bar[1])), LINE, 1)
            for v in bar:
                cv2.line(img, (px(x) - 5, py(v)), (px(x) + 5, py(v)), LINE, 1)
    for p in points:
        cv2.circle(img, p, 4, LINE, -1, cv2.LINE_AA)
    cv2.putText(img, title, (LEFT, 25), FONT, 0.55, INK, 1, cv2.LINE_AA)
    size = cv2.getTextSize(xlabel, FONT, 0.5, 1)[0][0]
    cv2.putText(img, xlabel, ((W - size) // 2, H - 15), FONT, 0.5, INK, 1, cv2.LINE_AA)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)


def plot_sweep(out: Path, rows: list[dict], vary: dict[str, list[str]]) -> list[Path]:
    """Every metric against every varied parameter (nothing when nothing varies); the files written."""
    written = []
    for name, values in vary.items():
        groups = [[r for r in rows if str(r[name]) == v] for v in values]
        stats = [aggregate(g) if g else None for g in groups]
        for metric, (label, value, interval) in METRICS.items():
            ys = [None if a is None else value(a) for a in stats]
            if all(y is None for y in ys):
                continue
            bars = None if interval is None else [None if a is None else tuple(interval(a)) for a in stats]
            path = out / "plots" / f"{metric}_vs_{name}.png"
            plot(path, f"{label} against {name} ({len(rows)} runs)", name, values, ys, bars)
            written.append(path)
    return written
