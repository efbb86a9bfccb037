"""Rotated square crops, their projection back, and the crops MediaPipe derives from a palm or
from landmarks, on hand-made numbers."""

import math

import cv2
import numpy as np
import pytest

from hsi.vision.landmarks.config import LandmarkerConfig, RoiConfig
from hsi.vision.landmarks.palm import Palm
from hsi.vision.landmarks.roi import landmarks_roi, palm_roi
from hsi.vision.landmarks.square import RotatedSquare, upright_rotation


def test_upright_rotation_is_zero_for_fingers_up_and_quarter_turn_for_fingers_right():
    assert upright_rotation(np.array([10, 50]), np.array([10, 20])) == pytest.approx(0)
    assert upright_rotation(np.array([10, 50]), np.array([40, 50])) == pytest.approx(math.pi / 2)
    assert upright_rotation(np.array([10, 50]), np.array([10, 80])) == pytest.approx(-math.pi)  # fingers down


def test_letterbox_square_of_a_landscape_frame():
    sq = RotatedSquare.around_frame(640, 480)
    assert np.allclose(sq.corners(), [[0, -80], [640, -80], [640, 560], [0, 560]])
    wide = RotatedSquare.around_frame(640, 480, border=0.25)
    assert wide.side == pytest.approx(960) and (wide.cx, wide.cy) == (320, 240)


def test_crop_and_to_frame_agree_on_where_a_pixel_goes():
    """A bright dot in the frame shows up in the crop at the input coordinates that `to_frame`
    maps back onto the dot, for a turned square."""
    frame = np.zeros((200, 300), np.uint8)
    frame[60:63, 180:183] = 255  # dot centred at (181.5, 61.5) in continuous px
    sq = RotatedSquare(160, 90, 100, rotation=math.pi / 2)
    crop = sq.crop(frame, 100)
    v, u = np.unravel_index(np.argmax(cv2.GaussianBlur(crop.astype(np.float32), (5, 5), 0)), crop.shape)
    back = sq.to_frame(np.array([(u + 0.5) / 100, (v + 0.5) / 100]))
    assert np.allclose(back, [181.5, 61.5], atol=1.0)
    # a quarter turn: the crop's up (small v) is the frame's right (large x)
    assert v < 50 and abs(u - 50) < 40


def test_palm_crop_is_turned_by_wrist_to_middle_knuckle_and_shifted_towards_the_fingers():
    kps = np.zeros((7, 2), np.float32)
    kps[0], kps[2] = (100, 100), (160, 100)  # wrist left of the knuckles: fingers point right
    palm = Palm(0.9, np.array([90, 70, 170, 130], np.float32), kps)
    sq = palm_roi(palm, RoiConfig(scale=2.6, shift_y=-0.5))
    assert sq.rotation == pytest.approx(math.pi / 2)
    assert sq.side == pytest.approx(80 * 2.6)  # the longer side (80 px wide), squared, scaled
    # shift_y -0.5 of the box's height (60 px) along the crop's up axis: to the right
    assert (sq.cx, sq.cy) == pytest.approx((130 + 30, 100))


def upright_hand(x0=200.0, y0=400.0, s=10.0) -> np.ndarray:
    """21 points of an upright open hand, wrist at (x0, y0), fingers up, s px per unit."""
    p = np.zeros((21, 3), np.float32)
    p[0] = (x0, y0, 0)
    fingers = {1: -4, 5: -2, 9: 0, 13: 2, 17: 4}  # first joint of each finger -> its x offset
    for first, dx in fingers.items():
        for k in range(4):
            p[first + k] = (x0 + dx * s, y0 - (8 + 3 * k) * s, 0)
    return p


def test_landmark_crop_of_an_upright_hand():
    sq = landmarks_roi(upright_hand(), RoiConfig(scale=2.0, shift_y=-0.1))
    assert sq.rotation == pytest.approx(0, abs=1e-6)
    # the stable points (no fingertips, no DIPs) span x 160..240 (80 px) and y 400 (wrist) up to
    # 260 (the thumb's IP joint): 140 px; centred at y 330, shifted up by 0.1 x 140
    assert sq.side == pytest.approx(2.0 * 140)
    assert (sq.cx, sq.cy) == pytest.approx((200, 330 - 0.1 * 140))


def test_landmark_crop_turns_with_the_hand():
    """The same hand turned by 90 degrees about its wrist gives the same crop, turned."""
    hand = upright_hand()
    turn = cv2.getRotationMatrix2D((200.0, 400.0), -90, 1.0)  # cv2: positive is counter-clockwise on screen
    turned = hand.copy()
    turned[:, :2] = hand[:, :2] @ turn[:, :2].T + turn[:, 2]
    a, b = (landmarks_roi(p, LandmarkerConfig().track_roi) for p in (hand, turned))
    assert b.rotation == pytest.approx(a.rotation + math.pi / 2) and b.side == pytest.approx(a.side)
    expected = np.array([a.cx, a.cy]) @ turn[:, :2].T + turn[:, 2]
    assert (b.cx, b.cy) == pytest.approx(tuple(expected))
