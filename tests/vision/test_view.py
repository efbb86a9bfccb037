"""A robot's camera view of the operator's hand (`hsi.vision.view`): the sight line from geometry,
the frame from the pinhole formulae, and what the shipped classifier still reads in it."""

import math

import cv2
import numpy as np
import pytest

from hsi.vision.config import TrainConfig, ViewConfig
from hsi.vision.preprocess import analyse
from hsi.vision.view import Sight, focal_px, hand_px, project, sight, sights

CFG = ViewConfig()
CLEAN = CFG.model_copy(update={"noise": 0.0, "roll_deg": 0.0, "blur_px_per_m": 0.0})  # the geometry alone
F = (CFG.width / 2) / math.tan(math.radians(62.2) / 2)  # 132.6 px


def disc_frame(side: int = 240, diameter: int = 120) -> np.ndarray:
    """A canonical frame holding a centred white disc and nothing on its bottom row (no arm)."""
    img = np.zeros((side, side), np.uint8)
    cv2.circle(img, (side // 2, side // 2), diameter // 2, 255, -1, lineType=cv2.LINE_AA)
    return img


def mass(img: np.ndarray) -> float:
    """White area in px, grey levels counted as fractions of a pixel."""
    return float(img.sum()) / 255.0


def centroid(img: np.ndarray) -> tuple[float, float]:
    """(u, v) of the white mass, in continuous image coordinates (a pixel's centre at index + 0.5)."""
    w = img.astype(np.float64)
    ys, xs = np.mgrid[: img.shape[0], : img.shape[1]]
    return float((w * xs).sum() / w.sum()) + 0.5, float((w * ys).sum() / w.sum()) + 0.5


def seen(distance=1.0, bearing=0.0, aspect=1.0) -> Sight:
    return Sight(True, "", distance, bearing, aspect)


# --- geometry ------------------------------------------------------------------------------------

def test_focal_length_of_the_pi_camera_at_160_px():
    assert focal_px(CFG) == pytest.approx(F) and 132 < F < 133
    assert hand_px(2.0, CFG) == pytest.approx(F * 0.25 / 2)


def test_distance_and_bearing_left_is_positive():
    s = sight((2.0, 1.0), math.pi, (0.0, 0.0, 0.0), cfg=CFG)
    assert s.visible and s.reason == ""
    assert s.distance == pytest.approx(math.sqrt(5)) and s.bearing == pytest.approx(math.atan2(1, 2))
    right = sight((2.0, -1.0), math.pi, (0.0, 0.0, 0.0), cfg=CFG)
    assert right.bearing == pytest.approx(-math.atan2(1, 2))
    # heading north, the hand north-west of the robot: 45 degrees to its left
    turned = sight((-1.0, 2.0), 0.0, (0.0, 1.0, math.pi / 2), cfg=CFG)
    assert turned.bearing == pytest.approx(math.pi / 4) and turned.distance == pytest.approx(math.sqrt(2))


def test_bearing_wraps_across_pi():
    s = sight((-2.0, -0.1), 0.0, (0.0, 0.0, math.pi), cfg=CFG)  # straight ahead, just to the left
    assert s.bearing == pytest.approx(math.atan2(0.1, 2)) and s.visible


def test_out_of_the_field_of_view():
    half = math.radians(62.2) / 2  # 0.543 rad
    inside = sight((2 * math.cos(half - 0.02), 2 * math.sin(half - 0.02)), math.pi, (0, 0, 0), cfg=CFG)
    outside = sight((2 * math.cos(half + 0.02), -2 * math.sin(half + 0.02)), math.pi, (0, 0, 0), cfg=CFG)
    behind = sight((-2.0, 0.0), 0.0, (0, 0, 0), cfg=CFG)
    assert inside.visible
    assert (outside.visible, outside.reason) == (False, "fov")
    assert (behind.visible, behind.reason) == (False, "fov")


def test_out_of_range_far_and_near_and_range_before_fov():
    assert sight((4.9, 0.0), math.pi, (0, 0, 0), cfg=CFG).visible
    assert sight((5.1, 0.0), math.pi, (0, 0, 0), cfg=CFG).reason == "range"
    assert sight((0.1, 0.0), math.pi, (0, 0, 0), cfg=CFG).reason == "range"  # under min_range_m 0.2
    assert sight((-6.0, 0.0), 0.0, (0, 0, 0), cfg=CFG).reason == "range"  # behind and far: range first


@pytest.mark.parametrize("other, reason", [
    ((1.5, 0.0), "occluded"),  # on the line, half way
    ((1.5, 0.1), "occluded"),  # 0.1 m off the line: its 0.105 m disc still covers it
    ((1.5, 0.3), ""),  # 0.3 m off the line
    ((3.5, 0.0), ""),  # behind the hand
    ((-1.0, 0.0), ""),  # behind the camera
])
def test_occlusion_by_another_robot(other, reason):
    s = sight((3.0, 0.0), math.pi, (0.0, 0.0, 0.0), np.array([other]), CFG)
    assert s.reason == reason and s.visible == (reason == "")


def test_no_others_and_an_empty_array_are_the_same():
    a = sight((3.0, 0.0), math.pi, (0.0, 0.0, 0.0), np.zeros((0, 2)), CFG)
    assert a == sight((3.0, 0.0), math.pi, (0.0, 0.0, 0.0), cfg=CFG) and a.visible


def test_aspect_from_the_palm_facing():
    pose = (0.0, 0.0, 0.0)
    assert sight((2.0, 0.0), math.pi, pose, cfg=CFG).aspect == pytest.approx(1.0)  # palm towards the camera
    assert sight((2.0, 0.0), math.pi / 2, pose, cfg=CFG).aspect == pytest.approx(0.0, abs=1e-12)  # edge-on
    assert sight((2.0, 0.0), 0.0, pose, cfg=CFG).aspect == pytest.approx(-1.0)  # the back of the hand
    assert sight((2.0, 2.0), math.pi, pose, cfg=CFG).aspect == pytest.approx(math.cos(math.pi / 4))


def test_sights_equals_sight_robot_by_robot():
    rng = np.random.default_rng(4)
    poses = np.c_[rng.uniform(-4, 4, (50, 2)), rng.uniform(-math.pi, math.pi, 50)]
    hand, facing = (0.3, -0.2), 0.7
    many = sights(hand, facing, poses, CFG)
    one = [sight(hand, facing, poses[i], np.delete(poses[:, :2], i, axis=0), CFG) for i in range(len(poses))]
    assert [(s.visible, s.reason) for s in many] == [(s.visible, s.reason) for s in one]
    for a, b in zip(many, one):
        assert (a.distance, a.bearing, a.aspect) == pytest.approx((b.distance, b.bearing, b.aspect), abs=1e-12)
    assert {s.reason for s in many} == {"", "fov", "range", "occluded"}  # every branch taken


def test_sights_of_no_robots():
    assert sights((0.0, 0.0), 0.0, np.zeros((0, 3)), CFG) == []


# --- image ---------------------------------------------------------------------------------------

def test_frame_shape_and_the_hand_s_size_from_the_pinhole():
    img = project(disc_frame(), seen(1.0), np.random.default_rng(0), CLEAN)
    assert img.shape == (120, 160) and img.dtype == np.uint8
    # the 240 px frame spans F * 0.25 / 1 = 33.2 px; its disc (half the side) 16.6 px across
    r = 0.5 * F * 0.25 / 2
    assert mass(img) == pytest.approx(math.pi * r * r, rel=0.05)


def test_area_shrinks_with_the_square_of_distance():
    near = mass(project(disc_frame(), seen(0.5), np.random.default_rng(0), CLEAN))
    far = mass(project(disc_frame(), seen(1.0), np.random.default_rng(0), CLEAN))
    assert near / far == pytest.approx((1.0 / 0.5) ** 2, rel=0.08)


@pytest.mark.parametrize("aspect, squash", [(0.5, 0.5), (-0.5, 0.5), (0.05, 0.15)])  # min_aspect 0.15
def test_width_shrinks_by_the_aspect(aspect, squash):
    full = project(disc_frame(), seen(0.5), np.random.default_rng(0), CLEAN)
    thin = project(disc_frame(), seen(0.5, aspect=aspect), np.random.default_rng(0), CLEAN)
    assert mass(thin) / mass(full) == pytest.approx(squash, rel=0.08)
    cols = lambda im: np.flatnonzero(im.max(axis=0) > 127)  # noqa: E731
    assert np.ptp(cols(thin)) == pytest.approx(squash * np.ptp(cols(full)), abs=2)
    spread = lambda im: np.sqrt(np.cov(np.arange(im.shape[0]), aweights=im.sum(axis=1, dtype=float)))  # noqa: E731
    assert spread(thin) == pytest.approx(spread(full), rel=0.03)  # as tall as before


@pytest.mark.parametrize("bearing", [0.0, 0.2, -0.35])
def test_the_hand_sits_where_its_bearing_points(bearing):
    u, v = centroid(project(disc_frame(), seen(1.0, bearing), np.random.default_rng(0), CLEAN))
    assert u == pytest.approx(80 - F * math.tan(bearing), abs=0.3)  # positive bearing: left of centre
    assert v == pytest.approx(60, abs=0.3)


def test_seen_from_behind_the_hand_is_mirrored():
    hand = np.zeros((240, 240), np.uint8)
    cv2.rectangle(hand, (40, 60), (110, 239), 255, -1)  # an arm, left of centre
    cv2.rectangle(hand, (110, 60), (200, 100), 255, -1)  # a finger pointing right
    front = project(hand, seen(0.5, aspect=1.0), np.random.default_rng(0), CLEAN)
    back = project(hand, seen(0.5, aspect=-1.0), np.random.default_rng(0), CLEAN)
    assert np.abs(front.astype(int) - np.fliplr(front)).max() == 255  # the shape is not symmetric...
    assert np.abs(back.astype(int) - np.fliplr(front)).max() <= 1  # ...and from behind it is its mirror


def test_the_arm_enters_from_the_bottom_edge_however_far():
    hand = np.zeros((240, 240), np.uint8)
    cv2.rectangle(hand, (100, 120), (140, 239), 255, -1)  # forearm out of the bottom edge
    cv2.circle(hand, (120, 110), 40, 255, -1)  # palm
    for d in (0.5, 1.0, 3.0):
        img = project(hand, seen(d), np.random.default_rng(0), CLEAN)
        below = img[-1]  # the arm on the robot frame's bottom row, under the hand
        width = 40 * F * 0.25 / (d * 240)  # px
        assert (below > 127).sum() == pytest.approx(width, abs=1.5), d
        assert np.flatnonzero(below > 127).mean() + 0.5 == pytest.approx(80, abs=1)
    # and the classifier's pipeline finds the arm there (a frame it can read, noise and all)
    assert analyse(project(hand, seen(1.0), np.random.default_rng(1), CFG))[1].edge == "bottom"


def test_a_hand_not_seen_is_a_black_frame_with_noise():
    hidden = Sight(False, "occluded", 1.0, 0.0, 1.0)
    assert not project(disc_frame(), hidden, np.random.default_rng(0), CLEAN).any()
    img = project(disc_frame(), hidden, np.random.default_rng(0), CFG)
    assert set(np.unique(img)) <= {0, 255}
    assert (img == 255).mean() == pytest.approx(CFG.noise / 2, abs=0.004)  # salt: half of the 1 %


def test_pepper_on_the_hand():
    """Binomial(n, p) pixels drawn with replacement: a share 1 - exp(-p) is hit, half of it black."""
    cfg = CLEAN.model_copy(update={"noise": 0.5})
    white = np.full((240, 240), 255, np.uint8)
    img = project(white, seen(0.2), np.random.default_rng(0), cfg)  # 166 px square: fills the frame
    assert (img == 0).mean() == pytest.approx((1 - math.exp(-0.5)) / 2, abs=0.01)
    assert set(np.unique(img)) == {0, 255}


def test_same_seed_same_frame_other_seed_other_frame():
    hand = disc_frame()
    a = project(hand, seen(2.0, 0.1, 0.8), np.random.default_rng(7), CFG)
    b = project(hand, seen(2.0, 0.1, 0.8), np.random.default_rng(7), CFG)
    c = project(hand, seen(2.0, 0.1, 0.8), np.random.default_rng(8), CFG)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_the_roll_turns_the_frame():
    bar = np.zeros((240, 240), np.uint8)
    bar[:, 110:130] = 255  # a vertical bar, top to bottom

    def tilt(cfg, seed):  # degrees from vertical of the bar in the robot's frame
        ys, xs = np.nonzero(project(bar, seen(0.5), np.random.default_rng(seed), cfg) > 127)
        return float(np.degrees(np.arctan(np.polyfit(ys, xs, 1)[0])))

    rolled = CLEAN.model_copy(update={"roll_deg": 10.0})
    tilts = [tilt(rolled, seed) for seed in range(20)]
    assert 5 < np.std(tilts) < 15  # about roll_deg
    assert [tilt(CLEAN, seed) for seed in range(3)] == pytest.approx([0, 0, 0], abs=1e-6)


@pytest.mark.parametrize("distance", [1.0, 2.0, 4.0])
def test_blur_sigma_grows_with_distance(distance):
    """A Gaussian blur adds its sigma^2 to the variance of the white mass's column profile."""
    blurred = CLEAN.model_copy(update={"blur_px_per_m": 0.6})

    def variance(cfg):
        img = project(disc_frame(), seen(distance), np.random.default_rng(0), cfg)
        return float(np.cov(np.arange(img.shape[1]), aweights=img.sum(axis=0, dtype=float)))

    assert variance(blurred) - variance(CLEAN) == pytest.approx((0.6 * distance) ** 2, rel=0.1)


def test_a_colour_frame_is_refused():
    with pytest.raises(ValueError, match="uint8 frame"):
        project(np.zeros((10, 10, 3), np.uint8), seen(), np.random.default_rng(0), CFG)


# --- the shipped classifier on real held-out silhouettes ------------------------------------------

@pytest.fixture(scope="module")
def held_out(data_dir):
    """60 frames of the held-out test blocks, 10 per gesture spread over each class's blocks."""
    from hsi.sources import read_image
    from hsi.vision.dataset import list_samples
    from hsi.vision.training.data import split_blocks

    c = TrainConfig()
    test = split_blocks(list_samples(data_dir), val_fraction=c.val_fraction, test_fraction=c.test_fraction,
                        block_frames=c.block_frames, guard_frames=c.guard_frames).test
    picked = []
    for label in sorted({s.label for s in test}):
        cls = [s for s in test if s.label == label]
        picked += [cls[int(k)] for k in np.linspace(0, len(cls) - 1, 10)]
    assert len({s.label for s in picked}) == 6
    return [read_image(s.path) for s in picked], [s.label for s in picked]


@pytest.fixture(scope="module")
def onnx_classifier():
    from hsi.vision.loader import load_classifier
    from hsi.vision.weights_path import DEFAULT_ONNX

    return load_classifier(DEFAULT_ONNX)


def right(clf, frames, labels) -> float:
    """Share of frames whose most probable label (before the reject rule) is the true one."""
    return float(np.mean([p.raw == t for p, t in zip(clf.predict_batch(frames), labels)]))


def test_the_classifier_reads_a_near_hand_and_loses_a_far_edge_on_one(held_out, onnx_classifier):
    """At 1 m, palm-on, the frame is 33 px high at 160 x 120: most frames keep their label
    (measured 0.92-0.93 against 0.98 on the raw frames). At 4.9 m edge-on (aspect 0.2) the hand is
    7 px high and under 2 px wide, fingers below a pixel: far fewer are right (measured 0.0)."""
    frames, labels = held_out
    raw = right(onnx_classifier, frames, labels)
    rng = np.random.default_rng(0)
    near = right(onnx_classifier, [project(f, seen(1.0), rng, CFG) for f in frames], labels)
    far = right(onnx_classifier, [project(f, seen(4.9, 0.0, 0.2), rng, CFG) for f in frames], labels)
    assert raw >= 0.9
    assert near >= 0.8 * raw
    assert far < near and far <= 0.5 * near


def test_the_classifier_commands_nothing_on_a_frame_without_a_hand(onnx_classifier):
    rng = np.random.default_rng(0)
    hidden = Sight(False, "fov", 1.0, 1.0, 1.0)
    frames = [project(disc_frame(), hidden, rng, CFG) for _ in range(20)]
    assert [p.gesture for p in onnx_classifier.predict_batch(frames)] == ["None"] * 20


def test_a_robot_hides_the_hand_only_where_the_sight_line_runs_below_its_top():
    from hsi.vision.view import occluding_share

    # camera 0.17 m up, robots 0.192 m tall, the hand at 1.2 m: the line is below a robot's top
    # for the first (0.192 - 0.17) / (1.2 - 0.17) = 2.1 % of the way
    high = ViewConfig(camera_height_m=0.17, occluder_height_m=0.192, hand_height_m=1.2, range_m=15.0)
    assert occluding_share(high) == pytest.approx(0.022 / 1.03)
    ahead = [(0.6, 0.0)]  # a robot 0.6 m straight ahead: its disc meets the line 0.495 m out
    assert sight((7.0, 0.0), math.pi, (0.0, 0.0, 0.0), ahead, high).visible  # 0.495 / 7 = 7 % > 2 %
    # held low (0.3 m), the line is below the robots' tops for (0.022 / 0.13) = 17 % of the way
    low = high.model_copy(update={"hand_height_m": 0.3})
    assert sight((7.0, 0.0), math.pi, (0.0, 0.0, 0.0), ahead, low).reason == "occluded"  # 7 % < 17 %
    assert sight((2.0, 0.0), math.pi, (0.0, 0.0, 0.0), ahead, low).visible  # 0.495 / 2 = 25 % > 17 %
    # a hand below the robots' tops: any robot on the line hides it, as in the flat world
    assert occluding_share(high.model_copy(update={"hand_height_m": 0.1})) == 1.0
    many = sights((7.0, 0.0), math.pi, [(0.0, 0.0, 0.0), (0.6, 0.0, 0.0)], low)
    assert [s.reason for s in many] == ["occluded", ""]
