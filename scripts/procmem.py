"""A process's resident memory, from /proc (Linux), for the soak and the security bench."""

from __future__ import annotations

from pathlib import Path


def children(pid: int) -> list[int]:
    """The process's direct children (the secure hub's router, say); empty when it is gone."""
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def rss_mib(pid: int) -> float | None:
    """VmRSS in MiB, or None when the process is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        return None
    return None
