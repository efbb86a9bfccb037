"""Benchmark the simulated LDS-01 (`hsi.world.lidar`): one scan of the whole swarm, numpy against
the pymunk reference, per scan and per robot.

    python scripts/bench_lidar.py [--repeats 15] [--ref-repeats 3] [--ref-robots 50]
                                  [--json runs/bench_lidar.json]

Worlds at their start poses (seed 0): testbed3 (N = 3), gate (64), field (100 and 1000); each at
the full range (3.5 m) and with the horizons 1.0 m (the safety filter's default reach) and 0.6 m.
``numpy`` is `Lidar.ranges` for every robot, noise on (what the world publishes): the median
over ``--repeats`` scans. ``pymunk`` is `Lidar.ranges_pymunk` (one ``segment_query_first`` a
beam) for ``--ref-robots`` robots spread through the swarm (all of them up to that many), median
over ``--ref-repeats``; its per-scan figure is per robot x N. Per robot = per scan / robots.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi.config import load_world  # noqa: E402
from hsi.world.lidar import Lidar  # noqa: E402
from hsi.world.sim import World  # noqa: E402

CASES = [("testbed3", None), ("gate", None), ("field", 100), ("field", 1000)]
HORIZONS = [None, 1.0, 0.6]  # None: range_max


def median_s(scan, repeats: int) -> float:
    """Median wall time (s) of ``scan()`` over ``repeats`` calls, after one to warm up."""
    scan()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        scan()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def bench(name: str, robots: int | None, horizon: float | None, repeats: int, ref_repeats: int, ref_robots: int) -> dict:
    world = World(load_world(name, robots=robots))
    poses = world.reset(seed=0)
    cfg = world.cfg.robot.lidar
    lidar = Lidar(world, cfg, seed=0)
    n = world.n
    ours = median_s(lambda: lidar.ranges(poses, horizon=horizon), repeats)
    subset = np.unique(np.linspace(0, n - 1, min(n, ref_robots)).round().astype(int))
    ref = median_s(lambda: lidar.ranges_pymunk(poses, subset, horizon=horizon), ref_repeats) / len(subset)
    exact = lidar.ranges(poses, horizon=horizon, noise=False)
    assert np.allclose(exact[subset], lidar.ranges_pymunk(poses, subset, horizon=horizon, noise=False), atol=1e-5)
    return {
        "world": name, "robots": n, "horizon_m": horizon if horizon is not None else cfg.range_max, "beams": cfg.beams,
        "returns": round(float((exact > 0).mean()), 3),
        "numpy_ms_per_scan": round(ours * 1e3, 3), "numpy_us_per_robot": round(ours / n * 1e6, 2),
        "pymunk_us_per_robot": round(ref * 1e6, 1), "pymunk_us_per_beam": round(ref / cfg.beams * 1e6, 2),
        "pymunk_ms_per_scan": round(ref * n * 1e3, 1), "pymunk_robots_timed": len(subset),
        "speedup": round(ref * n / ours, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15, help="numpy scans timed per row (median)")
    ap.add_argument("--ref-repeats", type=int, default=3, help="pymunk scans timed per row (median)")
    ap.add_argument("--ref-robots", type=int, default=50, help="robots the pymunk reference scans per row")
    ap.add_argument("--json", type=Path, default=Path("runs/bench_lidar.json"))
    args = ap.parse_args()

    rows = []
    for name, robots in CASES:
        for horizon in HORIZONS:
            rows.append(bench(name, robots, horizon, args.repeats, args.ref_repeats, args.ref_robots))
            print(f"  measured {name} N = {rows[-1]['robots']}, horizon {rows[-1]['horizon_m']} m", flush=True)

    print(f"\n{'world':<9}{'robots':>7}{'horizon':>9}{'returns':>9}{'numpy ms/scan':>15}{'us/robot':>10}"
          f"{'pymunk ms/scan':>16}{'us/robot':>10}{'us/beam':>9}{'speed-up':>10}")
    for r in rows:
        print(f"{r['world']:<9}{r['robots']:>7}{r['horizon_m']:>8.1f}m{r['returns']:>9.2f}{r['numpy_ms_per_scan']:>15.3f}"
              f"{r['numpy_us_per_robot']:>10.2f}{r['pymunk_ms_per_scan']:>16.1f}{r['pymunk_us_per_robot']:>10.1f}"
              f"{r['pymunk_us_per_beam']:>9.2f}{r['speedup']:>9.0f}x")
    result = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version(),
              "numpy": np.__version__, "note": "shared 2-core machine: other jobs ran beside these measurements; "
              "returns = share of beams with a return (noise off); pymunk per scan = per robot x robots",
              "repeats": args.repeats, "ref_repeats": args.ref_repeats, "rows": rows}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
