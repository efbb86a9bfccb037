"""Latency compensation: dead reckoning over the commands already sent.

Odometry that took ``d`` seconds to arrive shows where the robot *was*; a command sent now acts
about ``d`` seconds later (we assume the way down is as slow as the way up). So the controller
should steer from the pose the robot will have when its command lands: the odometry pose,
moved forward by the unicycle model through every command the base will have applied between
the odometry's stamp and ``now + d`` (a command sent at ``t`` acts from ``t + d``). This is the
idea of a Smith predictor; without it a 1 s loop makes the paper's controller oscillate.
"""

from __future__ import annotations

import math
from collections import deque

Pose = tuple[float, float, float]


def integrate(pose: Pose, v: float, omega: float, dt: float) -> Pose:
    """The unicycle's exact motion for ``dt`` seconds at constant (v, omega)."""
    x, y, th = pose
    if abs(omega) < 1e-9:
        return x + v * dt * math.cos(th), y + v * dt * math.sin(th), th
    th2 = th + omega * dt
    r = v / omega
    return x + r * (math.sin(th2) - math.sin(th)), y - r * (math.cos(th2) - math.cos(th)), th2


class CommandHistory:
    """The commands one agent sent, kept for ``horizon_s`` seconds."""

    def __init__(self, horizon_s: float = 10.0) -> None:
        self.horizon_s = horizon_s
        self._sent: deque[tuple[float, float, float]] = deque()  # (t, v, omega), t increasing

    def record(self, t: float, v: float, omega: float) -> None:
        self._sent.append((t, v, omega))
        while self._sent and self._sent[0][0] < t - self.horizon_s:
            self._sent.popleft()

    def predict(self, pose: Pose, stamp: float, now: float, lag: float) -> Pose:
        """Where the robot seen at ``pose`` at time ``stamp`` will be at ``now + lag``."""
        end = now + lag
        t = stamp
        v, omega = 0.0, 0.0  # before the first known command the base stands still
        for sent, cv, cw in self._sent:
            acts = sent + lag
            if acts > t:
                if acts >= end:
                    break
                pose = integrate(pose, v, omega, acts - t)
                t = acts
            v, omega = cv, cw
        return integrate(pose, v, omega, max(0.0, end - t))
