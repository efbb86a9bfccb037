import math

import pytest

from hsi.swarm.predict import CommandHistory, integrate


def test_integrate_straight_and_on_an_arc():
    assert integrate((0.0, 0.0, 0.0), 0.2, 0.0, 2.0) == pytest.approx((0.4, 0.0, 0.0))
    # a quarter circle of radius 0.5 m to the left ends at (0.5, 0.5) heading +y
    x, y, th = integrate((0.0, 0.0, 0.0), 0.5, 1.0, math.pi / 2)
    assert (x, y, th) == pytest.approx((0.5, 0.5, math.pi / 2))
    # a full circle comes back
    assert integrate((1.0, 2.0, 0.3), 0.1, 0.5, 4 * math.pi)[:2] == pytest.approx((1.0, 2.0))


def test_no_lag_no_change():
    h = CommandHistory()
    h.record(0.0, 0.2, 0.0)
    assert h.predict((1.0, 1.0, 0.0), stamp=5.0, now=5.0, lag=0.0) == pytest.approx((1.0, 1.0, 0.0))


def test_a_robot_that_was_never_commanded_stands_still():
    assert CommandHistory().predict((1.0, 1.0, 0.5), stamp=0.0, now=1.0, lag=1.0) == (1.0, 1.0, 0.5)


def test_prediction_adds_the_motion_still_in_the_pipe():
    # commands of 0.1 m/s every 0.1 s since t = 0; the base applies each 0.5 s after it was sent.
    # Odometry stamped 1.0 arrives at 1.5; the next command lands at 2.0: between 1.0 and 2.0 the
    # base runs commands sent from 0.5 to 1.5, all 0.1 m/s: 0.1 m more.
    h = CommandHistory()
    for k in range(16):
        h.record(k / 10, 0.1, 0.0)
    x, y, th = h.predict((0.55, 0.0, 0.0), stamp=1.0, now=1.5, lag=0.5)
    assert x == pytest.approx(0.65) and y == 0.0 and th == 0.0


def test_a_stop_in_the_pipe_is_predicted_too():
    h = CommandHistory()
    for k in range(10):
        h.record(k / 10, 0.1, 0.0)  # moving until 0.9 ...
    h.record(1.0, 0.0, 0.0)  # ... stopped from 1.0 (acts at 1.5)
    x, _, _ = h.predict((0.0, 0.0, 0.0), stamp=1.0, now=1.5, lag=0.5)
    assert x == pytest.approx(0.05)  # only 1.0 .. 1.5 still moving


def test_old_commands_are_forgotten():
    h = CommandHistory(horizon_s=1.0)
    for k in range(100):
        h.record(k / 10, 0.1, 0.0)  # moving at 0.1 m/s from 0.0 to 9.9 s
    # predicting from a pose seen at 0 s: only the last second of commands is still known, so
    # the base is taken to stand still before them (kept forever, it would have moved ~1 m)
    x, _, _ = h.predict((0.0, 0.0, 0.0), stamp=0.0, now=9.9, lag=0.0)
    assert x == pytest.approx(0.1, abs=0.015)
