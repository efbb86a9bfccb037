"""What the benchmark scripts print: a titled plain-text table, columns as wide as their
widest cell (the JSON beside it holds the same figures for machines).

    from tables import table        # (a script's own folder is on sys.path when it runs)
    table("time per frame", ["model", "ms"], [["lite", 2.3], ["full", 4.4]])
"""

from __future__ import annotations


def table(title: str, head: list[str], rows: list[list]) -> None:
    print(f"\n{title}")
    widths = [max(len(str(r[i])) for r in [head] + rows) for i in range(len(head))]
    for r in [head, ["-" * w for w in widths]] + rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths)))
