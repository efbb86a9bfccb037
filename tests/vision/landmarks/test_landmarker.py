"""The landmarker on real photos (rgb-hands): found, in place, consistent under rotation, mirror,
shift and greyscale; nothing on a frame without a hand; tracking skips the detector; the
zoom-out retry finds hands that fill the frame."""

import cv2
import numpy as np
import pytest

from hsi.vision.landmarks import HandLandmarks, load_landmarker
from hsi.vision.landmarks.config import LandmarkerConfig
from tests.vision.landmarks.hands import SETS, fill_frame, palm_length


def skin_share(bgr: np.ndarray, points: np.ndarray) -> float:
    """Share of the points on skin-coloured pixels (the classic YCrCb box: Cr 133..180, Cb 77..135);
    a point off the frame counts as off skin."""
    ycc = cv2.cvtColor(bgr, cv2.COLOR_BGR2YCrCb)
    h, w = bgr.shape[:2]
    hits = []
    for x, y in points[:, :2].astype(int):
        inside = 0 <= x < w and 0 <= y < h
        hits.append(inside and 133 <= ycc[y, x, 1] <= 180 and 77 <= ycc[y, x, 2] <= 135)
    return float(np.mean(hits))


def test_a_hand_is_found_in_most_photos_of_each_set(found, photos):
    per_set = {s: sum(1 for fs, _, _ in found if fs == s) for s in SETS}
    assert all(n >= len(photos[s]) - 1 for s, n in per_set.items()), per_set


def test_the_result_is_well_formed(found):
    _, img, hand = found[0]
    assert isinstance(hand, HandLandmarks) and not hand.tracked
    assert hand.points.shape == (21, 3) and hand.points.dtype == np.float32 and np.isfinite(hand.points).all()
    assert hand.box.shape == (4, 2) and hand.box.dtype == np.float32
    assert 0.5 <= hand.presence <= 1 and 0 <= hand.handedness <= 1 and 0.3 < hand.palm_score <= 1
    with pytest.raises(AttributeError):
        hand.presence = 0.0  # frozen: a result handed on is never changed


def test_points_lie_inside_the_frame_and_on_the_hand(found):
    """The 21 points are inside the frame, on skin, and within the crop; the same points moved
    200 px sideways (towards the frame's centre) land on skin much less often, so the skin test
    tells a hand from its surroundings."""
    on, off = [], []
    for _, img, hand in found:
        h, w = img.shape[:2]
        xy = hand.points[:, :2]
        assert ((xy >= 0) & (xy <= (w, h))).all()
        assert 40 < palm_length(hand.points) < 400  # a hand's size, not a point or the whole frame
        inside = cv2.pointPolygonTest(hand.box.reshape(-1, 1, 2), tuple(map(float, xy.mean(0))), False)
        assert inside > 0
        on.append(skin_share(img, hand.points))
        off.append(skin_share(img, hand.points + (200 if xy[0, 0] < w / 2 else -200, 0, 0)))
    assert min(on) >= 0.8, on
    assert np.mean(off) < np.mean(on) - 0.3


def test_a_photo_turned_by_90_degrees_gives_the_points_turned(found, photo_reader):
    for _, img, hand in found[::4]:
        h = img.shape[0]
        turned = photo_reader.find(cv2.rotate(img, cv2.ROTATE_90_CLOCKWISE))
        assert turned is not None
        # clockwise quarter turn of an (h, w) image: (x, y) -> (h - y, x) in continuous px
        expected = np.stack([h - hand.points[:, 1], hand.points[:, 0]], axis=1)
        err = np.linalg.norm(turned.points[:, :2] - expected, axis=1)
        assert np.median(err) < 0.1 * palm_length(hand.points), err


def test_a_mirrored_photo_flips_handedness(found, photo_reader):
    """Handedness reads the hand's shape: mirror the photo and a confident right hand becomes a
    left one (and the points mirror with it)."""
    checked = 0
    for _, img, hand in found:
        if abs(hand.handedness - 0.5) < 0.4:
            continue  # only confident answers
        mirrored = photo_reader.find(cv2.flip(img, 1))
        assert mirrored is not None and (mirrored.handedness > 0.5) != (hand.handedness > 0.5)
        w = img.shape[1]
        assert np.median(np.abs(mirrored.points[:, 0] - (w - hand.points[:, 0]))) < 0.1 * palm_length(hand.points)
        checked += 1
    assert checked >= len(found) // 2


