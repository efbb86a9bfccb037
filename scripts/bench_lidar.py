"""Benchmark the simulated LDS-01 (`hsi.world.lidar`): one scan of the whole swarm, numpy against
the pymunk reference, per scan and per robot.

    python scripts/bench_lidar.py [--repeats 15] [--ref-repeats 3] [--ref-robots 50]
                                  [--json runs/bench_lidar.json]
    python scripts/bench_lidar.py --compiled     # the compiled scan against numpy, big swarms

Worlds at their start poses (seed 0): testbed3 (N = 3), gate (64), field (100 and 1000); each at
the full range (3.5 m) and with the horizons 1.0 m (the safety filter's default reach) and 0.6 m.
``numpy`` is `Lidar.ranges` for every robot, noise on (what the world publishes): the median
over ``--repeats`` scans. ``pymunk`` is `Lidar.ranges_pymunk` (one ``segment_query_first`` a
beam) for ``--ref-robots`` robots spread through the swarm (all of them up to that many), median
over ``--ref-repeats``; its per-scan figure is per robot x N. Per robot = per scan / robots.

``--compiled``: the field's block of 1000, 10 000 and 100 000 robots at its start with the
kernel's horizon (0.66 m), `Lidar.returns` compiled (`hsi.world.cast`, on every core) against
`Lidar.returns_numpy`, median per scan, the readings checked equal bit for bit; writes
``runs/bench_lidar_compiled.json``.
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
    lidar.compiled_from = 10**9  # (numpy, whatever the scans cost: --compiled times the compiled path)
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


def compiled(sizes: list[int], repeats: int, json_path: Path) -> None:
    """The compiled scan against numpy, the field's block at its start, the kernel's horizon."""
    from hsi.world.loop import BATCH_REACH

    rows = []
    for n in sizes:
        world = World(load_world("field" if n <= 10000 else "field-100k", robots=n))
        poses = world.reset(seed=0)
        cfg = world.cfg.robot.lidar
        horizon = BATCH_REACH + 6 * cfg.noise_m
        fast, slow = Lidar(world, cfg, seed=0), Lidar(world, cfg, seed=0)
        fast.compiled, slow.compiled_from = True, 10**9
        a, b = fast.returns(poses, horizon=horizon), slow.returns(poses, horizon=horizon)  # (the first call loads numba)
        assert np.array_equal(a[0], b[0]) and a[1].tobytes() == b[1].tobytes()
        reps = max(3, repeats // (1 if n <= 10000 else 5))
        t_fast = median_s(lambda: fast.returns(poses, horizon=horizon), reps)
        t_slow = median_s(lambda: slow.returns(poses, horizon=horizon), reps)
        rows.append({"robots": n, "horizon_m": round(horizon, 3), "returns": len(a[0]), "compiled_ms": round(t_fast * 1e3, 3),
                     "numpy_ms": round(t_slow * 1e3, 3), "speedup": round(t_slow / t_fast, 2)})
        print(f"  measured N = {n}", flush=True)
    print(f"\n{'robots':>8}{'horizon':>9}{'returns':>10}{'compiled ms':>13}{'numpy ms':>10}{'speed-up':>10}   (cores: {os.cpu_count()})")
    for r in rows:
        print(f"{r['robots']:>8}{r['horizon_m']:>8.2f}m{r['returns']:>10}{r['compiled_ms']:>13.3f}{r['numpy_ms']:>10.3f}{r['speedup']:>9.2f}x")
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps({"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                                     "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "rows": rows}, indent=2) + "\n")
    print(f"\nwrote {json_path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15, help="numpy scans timed per row (median)")
    ap.add_argument("--ref-repeats", type=int, default=3, help="pymunk scans timed per row (median)")
    ap.add_argument("--ref-robots", type=int, default=50, help="robots the pymunk reference scans per row")
    ap.add_argument("--json", type=Path, default=Path("runs/bench_lidar.json"))
    ap.add_argument("--compiled", action="store_true", help="only the compiled scan against numpy (1000, 10 000, 100 000 robots)")
    args = ap.parse_args()
    if args.compiled:
        compiled([1000, 10000, 100000], args.repeats, args.json.with_name("bench_lidar_compiled.json"))
        return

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
