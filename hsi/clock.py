"""Two clocks behind one interface: simulated (fast, deterministic) and wall (real time).

Tasks only ever ``await clock.sleep_until(t)`` and read ``clock.now()``. The world owns time:
it calls ``await clock.advance_to(t)`` once per control tick. On the wall clock that sleeps
until ``t`` (fixed-rate loops sleep until ``start + n * period``, never ``time.sleep``); on the
simulated clock it jumps to ``t``, runs the callbacks that have come due (``call_at``), wakes every task whose
deadline has come, and returns only
when each woken task is waiting on the clock again (or has finished), so that what a task does
at simulated time ``t`` is done before time moves on.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import logging
import time
from typing import Any, Callable, Protocol

log = logging.getLogger("hsi.clock")


class Clock(Protocol):
    realtime: bool  # True on the wall clock, False on the simulated one

    def now(self) -> float: ...
    async def sleep_until(self, t: float) -> None: ...
    async def advance_to(self, t: float) -> None: ...
    def call_at(self, t: float, callback: Callable[..., None], *args: Any) -> None:
        """Run ``callback(*args)`` on the loop at time ``t`` (a delayed delivery, say)."""


class WallClock:
    """Unix time; ``advance_to`` simply sleeps until then."""

    realtime = True

    def now(self) -> float:
        return time.time()

    async def sleep_until(self, t: float) -> None:
        delay = t - time.time()
        if delay > 0:
            await asyncio.sleep(delay)
        else:
            await asyncio.sleep(0)

    async def advance_to(self, t: float) -> None:
        await self.sleep_until(t)

    def call_at(self, t: float, callback: Callable[..., None], *args: Any) -> None:
        asyncio.get_running_loop().call_later(max(0.0, t - time.time()), callback, *args)


class SimClock:
    """Simulated time, starting at 0 s. ``settle_timeout_s`` bounds (in wall time) how long
    ``advance_to`` waits for woken tasks, so a task that blocks elsewhere cannot hang the run."""

    realtime = False

    def __init__(self, settle_timeout_s: float = 5.0) -> None:
        self._now = 0.0
        self._sleepers: list[tuple[float, int, asyncio.Future[None]]] = []
        self._seq = itertools.count()
        self._busy: set[asyncio.Task] = set()  # woken, not yet waiting on the clock again
        self._watched: set[asyncio.Task] = set()  # tasks whose exit releases them
        self._idle = asyncio.Event()
        self._idle.set()
        self._settle_timeout_s = settle_timeout_s
        self._calls: list[tuple[float, int, Callable[..., None], tuple]] = []

    def call_at(self, t: float, callback: Callable[..., None], *args: Any) -> None:
        heapq.heappush(self._calls, (t, next(self._seq), callback, args))

    def now(self) -> float:
        return self._now

    async def sleep_until(self, t: float) -> None:
        task = asyncio.current_task()
        if t <= self._now:  # due already: stay busy, just let others run
            self._busy_add(task)
            await asyncio.sleep(0)
            return
        fut = asyncio.get_running_loop().create_future()
        heapq.heappush(self._sleepers, (t, next(self._seq), fut))
        self._release(task)
        try:
            await fut
        except asyncio.CancelledError:
            fut.cancel()
            raise
        self._busy_add(task)

    def _busy_add(self, task: asyncio.Task | None) -> None:
        if task is None or task.done():
            return
        if task not in self._watched:
            self._watched.add(task)
            task.add_done_callback(self._forget)
        self._busy.add(task)
        self._idle.clear()

    def _forget(self, task: asyncio.Task) -> None:
        self._watched.discard(task)
        self._release(task)

    def _release(self, task: asyncio.Task | None) -> None:
        self._busy.discard(task)
        if not self._busy:
            self._idle.set()

    async def advance_to(self, t: float) -> None:
        self._now = max(self._now, t)
        while self._calls and self._calls[0][0] <= self._now:  # due callbacks first, in order
            _, _, callback, args = heapq.heappop(self._calls)
            callback(*args)
        woke = False
        while self._sleepers and self._sleepers[0][0] <= self._now:
            _, _, fut = heapq.heappop(self._sleepers)
            if not fut.done():
                fut.set_result(None)
                woke = True
        await asyncio.sleep(0)  # let woken (and newly started) tasks resume and mark themselves busy
        if woke or self._busy:
            try:
                await asyncio.wait_for(self._idle.wait(), self._settle_timeout_s)
            except TimeoutError:  # (a run that gets here is no longer exactly repeatable: say so)
                log.warning("simulated clock at %.3f s: %s still busy after %.1f s of wall time; moving on",
                            self._now, sorted(t.get_name() for t in self._busy), self._settle_timeout_s)
                self._busy.clear()
                self._idle.set()
