"""``hsi sweep``: a grid of parameters x seeds, each run on a worker (a Dask cluster by default),
one table.

    grid (hsi.sweep.grid) ─> runs not yet in runs.csv ─> executor (hsi.sweep.cluster) ─> rows
    rows ─> runs.csv (as each ends) ─> summary.json, plots/ (hsi.sweep.summary, hsi.sweep.plots)

Every run is ``hsi run --transport memory --eyes label --no-out`` with its own seed and grid point
(`hsi.sweep.worker`). The rows are appended to ``runs.csv`` as the runs end, so a sweep
interrupted (Ctrl-C, a crash, a machine lost) and started again with the same ``--out`` runs
only what is missing; on Dask a worker that dies loses no run. ``summary.json`` and the plots are
made from the whole table at the end.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from hsi.sweep.cluster import executor
from hsi.sweep.grid import Base, RunSpec, grid, parse_seeds, point_runs
from hsi.sweep.plots import plot_sweep
from hsi.sweep.summary import aggregate, percentile, summarise
from hsi.sweep.table import SweepFolder
from hsi.sweep.worker import COLUMNS, run_spec

__all__ = ["COLUMNS", "SweepOptions", "aggregate", "parse_seeds", "percentile", "plan", "run_spec", "sweep"]


@dataclass(frozen=True)
class SweepOptions:
    base: Base
    seeds: tuple[int, ...]
    vary: dict[str, tuple[str, ...]] = field(default_factory=dict)
    jobs: int = 2  # workers of a local cluster, or processes
    cluster: str = "local"  # `hsi.sweep.cluster.executor`


@dataclass(frozen=True)
class Progress:
    """Handed to ``on_progress`` at the start (``done`` = runs found in the folder) and as each run ends."""

    done: int
    total: int
    where: str = ""


def plan(opts: SweepOptions) -> list[RunSpec]:
    """Every run of the sweep, grid point by grid point, seed by seed (every option checked)."""
    return [spec for point in grid(opts.vary) for spec in point_runs(opts.base, point, list(opts.seeds))]


def sweep(opts: SweepOptions, out: Path, on_progress: Callable[[Progress], None] = lambda p: None) -> dict:
    """Run what ``out`` does not hold yet; write runs.csv, summary.json and the plots; the summary."""
    specs = plan(opts)
    names = list(opts.vary)
    folder = SweepFolder(out, names)
    manifest = {"base": opts.base.as_dict(), "vary": {n: list(v) for n, v in opts.vary.items()}, "seeds": list(opts.seeds)}
    done = folder.open(manifest)
    try:
        todo = [s for s in specs if s.key not in done]
        rows = {s.key: done[s.key] for s in specs if s.key in done}
        on_progress(Progress(len(rows), len(specs)))
        if todo:
            with executor(opts.cluster, opts.jobs) as (runner, where):
                on_progress(Progress(len(rows), len(specs), where))
                for spec, row in runner.map(run_spec, todo):
                    rows[spec.key] = row
                    folder.append(row)
                    on_progress(Progress(len(rows), len(specs), where))
    finally:
        folder.close()
    ordered = [rows[s.key] for s in specs]
    summary = summarise(ordered, grid(opts.vary), base=manifest["base"], seeds=list(opts.seeds))
    (Path(out) / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    summary["plots"] = [str(p) for p in plot_sweep(Path(out), ordered, summary["vary"])]
    return summary
