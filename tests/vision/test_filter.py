"""The temporal filter on scripted per-frame predictions (no classifier involved)."""

import pytest

from hsi.vision.config import FilterConfig
from hsi.vision.filter import GestureFilter

FPS = 30.0


def _run(labels, conf=0.95, cfg=FilterConfig()):
    f = GestureFilter(cfg)
    out = []
    for i, lab in enumerate(labels):
        d = f.update(lab, conf if not isinstance(conf, list) else conf[i], i / FPS)
        if d is not None:
            out.append(d)
    return out


def test_four_events_for_fist_c_fist_c():
    seq = ["Fist"] * 15 + ["C"] * 15 + ["Fist"] * 15 + ["C"] * 15
    assert [d.gesture for d in _run(seq)] == ["Fist", "C", "Fist", "C"]


def test_a_held_gesture_fires_once():
    assert [d.gesture for d in _run(["Palm"] * 300)] == ["Palm"]


def test_the_hand_leaving_re_arms_the_same_gesture():
    seq = ["Fist"] * 15 + ["None"] * 15 + ["Fist"] * 15
    assert [d.gesture for d in _run(seq)] == ["Fist", "Fist"]


def test_short_blips_and_a_wobbly_transition_give_no_event():
    # a transition: no label holds more than 2 of any 5 consecutive frames
    mess = ["L", "Ok", "L", "Palm", "Peace", "Ok", "None", "Palm", "L", "Peace", "Ok", "None"]
    seq = ["Fist"] * 15 + ["Ok"] * 3 + ["Fist"] * 10 + mess + ["C"] * 15
    assert [d.gesture for d in _run(seq)] == ["Fist", "C"]


def test_low_confidence_votes_do_not_fire():
    assert _run(["L"] * 30, conf=0.4) == []


def test_none_never_becomes_an_event():
    assert _run(["None"] * 100) == []


def test_latency_is_min_votes_frames():
    cfg = FilterConfig()
    events = _run(["None"] * 10 + ["Peace"] * 20, cfg=cfg)
    assert len(events) == 1
    latency = events[0].t - 10 / FPS
    assert latency == pytest.approx((cfg.min_votes - 1) / FPS)
    assert latency <= 0.25


def test_min_votes_above_window_is_rejected():
    with pytest.raises(ValueError):
        GestureFilter(FilterConfig(window=3, min_votes=4))
