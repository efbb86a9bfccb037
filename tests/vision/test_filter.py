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


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_a_held_gesture_flickering_to_another_for_a_few_frames_gives_no_event(n):
    seq = ["Palm"] * 20 + ["Fist"] * n + ["Palm"] * 20
    assert [d.gesture for d in _run(seq)] == ["Palm"]


def test_intermittent_flicker_gives_no_event():
    seq = ["Peace"] * 20 + ["Fist", "Fist", "Peace"] * 8 + ["Peace"] * 10
    assert [d.gesture for d in _run(seq)] == ["Peace"]


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_a_held_gesture_losing_the_hand_for_a_few_frames_does_not_fire_again(n):
    seq = ["L"] * 20 + ["None"] * n + ["L"] * 20
    assert [d.gesture for d in _run(seq)] == ["L"]


def test_leaving_a_held_gesture_takes_more_evidence_than_entering_one():
    """The same four frames of Fist: an event from no hand, none while Palm is held."""
    blip = ["Fist"] * 4
    assert [d.gesture for d in _run(["None"] * 10 + blip + ["None"] * 10)] == ["Fist"]
    assert [d.gesture for d in _run(["Palm"] * 10 + blip + ["Palm"] * 10)] == ["Palm"]


def test_the_misread_of_a_leaving_hand_needs_confidence_to_switch():
    """Peace held, then frames read as Fist at confidence 0.55 as the hand leaves: no event."""
    seq = ["Peace"] * 20 + ["Fist"] * 6 + ["None"] * 20
    conf = [0.95] * 20 + [0.55] * 6 + [0.95] * 20
    assert [d.gesture for d in _run(seq, conf)] == ["Peace"]


def test_short_blips_and_a_wobbly_transition_give_no_event():
    # a transition: no label holds more than 2 of any 5 consecutive frames
    mess = ["L", "Ok", "L", "Palm", "Peace", "Ok", "None", "Palm", "L", "Peace", "Ok", "None"]
    seq = ["Fist"] * 15 + ["Ok"] * 3 + ["Fist"] * 10 + mess + ["C"] * 15
    assert [d.gesture for d in _run(seq)] == ["Fist", "C"]


def test_low_confidence_votes_do_not_fire():
    assert _run(["L"] * 30, conf=0.4) == []


def test_none_never_becomes_an_event():
    assert _run(["None"] * 100) == []


def test_latency_entering_and_switching():
    cfg = FilterConfig()
    enter = _run(["None"] * 10 + ["Peace"] * 20, cfg=cfg)
    assert len(enter) == 1 and enter[0].t - 10 / FPS == pytest.approx((cfg.min_votes - 1) / FPS)
    switch = _run(["Palm"] * 10 + ["Peace"] * 20, cfg=cfg)
    assert [d.gesture for d in switch] == ["Palm", "Peace"]
    assert switch[1].t - 10 / FPS == pytest.approx((cfg.switch_votes - 1) / FPS)
    assert switch[1].t - 10 / FPS <= 0.25


def test_votes_above_their_window_are_rejected():
    with pytest.raises(ValueError):
        GestureFilter(FilterConfig(window=3, min_votes=4))
    with pytest.raises(ValueError):
        GestureFilter(FilterConfig(switch_window=4, switch_votes=5))
