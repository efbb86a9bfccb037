from pathlib import Path

import cv2
import numpy as np
import pytest

from hsi import GESTURES
from hsi.sources import FolderSource, ImageSource, SourceError, open_source, read_image
from hsi.vision.render import HandRenderer


@pytest.mark.parametrize("spec, match", [
    ("bogus:1", "unknown source kind"),
    ("camera:x", "camera index"),
    ("video:/no/such/file.mp4", "not found"),
    ("folder:/no/such/dir", "not a folder"),
    ("render:Fist,Banana", "unknown gesture"),
    ("render:Fist:soon", "bad duration"),
    ("definitely-not-a-source", "bad source"),
    ("video:", "needs a path"),
    ("image:/no/such.png", "not found"),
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
    assert isinstance(src, FolderSource)
    # the broken file is a frame that could not be read, not a silent gap
    assert [(Path(f.name).name, f.label, f.image is None) for f in frames] == [
        ("x.png", "Peace", False), ("broken.jpg", None, True), ("fist_001.jpg", "Fist", False)]
    assert [f.t for f in frames] == pytest.approx([0, 1 / 30, 2 / 30])


def test_render_source_follows_its_script():
    with open_source("render:Fist:0.5,None:0.2", fps=30, hand=HandRenderer) as src:
        frames = list(src)
    assert len(frames) == 21
    assert [f.label for f in frames] == ["Fist"] * 15 + ["None"] * 6
    assert frames[10].image.shape == (240, 240) and frames[10].image.any()
    assert open_source("render", hand=HandRenderer).fps == 30


def test_a_rendered_hand_needs_the_renderer_from_its_caller():
    with pytest.raises(SourceError, match="needs a renderer") as e:
        open_source("render:Fist")
    assert "\n" not in str(e.value)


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
    src = open_source("render", hand=HandRenderer)
    assert {lab for lab, _ in src.script} == set(GESTURES)


def test_bare_paths_and_the_image_kind(tmp_path):
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), np.full((20, 20, 3), 40 * i, np.uint8))
    assert len(list(open_source(str(tmp_path)))) == 3  # a bare folder
    assert len(list(open_source(f"folder:{tmp_path}"))) == 3
    one = open_source(f"image:{tmp_path / 'f1.png'}")
    assert isinstance(one, ImageSource)
    (frame,) = list(one)
    assert frame.image.shape == (20, 20, 3) and frame.image[0, 0, 0] == 40
    assert isinstance(open_source(str(tmp_path / "f2.png")), ImageSource)  # a bare image path


def test_unreadable_inputs_fail_when_opened(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(SourceError, match="no images under"):
        open_source(str(tmp_path / "empty"))
    (tmp_path / "bad.png").write_text("x")
    with pytest.raises(SourceError, match="not a readable image"):
        open_source(f"image:{tmp_path / 'bad.png'}")
    with pytest.raises(SourceError, match="not a readable image"):
        read_image(tmp_path / "bad.png")
    (tmp_path / "bad.avi").write_text("x")
    with pytest.raises(SourceError, match="cannot open"):
        open_source(str(tmp_path / "bad.avi"))
    with pytest.raises(SourceError, match="cannot open camera 57"):
        open_source("57")
    with pytest.raises(SourceError, match="cannot open camera 57"):
        open_source("camera:57")


def test_read_image_keeps_greyscale_and_scales_16_bit(tmp_path):
    cv2.imwrite(str(tmp_path / "grey.png"), np.full((8, 8), 7, np.uint8))
    cv2.imwrite(str(tmp_path / "deep.png"), np.full((8, 8), 1000, np.uint16))
    assert read_image(tmp_path / "grey.png").shape == (8, 8)
    deep = read_image(tmp_path / "deep.png")
    assert deep.dtype == np.uint8 and deep.max() == 255
