"""A robot's own eyes on landmarks, as a process: ``hsi robot --perception onboard --source
video:FILE --recognizer landmarks`` (the Pi's camera, played from a colour video of real photos),
alone in its swarm, decides exactly the gestures the video shows, over zenoh (issue 23, part 5).
The video plays at its own speed, its frames stamped at their own time."""

import asyncio

import numpy as np
import pytest

from hsi.messages import Decision
from hsi.transport import Keys
from hsi.transport.zenoh_bus import ZenohBus, free_port, zenoh_config
from hsi.vision.training.color_video import SetPhotos, write_color_video
from hsi.vision.training.landmark_data import find_rgb_hands
from hsi.vision.training.webcam import UNKNOWN
from tests.processes import hsi_processes
from tests.test_cli import TB3

pytestmark = pytest.mark.slow  # processes, a video through the models in real time

SCRIPT = [(UNKNOWN, 1.0), ("Peace", 1.2), (UNKNOWN, 1.0), ("Palm", 1.2), ("Fist", 1.2), ("C", 1.2), (UNKNOWN, 1.0),
          ("Peace", 1.2), (UNKNOWN, 1.5)]


async def test_a_robot_decides_what_its_camera_shows(tmp_path):
    clip = tmp_path / "pi-camera.mp4"
    write_color_video(SetPhotos.of(find_rgb_hands() / "habul"), SCRIPT, np.random.default_rng(7), clip)
    world = tmp_path / "alone.toml"
    world.write_text(TB3.replace("count = 3", "count = 1"))  # one robot: its own sightings decide
    endpoint, keys = f"tcp/127.0.0.1:{free_port()}", Keys()
    hub = ZenohBus(zenoh_config("router", listen=[endpoint]))
    try:
        decisions = hub.subscribe({keys.decision(0): Decision})
        with hsi_processes(merged=True) as start:
            robot = start("robot", "--id", "0", "--world", str(world), "--perception", "onboard", "--source", f"video:{clip}",
                          "--recognizer", "landmarks", "--connect", endpoint, "-v")
            want = [g for g, _ in SCRIPT if g != UNKNOWN]
            got: list[str] = []
            ended = lambda: any("the camera ended" in line for line in robot.lines)  # noqa: E731
            async with asyncio.timeout(180):  # until the video has ended and every decision came (or more)
                while robot.poll() is None and not (ended() and len(got) >= len(want)):
                    item = decisions.get_nowait()
                    if item is None:
                        await asyncio.sleep(0.05)
                        continue
                    got.append(item[1].gesture)
            assert got == want, "".join(robot.lines)
            assert robot.poll() is None  # the agent runs on when its camera ends
    finally:
        await hub.close()
