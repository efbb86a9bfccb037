"""`hsi track --secure`: the tracker's odometry over mutual TLS, as the tracker role, through
the secure hub's access control (nothing denied), to a console that reads everything."""

import asyncio
import json
import subprocess
import sys

from hsi.messages import Odom
from hsi.security.hub import SecureHub
from hsi.security.tls import client_config
from hsi.transport import Keys
from hsi.transport.zenoh_bus import ZenohBus, free_port
from tests.tracker.test_track_node import write_folder
from tests.waiting import reached, until

K = Keys()


async def test_hsi_track_secure_publishes_as_the_tracker_role(tmp_path, testbed, world, camera, calib):
    write_folder(tmp_path / "frames", world, camera)
    calib.save(tmp_path / "cam.toml")
    endpoint = f"tls/127.0.0.1:{free_port()}"
    async with SecureHub(testbed, [endpoint]) as hub:
        console = ZenohBus(client_config(testbed, "console", [endpoint]))
        try:
            inbox = console.subscribe({K.odom("*"): Odom})
            # until the console's subscription is at the hub: a probe from another tracker-role
            # session (robot 99: no robot of this test) is heard
            prober = ZenohBus(client_config(testbed, "tracker", [endpoint]))
            try:
                await reached(prober, console, key=K.odom(99), payload=Odom(robot=99, stamp=0, x=0, y=0, theta=0).encode())
            finally:
                await prober.close()
            p = await asyncio.to_thread(
                subprocess.run, [sys.executable, "-m", "hsi", "track", "--source", f"folder:{tmp_path / 'frames'}",
                                 "--calib", str(tmp_path / "cam.toml"), "--rate", "20", "--connect", endpoint,
                                 "--secure", str(testbed), "--json"],
                capture_output=True, text=True, timeout=60)
            assert p.returncode == 0, p.stderr
            assert json.loads(p.stdout.strip().splitlines()[-1])["published"] == 4
            got = []

            def take() -> bool:
                while (item := inbox.get_nowait()) is not None:
                    if item[1].robot != 99:
                        got.append(item[1].robot)
                return len(got) >= 4

            await until(take, 10, "the tracker's four odometry messages at the console")
            assert sorted(got) == [0, 0, 1, 1]
            assert hub.denials.total == 0
        finally:
            await console.close()
