"""Which recognizer a source gets when none is asked for: landmarks for a live camera and colour
pictures, the paper's silhouette CNN for greyscale ones and rendered hands (issue 23)."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from hsi.config import Recognizer
from hsi.sources import is_colour, open_source
from hsi.vision.recognizer import default_recognizer
from hsi.vision.render import HandRenderer

RGB = Path(__file__).parents[1] / ".." / "shared" / "datasets" / "rgb-hands"
SILHOUETTES = Path(__file__).parents[1] / ".." / "shared" / "datasets" / "silhouettes"


def video(path: Path, frames: list[np.ndarray]) -> str:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (frames[0].shape[1], frames[0].shape[0]))
    for f in frames:
        writer.write(f if f.ndim == 3 else cv2.cvtColor(f, cv2.COLOR_GRAY2BGR))
    writer.release()
    return f"video:{path}"


def photo(name: str = "habul/Palm/B_0.jpg") -> np.ndarray:
    img = cv2.imread(str(RGB / name))
    assert img is not None, f"{RGB / name} missing (the rgb-hands set)"
    return img


def test_a_colour_video_gets_landmarks_and_a_silhouette_video_the_cnn(tmp_path):
    with open_source(video(tmp_path / "room.mp4", [photo()] * 5)) as src:
        assert default_recognizer(src) is Recognizer.LANDMARKS
        assert len(list(src)) == 5  # (peeking took no frame away)
    sil = HandRenderer(3).frame("Fist", 0.0)
    with open_source(video(tmp_path / "sil.mp4", [sil] * 5)) as src:  # greyscale stored as BGR, through the codec
        assert default_recognizer(src) is Recognizer.SILHOUETTE


def test_folders_and_images_by_their_first_picture(tmp_path):
    assert default_recognizer(open_source(f"folder:{RGB / 'hawkcodesz'}")) is Recognizer.LANDMARKS
    assert default_recognizer(open_source(f"folder:{SILHOUETTES}")) is Recognizer.SILHOUETTE
    assert default_recognizer(open_source(f"image:{RGB / 'thanakrit' / 'L' / sorted((RGB / 'thanakrit' / 'L').iterdir())[0].name}")) \
        is Recognizer.LANDMARKS
    grey = tmp_path / "grey.png"
    cv2.imwrite(str(grey), cv2.cvtColor(photo(), cv2.COLOR_BGR2GRAY))  # a greyscale photo of a room
    assert default_recognizer(open_source(f"image:{grey}")) is Recognizer.SILHOUETTE


def test_a_rendered_hand_and_no_source_get_the_cnn():
    assert default_recognizer(open_source("render:Fist:0.2", hand=HandRenderer)) is Recognizer.SILHOUETTE
    assert default_recognizer(None) is Recognizer.SILHOUETTE


def test_a_live_camera_gets_landmarks_without_a_frame_read():
    class Camera:
        fps, is_camera = 30.0, True

        def peek(self):
            raise AssertionError("a camera's frame would be lost")

    assert default_recognizer(Camera()) is Recognizer.LANDMARKS


@pytest.mark.parametrize("name", ["habul/C/C_0.jpg", "hands4all", "hawkcodesz", "thanakrit"])
def test_every_set_of_colour_photos_is_colour_and_its_grey_copy_is_not(name):
    folder = RGB / name
    path = folder if folder.is_file() else sorted(p for p in folder.rglob("*.jpg"))[0]
    img = cv2.imread(str(path))
    assert is_colour(img)
    grey = cv2.cvtColor(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
    ok, jpg = cv2.imencode(".jpg", grey)
    assert not is_colour(cv2.imdecode(jpg, cv2.IMREAD_COLOR)) and not is_colour(grey[..., 0])
