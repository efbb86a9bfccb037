"""The override log a console serves (`hsi.swarm.override_log`): each override once, in time
order, read back as served; a malformed reply counted and ignored; bounded."""

from __future__ import annotations

import json

import pytest

from hsi.messages import Override
from hsi.swarm.override_log import OverrideLog


def stop(stamp: float, seq: int, source: str = "console-a") -> tuple[str, Override]:
    return "stop", Override(stamp=stamp, seq=seq, source=source)


def resume(stamp: float, seq: int, source: str = "console-a") -> tuple[str, Override]:
    return "resume", Override(stamp=stamp, seq=seq, source=source)


def test_each_override_once_oldest_first():
    log = OverrideLog()
    assert log.add(*stop(2.0, 1)) and log.add(*resume(1.0, 0)) and log.add(*stop(1.5, 0, "console-b"))
    assert not log.add(*stop(2.0, 1))  # a repeat (the console sends each three times)
    assert [(kind, o.stamp, o.source) for kind, o in log.in_order()] == [
        ("resume", 1.0, "console-a"), ("stop", 1.5, "console-b"), ("stop", 2.0, "console-a")]
    assert len(log) == 3
    assert [kind for kind, _ in log.stops().in_order()] == ["stop", "stop"]


def test_what_is_served_reads_back_and_several_consoles_merge():
    a, b = OverrideLog([stop(1.0, 0), resume(3.0, 1)]), OverrideLog([stop(2.0, 0, "console-b"), stop(1.0, 0)])
    merged, bad = OverrideLog.from_replies([a.encode(), b.encode()])
    assert bad == 0
    assert [(kind, o.stamp, o.seq, o.source) for kind, o in merged.in_order()] == [
        ("stop", 1.0, 0, "console-a"), ("stop", 2.0, 0, "console-b"), ("resume", 3.0, 1, "console-a")]


@pytest.mark.parametrize("payload", [
    b"not json", b'{"kind": "stop"}', b'[{"kind": "go", "override": {"stamp": 1.0, "seq": 0}}]',
    b'[{"kind": "stop", "override": {"stamp": "soon", "seq": 0}}]', b'[{"kind": "stop"}]', b"[1]", b"\xff\xfe",
    json.dumps([{"kind": "stop", "override": {"stamp": 1.0, "seq": -1}}]).encode()])
def test_a_malformed_reply_is_counted_and_ignored(payload):
    good = OverrideLog([stop(1.0, 0)]).encode()
    merged, bad = OverrideLog.from_replies([payload, good])
    assert bad == 1 and [kind for kind, _ in merged.in_order()] == ["stop"]


def test_a_reply_too_long_for_an_honest_log_is_malformed():
    from hsi.swarm.override_log import MAX_OVERRIDES, MAX_REPLY_BYTES

    full = OverrideLog([stop(float(i), i) for i in range(MAX_OVERRIDES)]).encode()
    assert len(full) < MAX_REPLY_BYTES and OverrideLog.from_replies([full])[1] == 0  # (a full log is fine)
    many = json.dumps([{"kind": "stop", "override": {"stamp": 1.0, "seq": i}} for i in range(MAX_OVERRIDES + 1)]).encode()
    padded = b"[" + b" " * MAX_REPLY_BYTES + b"]"
    assert OverrideLog.from_replies([many, padded])[1] == 2


def test_a_full_log_forgets_its_oldest():
    log = OverrideLog(limit=3)
    for seq, stamp in enumerate([5.0, 1.0, 3.0, 4.0]):
        log.add(*stop(stamp, seq))
    assert [o.stamp for _, o in log.in_order()] == [3.0, 4.0, 5.0]
    assert not log.add(*stop(2.0, 9))  # (older than all a full log keeps: not kept, as a merge would not keep it)
    merged = OverrideLog([stop(stamp, seq) for seq, stamp in enumerate([5.0, 1.0, 3.0, 4.0, 1.0])], limit=3)  # (at once)
    assert [o.stamp for _, o in merged.in_order()] == [3.0, 4.0, 5.0]
    with pytest.raises(ValueError, match="'stop' or 'resume'"):
        log.add("pause", Override(stamp=1.0, seq=9))
