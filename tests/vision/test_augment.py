import numpy as np

from hsi.vision.training.augment import dihedral, paper_variants, random_augment, wrist_cut
from hsi.vision.config import AugmentConfig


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


def test_random_augment_stays_a_binary_silhouette_of_the_same_size():
    rng = np.random.default_rng(0)
    img = _asymmetric()
    for _ in range(30):
        out = random_augment(img, rng, AugmentConfig())
        assert out.shape == (240, 240) and out.dtype == np.uint8
        assert set(np.unique(out).tolist()) <= {0, 255}
        assert out.any()


def test_wrist_cut_blanks_the_bottom_of_the_silhouette_only():
    img = _asymmetric()
    cut = wrist_cut(img, 0.3)
    assert cut[220:].max() == 0 and cut[100:150].any()
