"""`hsi` commands as separate processes for a test: each started as a user would start it, and
all of them stopped on the way out (SIGTERM, then SIGKILL after ``grace_s``), also when the
test fails."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Iterator


@contextlib.contextmanager
def hsi_processes(*, merged: bool = False, grace_s: float = 10.0) -> Iterator[Callable[..., subprocess.Popen]]:
    """Yields ``start(*args)``, which runs ``python -m hsi *args`` with its output piped.

    ``merged``: stderr goes into stdout, which a thread reads into ``p.lines`` as it comes (for
    tests that watch a long-running process's output while it runs)."""
    started: list[subprocess.Popen] = []

    def start(*args: str) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, "-m", "hsi", *args], stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT if merged else subprocess.PIPE, text=True)
        started.append(p)
        if merged:
            p.lines = []
            threading.Thread(target=lambda: p.lines.extend(p.stdout), daemon=True).start()
        return p

    try:
        yield start
    finally:
        for p in started:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for p in started:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)
