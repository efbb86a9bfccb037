"""Benchmark the whole loop on the simulated clock: × real time, robot-steps/s, memory per robot.

    python scripts/bench_sim.py [--sizes 10 100 1000 10000] [--sim-seconds 20] [--repeats 3]
                                [--baseline DIR] [--json runs/bench_sim.json]
    python scripts/bench_sim.py --safety-cost [--repeats 3] [--only 100 1000]

``--safety-cost``: the safety filter's cost, each of `SAFETY_SPECS` (N = 100 and 1000 agent
coroutines, the kernel at 1000 and 10 000 for a set simulated time, 10 000 and 100 000
(``field-100k``) for the whole run, the default path at N = 100) with the
filter on and off, interleaved, and the ratio on / off of the medians; peak RSS per robot;
writes ``runs/bench_safety_cost.json``. The scale table of docs/results.md comes from it.

Every measurement is one run in a fresh subprocess (so its peak RSS is its own):
- ``testbed3`` to its end, and the ``field`` block for ``--sim-seconds`` of simulated time at
  each size, on the fast path (memory transport, label eyes, no outputs; every agent, the
  operator and the world in one asyncio loop), with one agent coroutine per robot (``fast``,
  what a deployment runs: 10 000 robots only for ``--big-seconds``) and with the vectorised
  kernel (``vector``, ``--agents vector``: the same decisions, `hsi.swarm.kernel`);
- ``field`` at N = 100 on the default path of ``hsi run``: zenoh transport, one session per
  component through a router on 127.0.0.1, the operator's hand rendered and read by the classifier;
- peak RSS per robot: (RSS at the largest size - RSS at the smallest) / (difference in robots),
  for each path.

× real time is simulated seconds per wall second; robot-steps/s is robots × physics steps per
wall second; both count the start (building the world, the agents' parameters). Medians of
``--repeats`` runs up to N = 100, one run above. With ``--baseline DIR`` (a checkout of older
code) every row is also measured with that code, interleaved with ours on the same machine, and
the ratio printed (rows the old code cannot run are skipped). Then one run of N = 1000 on each
fast path is profiled (cProfile) and the time grouped by part. Prints a table; writes JSON.
"""

from __future__ import annotations

import argparse
import asyncio
import cProfile
import json
import os
import platform
import pstats
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

GROUPS = [  # (label, substrings of a profiled function's file or name): first match wins
    ("physics (pymunk step, batch reads and writes, contacts)", ("hsi/world/sim.py", "pymunk", "_chipmunk", "_cffi")),
    ("robot agents (grammar, waypoints, controller, coroutine; or the kernel)", ("hsi/swarm/", "hsi/lattice.py")),
    ("bus (routing, inboxes, message validation)", ("hsi/transport/", "hsi/messages.py", "pydantic")),
    ("world loop (odometry, lockstep)", ("hsi/world/loop.py",)),
    ("operator", ("hsi/operator/", "hsi/vision/")),
    ("asyncio scheduling", ("asyncio",)),
]


def options(world: str, robots: int | None, sim_seconds: float | None, path: str, safety: bool | None = None):
    from hsi.config import TransportConfig, load_world, with_safety
    from hsi.nodes.run import RunOptions

    cfg = load_world(world, robots=robots)
    if sim_seconds is not None:
        cfg = cfg.model_copy(update={"time_limit_s": sim_seconds})
    if safety is not None:
        cfg = with_safety(cfg, safety)
    if path == "fast":  # (no agents= here: a baseline that predates the kernel runs it too)
        return RunOptions(world=cfg, transport=TransportConfig(kind="memory"))
    if path == "vector":
        return RunOptions(world=cfg, transport=TransportConfig(kind="memory"), agents="vector")
    from hsi.vision.eyes import make_eyes

    eyes = make_eyes("render", frames_dir=None, weights=None, seed=0, fps=cfg.operator.fps, silhouette="threshold")
    return RunOptions(world=cfg, transport=TransportConfig(kind="zenoh"), eyes=lambda: eyes, operator_label="rendered frames")


