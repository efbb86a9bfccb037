"""The live operator on landmarks, as a process: a colour webcam video of real photos (people in
their rooms, rgb-hands) through ``hsi operator --source video:FILE --recognizer landmarks``, the
palm detector, the hand-landmark model, the landmark classifier and the filter, onto hsi/gesture
over zenoh. Exactly the gestures shown come out: none for the hand shapes outside our vocabulary
between them, one per gesture across direct switches."""

import numpy as np
import pytest

from hsi.vision.training.color_video import SetPhotos, write_color_video
from hsi.vision.training.landmark_data import find_rgb_hands
from hsi.vision.training.webcam import UNKNOWN
from tests.test_live_operator import _events_of

pytestmark = pytest.mark.slow  # separate processes, whole videos through the models


SCRIPT = [(UNKNOWN, 1.0), ("Palm", 1.2), ("Fist", 1.1), (UNKNOWN, 1.0), ("C", 1.3), ("Peace", 1.0), (UNKNOWN, 0.9),
          ("L", 1.2), ("Ok", 1.1), ("Fist", 1.2), (UNKNOWN, 1.0)]


@pytest.mark.parametrize("person", ["hands4all", "thanakrit"])
async def test_a_colour_video_of_real_photos_becomes_exactly_its_gestures(tmp_path, person):
    clip = tmp_path / f"{person}.mp4"
    write_color_video(SetPhotos.of(find_rgb_hands() / person), SCRIPT, np.random.default_rng(11), clip)
    got = await _events_of(clip, timeout_s=240.0, args=("--recognizer", "landmarks"))
    assert [e.gesture for e in got] == [g for g, _ in SCRIPT if g != UNKNOWN]
    assert [e.seq for e in got] == list(range(len(got)))


async def test_a_colour_video_gets_landmarks_by_default(tmp_path):
    """No --recognizer: a colour video is read by the landmarks (the silhouette CNN would see a
    face and a room through a threshold)."""
    clip = tmp_path / "default.mp4"
    script = [(UNKNOWN, 0.8), ("Peace", 1.2), (UNKNOWN, 0.8), ("Palm", 1.2), (UNKNOWN, 0.8)]
    write_color_video(SetPhotos.of(find_rgb_hands() / "hawkcodesz"), script, np.random.default_rng(4), clip)
    got = await _events_of(clip, timeout_s=180.0)
    assert [e.gesture for e in got] == ["Peace", "Palm"]
