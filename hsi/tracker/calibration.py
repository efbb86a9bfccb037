"""The overhead camera's calibration: which floor point each pixel shows, and which markers to look for.

A `Calibration` is a frozen model saved as JSON or TOML (chosen by the file's suffix)::

    floor_from_pixel = [[h00, h01, h02], [h10, h11, h12], [h20, h21, h22]]  # 3x3, pixel -> floor m
    marker_size_m = 0.127          # outer edge of the black border (the paper's markers)
    dictionary = "DICT_4X4_50"     # an OpenCV ArUco dictionary name
    heading_offset_deg = 0.0       # added to every measured heading (a marker taped on askew)
    image_size = [1280, 960]       # px (width, height) of the frames it was made from
    [robots]                       # optional: marker id -> robot id (default: the id is the robot)
    "7" = 0

The homography maps a pixel ``(u, v, 1)`` (OpenCV convention: pixel centres at integers, v
down) to homogeneous floor coordinates in metres. It is exact for a distortion-free
(rectilinear, or undistorted) camera and for points on *one* plane: make it on the plane of the
robots' markers (the top of a TurtleBot3 Burger is about 0.19 m above the floor), not on the
floor itself, or a tilted camera sees every robot displaced away from the image centre.

Making one (also in ``docs/tracking.md``):

1. Fix the camera; frames must stay the size given in ``image_size``.
2. Either measure four or more points, or lay reference markers:
   - *points* (`from_points`): mark four or more spots on the marker plane, spread towards the
     image corners, no three in a line; measure their floor coordinates (m) with a tape and read
     their pixels off one frame;
   - *markers* (`from_markers`): print markers of the same dictionary with ids no robot uses
     (e.g. 46..49), lay them flat at measured floor positions (centre x, y and, when squared to
     the arena, their heading), take one frame. A marker with a known heading gives four point
     pairs (its corners), one without gives one (its centre), so four markers are needed then.
3. Write the references in a TOML file (`load_references`) and run `calibrate_command`
   (``hsi calibrate REFS.toml OUT.toml --image FRAME.png``). Check the RMS
   residual: with markers, half to one ground pixel is normal (the detector puts corners about
   half a pixel inside a marker's border, the same for every marker, so the map itself is
   better than that); several pixels mean a mismeasured reference.

Every problem with a file or a reference set raises `CalibrationError`, a one-line message.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Mapping, Sequence

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from hsi.config import ConfigError, bad_number
from hsi.tracker.detect import aruco_dictionary, detect_corners
from hsi.tracker.marker import marker_corners


class CalibrationError(ConfigError):
    """A calibration file or reference set that cannot be used (one-line message)."""


Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def apply_homography(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``(N, 2)`` points mapped through the 3x3 homography ``h`` (float64)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    q = np.concatenate([p, np.ones((len(p), 1))], axis=1) @ np.asarray(h, dtype=float).T
    return q[:, :2] / q[:, 2:3]


class Calibration(BaseModel):
    """Pixel -> floor mapping of one fixed overhead camera, and the markers it tracks."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    floor_from_pixel: Matrix3 = Field(description="3x3 homography, pixel (u, v, 1) -> floor (x, y, 1) in m")
    marker_size_m: float = Field(0.127, gt=0, description="m, outer edge of a marker's black border")
    dictionary: str = Field("DICT_4X4_50", description="OpenCV ArUco dictionary name")
    robots: dict[int, int] | None = Field(None, description="marker id -> robot id; None: marker id = robot id")
    heading_offset_deg: float = Field(0.0, description="deg, added to every measured heading")
    image_size: tuple[int, int] | None = Field(None, description="px (width, height) of the calibrated frames")
    rms_error_m: float | None = Field(None, ge=0, description="m, RMS residual of the fit (information only)")

    @field_validator("floor_from_pixel")
    @classmethod
    def _invertible(cls, v: Matrix3) -> Matrix3:
        h = np.array(v, dtype=float)
        if not np.isfinite(h).all():
            raise ValueError("homography has non-finite entries")
        if not np.abs(h).max() > 0:
            raise ValueError("homography is all zeros")
        # Scale-free test: a singular homography maps the image onto a line or a point.
        if abs(np.linalg.det(h / np.abs(h).max())) < 1e-12:
            raise ValueError("homography is singular")
        return v

    @field_validator("dictionary")
    @classmethod
    def _known_dictionary(cls, v: str) -> str:
        aruco_dictionary(v)
        return v

    @field_validator("robots")
    @classmethod
    def _robot_ids(cls, v: dict[int, int] | None) -> dict[int, int] | None:
        if v is not None and any(m < 0 or r < 0 for m, r in v.items()):
            raise ValueError("marker and robot ids must be >= 0")
        if v is not None and len(set(v.values())) != len(v):
            raise ValueError("two markers map to the same robot")
        return v

    # -- using it -------------------------------------------------------------------------
    @property
    def homography(self) -> np.ndarray:
        return np.array(self.floor_from_pixel, dtype=float)

    def to_floor(self, pixels: np.ndarray) -> np.ndarray:
        """``(N, 2)`` pixels -> ``(N, 2)`` floor points in metres."""
        return apply_homography(self.homography, pixels)

    def robot_of(self, marker: int) -> int | None:
        """The robot carrying marker ``marker``, or None for a marker that is not a robot's."""
        if self.robots is None:
            return marker
        return self.robots.get(marker)

    # -- files ----------------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> "Calibration":
        path = Path(path)
        try:
            text = path.read_text()
        except FileNotFoundError:
            raise CalibrationError(f"calibration file not found: {path}") from None
        except (OSError, UnicodeDecodeError) as e:
            raise CalibrationError(f"cannot read calibration {path}: {e}") from None
        if path.suffix == ".json":
            try:
                data = json.loads(text)
            except json.JSONDecodeError as e:
                raise CalibrationError(f"{path}: invalid JSON: {e}") from None
        elif path.suffix == ".toml":
            try:
                data = tomllib.loads(text)
            except tomllib.TOMLDecodeError as e:
                raise CalibrationError(f"{path}: invalid TOML: {e}") from None
        else:
            raise CalibrationError(f"{path}: a calibration file ends in .json or .toml")
        if not isinstance(data, dict):
            raise CalibrationError(f"{path}: expected an object at the top level")
        try:
            calib = cls.model_validate(data)
        except ValidationError as e:
            raise _one_line(e, str(path)) from None
        if (found := bad_number(calib.model_dump(), limit=None)) is not None:
            raise CalibrationError(f"{path}: {found[0]}: {found[1]!r} is not a finite number")
        return calib

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        if path.suffix == ".json":
            text = self.model_dump_json(indent=2, exclude_none=True) + "\n"
        elif path.suffix == ".toml":
            text = self._toml()
        else:
            raise CalibrationError(f"{path}: a calibration file ends in .json or .toml")
        path.write_text(text)
        return path

    def _toml(self) -> str:
        # The standard library reads TOML but cannot write it; this structure is small and flat
        # enough to write by hand (floats via repr round-trip exactly).
        rows = ", ".join("[" + ", ".join(repr(float(x)) for x in row) + "]" for row in self.floor_from_pixel)
        lines = [
            f"floor_from_pixel = [{rows}]",
            f"marker_size_m = {self.marker_size_m!r}",
            f"dictionary = {json.dumps(self.dictionary)}",
            f"heading_offset_deg = {self.heading_offset_deg!r}",
        ]
        if self.image_size is not None:
            lines.append(f"image_size = [{self.image_size[0]}, {self.image_size[1]}]")
        if self.rms_error_m is not None:
            lines.append(f"rms_error_m = {self.rms_error_m!r}")
        if self.robots is not None:
            lines += ["", "[robots]  # marker id -> robot id"]
            lines += [f'"{m}" = {r}' for m, r in sorted(self.robots.items())]
        return "\n".join(lines) + "\n"

    # -- making one -----------------------------------------------------------------------
    @classmethod
    def from_points(
        cls, pixels: Sequence[Sequence[float]], floor: Sequence[Sequence[float]], **fields: object
    ) -> "Calibration":
        """Fit the homography to four or more pixel <-> floor (m) point pairs (least squares,
        `cv2.findHomography` with method 0). ``fields`` sets the other fields (marker size...)."""
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        fl = np.asarray(floor, dtype=np.float64).reshape(-1, 2)
        if len(px) != len(fl):
            raise CalibrationError(f"{len(px)} pixel points but {len(fl)} floor points")
        if len(px) < 4:
            raise CalibrationError(f"need at least 4 reference points, got {len(px)}")
        if not (np.isfinite(px).all() and np.isfinite(fl).all()):
            raise CalibrationError("reference points must be finite numbers")
        if _degenerate(px) or _degenerate(fl):
            raise CalibrationError("reference points are degenerate: need 4 with no 3 on one line")
        h, _ = cv2.findHomography(px, fl, 0)
        if h is None:
            raise CalibrationError("cv2.findHomography found no homography for these points")
        h = h / h[2, 2]
        rms = float(np.sqrt(np.mean(np.sum((apply_homography(h, px) - fl) ** 2, axis=1))))
        try:
            return cls(floor_from_pixel=tuple(map(tuple, h.tolist())), rms_error_m=rms, **fields)
        except ValidationError as e:
            raise _one_line(e, "calibration") from None

    @classmethod
    def from_markers(
        cls,
        frame: np.ndarray,
        references: Mapping[int, tuple[float, float, float | None]],
        *,
        marker_size_m: float = 0.127,
        dictionary: str = "DICT_4X4_50",
        **fields: object,
    ) -> "Calibration":
        """Fit the homography to reference markers seen in ``frame``.

        ``references`` maps a marker id to its floor pose ``(x m, y m, theta rad or None)``: with
        a heading the marker's four corners are used, without it only its centre. Markers in the
        frame that are not references (the robots' own) are ignored.
        """
        pixels, floor, used = marker_pairs(frame, references, marker_size_m=marker_size_m, dictionary=dictionary)
        if len(pixels) < 4:
            missing = sorted(set(references) - set(used))
            raise CalibrationError(
                f"only {len(pixels)} reference point(s) from markers {used}; need 4 (not seen: {missing})"
            )
        h, w = frame.shape[:2]
        fields.setdefault("image_size", (w, h))
        return cls.from_points(pixels, floor, marker_size_m=marker_size_m, dictionary=dictionary, **fields)


