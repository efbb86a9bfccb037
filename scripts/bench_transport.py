"""Transport benchmark over real zenoh sessions on 127.0.0.1.

    python scripts/bench_transport.py [--rtt-samples 1000] [--sizes 3 30 300] [--json FILE]

1. Round trip odom -> cmd_vel between two OS processes: this process (a zenoh router) sends
   odometry to an ``hsi robot`` process and times its velocity command (p50, p99, max).
2. Messages per second the world sustains over zenoh, N = 3, 30, 300: ``hsi run --transport
   zenoh`` on the simulated clock (the world waits for every robot's answer each tick, so this
   is the loop's full speed), every component with its own zenoh session through the router.
3. Wall time of the five-process testbed3 run (world, three robots, operator), on the wall clock.
4. What TLS costs (the secure profile, ``--secure``: mutual TLS, the hub's access control, its
   router in a child process whose trace it reads): 1. and 3. again with keys made by ``hsi keys``
   in a temporary folder, plain and secure interleaved on the same machine state.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hsi.nodes.run import RunOptions, run
from hsi.config import TransportConfig, load_world
from hsi.messages import CmdVel, GestureEvent, Odom
from hsi.transport import Keys
from hsi.transport.zenoh_bus import ZenohBus, free_port, zenoh_config


def hsi(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "hsi", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def stop(*procs: subprocess.Popen) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()


async def round_trips(samples: int, secure: Path | None = None) -> dict:
    """``secure``: a key folder; this process then runs the secure hub and talks as the world."""
    keys = Keys()
    secure_hub = None
    if secure is None:
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        hub = ZenohBus(zenoh_config("router", listen=[endpoint]))
        robot = hsi("robot", "--id", "1", "--world", "testbed3", "--connect", endpoint)
    else:
        from hsi.security.hub import SecureHub
        from hsi.security.tls import client_config

        endpoint = f"tls/127.0.0.1:{free_port()}"
        secure_hub = await SecureHub(secure, [endpoint]).start()
        hub = ZenohBus(client_config(secure, "world", [endpoint]))
        operator = ZenohBus(client_config(secure, "operator", [endpoint]))
        robot = hsi("robot", "--id", "1", "--world", "testbed3", "--connect", endpoint, "--secure", str(secure))
    try:
        replies = hub.subscribe({keys.cmd_vel(1): CmdVel})
        alive = hub.watch_presence(keys.alive("robot", 1))
        async with asyncio.timeout(30):
            await alive.get()
        (hub if secure is None else operator).put(keys.gesture, GestureEvent(gesture="Peace", stamp=0.0, seq=0, source="bench"))
        await asyncio.sleep(0.3)
        rtts = []
        for i in range(samples + 20):
            stamp = time.time()
            sent = time.perf_counter()
            hub.put(keys.odom(1), Odom(robot=1, stamp=stamp, x=0.5 + 1e-5 * i, y=1.25, theta=0.0))
            async with asyncio.timeout(2):
                while True:
                    _, cmd = await replies.get()
                    if cmd.stamp == stamp:
                        break
            if i >= 20:  # warm-up excluded
                rtts.append((time.perf_counter() - sent) * 1e3)
            await asyncio.sleep(0.002)
    finally:
        stop(robot)
        await hub.close()
        if secure_hub is not None:
            await operator.close()
            await secure_hub.close()
    rtts.sort()
    return {"secure": secure is not None, "samples": len(rtts), "p50_ms": round(statistics.median(rtts), 3),
            "p99_ms": round(rtts[int(0.99 * (len(rtts) - 1))], 3), "max_ms": round(rtts[-1], 3)}


def throughput(n: int, sim_seconds: float) -> dict:
    world = load_world("field", robots=n).model_copy(update={"time_limit_s": sim_seconds})
    s = asyncio.run(run(RunOptions(world=world, transport=TransportConfig(kind="zenoh"))))
    ticks = int(round(s["sim_time_s"] * world.odom_rate)) + 1
    messages = 2 * n * ticks  # odometry out, commands back (state changes and gestures not counted)
    return {"robots": n, "sim_time_s": s["sim_time_s"], "wall_time_s": s["wall_time_s"],
            "messages_per_s": round(messages / s["wall_time_s"]), "realtime_factor": round(s["sim_time_s"] / s["wall_time_s"], 2),
            "late_ticks": s["late_ticks"]}


def five_processes(delay: float = 0.0, secure: Path | None = None) -> dict:
    """World, three robots and the operator; with ``delay``, every process delays what it
    receives and the robots use the slow-network profile; with ``secure`` (a key folder), the
    secure profile."""
    endpoint = f"{'tls' if secure else 'tcp'}/127.0.0.1:{free_port()}"
    tls = ["--secure", str(secure)] if secure else []
    net = ["--connect", endpoint, "--delay", str(delay), *tls]
    profile = ["--robot", "burger-slow-network"] if delay else []
    started = time.perf_counter()
    world = hsi("world", "--world", "testbed3", "--listen", endpoint, "--delay", str(delay), "--json", *tls)
    others = [hsi("robot", "--id", str(i), "--world", "testbed3", *net, *profile) for i in range(3)]
    others.append(hsi("operator", "--world", "testbed3", *net))
    try:
        out, _ = world.communicate(timeout=180)
        wall = time.perf_counter() - started
        s = json.loads(out.strip().splitlines()[-1])
    finally:
        stop(world, *others)
    return {"delay_s": delay, "secure": secure is not None, "success": s["success"], "wall_time_s": round(wall, 2),
            "sim_time_s": s["sim_time_s"], "gestures": s["gestures"],
            **({"denied": s["denied"]["total"]} if secure else {})}


def tls_cost(samples: int, repeats: int) -> dict:
    """Section 4: round trips and five-process runs, plain and secure, interleaved."""
    from hsi.security import keys

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "keys"
        keys.init(folder, robots=3)
        rtt = {}
        for secure in (None, folder):
            rtt["secure" if secure else "plain"] = r = asyncio.run(round_trips(samples, secure))
            print(f"odom -> cmd_vel round trip, {'secure (mutual TLS, ACL)' if secure else 'plain tcp'}: p50 {r['p50_ms']:.3f} ms, "
                  f"p99 {r['p99_ms']:.3f} ms, max {r['max_ms']:.3f} ms", flush=True)
        runs = {"plain": [], "secure": []}
        for _ in range(repeats):
            for secure in (None, folder):
                f = five_processes(0.0, secure)
                runs["secure" if secure else "plain"].append(f)
                print(f"five processes, testbed3, {'secure' if secure else 'plain'}: {'success' if f['success'] else 'FAILED'} "
                      f"in {f['wall_time_s']:.1f} s wall ({f['sim_time_s']:.1f} s of scenario)"
                      + (f", {f['denied']} denied" if secure else ""), flush=True)
    walls = {k: sorted(r["wall_time_s"] for r in v) for k, v in runs.items()}
    print(f"five processes, median wall: plain {statistics.median(walls['plain']):.1f} s, "
          f"secure {statistics.median(walls['secure']):.1f} s ({repeats} runs each)")
    return {"round_trip": rtt, "five_processes": runs,
            "median_wall_s": {k: statistics.median(v) for k, v in walls.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rtt-samples", type=int, default=1000)
    ap.add_argument("--sizes", type=int, nargs="+", default=[3, 30, 300])
    ap.add_argument("--sim-seconds", type=float, default=10.0)
    ap.add_argument("--json", type=Path, default=Path("runs/bench_transport.json"))
    ap.add_argument("--tls-repeats", type=int, default=3, help="plain/secure pairs of the five-process run")
    ap.add_argument("--only-tls", action="store_true", help="only the TLS cost (section 4)")
    args = ap.parse_args()
    if args.only_tls:
        result = {"tls": tls_cost(args.rtt_samples, args.tls_repeats)}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
        print(json.dumps(result))
        return

    rtt = asyncio.run(round_trips(args.rtt_samples))
    print(f"odom -> cmd_vel round trip between processes ({rtt['samples']} samples): "
          f"p50 {rtt['p50_ms']:.3f} ms, p99 {rtt['p99_ms']:.3f} ms, max {rtt['max_ms']:.3f} ms", flush=True)
    rows = [throughput(n, args.sim_seconds) for n in args.sizes]
    print(f"\n{'robots':>7}{'msgs/s':>10}{'x real time':>13}{'wall s':>9}")
    for r in rows:
        print(f"{r['robots']:>7}{r['messages_per_s']:>10,}{r['realtime_factor']:>13.2f}{r['wall_time_s']:>9.2f}")
    five = [five_processes(0.0), five_processes(0.5)]
    for f in five:
        print(f"\nfive processes, testbed3 on the wall clock, {f['delay_s']:g} s delay per message: "
              f"{'success' if f['success'] else 'FAILED'} in {f['wall_time_s']:.1f} s wall ({f['sim_time_s']:.1f} s of scenario, "
              f"{len(f['gestures'])} gestures)")
    result = {"round_trip": rtt, "world_throughput": rows, "five_processes": five,
              "tls": tls_cost(args.rtt_samples, args.tls_repeats)}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
