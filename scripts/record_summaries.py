"""Record fixed-seed run summaries on the memory transport, for before/after comparisons.

    python scripts/record_summaries.py OUT.json [--cases testbeds|field|all]

Each case runs ``hsi run --transport memory --eyes label --no-out`` in process and keeps its
summary without the wall-clock figure. Run it on the *old* code to record the "before" file
that `tests/test_same_summaries.py` compares the current code with: a speed-up must not change
a single decision, so the summaries must be equal field by field (floats bit for bit).
"""

from __future__ import annotations

import argparse
import asyncio
import json
from pathlib import Path

from hsi.config import TransportConfig, load_world, with_safety
from hsi.nodes.run import RunOptions, run

# (world, robots or None, seed, plan or None)
TESTBEDS = [
    ("testbed1", None, 0, None), ("testbed1", None, 3, None),
    ("testbed2", None, 0, None), ("testbed2", None, 1, None),
    ("testbed3", None, 0, None), ("testbed3", None, 2, None),
    ("testbed3", None, 0, "0:Peace"), ("testbed2", None, 0, "0:Peace"),  # negative controls: collisions
]
FIELD = [("field", 3, 0, None), ("field", 10, 1, None), ("field", 30, 0, None), ("field", 100, 0, None)]
GATE = [("gate", None, 0, None), ("gate", None, 0, "0:Peace")]
CASES = {"testbeds": TESTBEDS, "field": FIELD, "gate": GATE, "all": TESTBEDS + FIELD + GATE}


def case_id(world: str, robots: int | None, seed: int, plan: str | None) -> str:
    return f"{world}/N={robots or 'default'}/seed={seed}/plan={plan or 'default'}"


def summary_of(world: str, robots: int | None, seed: int, plan: str | None) -> dict:
    """(With the safety filter off: the files were recorded before there was one, and with it
    off a run is the run the code without it gave.)"""
    cfg = with_safety(load_world(world, robots=robots, plan=plan), False)
    s = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), seed=seed)))
    s.pop("wall_time_s")
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--cases", choices=sorted(CASES), default="all")
    args = ap.parse_args()
    got = {}
    for case in CASES[args.cases]:
        got[case_id(*case)] = summary_of(*case)
        print(case_id(*case), "success" if got[case_id(*case)]["success"] else "FAILED", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(got, indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
