"""Waiting in tests: on the condition a wait stands for, polled, bounded in wall time; never a
fixed sleep that guesses how long something takes (a loaded machine outruns every guess).

    wait_for(lambda: p.poll() is not None, 30, "the process to end")          # in a plain test
    await until(lambda: inbox.pending() >= 4, 10, "four odometry messages")   # in an async one
    await reached(publisher, subscriber)    # a subscription has reached a publisher (through a router)
    await stopped(task, *more)              # cancel tasks in a teardown; one that crashed fails the test
"""

from __future__ import annotations

import asyncio
import inspect
import time
from typing import Callable

from hsi.transport import Bus


def wait_for(condition: Callable[[], object], timeout_s: float, what: str, *, poll_s: float = 0.05):
    """``condition()``'s first true value, polled every ``poll_s``; AssertionError after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not (value := condition()):
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        time.sleep(poll_s)
    return value


async def until(condition: Callable[[], object], timeout_s: float, what: str, *, poll_s: float = 0.005):
    """`wait_for` on the event loop: the loop runs on while it waits. ``condition`` may be a
    coroutine function (``await condition()`` each time: a query on the bus, say)."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if inspect.isawaitable(value):
            value = await value
        if value:
            return value
        assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
        await asyncio.sleep(poll_s)


async def stopped(*tasks: asyncio.Task) -> None:
    """Cancel ``tasks`` and wait until they have ended (a test's teardown). A task that had
    crashed, or raises while it stops, fails the test with its exception: a teardown never
    hides a crashed agent behind ``return_exceptions``. A task that had returned is fine."""
    for task in tasks:
        task.cancel()
    ended = await asyncio.gather(*tasks, return_exceptions=True)
    crashed = [e for e in ended if isinstance(e, BaseException) and not isinstance(e, asyncio.CancelledError)]
    if len(crashed) == 1:
        raise crashed[0]
    if crashed:
        raise BaseExceptionGroup(f"{len(crashed)} tasks crashed", crashed)


async def reached(publisher: Bus, subscriber: Bus, *, key: str = "probe/reached", payload: bytes = b"?",
                  timeout_s: float = 10.0) -> None:
    """Until what ``subscriber`` subscribed to before this call reaches ``publisher``'s puts: a
    probe it subscribes to last is heard from ``publisher`` (a session's declarations travel in
    order, so the earlier ones have arrived too). Memory: at once. ``key`` must be one both may
    use (in the secure profile: a key the roles' access control allows)."""
    probe = subscriber.subscribe({key: lambda _key, data: data})
    try:
        deadline = time.monotonic() + timeout_s
        while probe.get_nowait() is None:
            assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s: {key} never reached the publisher"
            publisher.put_bytes(key, payload)
            await asyncio.sleep(0.01)
    finally:
        probe.close()
