"""The eyes on the landmark recognizer: the same temporal filter, its abstain rule, and what the
console is told of the hand. A scripted recognizer stands in for the models here (it says what
each frame shows, and where the hand is), so each rule is tested alone; the real models on real
photos are tested in test_landmark_eyes_real.py."""

from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from hsi import GESTURES
from hsi.config import Recognizer
from hsi.messages import EyesView, HandSeen
from hsi.vision.eyes import LandmarkEyes, make_eyes
from hsi.vision.prediction import Prediction


@dataclass
class Hand:
    points: np.ndarray
    box: np.ndarray
    handedness: float = 0.9
    tracked: bool = False


def prediction(what: str) -> Prediction:
    """A frame showing a gesture, or giving no command for a reason (`hsi.vision.landmarks`' rule)."""
    if what in GESTURES[:-1]:
        return Prediction(what, 0.95, {g: 0.95 if g == what else 0.05 / 6 for g in GESTURES}, what, None)
    raw = "None" if what in ("unknown_shape", "no_hand") else "Fist"
    return Prediction("None", 0.5, {g: 1 / 7 for g in GESTURES}, raw, what)


class Scripted:
    """A recognizer that answers a script, one entry per frame; a hand in the middle of the frame
    whenever the entry is not ``no_hand``."""

    def __init__(self, script: list[str]) -> None:
        self.script, self.k, self.last_hand = list(script), 0, None

    def predict(self, frame: np.ndarray) -> Prediction:
        what = self.script[self.k]
        self.k += 1
        h, w = frame.shape[:2]
        pts = np.stack([np.linspace(0.3, 0.6, 21) * w, np.linspace(0.7, 0.2, 21) * h, np.zeros(21)], 1).astype(np.float32)
        box = np.array([[0.2 * w, 0.1 * h], [0.7 * w, 0.1 * h], [0.7 * w, 0.8 * h], [0.2 * w, 0.8 * h]], np.float32)
        self.last_hand = None if what == "no_hand" else Hand(pts, box)
        return prediction(what)


FRAME = np.full((480, 640, 3), (40, 90, 160), np.uint8)  # a colour frame


def events(script: list[str], fps: float = 30.0) -> list[str]:
    eyes = LandmarkEyes(Scripted(script), fps=fps)
    return [d.gesture for i in range(len(script)) for d in eyes.see_frame(FRAME, i / fps)]


def test_unsure_frames_neither_make_nor_release_a_gesture():
    # Fist held, its frames unsure for half a second: still one Fist; a hand shape outside the
    # vocabulary then releases it, and the next Fist is a second command
    script = ["Fist"] * 10 + ["uncertain"] * 8 + ["ambiguous"] * 7 + ["Fist"] * 10 + ["unknown_shape"] * 10 + ["Fist"] * 10
    assert events(script) == ["Fist", "Fist"]
    assert events(["uncertain"] * 5 + ["ambiguous"] * 5) == []  # unsure frames alone make nothing


@pytest.mark.parametrize("no_command", ["no_hand", "unknown_shape", "low_presence"])
def test_frames_that_say_no_command_release_a_held_gesture(no_command):
    assert events(["Palm"] * 10 + [no_command] * 10 + ["Palm"] * 10) == ["Palm", "Palm"]


def test_the_filter_is_scaled_to_the_frames_rate():
    """At 15 frames/s two frames of three enter a gesture (3 of 5 at 30): two frames are enough."""
    assert events(["no_hand"] * 3 + ["C"] * 2, fps=15.0) == ["C"]
    assert events(["no_hand"] * 3 + ["C"] * 2, fps=30.0) == []


def test_the_view_tells_the_console_where_the_hand_is_and_why_no_command():
    eyes = LandmarkEyes(Scripted(["Peace", "no_hand", "unknown_shape"]), fps=30.0)
    eyes.see_frame(FRAME, 0.0)
    v = eyes.view(0.0, None)
    assert v.recognizer == "landmarks" and v.reason == "" and v.predicted == "Peace"
    assert isinstance(v.hand, HandSeen) and len(v.hand.points) == 21 and len(v.hand.box) == 4
    assert v.hand.points[0] == pytest.approx((0.3, 0.7)) and v.hand.box[2] == pytest.approx((0.7, 0.8))
    assert EyesView.model_validate_json(v.encode()) == v  # what the console receives
    eyes.see_frame(FRAME, 1 / 30)
    v = eyes.view(1 / 30, None)
    assert v.reason == "no_hand" and v.hand is None and v.predicted == "None"
    eyes.see_frame(FRAME, 2 / 30)
    assert eyes.view(2 / 30, None).reason == "unknown_shape"


def test_a_landmark_off_the_frame_is_clipped_into_the_messages_bounds():
    class Far(Scripted):
        def predict(self, frame):
            p = super().predict(frame)
            self.last_hand.points[4] = (5000.0, -900.0, 0.0)  # an extrapolated thumb tip
            return p

    eyes = LandmarkEyes(Far(["L"]), fps=30.0)
    eyes.see_frame(FRAME, 0.0)
    assert eyes.view(0.0, None).hand.points[4] == (2.0, -1.0)


def test_the_picture_is_the_colour_frame_itself():
    eyes = LandmarkEyes(Scripted(["Ok"]), fps=30.0)
    eyes.see_frame(FRAME, 0.0)
    img = cv2.imdecode(np.frombuffer(eyes.jpeg(), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (240, 320, 3)  # 4:3 like the camera: no silhouette beside it
    assert np.abs(img.reshape(-1, 3).mean(0) - (40, 90, 160)).max() < 4  # its colours


def test_landmark_eyes_are_for_live_frames_only():
    with pytest.raises(ValueError, match="silhouette recognizer"):
        make_eyes("render", recognizer=Recognizer.LANDMARKS)
    with pytest.raises(ValueError, match="background subtraction"):
        make_eyes("live", recognizer=Recognizer.LANDMARKS, silhouette="background")
    with pytest.raises(ValueError, match="their own"):
        make_eyes("live", recognizer=Recognizer.LANDMARKS, classifier=Scripted([]))


@pytest.mark.parametrize("bad", [
    {"points": [(0.5, 0.5)] * 20, "box": [(0, 0)] * 4, "right": 0.5},  # 20 landmarks
    {"points": [(0.5, 0.5)] * 21, "box": [(0, 0)] * 3, "right": 0.5},  # a box of three corners
    {"points": [(0.5, 7.0)] * 21, "box": [(0, 0)] * 4, "right": 0.5},  # far outside the frame
    {"points": [(0.5, float("nan"))] * 21, "box": [(0, 0)] * 4, "right": 0.5},
    {"points": [(0.5, 0.5)] * 21, "box": [(0, 0)] * 4, "right": 1.5},
])
def test_a_malformed_hand_is_refused(bad):
    with pytest.raises(ValueError):
        HandSeen(**bad)


def test_a_reason_is_a_short_word():
    with pytest.raises(ValueError):
        EyesView(stamp=0.0, reason="<script>")
    with pytest.raises(ValueError):
        EyesView(stamp=0.0, reason="x" * 33)
