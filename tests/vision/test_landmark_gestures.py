"""The landmark gesture recognizer on real colour photos (../shared/datasets/rgb-hands): its
features' invariances on real hands, the shipped model through the whole pipeline, unknown
shapes, photos without a hand, the recognizer's surface, and adapt on a held-out set."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from hsi import GESTURES
from hsi.sources import read_image
from hsi.vision.landmarks.features import FEATURES, N_FEATURES, features, features_batch
from hsi.vision.training.landmark_data import find_rgb_hands, list_photos

PER_LABEL = 4  # photos per label and set read by the shared fixture (112 photos)


@pytest.fixture(scope="session")
def rgb_dir():
    """The real colour photos. Missing data fails (a skip would hide a broken set-up)."""
    try:
        return find_rgb_hands()
    except ValueError as e:
        pytest.fail(str(e), pytrace=False)


@pytest.fixture(scope="session")
def recognizer():
    from hsi.vision.landmarks.recognizer import load_recognizer

    return load_recognizer(threads=1, tracking=False)


@pytest.fixture(scope="session")
def photos(rgb_dir):
    """`PER_LABEL` photos per label and set, spread over each capture."""
    out = []
    by = {}
    for ph in list_photos(rgb_dir):
        by.setdefault((ph.set, ph.label), []).append(ph)
    for group in by.values():
        out += [group[int(i)] for i in np.linspace(0, len(group) - 1, PER_LABEL).round()]
    return out


@pytest.fixture(scope="session")
def read(photos, recognizer):
    """Each photo through the whole pipeline: (photo, hand or None, prediction)."""
    rows = []
    for ph in photos:
        pred = recognizer.predict_batch([read_image(ph.path)])[0]
        rows.append((ph, recognizer.last_hand, pred))
    return rows


@pytest.fixture(scope="session")
def hands(read):
    """The real hands found: (N, 21, 3) points, (N,) handedness, their labels."""
    found = [(h, ph.label) for ph, h, _ in read if h is not None]
    assert len(found) >= 0.8 * len(read), "the landmarker found too few hands to test on"
    return (np.stack([h.points for h, _ in found]), np.array([h.handedness for h, _ in found]),
            np.array([lab for _, lab in found]))


# --- features ------------------------------------------------------------------------------------

def _rotate(points: np.ndarray, deg: float, centre: tuple[float, float]) -> np.ndarray:
    a = np.radians(deg)
    out = points.copy()
    x, y = points[:, 0] - centre[0], points[:, 1] - centre[1]
    out[:, 0], out[:, 1] = np.cos(a) * x - np.sin(a) * y + centre[0], np.sin(a) * x + np.cos(a) * y + centre[1]
    return out


@settings(max_examples=60, deadline=None)
@given(i=st.integers(0, 10_000), dx=st.floats(-500, 500), dy=st.floats(-500, 500), scale=st.floats(0.2, 5.0),
       deg=st.floats(-180, 180), mirror=st.booleans())
def test_features_ignore_position_scale_rotation_and_mirror(hands, i, dx, dy, scale, deg, mirror):
    """A real hand moved, scaled (x, y and z alike, as a nearer hand is), turned in the image
    plane and mirrored (a selfie camera: x flipped, and the landmarker's handedness with it)
    gives the same features."""
    pts, hd, _ = hands
    p, h = pts[i % len(pts)].astype(np.float64), float(hd[i % len(hd)])
    q = _rotate(p, deg, (320.0, 240.0)) * scale
    q[:, :2] += (dx, dy)
    if mirror:
        q[:, 0], h2 = 640.0 - q[:, 0], 1.0 - h
    else:
        h2 = h
    np.testing.assert_allclose(features(q, h2), features(p, h), atol=2e-4)


def test_features_tell_the_gestures_apart(hands):
    """Not invariant to everything: the mean feature vectors of any two gestures on real hands
    differ, by far more than a hand differs from itself moved."""
    pts, hd, labels = hands
    x = features_batch(pts, hd)
    assert x.shape == (len(pts), N_FEATURES) and np.isfinite(x).all()
    assert sum(n for _, n in FEATURES) == N_FEATURES
    means = {g: x[labels == g].mean(0) for g in GESTURES[:-1]}
    gaps = [np.abs(means[a] - means[b]).max() for a in means for b in means if a < b]
    assert min(gaps) > 0.1


def test_a_wrong_handedness_only_flips_the_signed_angles(hands):
    """The handedness decides the mirror, and the mirror only the sign of the signed image-plane
    blocks (`bend2d`, `spread`): a landmarker that names the wrong hand changes nothing else."""
    pts, hd, _ = hands
    a, b = features_batch(pts, hd), features_batch(pts, 1 - hd)
    start = np.cumsum([0] + [n for _, n in FEATURES])
    signed = np.zeros(N_FEATURES, bool)
    for k, (name, _) in enumerate(FEATURES):
        if name in ("bend2d", "spread"):
            signed[start[k]:start[k + 1]] = True
    np.testing.assert_allclose(a[:, signed], -b[:, signed], atol=1e-5)
    np.testing.assert_allclose(a[:, ~signed], b[:, ~signed], atol=1e-5)
    assert np.abs(a[:, signed]).max() > 0.1


# --- the shipped model, whole pipeline ------------------------------------------------------------

def test_shipped_model_reads_the_photos(read):
    """Every photo given whole to the pipeline (detector included; no hand found is a miss). These
    photos are among the shipped model's training photos, so the bar only catches breakage; the
    figures on people it did not see are the leave-one-set-out ones of the bench script."""
    gestures = [(ph.label, p.gesture) for ph, _, p in read if ph.label != "None"]
    right = np.mean([t == c for t, c in gestures])
    wrong = np.mean([c not in (t, "None") for t, c in gestures])
    assert right >= 0.85 and wrong <= 0.03
    for g in GESTURES[:-1]:
        assert np.mean([c == g for t, c in gestures if t == g]) >= 0.6, g


def test_unknown_shapes_give_no_command(read):
    """ASL D, I, W, Y (index up, pinky up, three fingers, thumb and pinky): no command, nearly always."""
    nones = [p for ph, _, p in read if ph.label == "None"]
    assert len(nones) == 4 * PER_LABEL
    assert sum(p.gesture != "None" for p in nones) <= 1
    assert all(p.reason in ("unknown_shape", "no_hand", "low_presence", "uncertain", "ambiguous")
               for p in nones if p.gesture == "None")


def test_no_hand_is_none_never_an_error(recognizer):
    rng = np.random.default_rng(0)
    for frame in (np.zeros((480, 640, 3), np.uint8), rng.integers(0, 256, (480, 640, 3), dtype=np.uint8),
                  np.full((120, 160), 200, np.uint8)):
        p = recognizer.predict(frame)
        assert (p.gesture, p.reason, p.raw) == ("None", "no_hand", "None")
        assert abs(sum(p.probs.values()) - 1) < 1e-6 and recognizer.last_hand is None


# --- the recognizer's surface ---------------------------------------------------------------------

def test_tracking_follows_a_video_and_batches_do_not(rgb_dir):
    """With tracking, the second frame of a still hand is tracked (no detector run); a batch of
    photos is never tracked; reset forgets the hand."""
    from hsi.vision.landmarks.recognizer import load_recognizer

    frame = read_image(rgb_dir / "hands4all" / "Palm" / sorted(p.name for p in (rgb_dir / "hands4all" / "Palm").iterdir())[5])
    rec = load_recognizer(tracking=True)
    assert rec.tracking and rec.path.name == "gesture_landmarks.npz"
    first, second = rec.predict(frame), rec.predict(frame)
    assert rec.last_hand is not None and rec.last_hand.tracked
    assert first.gesture == second.gesture == "Palm"
    runs = rec.landmarker.stats.detector_runs
    rec.predict_batch([frame, frame])
    assert rec.landmarker.stats.detector_runs >= runs + 2 and not rec.last_hand.tracked
    rec.reset()
    assert rec.last_hand is None


# --- adapt -----------------------------------------------------------------------------------------

@pytest.mark.slow
def test_adapt_improves_a_set_the_base_never_saw():
    """A base trained on three sets (the shipped model's own training hands, which its file
    carries), adapted on the first half of the fourth set's photos: the rest of that set is read
    better, and the three others about as well."""
    from hsi.vision.landmarks.gesture_model import GestureModel
    from hsi.vision.training.landmark_adapt import LandmarkAdaptConfig, adapt_model, first_half, replay_data
    from hsi.vision.training.landmark_train import LandmarkTrainConfig, fit, predict_data, scores

    hands = replay_data(GestureModel.load())
    target = "hawkcodesz"
    other, mine = hands.where(hands.set != target), hands.where(hands.set == target)
    base = fit(other, LandmarkTrainConfig(epochs=12))
    base = GestureModel(base.mean, base.scale, base.layers, GestureModel.load().reject,
                        replay={"replay_points": other.points.astype(np.float16),
                                "replay_handedness": other.handedness.astype(np.float16),
                                "replay_labels": other.y.astype(np.int8), "replay_sets": other.set,
                                "replay_letters": other.letter, "replay_names": other.path})
    first = first_half(mine)
    tuned = adapt_model(base, mine.where(first), LandmarkAdaptConfig(epochs=6))
    rest = mine.where(~first)
    before, after = (scores(predict_data(m, rest), rest.labels) for m in (base, tuned))
    assert after["right"] >= before["right"] and after["right"] >= 0.9
    assert after["wrong"] <= max(before["wrong"], 0.02)
    o_before, o_after = (scores(predict_data(m, other), other.labels) for m in (base, tuned))
    assert o_after["right"] >= o_before["right"] - 0.03
