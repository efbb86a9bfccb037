"""What the benchmark scripts print and write: a titled plain-text table, columns as wide as
their widest cell, and the JSON beside it that holds the same figures for machines.

    from tables import table, write_json    # (a script's own folder is on sys.path when it runs)
    table("time per frame", ["model", "ms"], [["lite", 2.3], ["full", 4.4]])
    write_json(Path("runs/bench_x.json"), result)
"""

from __future__ import annotations

import json
from pathlib import Path


def table(title: str, head: list[str], rows: list[list]) -> None:
    print(f"\n{title}")
    widths = [max(len(str(r[i])) for r in [head] + rows) for i in range(len(head))]
    for r in [head, ["-" * w for w in widths]] + rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths)))


def write_json(path: Path, result: dict, indent: int = 1) -> None:
    """``result`` as JSON at ``path`` (its folder made), and a line saying where."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=indent) + "\n")
    print(f"\nwrote {path}")
