"""Hand landmarks of every rgb-hands photo, once, for training and judging classifiers over them.

    python scripts/cache_landmarks.py [--data ../shared/datasets/rgb-hands] [--out /work/cache/rgb-hands-landmarks.npz]

Photo mode (`load_landmarker(tracking=False)`: detector on every photo, zoom-out retry when it
finds nothing), the shipped models, one thread. Each photo twice: `variant` "colour" as stored
and "grey" (the same photo through cv2.COLOR_BGR2GRAY, given as an (H, W) frame). One row per
photo and variant in an .npz:

| array | shape, type | meaning |
|---|---|---|
| `path` | (N,) str | file relative to the data folder: `<set>/<label>/<letter>_<frame>.jpg` |
| `set`, `letter`, `label` | (N,) str | its set (person), ASL letter (file name), our label (folder) |
| `variant` | (N,) str | "colour" or "grey" |
| `found` | (N,) bool | a hand was found |
| `points` | (N, 21, 3) float32 | `HandLandmarks.points` (x, y frame px, z), NaN where not found |
| `presence`, `handedness`, `palm_score` | (N,) float32 | as in `HandLandmarks`, NaN where not found |
| `box` | (N, 4, 2) float32 | the crop's corners (frame px), NaN where not found |
| `width`, `height` | (N,) int | the photo's size (px) |
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsi.sources import read_image  # noqa: E402
from hsi.vision.landmarks import load_landmarker  # noqa: E402

VARIANTS = {"colour": lambda img: img, "grey": lambda img: cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)}


def photos(data: Path) -> list[Path]:
    files = sorted(data.glob("*/*/*.jpg"))
    if not files:
        sys.exit(f"error: no photos under {data}/<set>/<label>/*.jpg")
    return files


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "datasets" / "rgb-hands")
    ap.add_argument("--out", type=Path, default=Path("/work/cache/rgb-hands-landmarks.npz"))
    args = ap.parse_args()
    lm = load_landmarker(threads=1, tracking=False)
    rows: dict[str, list] = {k: [] for k in ("path", "set", "letter", "label", "variant", "found", "points",
                                             "presence", "handedness", "palm_score", "box", "width", "height")}
    start = time.perf_counter()
    for path in photos(args.data):
        img = read_image(path)
        rel = path.relative_to(args.data)
        for variant, make in VARIANTS.items():
            hand = lm.find(make(img))
            rows["path"].append(str(rel))
            rows["set"].append(rel.parts[0])
            rows["label"].append(rel.parts[1])
            rows["letter"].append(path.stem.split("_")[0])
            rows["variant"].append(variant)
            rows["found"].append(hand is not None)
            rows["points"].append(hand.points if hand else np.full((21, 3), np.nan, np.float32))
            rows["box"].append(hand.box if hand else np.full((4, 2), np.nan, np.float32))
            for k in ("presence", "handedness", "palm_score"):
                rows[k].append(getattr(hand, k) if hand else np.nan)
            rows["height"].append(img.shape[0])
            rows["width"].append(img.shape[1])
    arrays = {k: np.array(v) for k, v in rows.items()}
    for k in ("points", "box", "presence", "handedness", "palm_score"):
        arrays[k] = arrays[k].astype(np.float32)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    partial = args.out.with_name(args.out.name + ".partial")
    with open(partial, "wb") as f:
        np.savez_compressed(f, **arrays)
    partial.replace(args.out)  # whole or not at all, for whoever polls for the file
    for variant in VARIANTS:
        sel = arrays["variant"] == variant
        print(f"{variant}: hand found in {arrays['found'][sel].sum()} of {sel.sum()} photos")
    print(f"{lm.stats}; {time.perf_counter() - start:.0f} s -> {args.out}")


if __name__ == "__main__":
    main()
