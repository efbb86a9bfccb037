"""`hsi` commands as separate processes for a test, as a user would run them.

    p = hsi("status", "--json")                 # run one to its end: returncode, stdout, stderr
    with hsi_processes() as start:              # long-running ones, all stopped on the way out
        world = start("world", "--listen", endpoint)

Processes started by `hsi_processes` are stopped on the way out (SIGTERM, then SIGKILL after
``grace_s``), also when the test fails."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import threading
import time
from typing import Callable, Iterator


def hsi(*args: str, timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    """``python -m hsi *args`` run to its end (at most ``timeout`` s), its output captured as text."""
    return subprocess.run([sys.executable, "-m", "hsi", *args], capture_output=True, text=True, timeout=timeout, **kwargs)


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


def status_when(condition: Callable[[dict], bool], *args: str, timeout_s: float = 60.0, duration: str = "0.5") -> dict:
    """``hsi status --json *args``, asked again until its report satisfies ``condition`` (the
    processes a test started are up, say); the report. AssertionError after ``timeout_s``."""
    import json

    deadline = time.monotonic() + timeout_s
    while True:
        p = hsi("status", *args, "--json", "--duration", duration, timeout=60)
        assert p.returncode == 0, p.stderr
        report = json.loads(p.stdout.strip().splitlines()[-1])
        if condition(report):
            return report
        assert time.monotonic() < deadline, f"hsi status never showed what the test waits for; last: {report}"
