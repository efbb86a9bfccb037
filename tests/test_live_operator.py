"""The live operator as a process: a recorded video of a hand, through the pipeline, the CNN
and the filter, onto hsi/gesture over zenoh (the webcam path, minus the webcam)."""

import asyncio
import signal
import subprocess
import sys

import cv2
import numpy as np
import pytest

from hsi.messages import GestureEvent
from hsi.transport import Keys
from hsi.transport.zenoh_bus import ZenohBus, free_port, zenoh_config
from hsi.sources import open_source
from hsi.vision.render import HandRenderer

pytestmark = pytest.mark.slow  # separate processes, whole runs: `pytest -m "not slow"` leaves them out


def write_clip(path, script: str) -> None:
    with open_source(f"render:{script}", fps=30.0, seed=3, hand=HandRenderer) as src:
        writer = None
        for frame in src:
            img = frame.image if frame.image.ndim == 3 else cv2.cvtColor(frame.image, cv2.COLOR_GRAY2BGR)
            if writer is None:
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (img.shape[1], img.shape[0]))
                assert writer.isOpened()
            writer.write(img)
        writer.release()


async def _events_of(clip, timeout_s: float = 90.0, args: tuple[str, ...] = ()) -> list:
    """Play `clip` through `hsi operator --source video:` (its own process, over zenoh; ``args``:
    more of its options) and return the gesture events it published."""
    endpoint, keys = f"tcp/127.0.0.1:{free_port()}", Keys()
    hub = ZenohBus(zenoh_config("router", listen=[endpoint]))
    operator = None
    try:
        events = hub.subscribe({keys.gesture: GestureEvent})
        operator = subprocess.Popen([sys.executable, "-m", "hsi", "operator", "--source", f"video:{clip}", "--connect", endpoint,
                                     *args],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        got = []
        async with asyncio.timeout(timeout_s):
            while operator.poll() is None or events.pending():
                item = events.get_nowait()
                if item is None:
                    await asyncio.sleep(0.05)
                    continue
                got.append(item[1])
        assert operator.returncode == 0, operator.stderr.read()
        return got
    finally:
        if operator is not None and operator.poll() is None:
            operator.send_signal(signal.SIGTERM)
            operator.wait(timeout=10)
        await hub.close()


def _webcam_video(path, person, script, seed):
    """Real held-out frames of `person` as a webcam records them (`hsi.vision.training.webcam`):
    640x480, 30 frames/s, the hand anywhere, tilted, half the holds with a sleeve, mp4."""
    from hsi.vision.training.webcam import Frames, make_video, write_mp4

    video = make_video(Frames(person.split.test), script, np.random.default_rng(seed), max_angle=30.0)
    write_mp4(video.frames, path)


async def test_the_papers_chain_from_real_held_out_frames_through_a_webcam_video(tmp_path):
    """The issue's failure: three Fist events vanished on real unseen frames of the training
    subject shown as a webcam would (mp4, gaps and direct switches, the arm ending mid-frame)."""
    from hsi.vision.training.people import kojak

    script = [("None", 0.5), ("Peace", 1.2), ("None", 0.4), ("Palm", 1.0), ("Fist", 1.3), ("C", 1.2), ("None", 0.5),
              ("Peace", 0.9), ("Palm", 1.1), ("None", 0.3), ("Fist", 1.0), ("None", 0.5), ("L", 1.4), ("Peace", 1.0),
              ("None", 0.5)]
    clip = tmp_path / "kojak.mp4"
    _webcam_video(clip, kojak(), script, seed=5)
    got = await _events_of(clip)
    assert [e.gesture for e in got] == [g for g, _ in script if g != "None"]


async def test_another_persons_hand_and_their_unknown_gestures(tmp_path):
    """A person we did not train on in this pipeline's way (emojinator: a skin mask, 50x50 crops)
    with gestures outside our vocabulary between the commands: every command, and nothing for
    the unknown gestures."""
    from hsi.vision.training.people import emojinator, find_other_hands
    from hsi.vision.training.webcam import UNKNOWN

    other = find_other_hands()
    assert other is not None, "other-hands not found beside the silhouettes (or set HSI_OTHER_HANDS)"
    script = [("None", 0.5), ("Palm", 1.2), ("None", 0.4), (UNKNOWN, 1.2), ("None", 0.4), ("Fist", 1.1), ("L", 1.2),
              ("None", 0.5), (UNKNOWN, 1.0), ("Peace", 1.2), ("None", 0.5)]
    clip = tmp_path / "emojinator.mp4"
    _webcam_video(clip, emojinator(other / "emojinator"), script, seed=6)
    got = await _events_of(clip)
    assert [e.gesture for e in got] == [g for g, _ in script if g not in ("None", UNKNOWN)]


async def test_a_recorded_hand_becomes_gesture_events(tmp_path):
    clip = tmp_path / "hand.avi"
    write_clip(clip, "None:0.5,Peace:1,None:0.5,Palm:1,None:0.5,Fist:1,C:1,None:0.5")
    got = await _events_of(clip, timeout_s=60)
    assert [e.gesture for e in got] == ["Peace", "Palm", "Fist", "C"]
    assert [e.seq for e in got] == [0, 1, 2, 3]
    # played at the video's own speed: Peace shown at 0.5 s, C at 4.0 s
    assert 2.8 < got[-1].stamp - got[0].stamp < 4.2
