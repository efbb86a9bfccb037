"""The tracker node on a memory bus: what it publishes, what it skips, and its sources."""

from __future__ import annotations

import asyncio
import logging
import math

import cv2
import numpy as np
import pytest

from hsi.clock import WallClock
from hsi.config import TransportConfig
from hsi.messages import Odom
from hsi.sources import Frame, open_source
from hsi.tracker.node import run_tracker
from hsi.tracker.render import render_world
from hsi.transport import Keys, MemoryBus
from tests.waiting import reached, until

KEYS = Keys("hsi")


class JumpClock:
    """Simulated time for one task: sleeping until t jumps there at once."""

    realtime = False

    def __init__(self, start: float = 100.0) -> None:
        self.t = start

    def now(self) -> float:
        return self.t

    async def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)
        await asyncio.sleep(0)

    async def advance_to(self, t: float) -> None:
        await self.sleep_until(t)


def drain(inbox) -> list[tuple[str, Odom]]:
    out = []
    while (item := inbox.get_nowait()) is not None:
        out.append(item)
    return out


def trajectory(k: int) -> np.ndarray:
    """Robot 0 drives at 0.2 m/s heading 0.4 rad; robot 1 turns on the spot at 1 rad/s (10 Hz)."""
    t = 0.1 * k
    return np.array([(0.6 + 0.2 * t * math.cos(0.4), 0.5 + 0.2 * t * math.sin(0.4), 0.4), (1.8, 1.9, -1.0 + t)])


async def test_publishes_odom_and_skips_bad_frames(world, camera, calib):
    rng = np.random.default_rng(5)
    frames = [render_world(world, trajectory(k), camera, rng=rng) for k in range(8)]
    frames[2] = None  # unreadable
    frames[5] = np.zeros((960, 1280), np.float64)  # not an image
    frames[6] = render_world(world, trajectory(6), camera, rng=rng, hidden={1})  # robot 1 occluded
    bus = MemoryBus()
    inbox = bus.subscribe({KEYS.odom("*"): Odom})
    stats = await run_tracker(bus, KEYS, [Frame(f, k / 10) for k, f in enumerate(frames)], calib, JumpClock(), rate_hz=10.0)
    assert (stats.frames, stats.skipped) == (8, 2)
    got = drain(inbox)
    assert stats.published == len(got) == 2 * 6 - 1
    by_robot = {r: [m for k, m in got if m.robot == r and k == KEYS.odom(r)] for r in (0, 1)}
    good = [0, 1, 3, 4, 6, 7]
    assert [round(m.stamp, 6) for m in by_robot[0]] == [round(100 + 0.1 * k, 6) for k in good]
    assert [round(m.stamp, 6) for m in by_robot[1]] == [round(100 + 0.1 * k, 6) for k in good if k != 6]
    gsd = 0.0047  # m per pixel at most across this arena (the calibration tests measure it)
    side_px = calib.marker_size_m / gsd
    for m in by_robot[0] + by_robot[1]:
        x, y, _ = trajectory(round((m.stamp - 100) / 0.1))[m.robot]
        assert math.hypot(m.x - x, m.y - y) < 0.5 * gsd
    # Finite differences: positions within 0.5 px each -> speed within 1 px / dt; headings within
    # atan(1 px / side) each -> turn rate within twice that over dt. The first sighting has none.
    assert by_robot[0][0].v == 0.0 and by_robot[1][0].omega == 0.0
    for m, k in zip(by_robot[0][1:], good[1:]):
        dt = 0.1 * (k - good[good.index(k) - 1])
        assert m.v == pytest.approx(0.2, abs=gsd / dt)
        assert m.omega == pytest.approx(0.0, abs=2 * math.atan(1 / side_px) / dt)
    for m in by_robot[1][1:]:
        assert m.omega == pytest.approx(1.0, abs=2 * math.atan(1 / side_px) / 0.1)
        assert m.v == pytest.approx(0.0, abs=gsd / 0.1)
    await bus.close()


async def test_duration_and_frame_limits_bound_an_endless_source(world, camera, calib):
    frame = render_world(world, trajectory(0), camera)
    calls = []

    def endless():
        while True:
            calls.append(1)
            yield Frame(frame, 0.1 * len(calls))

    bus = MemoryBus()
    stats = await run_tracker(bus, KEYS, endless(), calib, JumpClock(), rate_hz=10.0, duration_s=0.5)
    assert stats.frames == 5 and stats.published == 10
    stats = await run_tracker(bus, KEYS, endless(), calib, JumpClock(), rate_hz=None, max_frames=3)
    assert stats.frames == 3 and len(calls) == 8


