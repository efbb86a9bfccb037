"""Eyes in the loop: rendered or real frames -> classifier -> filter -> events."""

import numpy as np
import pytest

from hsi.vision.training.bench import play, run_bench, score, transition_scripts
from hsi.vision.eyes import Detection, FrameBank, LabelEyes, VisionEyes, make_eyes


def test_every_transition_of_the_rendered_bench(classifier):
    """No false and no missed events over transitions between every pair of gestures, and the
    event follows the first frame of its gesture within 250 ms at 30 frames/s (median)."""
    total = run_bench(lambda i: VisionEyes(classifier, seed=500 + i))
    assert total.expected == 30 * 2 + 4 + 2
    assert total.false == 0 and total.missed == 0, total.details
    assert np.median(total.latencies) <= 0.25
    assert max(total.latencies) <= 0.4


def test_real_silhouettes_from_held_out_blocks(classifier, data_dir):
    from hsi.vision.training.evaluate import heldout_split

    _, split = heldout_split(data_dir)
    scripts = transition_scripts()[::3]  # a third of the pairs keeps the suite fast
    total = run_bench(lambda i: VisionEyes(classifier, frames=FrameBank(split.test, seed=i)), scripts)
    assert total.missed == 0 and total.false == 0, total.details


def test_fist_c_fist_c_gives_four_events(classifier):
    script = [("None", 0.3), ("Fist", 1.0), ("C", 1.0), ("Fist", 1.0), ("C", 1.0), ("None", 0.3)]
    events = play(VisionEyes(classifier, seed=7), script)
    assert [e.gesture for e in events] == ["Fist", "C", "Fist", "C"]


def test_same_seed_same_events(classifier):
    script = transition_scripts()[4]
    a = play(VisionEyes(classifier, seed=3), script)
    b = play(VisionEyes(classifier, seed=3), script)
    assert a == b


def test_see_batches_frames_between_calls(classifier):
    eyes = VisionEyes(classifier, seed=1, keep_log=True)
    eyes.see("None", 0.0)
    events = eyes.see("Palm", 1.0)  # one call covering a second: 30 frames
    assert len(eyes.log.t) == 31 and [e.gesture for e in events] == ["Palm"]
    assert 0.0 < events[0].t <= 1.0


def test_see_frame_with_background_subtraction(classifier):
    from hsi.vision.render import Pose, render_pose

    rng = np.random.default_rng(0)
    scene = np.clip(rng.normal(120, 30, (480, 640)), 0, 255).astype(np.uint8)
    eyes = VisionEyes(classifier, silhouette="background", background_frames=5)
    hand = np.zeros((480, 640), np.uint8)
    hand[:, 80:560] = np.kron(render_pose("Fist", Pose()), np.ones((2, 2), np.uint8))
    events = []
    for i in range(5):
        events += eyes.see_frame(scene, i / 30)
    for i in range(5, 30):
        frame = np.where(hand > 0, 250, scene).astype(np.uint8)
        events += eyes.see_frame(frame, i / 30)
    assert [e.gesture for e in events] == ["Fist"]


def test_make_eyes_kinds(data_dir):
    assert isinstance(make_eyes("label"), LabelEyes)
    assert isinstance(make_eyes("render"), VisionEyes)
    assert isinstance(make_eyes("frames", frames_dir=data_dir), VisionEyes)
    with pytest.raises(ValueError, match="unknown eyes"):
        make_eyes("psychic")
    with pytest.raises(ValueError):
        make_eyes("frames")


def test_score_counts_false_and_missed():
    script = [("None", 0.5), ("Fist", 1.0), ("C", 1.0)]
    s = score(script, [Detection("Fist", 0.9, 0.7), Detection("L", 0.9, 1.2)])
    assert (s.expected, s.false, s.missed) == (2, 1, 1)
    assert s.latencies == [pytest.approx(0.2)]
