"""The live Foxglove view and the recording's Foxglove channels: what they cost (issue 25's
targets: live at 10 Hz for N <= 1000 without slowing the run by more than 10 %; the recording's
Foxglove channels for N = 10 000 without growing run.mcap by more than 2x).

    python scripts/bench_foxglove.py                  # both parts
    python scripts/bench_foxglove.py --live-only --reps 3

Live: `field` with N robots (the vectorised kernel, the simulated clock, no outputs) for
--sim-s simulated seconds, with and without the live server, interleaved; with it a Foxglove
client in another process (tests/foxglove_client.py, every channel subscribed) receives
everything, so the server builds and sends every scene. The figure is the run's wall time.
Recording: the same world at N = 10 000 with run.mcap written, with and without the Foxglove
channels (`McapRecorder(foxglove=False)`, today's file): its size and the run's wall time.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

CLIENT = """
import asyncio, json, sys, time
sys.path.insert(0, {repo!r})
from tests.foxglove_client import FoxgloveClient
from tables import write_json  # noqa: E402  (scripts/tables.py)
async def main():
    async with FoxgloveClient({url!r}, decode=False) as c:
        await asyncio.get_running_loop().run_in_executor(None, sys.stdin.read)  # until the bench closes stdin
    a = c.arrived.get("/hsi/scene", [])
    rate = (len(a) - 1) / (a[-1] - a[0]) if len(a) > 2 else 0.0
    print(json.dumps({{"scenes": len(a), "scene_hz": rate, "bytes": sum(c.bytes.values()), "topics": sorted(c.messages)}}))
asyncio.run(main())
"""


def world(robots: int, sim_s: float):
    from hsi.config import load_world

    return load_world("field", robots=robots).model_copy(update={"time_limit_s": sim_s})


async def one_live(robots: int, sim_s: float, foxglove: bool) -> dict:
    from hsi.config import TransportConfig
    from hsi.foxglove.live import FoxgloveOptions, LiveFoxglove
    from hsi.nodes.run import RunOptions, run

    cfg = world(robots, sim_s)
    client, live, components = None, None, ()
    if foxglove:
        live = LiveFoxglove(FoxgloveOptions(port=0))
        client = subprocess.Popen([sys.executable, "-c", CLIENT.format(repo=str(REPO), url=live.url)], stdin=subprocess.PIPE,
                                  stdout=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 30
        while not live.channels["/hsi/scene"].has_sinks():
            assert time.monotonic() < deadline, "no client subscribed"
            await asyncio.sleep(0.02)
        components = (live.run,)
    t = time.perf_counter()
    s = await run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), agents="vector", components=components))
    wall = time.perf_counter() - t
    out = {"wall_s": wall, "sim_s": s["sim_time_s"]}
    if client is not None:
        stdout, _ = client.communicate("", timeout=60)
        out |= json.loads(stdout.strip().splitlines()[-1])
    return out


def one_recording(robots: int, sim_s: float, foxglove: bool, out: Path) -> dict:
    import functools

    from hsi.config import TransportConfig
    from hsi.console import recording
    from hsi.nodes.run import RunOptions, run

    if not foxglove:
        recording.McapRecorder.__init__ = functools.partialmethod(recording.McapRecorder.__init__, foxglove=False)
    t = time.perf_counter()
    s = asyncio.run(run(RunOptions(world=world(robots, sim_s), transport=TransportConfig(kind="memory"), agents="vector", out=out,
                                   video=False)))
    return {"wall_s": time.perf_counter() - t, "sim_s": s["sim_time_s"], "mcap_bytes": (out / "run.mcap").stat().st_size}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=1000)
    ap.add_argument("--sim-s", type=float, default=60.0)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--record-robots", type=int, default=10_000)
    ap.add_argument("--record-sim-s", type=float, default=10.0)
    ap.add_argument("--live-only", action="store_true")
    ap.add_argument("--record-only", action="store_true")
    ap.add_argument("--one", help=argparse.SUPPRESS)  # (a recording run in its own process)
    a = ap.parse_args()
    if a.one:
        fox, out = a.one.split(":", 1)
        print(json.dumps(one_recording(a.record_robots, a.record_sim_s, fox == "on", Path(out))))
        return
    report: dict = {"load_before": os.getloadavg()}
    if not a.record_only:
        runs = {"off": [], "on": []}
        for _ in range(a.reps):
            for mode in ("off", "on"):
                r = asyncio.run(one_live(a.robots, a.sim_s, mode == "on"))
                runs[mode].append(r)
                extra = f", client: {r['scenes']} scenes at {r['scene_hz']:.1f} Hz, {r['bytes'] / 1e6:.1f} MB" if mode == "on" else ""
                print(f"live {mode:>3}: N={a.robots}, {r['sim_s']:.1f} s simulated in {r['wall_s']:.2f} s{extra}", flush=True)
        off, on = (statistics.median(r["wall_s"] for r in runs[m]) for m in ("off", "on"))
        report["live"] = {"robots": a.robots, "runs": runs, "median_off_s": off, "median_on_s": on, "slowdown": on / off - 1,
                          "scene_hz": statistics.median(r["scene_hz"] for r in runs["on"])}
        print(f"live: median {on:.2f} s with Foxglove against {off:.2f} s without: {100 * (on / off - 1):+.1f} %")
    if not a.live_only:
        rec = {}
        with tempfile.TemporaryDirectory() as tmp:
            for mode in ("off", "on"):
                p = subprocess.run([sys.executable, __file__, "--one", f"{mode}:{tmp}/{mode}", "--record-robots", str(a.record_robots),
                                    "--record-sim-s", str(a.record_sim_s)], capture_output=True, text=True, check=True)
                rec[mode] = json.loads(p.stdout.strip().splitlines()[-1])
                print(f"record {mode:>3}: N={a.record_robots}, {rec[mode]['sim_s']:.1f} s simulated in {rec[mode]['wall_s']:.1f} s, "
                      f"run.mcap {rec[mode]['mcap_bytes'] / 1e6:.1f} MB", flush=True)
        rec["growth"] = rec["on"]["mcap_bytes"] / rec["off"]["mcap_bytes"]
        rec["slowdown"] = rec["on"]["wall_s"] / rec["off"]["wall_s"] - 1
        report["recording"] = rec
        print(f"recording: run.mcap x{rec['growth']:.2f} with the Foxglove channels, the run {100 * rec['slowdown']:+.0f} % slower")
    report["load_after"] = os.getloadavg()
    write_json(REPO / "runs" / "bench_foxglove.json", report, indent=2)


if __name__ == "__main__":
    main()
