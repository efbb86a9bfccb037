"""The override log: the e-stops and Resumes given so far, each once, in time order.

An e-stop is a message (``hsi/estop``), heard by the robots that are up when it is given. A
robot that restarts during one (a Raspberry Pi rebooted, an agent crashed and brought back)
would never hear it, replay the gestures, and drive. So every console keeps the overrides it
gave and heard and serves them on ``hsi/override/log``, and every robot agent those it heard on
``hsi/robot/<id>/overrides``; an agent that starts asks for them all with the gesture log and
replays both in time order (`hsi.swarm.agent.replay`): restarted during an e-stop, it holds
still until a Resume or the grammar's resume gesture. Pure: no bus, no clock.

    log = OverrideLog()
    log.add("stop", override)   # False for a repeat: (kind, source, seq) seen before
    log.in_order()              # [(kind, override)], oldest first: the order to replay them in
    log.encode()                # what a console serves; OverrideLog.from_replies(replies) reads them

With no console up, the robots' logs still say it: only an e-stop that no process still up
heard is lost (every robot restarted at once, and no console).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import Literal

from pydantic import ValidationError

from hsi.messages import Override
from hsi.swarm.gesture_log import merge_replies

OverrideKind = Literal["stop", "resume"]
"""An e-stop (`hsi.swarm.core.SwarmCore.on_estop`) or a Resume (`SwarmCore.on_resume`)."""

MAX_OVERRIDES = 1024
"""Overrides a log keeps; beyond, the oldest goes (a replay needs the newest: the last stop or Resume)."""
MAX_REPLY_BYTES = 256 * 1024
"""A served log longer than this is malformed (a full one is some 100 kB): a peer cannot stall a
robot that starts with a log of millions."""
KINDS: tuple[OverrideKind, ...] = ("stop", "resume")


class OverrideLog:
    """Overrides keyed by (kind, source, seq): one console's, or several merged."""

    def __init__(self, entries: Iterable[tuple[OverrideKind, Override]] = (), limit: int = MAX_OVERRIDES) -> None:
        self._entries: dict[tuple[str, str, int], tuple[OverrideKind, Override]] = {}
        self._limit = limit
        for kind, msg in entries:  # (all at once, then the newest kept: many logs merged cost a sort, not a search per entry)
            self._check(kind)
            self._entries.setdefault((kind, msg.source, msg.seq), (kind, msg))
        if len(self._entries) > limit:
            self._entries = dict(sorted(self._entries.items(), key=lambda item: self._order(item[1]))[-limit:])
        self.served: bytes | None = self.encode() if self._entries else None
        """What a queryable answers: `encode` as of the last change, None while empty (made where
        the log changes, on the loop's thread; zenoh asks on a thread of its own)."""

    def __len__(self) -> int:
        return len(self._entries)

    def add(self, kind: OverrideKind, msg: Override) -> bool:
        """Keep ``msg`` (an e-stop, ``"stop"``, or a Resume); False (nothing kept) for a repeat, or
        for one older than every override of a full log."""
        self._check(kind)
        key = (kind, msg.source, msg.seq)
        if key in self._entries:
            return False
        if len(self._entries) >= self._limit:  # the oldest by stamp goes (this one, if it is older than all kept)
            oldest = min(self._entries, key=lambda k: self._order(self._entries[k]))
            if self._order((kind, msg)) < self._order(self._entries[oldest]):
                return False
            del self._entries[oldest]
        self._entries[key] = (kind, msg)
        self.served = self.encode()
        return True

    @staticmethod
    def _check(kind: str) -> None:
        if kind not in KINDS:
            raise ValueError(f"an override is 'stop' or 'resume', not {kind!r}")

    @staticmethod
    def _order(entry: tuple[OverrideKind, Override]) -> tuple[float, str, int]:
        kind, msg = entry
        return msg.stamp, msg.source, msg.seq

    def in_order(self) -> list[tuple[OverrideKind, Override]]:
        """Every override, oldest first (by stamp; one sender's by sequence number)."""
        return sorted(self._entries.values(), key=self._order)

    def stops(self) -> OverrideLog:
        """The e-stops only (what a robot replays in the secure profile, where no console may start it)."""
        return OverrideLog([(kind, msg) for kind, msg in self.in_order() if kind == "stop"], self._limit)

    def encode(self) -> bytes:
        """The log as a console serves it: a JSON list of ``{"kind": ..., "override": {...}}``, oldest first."""
        return json.dumps([{"kind": kind, "override": msg.model_dump()} for kind, msg in self.in_order()]).encode()

    @staticmethod
    def decode(payload: bytes) -> list[tuple[OverrideKind, Override]]:
        """A served log's overrides; `ValueError` when the payload is not one."""
        if len(payload) > MAX_REPLY_BYTES:
            raise ValueError(f"malformed override log: {len(payload)} bytes, more than {MAX_REPLY_BYTES}")
        try:
            items = json.loads(payload)
            if not isinstance(items, list) or len(items) > MAX_OVERRIDES:
                raise ValueError(f"an override log is a JSON list of at most {MAX_OVERRIDES}")
            out = []
            for item in items:
                if not isinstance(item, dict) or item.get("kind") not in KINDS:
                    raise ValueError("an override log's entry is {'kind': 'stop' | 'resume', 'override': {...}}")
                out.append((item["kind"], Override.model_validate(item.get("override"))))
            return out
        except (ValidationError, TypeError, UnicodeDecodeError, RecursionError) as e:
            raise ValueError(f"malformed override log: {str(e).splitlines()[0]}") from None

    @classmethod
    def from_replies(cls, replies: list[bytes]) -> tuple[OverrideLog, int]:
        """The logs served by every console and robot that answered, merged; and how many
        replies were malformed (and ignored)."""
        entries: list[tuple[OverrideKind, Override]] = []
        bad = merge_replies(replies, cls.decode, lambda kind, msg: entries.append((kind, msg)))
        return cls(entries), bad
