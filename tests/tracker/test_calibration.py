"""Calibration: fitting the homography (points, markers), files, and one-line errors."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from hsi.config import ConfigError
from hsi.tracker.calibration import Calibration, CalibrationError, calibrate_command
from hsi.tracker.render import PlacedMarker, render_world

# floor <- pixel, with a genuine perspective row: an arbitrary but well-conditioned camera.
H_TRUE = np.array([[2.1e-3, 4.0e-4, -0.31], [-3.0e-4, -2.2e-3, 2.45], [1.2e-5, 2.5e-5, 1.0]])


def by_hand(h: np.ndarray, u: float, v: float) -> tuple[float, float]:
    w = h[2, 0] * u + h[2, 1] * v + h[2, 2]
    return (h[0, 0] * u + h[0, 1] * v + h[0, 2]) / w, (h[1, 0] * u + h[1, 1] * v + h[1, 2]) / w


def test_four_points_reproduce_a_known_homography():
    pixels = [(100.0, 80.0), (1180.0, 60.0), (1200.0, 900.0), (90.0, 930.0)]
    floor = [by_hand(H_TRUE, u, v) for u, v in pixels]
    calib = Calibration.from_points(pixels, floor)
    # findHomography's fit is iterative: entries agree to ~1e-6 relative, which moves a floor
    # point by well under a micrometre (checked below).
    assert calib.homography == pytest.approx(H_TRUE, rel=1e-5, abs=1e-12)
    assert calib.rms_error_m < 1e-6
    probe = np.array([(640.0, 480.0), (300.0, 700.0)])
    assert calib.to_floor(probe) == pytest.approx(np.array([by_hand(H_TRUE, *p) for p in probe]), abs=1e-6)


def test_many_noisy_points_average_out():
    rng = np.random.default_rng(0)
    pixels = rng.uniform((0, 0), (1280, 960), (40, 2))
    floor = np.array([by_hand(H_TRUE, *p) for p in pixels]) + rng.normal(0, 0.001, (40, 2))  # 1 mm tape error
    calib = Calibration.from_points(pixels, floor)
    assert 0.0005 < calib.rms_error_m < 0.0015
    grid = np.stack(np.meshgrid(np.linspace(200, 1080, 5), np.linspace(150, 810, 5)), -1).reshape(-1, 2)
    err = np.hypot(*(calib.to_floor(grid) - np.array([by_hand(H_TRUE, *p) for p in grid])).T)
    assert err.max() < 0.001  # 40 points of 1 mm noise: the fit is better than any one point


@pytest.mark.parametrize(
    "pixels, floor, message",
    [
        ([(0, 0), (1, 0), (0, 1)], [(0, 0), (1, 0), (0, 1)], "at least 4"),
        ([(0, 0), (1, 0), (2, 0), (3, 0)], [(0, 0), (1, 0), (2, 0), (3, 0)], "degenerate"),
        ([(0, 0), (10, 0), (20, 0), (5, 8)], [(0, 0), (1, 0), (2, 0), (0.5, 0.8)], "degenerate"),
        ([(0, 0), (1, 0), (1, 1), (0, 1)], [(0, 0), (1, 0), (1, 1)], "3 floor points"),
        ([(0, 0), (1, 0), (1, 1), (0, math.nan)], [(0, 0), (1, 0), (1, 1), (0, 1)], "finite"),
    ],
)
def test_unusable_points_raise_one_line(pixels, floor, message):
    with pytest.raises(CalibrationError, match=message) as err:
        Calibration.from_points(pixels, floor)
    assert "\n" not in str(err.value)


def sample() -> Calibration:
    return Calibration(floor_from_pixel=tuple(map(tuple, H_TRUE.tolist())), robots={7: 0, 8: 1},
                       heading_offset_deg=-2.5, image_size=(1280, 960), rms_error_m=0.0012)


@pytest.mark.parametrize("suffix", [".json", ".toml"])
def test_save_and_load_round_trip(tmp_path, suffix):
    path = sample().save(tmp_path / f"cam{suffix}")
    assert Calibration.load(path) == sample()


def test_defaults_are_the_papers_markers(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("floor_from_pixel = [[0.002, 0, 0], [0, -0.002, 1.9], [0, 0, 1]]\n")
    calib = Calibration.load(path)
    assert (calib.marker_size_m, calib.dictionary, calib.robot_of(5)) == (0.127, "DICT_4X4_50", 5)


GOOD_H = "[[0.002, 0, 0], [0, -0.002, 1.9], [0, 0, 1]]"


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("c.json", "{not json", "invalid JSON"),
        ("c.toml", "floor_from_pixel = [[", "invalid TOML"),
        ("c.yaml", "floor_from_pixel: []", ".json or .toml"),
        ("c.json", "[1, 2, 3]", "object at the top level"),
        ("c.toml", "marker_size_m = 0.127\n", "floor_from_pixel: Field required"),
        ("c.toml", "floor_from_pixel = [[1, 2, 3], [2, 4, 6], [0, 0, 1]]\n", "singular"),
        ("c.toml", "floor_from_pixel = [[1, 2], [2, 4], [0, 0]]\n", "floor_from_pixel"),
        ("c.toml", f'floor_from_pixel = {GOOD_H}\ndictionary = "DICT_9X9_1"\n', "unknown ArUco dictionary"),
        ("c.toml", f"floor_from_pixel = {GOOD_H}\nmarker_size_m = -1\n", "marker_size_m"),
        ("c.toml", f"floor_from_pixel = {GOOD_H}\nfocal = 3\n", "focal: Extra inputs"),
        ("c.toml", f'floor_from_pixel = {GOOD_H}\n[robots]\n"1" = 0\n"2" = 0\n', "same robot"),
    ],
)
def test_bad_calibration_file_is_one_clear_line(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(CalibrationError) as err:
        Calibration.load(path)
    assert message in str(err.value) and str(path) in str(err.value)
    assert "\n" not in str(err.value)
    assert isinstance(err.value, ConfigError)  # the CLI prints ConfigErrors as one line


def test_missing_calibration_file(tmp_path):
    with pytest.raises(CalibrationError, match="not found"):
        Calibration.load(tmp_path / "nope.json")


# -- from a frame of reference markers -----------------------------------------------------------
REFERENCES = {46: (0.3, 0.3, 0.0), 47: (2.2, 0.3, 0.0), 48: (2.2, 2.2, math.pi / 2), 49: (0.3, 2.2, -math.pi)}


def reference_frame(world, camera, seed: int = 0) -> np.ndarray:
    extra = [PlacedMarker(i, x, y, t) for i, (x, y, t) in REFERENCES.items()]
    poses = np.array([(0.9, 0.7, 0.3), (1.2, 1.3, 2.0), (1.9, 1.6, -1.0)])  # robots in view too
    return render_world(world, poses, camera, rng=np.random.default_rng(seed), extra=extra)


def floor_grid_error(calib: Calibration, camera) -> float:
    """Largest error (m) of the calibration over floor points inside the references' square."""
    g = np.stack(np.meshgrid(np.linspace(0.3, 2.2, 9), np.linspace(0.3, 2.2, 9)), -1).reshape(-1, 2)
    h = camera.pixel_from_floor()
    pix = np.array([by_hand(h, x, y) for x, y in g])
    return float(np.hypot(*(calib.to_floor(pix) - g).T).max())


