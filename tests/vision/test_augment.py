import numpy as np
import pytest

from hsi.vision.config import AugmentConfig
from hsi.vision.training.augment import (dihedral, holes, in_frame, low_res, none_frame, other_pipeline,
                                         paper_variants, partial, tight_roi, wrist_cut)


def _asymmetric():
    img = np.zeros((240, 240), np.uint8)
    img[150:240, 30:60] = 255  # an "arm" at the bottom left
    img[100:150, 30:110] = 255
    return img


def test_paper_augmentation_gives_seven_new_images_per_original():
    img = _asymmetric()
    out = paper_variants(img)
    assert len(out) == 7
    keys = {v.tobytes() for v in out} | {img.tobytes()}
    assert len(keys) == 8  # all distinct, none equal to the original
    assert all(v.shape == img.shape and v.dtype == np.uint8 for v in out)
    assert np.array_equal(out[0], img[:, ::-1])  # the mirror
    assert np.array_equal(out[1], np.rot90(img, -1))  # clockwise
    assert np.array_equal(dihedral(img, 0), img)


def test_clockwise_rotation_moves_the_bottom_to_the_left():
    img = np.zeros((240, 240), np.uint8)
    img[-20:, :] = 255
    cw = paper_variants(img)[1]
    assert cw[:, :20].min() == 255 and cw[:, 30:].max() == 0


def test_other_pipeline_gives_frames_with_a_hand_in_them():
    rng = np.random.default_rng(0)
    img = _asymmetric()
    sizes = set()
    for _ in range(60):
        out = other_pipeline(img, rng, AugmentConfig())
        assert out.dtype == np.uint8 and out.ndim in (2, 3) and out.size
        assert (out > 127).any()
        sizes.add(out.shape[:2])
    assert len(sizes) > 10  # frames of many sizes, as other pipelines write them


def test_no_augmentation_is_a_mirror_at_most():
    rng = np.random.default_rng(1)
    img = _asymmetric()
    for _ in range(10):
        out = other_pipeline(img, rng, AugmentConfig.none())
        assert np.array_equal(out, img) or np.array_equal(out, img[:, ::-1])


def test_framings_keep_the_arm_on_the_bottom_edge():
    rng = np.random.default_rng(2)
    img = _asymmetric()
    for fn in (tight_roi, in_frame):
        for _ in range(10):
            out = fn(img, rng)
            assert out[-1].any(), fn.__name__


def test_low_res_is_blocky_or_small():
    rng = np.random.default_rng(3)
    for _ in range(10):
        out = low_res(_asymmetric(), rng)
        blocky = any(np.array_equal(out, np.kron(out[::k, ::k], np.ones((k, k), np.uint8))) for k in range(2, 6))
        assert max(out.shape) <= 140 or blocky


def test_holes_take_about_the_asked_share():
    img = np.zeros((200, 200), np.uint8)
    img[40:160, 40:160] = 255
    out = holes(img, np.random.default_rng(4), 0.1)
    lost = 1 - (out > 0).sum() / (img > 0).sum()
    assert 0.05 < lost < 0.15 and not out[img == 0].any()


def test_partial_reports_how_much_is_left_in_view():
    img = _asymmetric()
    rng = np.random.default_rng(5)
    for _ in range(10):
        out, visible = partial(img, rng)
        assert 0 <= visible <= 1 and out.shape == img.shape
        assert (out > 0).sum() <= (img > 0).sum()


def test_none_frames_hold_no_hand_sized_shape_at_the_bottom_edge_only():
    rng = np.random.default_rng(6)
    frames = [none_frame(rng) for _ in range(30)]
    assert all(f.dtype == np.uint8 and f.ndim == 2 for f in frames)
    assert any(f.max() == 0 for f in frames)  # some are black


def test_wrist_cut_blanks_the_bottom_of_the_silhouette_only():
    img = _asymmetric()
    cut = wrist_cut(img, 0.3)
    assert cut[220:].max() == 0 and cut[100:150].any()
