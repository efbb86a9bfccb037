"""Whether the loops of big swarms may run compiled: numba is installed (the ``sim`` extra, which
``make`` installs; a robot's Raspberry Pi does without it). Without it the simulated lidar
(`hsi.world.lidar`) and a crowd's safety filter (`hsi.swarm.safety`) stay on numpy: the same
numbers, bit for bit, only slower for thousands of robots."""

from __future__ import annotations

import importlib.util
from functools import cache


@cache
def available() -> bool:
    """numba can be imported (asked once a process, without importing it)."""
    return importlib.util.find_spec("numba") is not None
