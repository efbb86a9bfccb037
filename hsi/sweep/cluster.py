"""Where a sweep's runs go: a `concurrent.futures.Executor` for ``--cluster``.

| ``--cluster``     | what runs the runs                                                             |
|-------------------|--------------------------------------------------------------------------------|
| ``local``         | a Dask `LocalCluster` on 127.0.0.1 of ``jobs`` worker processes, one thread each (the default) |
| ``tcp://HOST:PORT`` | the workers of a running Dask scheduler (``dask scheduler`` / ``dask worker``, docs/deployment.md) |
| ``processes``     | a `ProcessPoolExecutor` of ``jobs`` processes, no Dask (``jobs`` 1: this process) |

On Dask a worker that dies takes no run with it: the scheduler gives the runs it held to another
worker (up to `ALLOWED_FAILURES` deaths per run; a run that raises is tried `RETRIES` more times).
A process pool has neither: a dead process breaks the pool (the runs already written stay).
"""

from __future__ import annotations

import contextlib
import re
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Callable, Iterator

from hsi.config import ConfigError
from hsi.sweep.worker import run_on_worker

QUIET = {
    "distributed.worker.profile.enabled": False,  # the workers' sampling profiler: every 10 ms, all threads' stacks
    "distributed.admin.tick.interval": "1s",  # the event loop's blocked-loop check (20 ms)
    "distributed.admin.system-monitor.interval": "5s",  # CPU and memory sampling (500 ms)
    "distributed.worker.memory.monitor-interval": "5s",  # the nanny's memory check (100 ms)
}
"""Dask's housekeeping, slowed: it runs on each worker's event loop thread beside the run's
thread and takes the GIL from it. With the defaults a run took 18 % longer on a worker than in a
process of its own on this machine; with these, as long (scripts/bench_sweep.py, docs/results.md).
`dask worker` on other machines takes them as environment variables (docs/deployment.md)."""

RETRIES = 2
"""Times a run that raised is tried again (on Dask)."""
ALLOWED_FAILURES = 3
"""Workers a run may see die under it before the scheduler gives it up (Dask's own default)."""


class Runner:
    """Runs ``fn`` over items on an executor (or in this process, one after the other, when there
    is none) and yields ``(item, result)`` as each ends; what is not done is cancelled on exit.
    ``wrap`` replaces ``fn`` on the executor (`hsi.sweep.worker.run_on_worker` on Dask)."""

    def __init__(self, pool: Executor | None, wrap: Callable | None = None) -> None:
        self.pool = pool
        self.wrap = wrap

    def map(self, fn: Callable, items: list) -> Iterator[tuple[object, object]]:
        fn = self.wrap or fn
        if self.pool is None:
            for item in items:
                yield item, fn(item)
            return
        futures = {self.pool.submit(fn, item): item for item in items}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        finally:
            for f in futures:
                f.cancel()


def check_cluster(cluster: str) -> str:
    """``local``, ``processes`` or ``tcp://HOST:PORT``; `ConfigError` (one line) otherwise."""
    if cluster in ("local", "processes") or re.fullmatch(r"tcp://[^\s:/]+:\d{1,5}", cluster):
        return cluster
    raise ConfigError(f"--cluster: use local, processes or tcp://HOST:PORT (a Dask scheduler), not {cluster!r}")


@contextlib.contextmanager
def executor(cluster: str, jobs: int, *, connect_timeout_s: float = 10.0) -> Iterator[tuple[Runner, str]]:
    """A `Runner` on ``cluster`` (`check_cluster`) and a line saying what it is; closed on exit."""
    check_cluster(cluster)
    if cluster == "processes":
        if jobs <= 1:
            yield Runner(None), "this process"
            return
        # spawn: a fresh interpreter per worker, nothing inherited from this process's event loop or threads
        with ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("spawn")) as pool:
            yield Runner(pool), f"{jobs} local processes"
        return
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                          "distributed.worker.daemon": False,  # (a run may open its own processes)
                          **QUIET}):
        if cluster == "local":
            # dashboard_address: the scheduler's HTTP routes (health, metrics; no dashboard without
            # bokeh) listen even when it is None, on 8787: any free loopback port instead, so that
            # two sweeps at once do not collide
            with LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address="127.0.0.1:0", silence_logs=40) as local, Client(local) as client:
                yield Runner(client.get_executor(retries=RETRIES, pure=False), run_on_worker), f"a local Dask cluster of {jobs} workers"
            return
        try:
            client = Client(cluster, timeout=connect_timeout_s)
        except (OSError, TimeoutError) as e:
            raise ConfigError(f"--cluster {cluster}: no Dask scheduler answers ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
        with client:
            workers = len(client.scheduler_info(n_workers=-1).get("workers", {}))
            yield Runner(client.get_executor(retries=RETRIES, pure=False), run_on_worker), f"the Dask scheduler at {cluster} ({workers} workers now)"
