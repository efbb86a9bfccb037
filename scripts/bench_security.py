"""Security benchmarks: fuzzing at full budget, and a robot agent under a flood.

    python scripts/bench_security.py [--cases 10000] [--flood-rate 10000] [--flood-s 20] [--json FILE]

1. Fuzzing: every decoder of every key (our JSON keys, and the ROS 2 CDR keys of Humble and
   Jazzy), ``--cases`` random hostile payloads each (the strategies of ``tests/fuzz/payloads.py``,
   not derandomized: a new sample every run). A case fails when the decoder raises anything but
   its own error type or returns a non-finite number. Prints cases, refused, failures, time.
2. Flood: an ``hsi robot`` process steered by this process's real odometry (10 Hz, robot 0),
   while a second process publishes ``--flood-rate`` messages per second at it for ``--flood-s``
   seconds: junk bytes on its odometry key, gestures (in sequence, or with gaps and random
   sources), or absurd odometry (x = 1e308). Prints the fraction of real odometry the agent
   answered, the answer's latency (p50, p99, max), the flood rate achieved, and the agent's
   resident memory at the start and the end of the flood and at its peak.
3. ``--secure``: the same floods from an authenticated robot-1 over mutual TLS, which the hub
   denies; adds the hub's denial count and its own memory.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi.messages import CmdVel, GestureEvent, Odom  # noqa: E402
from hsi.transport import Keys  # noqa: E402
from hsi.transport.zenoh_bus import ZenohBus, free_port, zenoh_config  # noqa: E402
from procmem import rss_mib  # noqa: E402  (scripts/procmem.py, beside this script)

K = Keys()


# -- 1. fuzzing ------------------------------------------------------------------------------
def fuzz(cases: int) -> list[dict]:
    import math

    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from hsi.transport.base import decoder_for
    from hsi.transport.ros2 import Ros2DecodeError, Ros2Profile, Ros2Wire
    from tests.fuzz.payloads import SPECS, any_ros_odometry, any_ros_twist, bad, cut_or_flip, keys_for, mutated, ros_odometry, ros_twist

    def numbers_finite(msg) -> bool:
        return all(math.isfinite(v) for v in msg.model_dump().values() if isinstance(v, float))

    targets = []
    for name, spec in SPECS.items():
        targets.append((f"{keys_for(name)} (JSON {spec.cls.__name__})", decoder_for(spec.cls), keys_for(name), ValueError,
                        st.one_of(bad(spec, oversized=False), mutated(spec), st.binary(max_size=512))))
    for distro in ("humble", "jazzy"):
        wire = Ros2Wire(Ros2Profile(distro=distro))
        odom0, twist0 = ros_odometry(wire.profile, stamp=(5, 0)), ros_twist(wire.profile, v=0.1, stamp=(5, 0))
        targets.append((f"{wire.odom_key(0)} (CDR Odometry, {distro})", wire.odom_decoder, wire.odom_key(0), Ros2DecodeError,
                        st.one_of(any_ros_odometry(wire.profile).map(lambda t: t[1]), cut_or_flip(st.just(odom0)), st.binary(max_size=512))))
        targets.append((f"{wire.cmd_vel_key(0)} (CDR {wire.profile.twist_type.split('/')[-1]}, {distro})", wire.cmd_vel_decoder,
                        wire.cmd_vel_key(0), Ros2DecodeError,
                        st.one_of(any_ros_twist(wire.profile).map(lambda t: t[1]), cut_or_flip(st.just(twist0)), st.binary(max_size=512))))
    rows = []
    for label, decode, key, error, strategy in targets:
        counts = {"cases": 0, "refused": 0, "failures": 0}
        first_failure: list[str] = []

        @settings(max_examples=cases, deadline=None, database=None, suppress_health_check=list(HealthCheck))
        @given(strategy)
        def run(payload):
            counts["cases"] += 1
            try:
                msg = decode(key, payload)
            except error:
                counts["refused"] += 1
                return
            except Exception as e:  # noqa: BLE001 - exactly what is counted here
                counts["failures"] += 1
                first_failure or first_failure.append(f"{type(e).__name__}: {e} on {payload[:60]!r}")
                return
            if not numbers_finite(msg):
                counts["failures"] += 1
                first_failure or first_failure.append(f"non-finite {msg}")

        started = time.perf_counter()
        run()
        wall = time.perf_counter() - started
        rows.append({"key": label, **counts, "wall_s": round(wall, 2), "us_per_case": round(1e6 * wall / max(1, counts["cases"]), 1),
                     "first_failure": first_failure[0] if first_failure else None})
        print(f"  {label:<52}{counts['cases']:>8}{counts['refused']:>9}{counts['failures']:>9}{wall:>8.1f}", flush=True)
    return rows


# -- 2. flood --------------------------------------------------------------------------------

def client_conf(endpoint: str, secure: Path | None, role: str):
    if secure is None:
        return zenoh_config("client", connect=[endpoint])
    from hsi.security.tls import client_config

    return client_config(secure, role, [endpoint])


def flood_child(endpoint: str, kind: str, rate: float, seconds: float, secure: str, role: str) -> None:
    """The flooding process: ``rate`` messages per second for ``seconds``; prints how many it sent."""
    import zenoh

    conf = client_conf(endpoint, Path(secure) if secure else None, role)
    session = zenoh.open(conf)
    rng = random.Random(1)
    key = K.gesture if kind.startswith("gesture") else K.odom(0)
    pub = session.declare_publisher(key)
    junk = [bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 200))) for _ in range(64)]
    absurd = Odom(robot=0, stamp=1e308, x=1e308, y=1e308, theta=0.0).encode()
    sent, start, seq = 0, time.perf_counter(), 0
    batch = max(1, int(rate / 1000))
    while (now := time.perf_counter()) - start < seconds:
        due = int((now - start) * rate)
        while sent < due:
            for _ in range(batch):
                if kind == "junk":
                    payload = junk[sent % 64]
                elif kind == "odom-absurd":
                    payload = absurd
                elif kind == "gesture-seq":
                    payload = GestureEvent(gesture=("Palm", "Peace")[seq % 2], stamp=time.time(), seq=seq, source="flood").encode()
                    seq += 1
                else:  # gesture-gaps: random sequence numbers from random sources (each gap asks for the log)
                    payload = GestureEvent(gesture="Peace", stamp=time.time(), seq=rng.randint(0, 2**40),
                                           source=f"f{rng.randint(0, 10**9)}").encode()
                pub.put(payload)
                sent += 1
        time.sleep(0.001)
    print(json.dumps({"sent": sent, "seconds": round(time.perf_counter() - start, 3)}), flush=True)
    session.close()


async def flood(kind: str | None, rate: float, seconds: float, secure: Path | None) -> dict:
    endpoint = f"{'tls' if secure else 'tcp'}/127.0.0.1:{free_port()}"
    hub = own = None
    if secure is None:
        own = ZenohBus(zenoh_config("router", listen=[endpoint]))
        world = own
    else:
        from hsi.security.hub import SecureHub

        hub = await SecureHub(secure, [endpoint]).start()
        world = ZenohBus(client_conf(endpoint, secure, "world"))
        operator = ZenohBus(client_conf(endpoint, secure, "operator"))
    agent_args = ["robot", "--id", "0", "--world", "testbed3", "--connect", endpoint, *(["--secure", str(secure)] if secure else [])]
    agent = subprocess.Popen([sys.executable, "-m", "hsi", *agent_args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    child = None
    try:
        replies = world.subscribe({K.cmd_vel(0): CmdVel}, maxsize=1 << 16)
        alive = world.watch_presence(K.alive("robot", 0))
        async with asyncio.timeout(30):
            await alive.get()
        gesturer = world if secure is None else operator
        gesturer.put(K.gesture, GestureEvent(gesture="Peace", stamp=time.time(), seq=0, source="bench"))
        await asyncio.sleep(1.0)
        if kind is not None:
            child = subprocess.Popen([sys.executable, __file__, "_flood", endpoint, kind, str(rate), str(seconds),
                                      str(secure or ""), "robot-1"], stdout=subprocess.PIPE, text=True)
            await asyncio.sleep(0.5)
        rss_start = rss_mib(agent.pid)
        rss_peak = rss_start or 0.0
        sent_at: dict[float, float] = {}
        latencies = []
        t0 = time.perf_counter()
        k = 0
        while time.perf_counter() - t0 < seconds:
            stamp = time.time()
            sent_at[stamp] = time.perf_counter()
            # back and forth at 0.1 m/s between x = 0.5 and 1.5 m: plausible, inside the arena, for any duration
            world.put(K.odom(0), Odom(robot=0, stamp=stamp, x=0.5 + 0.01 * abs(k % 200 - 100), y=0.65, theta=0.0))
            k += 1
            deadline = t0 + 0.1 * k
            while (left := deadline - time.perf_counter()) > 0:
                try:
                    _, cmd = await replies.get(timeout_s=left)
                except TimeoutError:
                    break
                if cmd.stamp in sent_at:
                    latencies.append((time.perf_counter() - sent_at.pop(cmd.stamp)) * 1e3)
            if k % 10 == 0:
                rss_peak = max(rss_peak, rss_mib(agent.pid) or 0.0)
        await asyncio.sleep(0.5)
        while (item := replies.get_nowait()) is not None:
            if item[1].stamp in sent_at:
                latencies.append((time.perf_counter() - sent_at.pop(item[1].stamp)) * 1e3)
        rss_end = rss_mib(agent.pid)
        flood_out = {}
        if child is not None:
            out, _ = await asyncio.to_thread(child.communicate, timeout=seconds + 30)
            flood_out = json.loads(out.strip().splitlines()[-1])
        latencies.sort()
        row = {
            "flood": kind or "none", "secure": secure is not None, "odometry_sent": k, "answered": len(latencies),
            "answered_fraction": round(len(latencies) / k, 3),
            "latency_p50_ms": round(statistics.median(latencies), 2) if latencies else None,
            "latency_p99_ms": round(latencies[int(0.99 * (len(latencies) - 1))], 2) if latencies else None,
            "latency_max_ms": round(latencies[-1], 2) if latencies else None,
            "flood_rate_per_s": round(flood_out.get("sent", 0) / flood_out["seconds"]) if flood_out else 0,
            "agent_rss_mib": {"start": rss_start, "end": rss_end, "peak": round(rss_peak, 1)},
            "agent_alive": agent.poll() is None,
        }
        if hub is not None:
            row["hub_denied"] = hub.denials.total
            row["hub_rss_mib"] = rss_mib(hub._proc.pid) if hub._proc else None
        return row
    finally:
        for p in (child, agent):
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
        for b in (own, world if secure else None, operator if secure else None):
            if b is not None:
                await b.close()
        if hub is not None:
            await hub.close()


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "_flood":
        flood_child(sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5]), sys.argv[6], sys.argv[7])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=10_000, help="fuzz cases per key")
    ap.add_argument("--flood-rate", type=float, default=10_000.0)
    ap.add_argument("--flood-s", type=float, default=20.0)
    ap.add_argument("--floods", nargs="*", default=["none", "junk", "gesture-seq", "gesture-gaps", "odom-absurd"])
    ap.add_argument("--secure", action="store_true", help="also run the floods over mutual TLS (keys made in a temporary folder)")
    ap.add_argument("--skip-fuzz", action="store_true")
    ap.add_argument("--json", type=Path, default=Path("runs/bench_security.json"))
    args = ap.parse_args()
    result: dict = {}
    if not args.skip_fuzz:
        print(f"fuzzing, {args.cases} cases per key:\n  {'key':<52}{'cases':>8}{'refused':>9}{'failures':>9}{'wall s':>8}")
        result["fuzz"] = fuzz(args.cases)
    modes = [None]
    tmp = None
    if args.secure:
        from hsi.security import keys

        tmp = tempfile.TemporaryDirectory()
        keys.init(Path(tmp.name) / "keys", robots=3)
        modes.append(Path(tmp.name) / "keys")
    rows = []
    print(f"\nflood at {args.flood_rate:g}/s for {args.flood_s:g} s beside 10 Hz real odometry (robot 0, one hsi robot process):")
    print(f"  {'flood':<14}{'secure':>7}{'sent/s':>9}{'answered':>10}{'p50 ms':>8}{'p99 ms':>8}{'max ms':>8}{'RSS MiB start/end/peak':>26}{'denied':>9}")
    for secure in modes:
        for kind in args.floods:
            r = asyncio.run(flood(None if kind == "none" else kind, args.flood_rate, args.flood_s, secure))
            rows.append(r)
            m = r["agent_rss_mib"]
            print(f"  {r['flood']:<14}{'yes' if secure else 'no':>7}{r['flood_rate_per_s']:>9}{r['answered_fraction']:>10.1%}"
                  f"{r['latency_p50_ms'] or 0:>8.2f}{r['latency_p99_ms'] or 0:>8.2f}{r['latency_max_ms'] or 0:>8.2f}"
                  f"{m['start']:>10}/{m['end']}/{m['peak']:<8}{r.get('hub_denied', ''):>9}", flush=True)
    result["flood"] = rows
    if tmp is not None:
        tmp.cleanup()
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    main()
