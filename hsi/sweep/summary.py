"""What a sweep's runs add up to (``summary.json``): the pooled figures of every run, and the
same per grid point.

Per group of runs (`aggregate`): the success rate with its 95 % Wilson score interval (good at
rates near 0 or 1 and at a few runs, where the normal approximation is not), collisions, the
distribution of each run's minimum clearance, the completion time of the runs that succeeded,
the safety filters' interventions and the swarm metrics (the mean over runs of each run's
median). A run's success is its own summary's (`hsi.outcome.succeeded`), never judged again here.
"""

from __future__ import annotations

import math
import statistics

Z95 = 1.959964  # the standard normal's 97.5 % quantile

SWARM = ("spread_m", "polarization", "formation_error_m", "response_s", "decision_latency_s")


def percentile(values: list[float], q: float) -> float:
    """The ``q`` quantile (0..1) with linear interpolation between closest ranks."""
    v = sorted(values)
    k = (len(v) - 1) * q
    lo, hi = math.floor(k), math.ceil(k)
    return v[lo] + (v[hi] - v[lo]) * (k - lo)


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a rate ``successes / n`` (Wilson 1927): for 10 of 10, (0.72, 1.0)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (round(max(0.0, centre - half), 4), round(min(1.0, centre + half), 4))


def _mean(values: list) -> float | None:
    v = [x for x in values if x is not None]
    return round(statistics.fmean(v), 4) if v else None


def aggregate(rows: list[dict]) -> dict:
    """The figures of ``rows`` (at least one run)."""
    clear = [r["min_clearance_m"] for r in rows]
    done = [r["sim_time_s"] for r in rows if r["success"]]
    wins = sum(bool(r["success"]) for r in rows)
    walls = [r["wall_time_s"] for r in rows]
    return {
        "runs": len(rows),
        "success_rate": wins / len(rows),
        "success_ci95": list(wilson(wins, len(rows))),
        "runs_with_collisions": sum(r["collisions"] > 0 for r in rows),
        "collisions": {"total": sum(r["collisions"] for r in rows), "mean": statistics.fmean(r["collisions"] for r in rows)},
        "min_clearance_m": {"min": min(clear), "p05": percentile(clear, 0.05), "p50": percentile(clear, 0.5),
                            "p95": percentile(clear, 0.95), "max": max(clear)},
        "completion_time_s": ({"min": min(done), "p50": percentile(done, 0.5), "p95": percentile(done, 0.95), "max": max(done)}
                              if done else None),
        "interventions": {"mean": _mean([r.get("interventions") for r in rows])},
        "swarm": {name: _mean([r.get(name) for r in rows]) for name in SWARM},
        "wall_time_s": {"sum": round(sum(walls), 3), "p50": percentile(walls, 0.5)},
    }


def summarise(rows: list[dict], points: list[dict[str, str]], *, base: dict, seeds: list[int]) -> dict:
    """``summary.json``: the sweep's setup, every run pooled, and one entry per grid point (its
    varied values and its figures), in grid order."""
    by_point: dict[tuple, list[dict]] = {}
    for r in rows:
        by_point.setdefault(tuple(str(r[n]) for n in (points[0] if points else {})), []).append(r)
    entries = []
    for p in points:
        runs = sorted(by_point.get(tuple(p.values()), []), key=lambda r: r["seed"])
        if runs:
            entries.append({"params": p, **aggregate(runs), "seeds": [r["seed"] for r in runs]})
    names = list(points[0]) if points else []
    vary = {n: list(dict.fromkeys(p[n] for p in points)) for n in names}
    return {"world": base.get("world"), "base": base, "vary": vary, "seeds": seeds, **aggregate(rows), "points": entries}
