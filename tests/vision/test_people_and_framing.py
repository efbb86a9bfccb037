"""The real hand sets and their held-out blocks; a webcam's framing of a real hand; the pipeline
bringing a tilted hand, or one whose arm ends mid-frame, back to the hand it saw upright."""

from pathlib import Path

import numpy as np
import pytest

from hsi.sources import read_image
from hsi.vision.config import PreprocessConfig
from hsi.vision.preprocess import analyse, silhouette
from hsi.vision.training.framing import Placement, binary, place
from hsi.vision.training.people import available_sets, emojinator, find_other_hands, stes

OTHER = Path(__file__).resolve().parents[2] / ".." / "shared" / "datasets" / "other-hands"


@pytest.fixture(scope="module")
def other_hands():
    root = find_other_hands()
    if root is None:
        pytest.fail(f"other-hands not found (expected at {OTHER.resolve()} or $HSI_OTHER_HANDS)", pytrace=False)
    return root


def _iou(a, b):
    a, b = a > 127, b > 127
    return (a & b).sum() / max(1, (a | b).sum())


def test_held_out_blocks_are_contiguous_runs_apart_from_training(other_hands):
    ps = emojinator(other_hands / "emojinator")
    assert {"Fist", "L", "Ok", "Palm", "Peace"} <= set(ps.classes) and "C" not in ps.classes
    for part in (ps.split.val, ps.split.test):
        assert part
        held = {(s.path.parent.name, s.path.stem.split("_")[0], s.frame) for s in part}
        train = {(s.path.parent.name, s.path.stem.split("_")[0], s.frame) for s in ps.split.train}
        assert not held & train
        # no training frame within the guard band of a held-out one of the same capture
        for lab, cls, f in list(held)[:200]:
            assert all((lab, cls, f + d) not in train for d in range(-5, 6))
    # every original class of None (six unknown gestures) is held out in part
    assert {s.path.stem.split("_")[0] for s in ps.split.test if s.label == "None"} == {"g1", "g5", "g6", "g7", "g8", "g9"}


def test_stes_is_judged_on_its_own_test_files(other_hands):
    ps = stes(other_hands / "stes")
    assert ps.split.test and all(s.path.name.startswith("test_") for s in ps.split.test)
    assert all(s.path.name.startswith("train_") for s in ps.split.train + ps.split.val)
    assert set(ps.classes) == {"Fist", "L", "Palm", "Peace", "None"}


def test_a_named_set_that_is_missing_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        available_sets(other_dir=tmp_path, names=("kojak", "stes"))
    with pytest.raises(ValueError, match="unknown hand set"):
        available_sets(names=("kojak", "bob"))


@pytest.fixture(scope="module")
def kojak_masks(data_dir):
    names = ["palm_420.jpg", "fist_420.jpg", "L_420.jpg", "peace_420.jpg", "okay_420.jpg", "C_160.jpg"]  # test blocks
    return [binary(read_image(data_dir / n)) for n in names]


def test_a_placement_frames_the_hand_as_asked(kojak_masks):
    m = kojak_masks[0]
    off = place(m, Placement(height=0.5, cx=0.5, cy=0.45))
    assert off.shape == (480, 640) and set(np.unique(off)) <= {0, 255}
    assert off[-1].any()  # the arm runs off the bottom edge
    sleeve = place(m, Placement(height=0.5, cx=0.5, cy=0.45, sleeve=0.5))
    assert not sleeve[-1].any() and not sleeve[:, 0].any() and not sleeve[:, -1].any() and not sleeve[0].any()
    ys, xs = np.nonzero(sleeve)
    assert 0.35 * 480 < ys.mean() < 0.65 * 480 and 0.4 * 640 < xs.mean() < 0.6 * 640
    small = place(m, Placement(height=0.2, cx=0.3, cy=0.5, sleeve=0.3))
    assert 0.1 * 640 < np.nonzero(small)[1].mean() < 0.45 * 640
    assert (small > 0).sum() < 0.25 * (sleeve > 0).sum()


@pytest.mark.parametrize("rows", [30])
def test_an_arm_that_ends_just_short_of_the_edge_gives_the_same_silhouette(kojak_masks, rows):
    """The issue's failure: the arm off the bottom edge read right, the same frame with its bottom
    30 rows blacked out (a dark sleeve) abstained, because the whole forearm stayed in the
    silhouette. Now the arm is found although it touches no edge, and cut the same way."""
    found = []
    for m in kojak_masks:
        frame = place(m, Placement(height=0.5, cx=0.5, cy=0.4))
        sleeve = frame.copy()
        sleeve[-rows:] = 0
        sil, geom = analyse(sleeve)
        found.append(geom.found and geom.edge == "sleeve" and _iou(sil, silhouette(frame)) > 0.8)
    # a compact hand (an L with its thumb out over a short forearm) shows no long axis to find
    # its arm by: at most one of the six may keep its stub uncut
    assert sum(found) >= 5, found


def _axis_deg(sil) -> float:
    """Orientation of a silhouette's principal axis, degrees from vertical."""
    import cv2

    mu = cv2.moments((sil > 127).astype(np.uint8), binaryImage=True)
    return float(np.degrees(0.5 * np.arctan2(2 * mu["mu11"], mu["mu02"] - mu["mu20"])))


# Fist and Palm: broad shapes whose overlap shows a tilt. Peace's two thin fingers and L's thumb
# overlap little at any angle and pull the centroid the arm's direction is taken from: their
# residual tilt is the model's to read (see the framing table of scripts/bench_recognition.py).
@pytest.mark.parametrize("gesture", ["Fist", "Palm"])
@pytest.mark.parametrize("angle", [-40.0, 40.0])
@pytest.mark.parametrize("sleeve", [None, 1.0])
def test_a_tilted_arm_is_turned_towards_upright(gesture, angle, sleeve):
    """A rendered hand on a straight arm, tilted by 40 degrees in the camera frame, its arm off the
    frame or ending at a sleeve, is turned until its arm is about `arm_tilt_keep` (12) degrees from
    straight down: much nearer the upright hand than the same frame left unturned. (The arm's
    direction is taken from the hand's centroid, which spread fingers pull aside by a few degrees:
    the model is trained on these residual tilts.)"""
    from hsi.vision.render import Pose, render_pose

    m = render_pose(gesture, Pose(x=0.5, y=0.78, scale=1.1))
    upright = silhouette(place(m, Placement(height=0.5, cx=0.5, cy=0.4)))
    frame = place(m, Placement(height=0.5, cx=0.5, cy=0.4, angle=angle, sleeve=sleeve))
    sil, geom = analyse(frame)
    assert geom.edge == ("sleeve" if sleeve is not None else "bottom")
    unturned, _ = analyse(frame, PreprocessConfig(arm_tilt_keep=90))
    assert _iou(sil, upright) > _iou(unturned, upright) + 0.05
