"""The live operator as a process: a recorded video of a hand, through the pipeline, the CNN
and the filter, onto hsi/gesture over zenoh (the webcam path, minus the webcam)."""

import asyncio
import signal
import subprocess
import sys

import cv2

from hsi.messages import GestureEvent
from hsi.transport import Keys
from hsi.transport.zenoh_bus import ZenohBus, free_port, zenoh_config
from hsi.sources import open_source
from hsi.vision.render import Hand


def write_clip(path, script: str) -> None:
    with open_source(f"render:{script}", fps=30.0, seed=3, hand=Hand) as src:
        writer = None
        for frame in src:
            img = frame.image if frame.image.ndim == 3 else cv2.cvtColor(frame.image, cv2.COLOR_GRAY2BGR)
            if writer is None:
                writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (img.shape[1], img.shape[0]))
                assert writer.isOpened()
            writer.write(img)
        writer.release()


async def test_a_recorded_hand_becomes_gesture_events(tmp_path):
    clip = tmp_path / "hand.avi"
    write_clip(clip, "None:0.5,Peace:1,None:0.5,Palm:1,None:0.5,Fist:1,C:1,None:0.5")
    endpoint, keys = f"tcp/127.0.0.1:{free_port()}", Keys()
    hub = ZenohBus(zenoh_config("router", listen=[endpoint]))
    operator = None
    try:
        events = hub.subscribe({keys.gesture: GestureEvent})
        operator = subprocess.Popen([sys.executable, "-m", "hsi", "operator", "--source", f"video:{clip}", "--connect", endpoint],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        got = []
        async with asyncio.timeout(60):
            while operator.poll() is None or events.pending():
                item = events.get_nowait()
                if item is None:
                    await asyncio.sleep(0.05)
                    continue
                got.append(item[1])
        assert operator.returncode == 0, operator.stderr.read()
        assert [e.gesture for e in got] == ["Peace", "Palm", "Fist", "C"]
        assert [e.seq for e in got] == [0, 1, 2, 3]
        # played at the video's own speed: Peace shown at 0.5 s, C at 4.0 s
        assert 2.8 < got[-1].stamp - got[0].stamp < 4.2
    finally:
        if operator is not None and operator.poll() is None:
            operator.send_signal(signal.SIGTERM)
            operator.wait(timeout=10)
        await hub.close()
