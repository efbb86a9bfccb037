import cv2
import numpy as np
import pytest

from hsi import GESTURES
from hsi.vision.sources import FolderSource, SourceError, open_source


@pytest.mark.parametrize("spec, match", [
    ("bogus:1", "unknown source kind"),
    ("camera:x", "camera index"),
    ("video:/no/such/file.mp4", "not found"),
    ("folder:/no/such/dir", "not a folder"),
    ("render:Fist,Banana", "unknown gesture"),
    ("render:Fist:soon", "bad duration"),
    ("definitely-not-a-source", "bad source"),
])
def test_bad_specs_are_one_line_errors(spec, match):
    with pytest.raises(SourceError, match=match) as e:
        open_source(spec)
    assert "\n" not in str(e.value)


def test_folder_source_labels_from_subfolders_and_prefixes(tmp_path):
    (tmp_path / "Peace").mkdir()
    cv2.imwrite(str(tmp_path / "Peace" / "x.png"), np.zeros((30, 30), np.uint8))
    cv2.imwrite(str(tmp_path / "fist_001.jpg"), np.zeros((30, 30), np.uint8))
    (tmp_path / "broken.jpg").write_bytes(b"not an image")
    with open_source(f"folder:{tmp_path}") as src:
        frames = list(src)
    assert sorted(f.label for f in frames) == ["Fist", "Peace"]
    assert isinstance(src, FolderSource)


def test_render_source_follows_its_script():
    with open_source("render:Fist:0.5,None:0.2", fps=30) as src:
        frames = list(src)
    assert len(frames) == 21
    assert [f.label for f in frames] == ["Fist"] * 15 + ["None"] * 6
    assert frames[10].image.shape == (240, 240) and frames[10].image.any()
    assert open_source("render").fps == 30


def test_video_file_source(tmp_path):
    path = tmp_path / "clip.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, (64, 48))
    assert w.isOpened()
    for i in range(10):
        w.write(np.full((48, 64, 3), i * 20, np.uint8))
    w.release()
    with open_source(f"video:{path}") as src:
        frames = list(src)
    assert len(frames) == 10 and frames[0].image.shape[:2] == (48, 64)
    assert frames[1].t == pytest.approx(1 / src.fps)


def test_render_script_default_covers_every_gesture():
    src = open_source("render")
    assert {lab for lab, _ in src.script} == set(GESTURES)
