"""What speed does a slow network allow? testbed3 under injected delay, for a grid of speeds
and heading gains, on the simulated clock (the delay is simulated time too, so this is fast).

    python scripts/bench_delay.py [--delays 0 0.25 0.5] [--v0 0.05 0.08 0.1 0.15 0.22] [--kp 0.5 0.8 1.2 2 4] [--json FILE]

The delay is added to every message each component receives (odometry to the agents and the
operator, commands to the world, gestures to the agents): with 0.5 s the control loop sees 1 s.
Each setting runs twice: the paper's controller, and with latency compensation
(``predict_latency``: steer from the pose dead-reckoned to when the command lands).
Cells: ``S`` success with every planned gesture shown; ``s`` success, but the robots were past
the goal line before the operator's last step; ``x r/3 cK`` failure (r robots at the goal, K
collisions); the number is the simulated time of the run.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
from pathlib import Path

from hsi.nodes.run import RunOptions, run
from hsi.config import TransportConfig, load_world
from hsi.operator.plan import parse_plan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="testbed3")
    ap.add_argument("--delays", type=float, nargs="+", default=[0.0, 0.25, 0.5])
    ap.add_argument("--v0", type=float, nargs="+", default=[0.05, 0.08, 0.1, 0.15, 0.22])
    ap.add_argument("--kp", type=float, nargs="+", default=[0.5, 0.8, 1.2, 2.0, 4.0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=Path("runs/bench_delay.json"))
    args = ap.parse_args()

    rows = []
    planned = [g for step in parse_plan(load_world(args.world).plan) for g in step.gestures]
    for predict, delay in itertools.product((False, True), args.delays):
        title = "with latency compensation" if predict else "the paper's controller"
        print(f"\n{args.world}, {delay:g} s delay per message, {title}: rows v0 (m/s), columns kp (1/s)")
        print("v0 \\ kp " + "".join(f"{kp:>14g}" for kp in args.kp))
        for v0 in args.v0:
            cells = []
            for kp in args.kp:
                world = load_world(args.world)
                robot = world.robot.model_copy(update={"v0": v0, "kp": kp, "predict_latency": predict,
                                                       "stale_odom_s": max(world.robot.stale_odom_s, 4 * delay)})
                s = asyncio.run(run(RunOptions(world=world.model_copy(update={"robot": robot}), transport=TransportConfig(kind="memory", delay_s=delay), seed=args.seed)))
                complete = s["gestures"] == planned
                rows.append({"predict_latency": predict, "delay_s": delay, "v0": v0, "kp": kp, "success": s["success"],
                             "plan_complete": complete, "reached": sum(s["reached"]), "collisions": s["collisions"],
                             "min_clearance_m": s["min_clearance_m"], "sim_time_s": s["sim_time_s"]})
                mark = ("S" if complete else "s") if s["success"] else f"x {sum(s['reached'])}/3 c{s['collisions']}"
                cells.append(f"{mark} {s['sim_time_s']:.0f}s")
            print(f"{v0:<8g}" + "".join(f"{c:>14}" for c in cells), flush=True)
    best = {}
    for predict, d in itertools.product((False, True), args.delays):
        ok = [r for r in rows if r["delay_s"] == d and r["predict_latency"] == predict and r["success"] and r["plan_complete"]]
        best[f"{'predict' if predict else 'paper'} {d}"] = max(ok, key=lambda r: (r["v0"], r["min_clearance_m"])) if ok else None
    print("\nfastest setting that succeeds with the whole plan shown:")
    for name, r in best.items():
        print(f"  {name} s: " + (f"v0 = {r['v0']} m/s, kp = {r['kp']}, clearance {r['min_clearance_m']:.3f} m" if r else "none"))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"world": args.world, "rows": rows, "fastest": best}, indent=2) + "\n")
    print(json.dumps({"fastest": best}))


if __name__ == "__main__":
    main()
