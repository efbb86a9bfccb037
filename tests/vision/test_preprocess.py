"""The hand-centred pipeline: the hand found from any edge and at any size, speckle and small holes
gone but the Ok ring kept, the forearm cut, low-resolution masks, no hand."""

import cv2
import numpy as np
import pytest

from hsi.vision.config import PreprocessConfig
from hsi.vision.preprocess import (BackgroundSubtractor, analyse, binarize_frame, preprocess, silhouette, to_grey,
                                   to_input)
from hsi.vision.render import Pose, render_pose


def _binary(img):
    return set(np.unique(img).tolist()) <= {0, 255}


def _iou(a, b):
    a, b = a > 127, b > 127
    return (a & b).sum() / max(1, (a | b).sum())


def _holes(sil):
    """Number of holes (inner contours) of the silhouette's largest component."""
    contours, hier = cv2.findContours((sil > 127).astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return 0
    big = max(range(len(contours)), key=lambda i: cv2.contourArea(contours[i]) if hier[0][i][3] < 0 else -1)
    return sum(1 for i in range(len(contours)) if hier[0][i][3] == big)


def _camera(square: np.ndarray, where: str = "bottom", size=(480, 640)) -> np.ndarray:
    """Put a square silhouette whose arm leaves through its bottom into a camera frame with the arm
    entering from `where`."""
    h, w = size
    k = {"bottom": 0, "right": 1, "top": 2, "left": 3}[where]  # counter-clockwise turns
    sq = np.ascontiguousarray(np.rot90(cv2.resize(square, (h, h), interpolation=cv2.INTER_NEAREST), k))
    out = np.zeros(size, np.uint8)
    x0 = {"left": 0, "right": w - h}.get(where, (w - h) // 3)
    out[:, x0 : x0 + h] = sq
    return out


@pytest.fixture(scope="module")
def palm():
    return render_pose("Palm", Pose(x=0.5, y=0.78, scale=1.1))


@pytest.mark.parametrize("where", ["left", "top", "right"])
def test_the_hand_is_found_and_turned_upright_from_any_edge(palm, where):
    upright = silhouette(_camera(palm, "bottom"))
    sil, geom = analyse(_camera(palm, where))
    assert geom.found and geom.edge == where
    assert _iou(sil, upright) > 0.9


def test_output_is_a_binary_square_the_hand_fills(palm):
    sil = silhouette(_camera(palm))
    assert sil.shape == (240, 240) and sil.dtype == np.uint8 and _binary(sil)
    ys, xs = np.nonzero(sil)
    assert ys.max() == 239  # the arm's cut lies on the bottom edge
    assert max(ys.max() - ys.min(), xs.max() - xs.min()) > 200  # the hand fills the square


@pytest.mark.parametrize("visible", [0.25, 0.5, 1.0])
def test_any_size_gives_the_same_silhouette(palm, visible):
    """The hand with its arm in view from a quarter of the frame's height to all of it."""
    ref = silhouette(_camera(palm))
    rows = np.flatnonzero(palm.any(axis=1))
    part = palm[rows[0] :]
    s = visible * 480 / part.shape[0]
    small = cv2.resize(part, (int(part.shape[1] * s), int(part.shape[0] * s)), interpolation=cv2.INTER_AREA)
    frame = np.zeros((480, 640), np.uint8)
    frame[480 - small.shape[0] :, 100 : 100 + small.shape[1]] = small[:, : 540]
    assert _iou(silhouette(frame), ref) > 0.85


def test_the_forearm_is_cut_at_a_length_relative_to_the_hand():
    short = render_pose("Fist", Pose(x=0.5, y=0.5, scale=0.8))  # much of the arm in view
    long = render_pose("Fist", Pose(x=0.5, y=0.25, scale=0.8))  # the same hand higher up: a longer forearm
    a, b = silhouette(_camera(short)), silhouette(_camera(long))
    assert _iou(a, b) > 0.85
    # what is kept ends within two palm widths of the fist's top: the arm below is gone
    _, geom = analyse(_camera(long))
    mask = binarize_frame(_camera(long))
    rows = np.flatnonzero(mask.any(axis=1))
    arm_in_view = rows[-1] - rows[0]
    assert arm_in_view > 8 * geom.radius_px  # the frame shows far more arm than the cut keeps


def test_speckle_is_removed_and_small_holes_filled_relative_to_the_hand():
    rng = np.random.default_rng(0)
    for scale in (0.6, 1.2):  # the same relative hole at two sizes: the same decision
        fist = render_pose("Fist", Pose(x=0.5, y=0.75, scale=scale))
        frame = _camera(fist)
        clean = silhouette(frame)
        dirty = frame.copy()
        ys, xs = np.nonzero(cv2.erode(frame, np.ones((25, 25), np.uint8)))
        r_px = analyse(frame)[1].radius_px * 640 / binarize_frame(frame).shape[1]  # palm radius, frame px
        for _ in range(6):  # holes of 0.01 r^2 each inside the hand
            i = int(rng.integers(len(xs)))
            cv2.circle(dirty, (int(xs[i]), int(ys[i])), max(1, int(0.056 * r_px)), 0, -1)
        for _ in range(40):  # specks outside
            cv2.circle(dirty, (int(rng.integers(640)), int(rng.integers(0, 100))), 2, 255, -1)
        sil, geom = analyse(dirty)
        assert _holes(sil) == 0 and _iou(sil, clean) > 0.97
        assert geom.second < 0.05


def test_a_hole_the_size_of_an_ok_ring_is_kept():
    for scale in (0.6, 1.3):
        ok = render_pose("Ok", Pose(x=0.5, y=0.75, scale=scale))
        assert _holes(ok) >= 1  # the renderer draws a ring
        assert _holes(silhouette(_camera(ok))) >= 1


def test_a_low_resolution_mask_scaled_up_gives_the_same_silhouette(palm):
    frame = _camera(palm)
    ref = silhouette(frame)
    small = cv2.resize(frame, (100, 75), interpolation=cv2.INTER_AREA)
    small = np.where(small > 127, 255, 0).astype(np.uint8)
    assert _iou(silhouette(small), ref) > 0.85  # the 100x75 mask itself
    blocky = cv2.resize(small, (400, 300), interpolation=cv2.INTER_NEAREST)
    assert _iou(silhouette(blocky), ref) > 0.85  # and scaled up with blocky edges


def test_the_pipeline_is_idempotent(palm):
    once = silhouette(_camera(palm))
    assert _iou(silhouette(once), once) > 0.95


def test_no_hand_gives_black(palm):
    rng = np.random.default_rng(1)
    noise = np.clip(rng.normal(10, 25, (480, 640)), 0, 255).astype(np.uint8)
    for frame in (np.zeros((480, 640), np.uint8), noise):
        sil, geom = analyse(frame)
        assert not geom.found and sil.max() == 0


def test_two_blobs_are_reported(palm):
    frame = np.hstack([_camera(palm, size=(240, 320)), _camera(palm, size=(240, 320))])
    _, geom = analyse(frame)
    assert geom.found and geom.second > 0.8


def test_threshold_separates_a_grey_hand_from_a_dark_background():
    rng = np.random.default_rng(0)
    frame = np.clip(rng.normal(30, 8, (480, 640)), 0, 255).astype(np.uint8)
    cv2.circle(frame, (320, 240), 100, 180, -1)
    sil, geom = analyse(frame)
    assert geom.found and geom.edge is None  # a disc touching no edge: not turned, not cut
    assert sil[120, 120] == 255 and sil[5, 5] == 0


def test_fixed_threshold_option():
    frame = np.zeros((240, 240), np.uint8)
    frame[60:180, 60:180] = 100
    assert silhouette(frame, PreprocessConfig(threshold=90)).max() == 255
    assert silhouette(frame, PreprocessConfig(threshold=110)).max() == 0


def test_model_input_range_and_size():
    x = preprocess(np.zeros((100, 50, 3), np.uint8), 80)
    assert x.shape == (80, 80) and x.dtype == np.float32 and x.max() == 0
    sil = np.zeros((240, 240), np.uint8)
    sil[:, 120:] = 255
    y = to_input(sil, 80)
    assert y.min() == 0.0 and y.max() == 1.0


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="image"):
        silhouette(np.zeros((0, 0), np.uint8))
    with pytest.raises(ValueError, match="shape"):
        silhouette(np.zeros((10, 10, 5), np.uint8))
    assert to_grey(np.zeros((4, 4, 4), np.uint8)).shape == (4, 4)


def test_background_subtraction_finds_a_hand_on_a_textured_scene(palm):
    rng = np.random.default_rng(2)
    scene = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    scene = cv2.GaussianBlur(scene, (31, 31), 0)
    bg = BackgroundSubtractor()
    with pytest.raises(RuntimeError):
        bg(scene)
    for _ in range(3):
        bg.learn(scene)
    hand = _camera(palm)
    with_hand = np.where(hand[:, :, None] > 0, 255, scene).astype(np.uint8)
    sil = bg(with_hand)
    assert _iou(sil, silhouette(hand)) > 0.9  # the hand, and nothing of the textured background