def test_tracking_runs_the_detector_once_and_follows_the_hand(found):
    """The same photo shifted 4 px right and 3 px down per frame: one detection, then the previous
    landmarks give each crop, and the points move with the shift."""
    _, img, _ = found[1]
    lm = load_landmarker(threads=1, tracking=True)
    hands = []
    for k in range(8):
        shift = np.float32([[1, 0, 4 * k], [0, 1, 3 * k]])
        hands.append(lm.find(cv2.warpAffine(img, shift, img.shape[1::-1], borderMode=cv2.BORDER_REPLICATE)))
    assert all(hands) and lm.stats.frames == 8 and lm.stats.detector_runs == 1 and lm.stats.retries == 0
    assert [h.tracked for h in hands] == [False] + [True] * 7
    assert len({h.palm_score for h in hands}) == 1  # the palm that started the track
    # from the first tracked frame on (the detector's crop differs a little from the tracked ones)
    for k in range(2, 8):
        moved = np.median(hands[k].points[:, :2] - hands[1].points[:, :2], axis=0)
        assert moved == pytest.approx([4 * (k - 1), 3 * (k - 1)], abs=3.0)


def test_reset_forgets_the_tracked_hand(found):
    _, img, _ = found[0]
    lm = load_landmarker(threads=1, tracking=True)
    assert lm.find(img) and lm.find(img).tracked and lm.stats.detector_runs == 1
    lm.reset()
    assert not lm.find(img).tracked and lm.stats.detector_runs == 2


def hand_free(img: np.ndarray, hand: HandLandmarks) -> np.ndarray | None:
    """The side of the photo left or right of the hand (with a margin), if the hand leaves one."""
    w = img.shape[1]
    x0, x1 = hand.points[:, 0].min(), hand.points[:, 0].max()
    margin = 0.3 * (x1 - x0)
    if x0 - margin > w / 2:
        return img[:, : int(x0 - margin)]
    if x1 + margin < w / 2:
        return img[:, int(x1 + margin):]
    return None


def test_no_hand_gives_none(found, photo_reader):
    """Real photos with the hand cut out (a face, a room), a plain wall patch, a black frame."""
    empty = [e for _, img, hand in found if (e := hand_free(img, hand)) is not None]
    assert len(empty) >= 5
    _, img, _ = found[0]
    wall = cv2.resize(img[:40, :40], (640, 480))  # the photo's top-left corner: wall or ceiling
    for frame in [*empty, wall, np.zeros((480, 640, 3), np.uint8)]:
        assert photo_reader.find(frame) is None


def test_greyscale_frames_work(found, photo_reader):
    """(H, W) and (H, W, 1) grey photos give the same answer; a hand is found in most, and mostly
    where the colour photo has it (greyscale is harder: the models learnt from colour)."""
    close = []
    for i, (_, img, hand) in enumerate(found):
        grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        a = photo_reader.find(grey)
        if i < 3:
            b = photo_reader.find(grey[:, :, None])
            assert (a is None) == (b is None) and (a is None or np.array_equal(a.points, b.points))
        if a is not None:
            close.append(np.median(np.linalg.norm(a.points[:, :2] - hand.points[:, :2], axis=1))
                         < 0.15 * palm_length(hand.points))
    assert len(close) >= 0.7 * len(found) and sum(close) >= 0.8 * len(close)


def test_the_zoom_out_retry_finds_hands_that_fill_the_frame(found):
    plain = load_landmarker(tracking=False, config=LandmarkerConfig(retry_border=0))
    retry = load_landmarker(tracking=False)
    frames = [fill_frame(img, hand.points) for _, img, hand in found]
    without = [plain.find(f) is not None for f in frames]
    with_retry = [retry.find(f) is not None for f in frames]
    assert plain.stats.retries == 0 and retry.stats.retries == without.count(False)
    assert all(b for a, b in zip(without, with_retry) if a)  # the retry loses nothing
    assert with_retry.count(True) > without.count(True)


def test_bad_frames_are_one_line_errors(photo_reader):
    for bad in (np.zeros((48, 64, 3), np.float32), np.zeros((48, 64, 4), np.uint8), np.zeros((0, 64), np.uint8)):
        with pytest.raises(ValueError) as e:
            photo_reader.find(bad)
        assert "\n" not in str(e.value)
