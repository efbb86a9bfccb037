"""Sweeps: a grid of runs on a local Dask cluster against today's local processes, and a worker
killed mid-sweep (issue 25's targets: within 10 % of the processes' wall time; no row lost).

    python scripts/bench_sweep.py                       # 1000 runs, both ways, then the kill
    python scripts/bench_sweep.py --seeds 0..49 --no-kill

Each sweep is the command line end to end (`hsi sweep ... --out TMP`), its wall time from start
to exit, the cluster's start included. The kill: a scheduler and two workers on 127.0.0.1 (no
nanny, as two machines), one killed with SIGKILL once a tenth of the rows are in.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from tables import write_json  # noqa: E402  (scripts/tables.py)

REPO = Path(__file__).resolve().parents[1]
ENV = os.environ | {"PYTHONPATH": str(REPO),  # the workers of `dask worker` as docs/deployment.md starts them
                    "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False", "DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL": "1s"}
HSI = [sys.executable, "-m", "hsi"]
DASK = str(Path(sys.executable).with_name("dask"))


def rows(path: Path) -> int:
    return len(list(csv.DictReader(path.open()))) if path.exists() else 0


def timed_sweep(args: list[str], out: Path) -> float:
    t = time.perf_counter()
    subprocess.run([*HSI, "sweep", *args, "--out", str(out)], check=True, env=ENV, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def kill_one(grid: list[str], out: Path) -> dict:
    procs = []
    try:
        sched = subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                  "--dashboard-address", "127.0.0.1:0"],
                                 stderr=subprocess.PIPE, text=True, env=ENV)
        procs.append(sched)
        address = next(m.group(1) for line in sched.stderr if (m := re.search(r"Scheduler at:\s+(tcp://\S+)", line)))
        workers = [subprocess.Popen([DASK, "worker", address, "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1",
                                     "--no-dashboard", "--dashboard-address", "127.0.0.1:0"], stderr=subprocess.DEVNULL, env=ENV) for _ in range(2)]
        procs += workers
        t = time.perf_counter()
        run = subprocess.Popen([*HSI, "sweep", *grid, "--cluster", address, "--out", str(out), "--json"],
                               stdout=subprocess.PIPE, env=ENV, text=True)
        procs.append(run)
        deadline = time.monotonic() + 600
        while rows(out / "runs.csv") < 20 and run.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        at_kill = rows(out / "runs.csv")
        workers[0].send_signal(signal.SIGKILL)
        stdout, _ = run.communicate(timeout=1800)
        summary = json.loads(stdout.strip().splitlines()[-1])
        table = list(csv.DictReader((out / "runs.csv").open()))
        names = list(json.loads((out / "sweep.json").read_text())["vary"])
        keys = {(*(r[n] for n in names), r["seed"]) for r in table}
        return {"runs": summary["runs"], "rows": len(table), "distinct_rows": len(keys), "rows_at_kill": at_kill,
                "wall_s": round(time.perf_counter() - t, 1), "exit": run.returncode}
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="testbed3")
    ap.add_argument("--seeds", default="0..249")
    ap.add_argument("--vary", action="append", default=None)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--no-kill", action="store_true")
    ap.add_argument("--kill-seeds", default="0..49")
    a = ap.parse_args()
    vary = a.vary or ["safety=on,off", "delay=0,0.02"]
    grid = ["--world", a.world, *(x for v in vary for x in ("--vary", v))]
    report: dict = {"load_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        for cluster in ("processes", "local"):
            out = Path(tmp) / cluster
            wall = timed_sweep([*grid, "--seeds", a.seeds, "--cluster", cluster, "--jobs", str(a.jobs)], out)
            n = rows(out / "runs.csv")
            report[cluster] = {"runs": n, "wall_s": round(wall, 1), "runs_per_s": round(n / wall, 2)}
            print(f"{cluster:>9}: {n} runs in {wall:.1f} s ({n / wall:.2f} runs/s)", flush=True)
        report["dask_over_processes"] = round(report["local"]["wall_s"] / report["processes"]["wall_s"], 3)
        print(f"local Dask cluster / local processes: {report['dask_over_processes']:.3f}")
        if not a.no_kill:
            k = kill_one([*grid, "--seeds", a.kill_seeds], Path(tmp) / "kill")
            report["kill"] = k
            print(f"kill one of two workers after {k['rows_at_kill']} rows: {k['rows']} rows of {k['runs']} "
                  f"({k['distinct_rows']} distinct), exit {k['exit']}, {k['wall_s']} s")
    report["load_after"] = os.getloadavg()
    write_json(REPO / "runs" / "bench_sweep.json", report, indent=2)


if __name__ == "__main__":
    main()
