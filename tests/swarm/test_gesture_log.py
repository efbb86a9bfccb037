"""The gesture log: repeats, gaps, replay order, and what the operator serves."""

import pytest

from hsi.messages import GestureEvent
from hsi.swarm.gesture_log import GestureLog


def ev(seq: int, gesture: str = "Peace", stamp: float | None = None, source: str = "op") -> GestureEvent:
    return GestureEvent(gesture=gesture, stamp=float(seq) if stamp is None else stamp, seq=seq, source=source)


def test_a_repeat_is_kept_once():
    log = GestureLog()
    assert log.add(ev(0)) is True
    assert log.add(ev(0)) is False
    assert log.add(ev(0, source="other")) is True  # another operator's 0 is another event
    assert len(log) == 2


def test_new_and_old_events_by_operator():
    log = GestureLog([ev(0), ev(1)])
    assert not log.is_new(ev(1)) and not log.is_new(ev(0))
    assert log.is_new(ev(2)) and log.is_new(ev(0, source="restarted"))


def test_gaps_are_counted_per_operator_and_a_fresh_start_is_none():
    log = GestureLog([ev(0), ev(1)])
    assert log.gap(ev(2)) == range(0)
    assert list(log.gap(ev(5))) == [2, 3, 4]
    assert log.gap(ev(7, source="new operator")) == range(0)  # nothing seen from it: no gap


def test_replay_order_is_by_stamp_whatever_the_arrival_order():
    log = GestureLog([ev(2, "Peace", 5.0), ev(0, "Palm", 1.0), ev(1, "Fist", 3.0)])
    assert [e.gesture for e in log.in_order()] == ["Palm", "Fist", "Peace"]
    assert log.latest.gesture == "Peace"
    assert GestureLog().latest is None


def test_encode_and_decode_round_trip():
    log = GestureLog([ev(1, "C", 2.0), ev(0, "Fist", 1.0)])
    back = GestureLog.decode(log.encode())
    assert back == log.in_order()


@pytest.mark.parametrize("payload", [b"", b"not json", b'{"gesture": "Palm"}', b'[{"gesture": "Banana", "stamp": 0, "seq": 0}]',
                                     b"[1, 2]", b"\xff\xfe", b"[" * 100000])
def test_a_malformed_log_is_a_value_error(payload):
    with pytest.raises(ValueError):
        GestureLog.decode(payload)


def test_replies_from_several_operators_merge_and_bad_ones_are_counted():
    a = GestureLog([ev(0, "Peace", 1.0, "a"), ev(1, "Palm", 4.0, "a")]).encode()
    b = GestureLog([ev(0, "Fist", 2.0, "b")]).encode()
    merged, bad = GestureLog.from_replies([a, b, b"junk", a])
    assert bad == 1
    assert [(e.source, e.gesture) for e in merged.in_order()] == [("a", "Peace"), ("b", "Fist"), ("a", "Palm")]