def ground_pixel(camera) -> float:
    """Metres per pixel at the image centre: the scale of a 1 px error on the floor."""
    h = np.linalg.inv(camera.pixel_from_floor())
    c = np.array([(camera.width - 1) / 2, (camera.height - 1) / 2])
    a, b = by_hand(h, *c), by_hand(h, *(c + (1, 0)))
    return math.dist(a, b)


def test_calibration_from_markers_matches_the_camera(world, camera):
    calib = Calibration.from_markers(reference_frame(world, camera), REFERENCES)
    assert calib.image_size == (camera.width, camera.height)
    # 16 corners each found to a fraction of a pixel: inside the references the fitted map
    # must be within one ground pixel (about 4.6 mm here) of the true one.
    assert floor_grid_error(calib, camera) < ground_pixel(camera)


def test_calibration_from_marker_centres_only(world, camera):
    centres = {i: (x, y, None) for i, (x, y, _) in REFERENCES.items()}
    calib = Calibration.from_markers(reference_frame(world, camera), centres)
    assert floor_grid_error(calib, camera) < ground_pixel(camera)  # 4 exact-fit points, same bound


def test_too_few_reference_markers_in_view(world, camera):
    frame = reference_frame(world, camera)
    refs = {46: REFERENCES[46], 30: (1.0, 1.0, None)}  # 30 is not in the frame
    with pytest.raises(CalibrationError, match=r"not seen: \[30\]"):
        Calibration.from_markers(frame, {46: (0.3, 0.3, None), 30: (1.0, 1.0, None)})
    assert Calibration.from_markers(frame, refs | {47: REFERENCES[47]}).rms_error_m < 0.005