def _degenerate(points: np.ndarray) -> bool:
    """True when no four of the points make a usable quadrilateral (three nearly on one line).

    Greedy: the two farthest-apart points, the point farthest from their line, then the point
    whose smallest triangle with those three is largest. Areas are relative to the spread.
    """
    p = np.asarray(points, dtype=float)
    p = (p - p.mean(axis=0)) / max(float(np.ptp(p, axis=0).max()), 1e-12)
    d = ((p[:, None] - p[None]) ** 2).sum(axis=-1)
    a, b = np.unravel_index(int(d.argmax()), d.shape)

    def area(i: np.ndarray | int, j: int, k: int) -> np.ndarray:
        u, v = p[j] - p[i], p[k] - p[i]
        return np.abs(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]) / 2

    c = int(np.argmax(area(np.arange(len(p)), a, b)))
    if area(c, a, b) < 1e-3:
        return True
    idx = np.arange(len(p))
    smallest = np.minimum.reduce([area(idx, a, b), area(idx, a, c), area(idx, b, c)])
    return float(smallest.max()) < 1e-3


def marker_pairs(
    frame: np.ndarray,
    references: Mapping[int, tuple[float, float, float | None]],
    *,
    marker_size_m: float,
    dictionary: str,
) -> tuple[list[tuple[float, float]], list[tuple[float, float]], list[int]]:
    """Pixel <-> floor point pairs from the reference markers visible in ``frame``: four corners
    for a marker with a known heading, its centre for one without. Returns ``(pixels, floor,
    markers used)``."""
    try:
        dico = aruco_dictionary(dictionary)
    except ValueError as e:
        raise CalibrationError(str(e)) from None
    seen = detect_corners(frame, dico)
    pixels: list[tuple[float, float]] = []
    floor: list[tuple[float, float]] = []
    used = []
    for marker, (x, y, theta) in sorted(references.items()):
        if marker not in seen:
            continue
        used.append(marker)
        if theta is None:
            pixels.append(_diagonal_crossing(seen[marker]))
            floor.append((x, y))
        else:
            pixels.extend((float(u), float(v)) for u, v in seen[marker])
            floor.extend((float(a), float(b)) for a, b in marker_corners(x, y, theta, marker_size_m))
    return pixels, floor, used


