"""Bad input to the eyes through the command line, as a user meets it (issue 23): a corrupt or
missing model file, a camera that is absent, a file that is no video or no image, a recognizer
that does not exist: one line on stderr and exit 2, never a traceback. A video that ends, and
frames without a hand, are no error at all."""

import numpy as np
import pytest

from hsi.transport.zenoh_bus import free_port
from tests.processes import hsi, hsi_processes


def one_line(p, message: str) -> None:
    assert p.returncode == 2, (p.stdout, p.stderr)
    assert message in p.stderr, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr, p.stderr


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A short colour video, a dark one, a corrupt model of each kind, files that are no video or image."""
    import cv2

    d = tmp_path_factory.mktemp("bad")
    frames = [np.full((480, 640, 3), (30, 80, 150), np.uint8)] * 10
    for name, fr in (("ok.mp4", frames), ("dark.mp4", [np.zeros((480, 640, 3), np.uint8)] * 45)):
        w = cv2.VideoWriter(str(d / name), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (640, 480))
        for f in fr:
            w.write(f)
        w.release()
    (d / "corrupt.npz").write_bytes(b"PK\x03\x04 not really a zip")
    (d / "corrupt.onnx").write_bytes(b"\x08\x07 not really a model")
    (d / "model.pt").write_bytes(b"a torch file a robot cannot read")
    (d / "garbage.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + bytes(200))
    (d / "text.jpg").write_text("this is not a picture")
    return d


@pytest.mark.parametrize("args, message", [
    (["operator", "--source", "camera:0", "--recognizer", "skin"], "--recognizer: use silhouette or landmarks, not 'skin'"),
    (["operator", "--recognizer", "landmarks"], "--recognizer landmarks reads a camera or a recording"),
    (["run", "--no-out", "--eyes", "render", "--recognizer", "landmarks"], "--recognizer landmarks reads a camera"),
    (["run", "--no-out", "--perception", "onboard", "--recognizer", "landmarks"], "is for a real camera"),
    (["operator", "--source", "camera:7", "--recognizer", "landmarks"], "cannot open camera 7"),
    (["robot", "--id", "0", "--perception", "onboard", "--source", "camera:7"], "cannot open camera 7"),
    (["robot", "--id", "0", "--perception", "onboard", "--recognizer", "skin"], "--recognizer: use silhouette or landmarks"),
    (["operator", "--source", "video:{d}/missing.mp4"], "video file not found"),
    (["operator", "--source", "video:{d}/garbage.mp4", "--recognizer", "landmarks"], "cannot open video"),
    (["operator", "--source", "image:{d}/text.jpg", "--recognizer", "landmarks"], "not a readable image"),
    (["robot", "--id", "0", "--perception", "onboard", "--source", "video:{d}/garbage.mp4"], "cannot open video"),
])
def test_bad_sources_and_choices_are_one_line(files, args, message):
    one_line(hsi(*[a.format(d=files) for a in args]), message)


@pytest.mark.parametrize("args, message", [
    (["operator", "--source", "video:{d}/ok.mp4", "--recognizer", "landmarks", "--weights", "{d}/corrupt.npz"], "corrupt.npz"),
    (["operator", "--source", "video:{d}/ok.mp4", "--recognizer", "landmarks", "--weights", "{d}/missing.npz"], "missing.npz"),
    (["operator", "--source", "video:{d}/ok.mp4", "--recognizer", "silhouette", "--weights", "{d}/corrupt.onnx"], "corrupt.onnx"),
    (["run", "--no-out", "--source", "video:{d}/ok.mp4", "--weights", "{d}/corrupt.npz"], "corrupt.npz"),
    (["robot", "--id", "0", "--perception", "onboard", "--source", "video:{d}/ok.mp4", "--weights", "{d}/corrupt.npz"],
     "corrupt.npz"),
    (["robot", "--id", "0", "--perception", "onboard", "--source", "video:{d}/ok.mp4", "--weights", "{d}/missing.npz"],
     "--weights: no such file"),
    (["robot", "--id", "0", "--perception", "onboard", "--recognizer", "silhouette", "--weights", "{d}/model.pt"],
     "a robot reads its silhouette classifier as an .onnx file"),
    (["robot", "--id", "0", "--perception", "onboard", "--recognizer", "silhouette", "--weights", "{d}/corrupt.onnx"],
     "corrupt.onnx"),
])
def test_a_corrupt_or_missing_model_is_one_line(files, args, message):
    """Before any session opens (no hub is running): the models load first."""
    one_line(hsi(*[a.format(d=files) for a in args]), message)


@pytest.mark.slow
def test_a_video_that_ends_and_frames_without_a_hand_are_no_error(files):
    """A dark video through the landmark eyes: no hand in any frame, no event, and when the video
    ends the operator says so and exits 0."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with hsi_processes() as start:
        start("hub", "--listen", endpoint)
        p = hsi("operator", "--source", f"video:{files}/dark.mp4", "--recognizer", "landmarks", "--connect", endpoint, "-v",
                timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "operator: stopped"
    assert "Traceback" not in p.stderr and "gesture " not in p.stderr  # (-v logs every event published: none)
