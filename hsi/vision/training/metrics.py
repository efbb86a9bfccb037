"""Classification metrics: confusion matrix, per-class precision/recall, a PNG of the matrix.

Pure numpy + OpenCV drawing (no plotting library), rows = true label, columns = predicted.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from hsi import GESTURES


def confusion(true: list[str] | np.ndarray, pred: list[str] | np.ndarray, labels=GESTURES) -> np.ndarray:
    """(K, K) int counts; rows are true labels, columns predictions, in `labels` order."""
    idx = {lab: i for i, lab in enumerate(labels)}
    m = np.zeros((len(labels), len(labels)), np.int64)
    for t, p in zip(true, pred):
        m[idx[t], idx[p]] += 1
    return m


def per_class(m: np.ndarray, labels=GESTURES) -> dict[str, dict[str, float | int]]:
    """{label: {"precision", "recall", "support"}} for labels with any true or predicted sample."""
    out: dict[str, dict[str, float | int]] = {}
    for i, lab in enumerate(labels):
        support, predicted = int(m[i].sum()), int(m[:, i].sum())
        if support == 0 and predicted == 0:
            continue
        out[lab] = {
            "precision": float(m[i, i] / predicted) if predicted else 0.0,
            "recall": float(m[i, i] / support) if support else 0.0,
            "support": support,
        }
    return out


def accuracy(m: np.ndarray) -> float:
    total = m.sum()
    return float(np.trace(m) / total) if total else 0.0


def save_confusion_png(m: np.ndarray, path: str | Path, labels=GESTURES, title: str = "") -> Path:
    """Draw the confusion matrix (cells shaded by row-normalised count) into a PNG."""
    cell, left, top = 64, 80, 60 if title else 40
    k = len(labels)
    img = np.full((top + k * cell + 10, left + k * cell + 10, 3), 255, np.uint8)
    font = cv2.FONT_HERSHEY_SIMPLEX
    if title:
        cv2.putText(img, title, (8, 22), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    rows = m.sum(axis=1, keepdims=True).clip(min=1)
    for i in range(k):
        cv2.putText(img, labels[i], (6, top + i * cell + cell // 2 + 5), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        cv2.putText(img, labels[i][:5], (left + i * cell + 6, top - 8), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        for j in range(k):
            shade = int(255 - 200 * m[i, j] / rows[i, 0])
            colour = (255, shade, shade) if i == j else (shade, shade, 255)
            x0, y0 = left + j * cell, top + i * cell
            cv2.rectangle(img, (x0, y0), (x0 + cell - 2, y0 + cell - 2), colour, -1)
            cv2.putText(img, str(int(m[i, j])), (x0 + 8, y0 + cell // 2 + 5), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"could not write {path}")
    return path


def format_confusion(m: np.ndarray, labels=GESTURES) -> str:
    """Plain-text matrix (rows true, columns predicted)."""
    w = max(6, max(len(x) for x in labels) + 1)
    lines = ["true\\pred".ljust(w + 3) + "".join(lab.rjust(w) for lab in labels)]
    for i, lab in enumerate(labels):
        lines.append(lab.ljust(w + 3) + "".join(str(int(v)).rjust(w) for v in m[i]))
    return "\n".join(lines)
