"""``python -m hsi.tracker calibrate REFS.toml OUT.toml [--image FRAME.png]``: make a calibration file.

(Tracking itself is ``hsi track``; see docs/tracking.md.)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from hsi.tracker.calibration import CalibrationError, calibrate_command


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hsi.tracker", description="Overhead-camera calibration.")
    sub = ap.add_subparsers(dest="command", required=True)
    cal = sub.add_parser("calibrate", help="fit the pixel -> floor homography (docs/tracking.md)")
    cal.add_argument("references", type=Path, help="TOML file of reference points and/or markers")
    cal.add_argument("out", type=Path, help="calibration file to write (.json or .toml)")
    cal.add_argument("--image", type=Path, help="a frame showing the reference markers")
    args = ap.parse_args(argv)
    try:
        made = calibrate_command(args.references, args.out, image=args.image)
    except CalibrationError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}: RMS residual of the fit {made.rms_error_m * 1000:.2f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
