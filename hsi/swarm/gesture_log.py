"""The gesture log: every gesture event an operator has shown, each once, in order.

The operator keeps one and serves it on ``hsi/gesture/log`` (a JSON list of `GestureEvent`);
a robot agent keeps one of what it has applied, so that it can tell a repeat from a new event
and a gap in an operator's sequence numbers from a fresh start; the recorder keeps one of what
the run showed. Pure: no bus, no clock.

    log = GestureLog()
    log.add(event)            # False for a repeat: (source, seq) seen before
    log.gap(event)            # the sequence numbers lost before `event` from its operator
    log.in_order()            # every event, oldest first: the order to replay them in
    log.encode()              # what the operator serves; GestureLog.decode(payload) reads it
"""

from __future__ import annotations

import json
from collections.abc import Callable

from pydantic import ValidationError

from hsi.messages import GestureEvent


class GestureLog:
    """Gesture events keyed by (source, seq): one operator's log, or several operators' merged."""

    def __init__(self, events: list[GestureEvent] = ()) -> None:
        self._events: dict[tuple[str, int], GestureEvent] = {}
        self._last: dict[str, int] = {}  # newest sequence number seen per operator
        for e in events:
            self.add(e)

    def __len__(self) -> int:
        return len(self._events)

    def add(self, event: GestureEvent) -> bool:
        """Keep ``event``; False (and nothing kept) when it is a repeat."""
        key = (event.source, event.seq)
        if key in self._events:
            return False
        self._events[key] = event
        self._last[event.source] = max(event.seq, self._last.get(event.source, -1))
        return True

    def is_new(self, event: GestureEvent) -> bool:
        """Whether ``event`` is newer than everything seen from its operator."""
        return event.seq > self._last.get(event.source, -1)

    def gap(self, event: GestureEvent) -> range:
        """Sequence numbers of ``event``'s operator lost between the newest seen and ``event``
        (empty when nothing was seen from it yet: a fresh start is no gap)."""
        last = self._last.get(event.source)
        return range(0) if last is None else range(last + 1, event.seq)

    def in_order(self) -> list[GestureEvent]:
        """Every event, oldest first (by stamp; an operator's own events by sequence number)."""
        return sorted(self._events.values(), key=lambda e: (e.stamp, e.source, e.seq))

    @property
    def latest(self) -> GestureEvent | None:
        """The newest event by stamp, or None."""
        return max(self._events.values(), key=lambda e: (e.stamp, e.seq), default=None)

    def encode(self) -> bytes:
        """The log as the operator serves it: a JSON list of events, oldest first."""
        return json.dumps([e.model_dump() for e in self.in_order()]).encode()

    @staticmethod
    def decode(payload: bytes) -> list[GestureEvent]:
        """A served log's events; `ValueError` when the payload is not one."""
        try:
            items = json.loads(payload)
            if not isinstance(items, list):
                raise ValueError("a gesture log is a JSON list")
            return [GestureEvent.model_validate(e) for e in items]
        except (ValidationError, TypeError, UnicodeDecodeError, RecursionError) as e:
            raise ValueError(f"malformed gesture log: {str(e).splitlines()[0]}") from None

    @classmethod
    def from_replies(cls, replies: list[bytes]) -> tuple[GestureLog, int]:
        """The logs served by every operator that answered, merged; and how many replies were
        malformed (and ignored)."""
        log = cls()
        return log, merge_replies(replies, cls.decode, log.add)


def merge_replies(replies: list[bytes], decode: Callable[[bytes], list], add: Callable[..., object]) -> int:
    """Each reply's entries (``decode``: `ValueError` for a malformed one) passed to ``add``
    (a tuple: as its arguments); how many replies were malformed (and ignored)."""
    bad = 0
    for payload in replies:
        try:
            entries = decode(payload)
        except ValueError:
            bad += 1
            continue
        for e in entries:
            if isinstance(e, tuple):
                add(*e)
            else:
                add(e)
    return bad