def one(world: str, robots: int | None, sim_seconds: float | None, path: str, safety: bool | None = None) -> dict:
    """One run in this process (the subprocess side)."""
    from hsi.nodes.run import run

    opts = options(world, robots, sim_seconds, path, safety)
    started = time.perf_counter()
    s = asyncio.run(run(opts))
    wall = time.perf_counter() - started
    n, sim = opts.world.swarm.count, s["sim_time_s"]
    return {"world": world, "robots": n, "path": path, "sim_time_s": sim, "wall_time_s": round(wall, 3),
            "realtime_factor": round(sim / wall, 3), "robot_steps_per_s": round(n * sim / opts.world.dt / wall),
            "success": s["success"], "collisions": s["collisions"], "safety": opts.world.robot.safety.enabled,
            "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}


def measure(spec: tuple, repeats: int, code: Path) -> dict:
    """Median of ``repeats`` runs, each in a fresh interpreter importing hsi from ``code``."""
    env = os.environ | {"PYTHONPATH": str(code)}
    runs = []
    for _ in range(repeats):
        out = subprocess.run([sys.executable, __file__, "--one", json.dumps(spec)], env=env, cwd=code,
                             capture_output=True, text=True, timeout=3600)
        if out.returncode != 0:
            raise RuntimeError(f"{spec}: {out.stderr.strip().splitlines()[-1] if out.stderr.strip() else out.returncode}")
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    row = dict(runs[0])
    row["wall_time_s"] = statistics.median(r["wall_time_s"] for r in runs)
    row["realtime_factor"] = round(row["sim_time_s"] / row["wall_time_s"], 3)
    row["robot_steps_per_s"] = round(row["robots"] * row["sim_time_s"] / 0.01 / row["wall_time_s"])
    row["peak_rss_mib"] = max(r["peak_rss_mib"] for r in runs)
    row["repeats"] = repeats
    return row


def profile(robots: int, sim_seconds: float, path: str = "fast") -> dict:
    from hsi.nodes.run import run

    opts = options("field", robots, sim_seconds, path)
    prof = cProfile.Profile()
    prof.enable()
    asyncio.run(run(opts))
    prof.disable()
    stats = pstats.Stats(prof).stats
    totals: dict[str, float] = {}
    top = []
    for (file, line, func), (_, calls, tottime, _, _) in stats.items():
        label = next((g for g, keys in GROUPS if any(k in file or k in func for k in keys)), "other")
        totals[label] = totals.get(label, 0.0) + tottime
        top.append((tottime, f"{Path(file).name}:{line}({func})", calls))
    whole = sum(totals.values())
    parts = [{"part": k, "seconds": round(v, 3), "share": round(v / whole, 3)} for k, v in sorted(totals.items(), key=lambda kv: -kv[1])]
    top.sort(reverse=True)
    return {"robots": robots, "sim_seconds": sim_seconds, "path": path, "parts": parts,
            "top": [{"function": f, "tottime_s": round(t, 3), "calls": c} for t, f, c in top[:12]]}


SAFETY_SPECS = [  # (world, robots, simulated s or None: to the end, path): the issue's sizes for the filter's cost
    ("field", 100, 20.0, "fast"),  # one agent coroutine per robot, each with its own filter
    ("field", 1000, 20.0, "fast"),
    ("field", 1000, 20.0, "vector"),
    ("field", 10000, 10.0, "vector"),
    ("field", 10000, None, "vector"),  # the whole run: every robot across the goal line (some 176 s simulated)
    ("field-100k", 100000, None, "vector"),  # the whole run (13.1 s simulated)
    ("field", 100, 20.0, "zenoh"),  # the default path of hsi run
]


def safety_cost(specs: list[tuple], repeats: int, json_path: Path) -> None:
    """The filter's cost: each size with the filter on and off, interleaved (on, off, on, off,
    ...: the machine's other load falls on both alike), and the ratio of the medians."""
    rows = []
    for world, robots, sim_seconds, path in specs:
        runs = {True: [], False: []}
        try:
            for _ in range(repeats if robots <= 1000 else 1):
                for on in (True, False):
                    runs[on].append(measure((world, robots, sim_seconds, path, on), 1, ROOT))
        except (RuntimeError, subprocess.TimeoutExpired) as e:  # (one size that cannot run does not lose the others)
            print(f"  {world} N={robots} {path}: {e}", flush=True)
            continue
        on, off = (statistics.median(r["realtime_factor"] for r in runs[k]) for k in (True, False))
        worst = max(runs[True], key=lambda r: r["peak_rss_mib"])
        row = {"world": world, "robots": robots, "sim_time_s": runs[True][0]["sim_time_s"], "path": path, "on_x": round(on, 3),
               "off_x": round(off, 3), "ratio": round(on / off, 3), "runs": len(runs[True]),
               "collisions_on": max(r["collisions"] for r in runs[True]), "collisions_off": max(r["collisions"] for r in runs[False]),
               "success_on": all(r["success"] for r in runs[True]), "whole_run": sim_seconds is None,
               "peak_rss_on_mib": worst["peak_rss_mib"], "rss_per_robot_kib": round(worst["peak_rss_mib"] * 1024 / robots, 1)}
        rows.append(row)
        print(f"  measured {world} N={robots} {path}: on {on:.2f}x, off {off:.2f}x, ratio {on / off:.2f}", flush=True)
    print(f"\n{'world':<11}{'path':<7}{'robots':>7}{'sim s':>7}{'whole':>6}{'on x':>8}{'off x':>8}{'on/off':>8}{'coll.':>6}{'RSS MiB':>9}{'KiB/robot':>10}")
    for r in rows:
        print(f"{r['world']:<11}{r['path']:<7}{r['robots']:>7}{r['sim_time_s']:>7.1f}{'yes' if r['whole_run'] else '':>6}{r['on_x']:>8.2f}{r['off_x']:>8.2f}"
              f"{r['ratio']:>8.2f}{r['collisions_on']:>6}{r['peak_rss_on_mib']:>9.0f}{r['rss_per_robot_kib']:>10.1f}")
    result = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version(),
              "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load_average": os.getloadavg(),
              "note": "shared 2-core machine: other jobs ran beside these measurements; on and off interleaved", "rows": rows}
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nload average {os.getloadavg()[0]:.2f}; wrote {json_path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000, 10000])
    ap.add_argument("--sim-seconds", type=float, default=20.0, help="simulated time of each field run")
    ap.add_argument("--big-seconds", type=float, default=3.0, help="simulated time at N = 10 000 and above")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--zenoh-robots", type=int, default=100)
    ap.add_argument("--baseline", type=Path, help="a checkout of older code, measured beside ours")
    ap.add_argument("--profile-seconds", type=float, default=3.0)
    ap.add_argument("--json", type=Path, default=Path("runs/bench_sim.json"))
    ap.add_argument("--safety-cost", action="store_true", help="only the filter's cost: on and off interleaved (SAFETY_SPECS)")
    ap.add_argument("--only", type=int, nargs="+", help="with --safety-cost: only these sizes (robots)")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(*json.loads(args.one))))
        return
    if args.safety_cost:
        specs = [s for s in SAFETY_SPECS if args.only is None or s[1] in args.only]
        default = ap.get_default("json")
        safety_cost(specs, args.repeats, args.json.with_name("bench_safety_cost.json") if args.json == default else args.json)
        return

    specs = [("testbed3", None, None, "fast"), ("testbed3", None, None, "vector")]
    specs += [("field", n, args.sim_seconds if n < 10000 else args.big_seconds, "fast") for n in args.sizes]
    specs += [("field", n, args.sim_seconds, "vector") for n in args.sizes]
    specs.append(("field", args.zenoh_robots, args.sim_seconds, "zenoh"))
    rows = []
    for spec in specs:
        repeats = args.repeats if (spec[1] or 3) <= 100 else 1
        row = measure(spec, repeats, ROOT)
        if args.baseline is not None:
            try:
                row["baseline"] = measure(spec, repeats, args.baseline.resolve())
                row["speedup"] = round(row["realtime_factor"] / row["baseline"]["realtime_factor"], 2)
            except RuntimeError as e:
                print(f"  (the baseline cannot run {spec}: {e})", flush=True)
        rows.append(row)
        print(f"  measured {spec}: {row['realtime_factor']}x real time", flush=True)
    rss_per_robot = {}
    for path in ("fast", "vector"):
        field = [r for r in rows if r["world"] == "field" and r["path"] == path]
        lo, hi = min(field, key=lambda r: r["robots"]), max(field, key=lambda r: r["robots"])
        if hi is not lo:
            rss_per_robot[path] = round((hi["peak_rss_mib"] - lo["peak_rss_mib"]) * 1024 / (hi["robots"] - lo["robots"]), 1)
    profiles = [profile(1000, args.profile_seconds, "fast"), profile(1000, args.sim_seconds, "vector")]

    print(f"\n{'world':<9}{'path':<7}{'robots':>7}{'sim s':>7}{'wall s':>8}{'x real':>8}{'robot-steps/s':>15}{'RSS MiB':>9}"
          f"{'ok':>4}{'  before x real, speed-up' if args.baseline else ''}")
    for r in rows:
        extra = f"  {r['baseline']['realtime_factor']:>8.2f}  {r['speedup']:.2f}x" if "baseline" in r else ("  (no baseline)" if args.baseline else "")
        print(f"{r['world']:<9}{r['path']:<7}{r['robots']:>7}{r['sim_time_s']:>7.1f}{r['wall_time_s']:>8.2f}"
              f"{r['realtime_factor']:>8.2f}{r['robot_steps_per_s']:>15,}{r['peak_rss_mib']:>9.0f}{'y' if r['success'] or r['sim_time_s'] < 60 else 'n':>4}{extra}")
    for path, kib in rss_per_robot.items():
        print(f"\npeak RSS per robot, {path} path (N = {min(args.sizes)} -> {max(args.sizes)}): {kib:.1f} KiB")
    for prof in profiles:
        print(f"\nwhere the time goes (cProfile, field N = 1000, {prof['path']} path, {prof['sim_seconds']:g} s simulated):")
        for p in prof["parts"]:
            print(f"  {p['share']:6.1%}  {p['part']}")
        print("top functions (own time):")
        for t in prof["top"][:8]:
            print(f"  {t['tottime_s']:7.3f} s  {t['calls']:>8}  {t['function']}")
    result = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version(),
              "note": "shared 2-core machine: other jobs ran beside these measurements", "rows": rows,
              "rss_per_robot_kib": rss_per_robot, "profiles": profiles}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
