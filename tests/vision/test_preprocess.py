import cv2
import numpy as np
import pytest

from hsi.vision.config import PreprocessConfig
from hsi.vision.preprocess import BackgroundSubtractor, centre_square, preprocess, silhouette, to_grey, to_input


def _binary(img):
    return set(np.unique(img).tolist()) <= {0, 255}


def test_dataset_frame_is_cropped_to_570_then_240():
    frame = np.zeros((576, 640), np.uint8)
    assert centre_square(frame).shape == (570, 570)
    # a bright stripe in the 35 columns the 570 crop removes on the left must vanish
    frame[:, :30] = 255
    frame[200:300, 300:340] = 255  # and a centred blob must survive
    sil = silhouette(frame)
    assert sil.shape == (240, 240) and sil.dtype == np.uint8 and _binary(sil)
    assert sil[:, :5].max() == 0
    assert sil[90:120, 114:126].min() == 255  # (x 300..340 - 35) * 240/570 = 112..128


def test_camera_frame_is_cropped_to_480_square():
    frame = np.zeros((480, 640, 3), np.uint8)
    assert centre_square(to_grey(frame)).shape == (480, 480)
    frame[:, :80] = 255  # outside the centre 480x480
    frame[200:280, 300:340] = (200, 200, 200)
    sil = silhouette(frame)
    assert sil.shape == (240, 240) and _binary(sil)
    assert sil[:, :10].max() == 0 and sil[110:130, 115:125].min() == 255


def test_threshold_separates_a_grey_hand_from_a_dark_background():
    rng = np.random.default_rng(0)
    frame = np.clip(rng.normal(30, 8, (480, 640)), 0, 255).astype(np.uint8)
    cv2.circle(frame, (320, 240), 100, 180, -1)
    sil = silhouette(frame)
    inside, outside = sil[100:140, 100:140], sil[:30, :30]
    assert inside.min() == 255 and outside.max() == 0


def test_noisy_handless_frame_thresholds_to_almost_black():
    rng = np.random.default_rng(1)
    noise = np.clip(rng.normal(10, 25, (480, 640)), 0, 255).astype(np.uint8)
    assert (silhouette(noise) > 0).mean() < 0.01


def test_fixed_threshold_option():
    frame = np.full((240, 240), 100, np.uint8)
    assert silhouette(frame, PreprocessConfig(threshold=90)).min() == 255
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


def test_background_subtraction_finds_a_hand_on_a_textured_scene():
    rng = np.random.default_rng(2)
    scene = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    scene = cv2.GaussianBlur(scene, (31, 31), 0)
    bg = BackgroundSubtractor()
    with pytest.raises(RuntimeError):
        bg(scene)
    for _ in range(3):
        bg.learn(scene)
    with_hand = scene.copy()
    cv2.rectangle(with_hand, (300, 200), (360, 480), (255, 255, 255), -1)
    sil = bg(with_hand)
    assert sil.shape == (240, 240)
    assert sil[110:230, 115:135].mean() > 200  # the "arm" (x 300..360 -> 110..140 in the crop)
    assert (sil[:, :90] > 0).mean() < 0.01  # the textured background stays black