def _diagonal_crossing(corners: np.ndarray) -> tuple[float, float]:
    """The image of a square's centre: where its diagonals cross (exact under perspective)."""
    tl, tr, br, bl = np.asarray(corners, dtype=float)
    d1, d2 = br - tl, bl - tr
    a = np.array([d1, -d2]).T
    s, _ = np.linalg.solve(a, tr - tl)
    c = tl + s * d1
    return float(c[0]), float(c[1])


def _one_line(e: ValidationError, where: str) -> CalibrationError:
    err = e.errors()[0]
    loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
    more = f" (and {e.error_count() - 1} more)" if e.error_count() > 1 else ""
    return CalibrationError(f"{where}: {loc}: {err['msg']}{more}")


def load_references(path: str | Path) -> tuple[list, list, dict[int, tuple[float, float, float | None]], dict]:
    """Read a reference file (TOML) for `calibrate_command`::

        marker_size_m = 0.127        # optional, also written into the calibration, as are
        dictionary = "DICT_4X4_50"   # dictionary, robots, heading_offset_deg and image_size
        [[point]]                    # a measured point: its pixel in the image, its floor place
        pixel = [412.5, 230.0]
        floor = [0.0, 2.5]           # m
        [[marker]]                   # a reference marker lying at a measured pose
        id = 46
        x = 0.1                      # m, its centre
        y = 0.1
        theta_deg = 0.0              # optional: its heading (top edge direction), if squared up

    Returns ``(pixels, floor, markers, fields)``.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CalibrationError(f"reference file not found: {path}") from None
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError) as e:
        raise CalibrationError(f"{path}: cannot read references: {e}") from None
    passed_on = ("marker_size_m", "dictionary", "robots", "heading_offset_deg", "image_size")
    known = {"point", "marker", *passed_on}
    if unknown := set(data) - known:
        raise CalibrationError(f"{path}: unknown key(s) {sorted(unknown)}; known: {sorted(known)}")
    pixels, floor, markers = [], [], {}
    try:
        for i, p in enumerate(data.get("point", [])):
            where = f"point[{i}]"
            px, fl = p["pixel"], p["floor"]
            if len(px) != 2 or len(fl) != 2:
                raise ValueError("pixel and floor are [a, b] pairs")
            pixels.append((float(px[0]), float(px[1])))
            floor.append((float(fl[0]), float(fl[1])))
        for i, m in enumerate(data.get("marker", [])):
            where = f"marker[{i}]"
            theta = m.get("theta_deg")
            markers[int(m["id"])] = (float(m["x"]), float(m["y"]), None if theta is None else math.radians(float(theta)))
    except (KeyError, TypeError, ValueError) as e:
        raise CalibrationError(f"{path}: {where}: {e.__class__.__name__}: {e}") from None
    fields = {k: data[k] for k in passed_on if k in data}
    return pixels, floor, markers, fields


def calibrate_command(references: str | Path, out: str | Path, *, image: str | Path | None = None) -> Calibration:
    """Make a calibration file from a reference file (see `load_references`) and, when it lists
    markers, the frame ``image`` that shows them; writes ``out`` (.json or .toml) and returns it.

    Points and markers may be mixed: all pairs go into one least-squares fit.
    """
    pixels, floor, markers, fields = load_references(references)
    if markers:
        if image is None:
            raise CalibrationError(f"{references} lists markers: give the image that shows them")
        frame = _read_image(image)
        size = float(fields.get("marker_size_m", 0.127))
        dictionary = str(fields.get("dictionary", "DICT_4X4_50"))
        mp, mf, used = marker_pairs(frame, markers, marker_size_m=size, dictionary=dictionary)
        if not used:
            raise CalibrationError(f"{image}: none of the reference markers {sorted(markers)} is visible")
        pixels, floor = pixels + mp, floor + mf
        fields.setdefault("image_size", (frame.shape[1], frame.shape[0]))
    calib = Calibration.from_points(pixels, floor, **fields)
    calib.save(out)
    return calib


def _read_image(path: str | Path) -> np.ndarray:
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError as e:
        raise CalibrationError(f"cannot read image {path}: {e}") from None
    frame = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if frame is None:
        raise CalibrationError(f"{path}: not a readable image")
    return frame

