"""The goal a run is judged by: where the swarm's plan ends, as the commands the swarm applied
have moved it.

At the start the goal is the world's: past the goal line ``x = swarm.goal_x`` (or inside its
goal region, `WorldConfig.reached`). A turn or a return (`hsi.swarm.behaviours`) moves the plan:
a new direction of travel ``psi`` and a new end of the leg ``U_e`` (the back row's, along
``psi``), computed by every robot from the commands and the times it applied them. This module
makes the same computation, by calling it: one row of the swarm's decision core
(`hsi.swarm.core.SwarmCore`, the world's config for robot 0; the plan is the same in every
robot) fed the commands at the times the swarm applied them, with no odometry. A robot has then
reached the goal when it is past the plan's goal line, ``x cos psi + y sin psi >= U_e -
goal_tolerance``: at the start (``psi = 0``, ``U_e = goal_x``) exactly the world's rule. A robot
that reached its goal takes no more commands (as in the paper): it is judged by the plan it had
then (`done`). A world with a goal region keeps its region: the world's author put it where the
swarm is to go, turns and all (the corridor).

    goal = PlannedGoal(cfg)
    goal.command(t, gesture)     # the swarm applied its next command at t (in order)
    goal.stop(t)                 # an emergency stop at t (as the robots take it: the grammar's stop)
    goal.done(robot, applied)    # robot reached its goal, having applied that many commands
    goal.reached(poses)          # which robots have reached the goal now
    goal.describe()              # the goal line now, for the run's summary

Pure: no bus, no clock, no I/O.
"""

from __future__ import annotations

import math

import numpy as np

from hsi.config import AgentParams, WorldConfig
from hsi.swarm.core import SwarmCore
from hsi.swarm.rows import ONE


class PlannedGoal:
    """The goal of a run in world ``cfg``, moved by the commands the swarm applied."""

    def __init__(self, cfg: WorldConfig) -> None:
        self.cfg = cfg
        self.core = SwarmCore([AgentParams.from_world(cfg, 0)], xp=ONE)
        self._psi, self._end = [float(self.core.psi)], [float(self.core.end_u)]  # the plan after k commands
        self._done = np.full(cfg.swarm.count, np.iinfo(np.int64).max)  # commands each robot had applied when it reached its goal
        self._t = -math.inf

    @property
    def applied(self) -> int:
        """Commands applied so far."""
        return len(self._psi) - 1

    def _at(self, t: float) -> float:
        self._t = max(self._t, float(t))  # (the core's plan moves on with time: never backwards)
        self.core.on_tick(self._t)  # a sequence begun may have expired since
        return self._t

    def command(self, t: float, gesture: str) -> None:
        """The swarm applied its next command, ``gesture``, at ``t`` (s on the run's clock)."""
        self.core.on_gesture(gesture, self._at(t))
        self._psi.append(float(self.core.psi))
        self._end.append(float(self.core.end_u))

    def stop(self, t: float) -> None:
        """An emergency stop at ``t``: the robots stop as the grammar's stop gesture stops them (no command)."""
        self.core.on_gesture(self.cfg.grammar.stop, self._at(t), command=False)

    def done(self, robot: int, applied: int) -> None:
        """``robot`` reached its goal having applied ``applied`` commands: later ones do not move its goal."""
        if 0 <= robot < len(self._done):
            self._done[robot] = min(self._done[robot], applied)

    def lines(self) -> tuple[np.ndarray, np.ndarray]:
        """Each robot's goal line: ``(psi, U_e)`` ``(N,)``, the plan's direction and the back row's end along it."""
        k = np.minimum(self._done, self.applied)
        return np.asarray(self._psi)[k], np.asarray(self._end)[k]

    def reached(self, poses: np.ndarray) -> np.ndarray:
        """Which robots of ``poses`` ``(N, >= 2)`` have reached the goal (see the module's docstring)."""
        if self.cfg.goal is not None:
            return self.cfg.reached(poses)
        psi, end = self.lines()
        return poses[:, 0] * np.cos(psi) + poses[:, 1] * np.sin(psi) >= end - self.cfg.goal_tolerance

    def describe(self) -> dict:
        """The goal now: a region (the world's), or the plan's goal line, ``heading_deg`` (the
        direction of travel it faces) and ``through`` (its point nearest the origin, m), after
        ``commands`` commands; ``moved``: whether the swarm's commands moved it off the world's."""
        if self.cfg.goal is not None:
            return {"kind": "region", "x": list(self.cfg.goal.x), "y": list(self.cfg.goal.y)}
        psi, end = self._psi[-1], self._end[-1]
        return {"kind": "line", "heading_deg": round(math.degrees(psi), 3),
                "through": [round(end * math.cos(psi), 4), round(end * math.sin(psi), 4)],
                "commands": self.applied, "moved": (psi, end) != (self._psi[0], self._end[0])}