def test_calibrate_command_mixes_points_and_markers(tmp_path, world, camera):
    image = tmp_path / "ref.png"
    assert cv2.imwrite(str(image), reference_frame(world, camera, seed=1))
    h = camera.pixel_from_floor()
    u, v = by_hand(h, 1.25, 1.25)
    refs = tmp_path / "refs.toml"
    refs.write_text(
        "marker_size_m = 0.127\n"
        f"[[point]]\npixel = [{u}, {v}]\nfloor = [1.25, 1.25]\n"
        + "".join(f"[[marker]]\nid = {i}\nx = {x}\ny = {y}\ntheta_deg = {math.degrees(t)}\n" for i, (x, y, t) in REFERENCES.items())
        + "[robots]\n\"0\" = 0\n\"1\" = 1\n\"2\" = 2\n"
    )
    calib = calibrate_command(refs, tmp_path / "cam.toml", image=image)
    assert Calibration.load(tmp_path / "cam.toml") == calib
    assert calib.robots == {0: 0, 1: 1, 2: 2}
    assert floor_grid_error(calib, camera) < ground_pixel(camera)


def test_calibrate_command_errors(tmp_path):
    refs = tmp_path / "refs.toml"
    refs.write_text("[[marker]]\nid = 46\nx = 0.0\ny = 0.0\n")
    with pytest.raises(CalibrationError, match="give the image"):
        calibrate_command(refs, tmp_path / "out.json")
    refs.write_text("[[point]]\npixel = [1, 2]\n")
    with pytest.raises(CalibrationError, match=r"point\[0\].*floor"):
        calibrate_command(refs, tmp_path / "out.json")
    refs.write_text("points = 3\n")
    with pytest.raises(CalibrationError, match="unknown key"):
        calibrate_command(refs, tmp_path / "out.json")


def test_hsi_calibrate(tmp_path, world, camera):
    """The command as a user runs it: a calibration file that maps the floor, and a one-line
    error (exit 2) when the markers' image is missing."""
    import subprocess
    import sys

    image = tmp_path / "ref.png"
    assert cv2.imwrite(str(image), reference_frame(world, camera))
    refs = tmp_path / "refs.toml"
    refs.write_text("".join(f"[[marker]]\nid = {i}\nx = {x}\ny = {y}\n" for i, (x, y, _) in REFERENCES.items()))

    def hsi(*args):
        return subprocess.run([sys.executable, "-m", "hsi", "calibrate", *args], capture_output=True, text=True, timeout=120)

    p = hsi(str(refs), str(tmp_path / "cam.json"), "--image", str(image))
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith(f"wrote {tmp_path / 'cam.json'}: RMS residual")
    assert floor_grid_error(Calibration.load(tmp_path / "cam.json"), camera) < ground_pixel(camera)
    p = hsi(str(refs), str(tmp_path / "other.json"))
    assert p.returncode == 2 and not (tmp_path / "other.json").exists()
    assert p.stderr.startswith("error: ") and "give the image" in p.stderr and p.stderr.count("\n") == 1, p.stderr