def write_folder(folder, world, camera) -> None:
    folder.mkdir()
    for k in range(3):
        assert cv2.imwrite(str(folder / f"f{k}.png"), render_world(world, trajectory(k), camera))
    good = (folder / "f0.png").read_bytes()
    (folder / "f1.png").write_bytes(good[: len(good) // 3])  # truncated mid-file
    (folder / "f3.png").write_text("not a picture")
    (folder / "notes.txt").write_text("ignored: not an image suffix")


async def test_a_folder_with_corrupt_files(tmp_path, world, camera, calib, caplog):
    write_folder(tmp_path / "frames", world, camera)
    bus = MemoryBus()
    inbox = bus.subscribe({KEYS.odom("*"): Odom})
    with caplog.at_level(logging.WARNING, logger="hsi.tracker"):
        stats = await run_tracker(bus, KEYS, open_source(str(tmp_path / "frames")), calib, WallClock(), rate_hz=None)
    assert (stats.frames, stats.skipped, stats.published) == (4, 2, 4)
    assert sorted({m.robot for _, m in drain(inbox)}) == [0, 1]
    assert sum("skipped frame" in r.message for r in caplog.records) == 1  # warned once, then counted


def test_video_file_source(tmp_path, world, camera, calib):
    path = tmp_path / "run.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (camera.width, camera.height))
    assert writer.isOpened()
    for k in range(3):
        writer.write(render_world(world, trajectory(k), camera))
    writer.release()
    frames = list(open_source(f"video:{path}"))
    assert len(frames) == 3
    from hsi.tracker.aruco import MarkerTracker

    seen = MarkerTracker(calib).detect(frames[2].image)
    assert sorted(seen) == [0, 1]  # through JPEG compression
    assert math.hypot(seen[0].x - trajectory(2)[0, 0], seen[0].y - trajectory(2)[0, 1]) < 0.005


async def test_track_over_zenoh_on_loopback(tmp_path, world, camera, calib):
    from hsi.transport import local_network

    write_folder(tmp_path / "frames", world, camera)
    calib.save(tmp_path / "cam.toml")
    async with local_network(TransportConfig(kind="zenoh")) as open_bus:  # a router on 127.0.0.1
        listener, tracker_bus = open_bus(), open_bus()
        inbox = listener.subscribe({KEYS.odom("*"): Odom})
        await reached(tracker_bus, listener)  # the subscription has reached the router
        stats = await run_tracker(tracker_bus, KEYS, open_source(str(tmp_path / "frames")), calib, WallClock(), rate_hz=50.0)
        got = []
        async with asyncio.timeout(5):
            while len(got) < stats.published:
                got.append(await inbox.get())
    assert stats.published == 4 and sorted(m.robot for _, m in got) == [0, 0, 1, 1]



def test_speed_and_turn_rate_across_the_pi_seam():
    from hsi.tracker.aruco import MarkerPose
    from hsi.tracker.node import _Motion

    motion = _Motion(max_gap_s=1.0)
    a = MarkerPose(0, 0, 1.0, 1.0, 3.1, 0.127, (0.0, 0.0))
    # 0.02 m towards -x (heading ~pi) while turning from 3.1 to -3.1 rad: +0.0832 rad.
    b = MarkerPose(0, 0, 0.98, 1.0, -3.1, 0.127, (0.0, 0.0))
    assert motion.odom(a, 10.0).v == 0.0
    odom = motion.odom(b, 10.1)
    assert odom.v == pytest.approx(0.2, rel=1e-3)
    assert odom.omega == pytest.approx((2 * math.pi - 6.2) / 0.1)
    assert motion.odom(a, 12.0).v == 0.0  # more than max_gap_s later: no difference taken


async def test_hsi_track_as_a_process(tmp_path, world, camera, calib):
    """`hsi track` as a user starts it: a folder of overhead frames, a calibration file, a hub."""
    import json
    import subprocess
    import sys

    from hsi.transport.base import Presence
    from hsi.transport.zenoh_bus import ZenohBus, free_port, zenoh_config

    write_folder(tmp_path / "frames", world, camera)
    calib.save(tmp_path / "cam.toml")
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    hub = ZenohBus(zenoh_config("router", listen=[endpoint]))
    try:
        inbox = hub.subscribe({KEYS.odom("*"): Odom})
        present = hub.watch_presence(KEYS.alive("tracker"))
        p = await asyncio.to_thread(
            subprocess.run, [sys.executable, "-m", "hsi", "track", "--source", f"folder:{tmp_path / 'frames'}",
                             "--calib", str(tmp_path / "cam.toml"), "--rate", "20", "--connect", endpoint, "--json"],
            capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stderr
        counts = json.loads(p.stdout.strip().splitlines()[-1])
        assert (counts["frames"], counts["skipped"], counts["published"]) == (4, 2, 4)
        # what the process sent before it ended, still on its way to the hub: four odometry
        # messages, and its presence coming and going
        await until(lambda: inbox.pending() >= 4 and present.pending() >= 2, 10, "the tracker's messages at the hub")
        got = drain(inbox)
        assert sorted(m.robot for _, m in got) == [0, 0, 1, 1]
        truth = trajectory(2)  # the last good frame, f2
        last0 = [m for _, m in got if m.robot == 0][-1]
        assert math.hypot(last0.x - truth[0, 0], last0.y - truth[0, 1]) < 0.005
        assert [p.alive for _, p in drain(present) if isinstance(p, Presence)] == [True, False]
    finally:
        await hub.close()


def test_hsi_track_input_errors_are_one_line(tmp_path, calib):
    import subprocess
    import sys

    calib.save(tmp_path / "cam.toml")
    for args, message in [(["--source", f"folder:{tmp_path / 'nope'}", "--calib", str(tmp_path / "cam.toml")], "not a folder"),
                          (["--source", f"folder:{tmp_path}", "--calib", str(tmp_path / "cam.json")], "not found"),
                          (["--source", "camera:x", "--calib", str(tmp_path / "cam.toml")], "bad camera index")]:
        p = subprocess.run([sys.executable, "-m", "hsi", "track", *args], capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and message in p.stderr, (args, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1
