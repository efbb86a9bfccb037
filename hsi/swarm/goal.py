"""The goal a run is judged by: where the swarm's plan ends, as the commands the swarm applied
have moved it.

At the start the goal is the world's: past the goal line ``x = swarm.goal_x`` (or inside its
goal region: `WorldConfig.reached`). A turn or a return (`hsi.swarm.behaviours`) moves the plan:
a new direction of travel ``psi``, centre line ``W_c`` and end of the leg ``U_e`` (the back
row's, along ``psi``), which every robot computes from the commands and the times it applied
them. This module makes the same computation by calling it: one row of the swarm's decision
core (`hsi.swarm.core.SwarmCore`, the world's config for robot 0: the plan is the same in every
robot) fed the commands at the times the swarm applied them, with no odometry.

Once the plan has moved, a robot has reached the goal when it is past the plan's goal line and
within its lanes: in the plan's frame ``(u, w) = (x cos psi + y sin psi, y cos psi - x sin psi)``,

    u >= U_e - goal_tolerance    and    |w - W_c| <= R s + s / 2

(``R``: the formation's widest lateral rank, `hsi.lattice.reach`; ``s``: the spacing the plan
holds): the leg's end across the formation, half a lane of slack outside its outer lanes. A
robot that drove on along the old direction is not there. While the plan has not moved (no
turn or return; cohesion, speed and formation changes keep the goal line and the centre line)
the world's rule stands, exactly. A robot that reached its goal takes no more commands (as in
the paper): it is judged by the plan it had then (`done`). A world with a goal region keeps its
region: the world's author put it where the swarm is to go, turns and all (the corridor).

    goal = PlannedGoal(cfg)
    goal.follow(commands, overrides)  # the commands the swarm applied, in order, with the times it applied them,
                                      # and the console's overrides, (t, "stop" | "resume"), as the robots take them
    goal.done(robot, applied)    # robot reached its goal, having applied that many commands
    goal.reached(poses)          # which robots have reached the goal now
    goal.describe()              # the goal now, for the run's summary

Pure: no bus, no clock, no I/O.
"""

from __future__ import annotations

import math

import numpy as np

from hsi import lattice
from hsi.config import AgentParams, WorldConfig
from hsi.swarm.core import SwarmCore
from hsi.swarm.override_log import OverrideKind
from hsi.swarm.rows import ONE

DONE_NEVER = np.iinfo(np.int64).max


class PlannedGoal:
    """The goal of a run in world ``cfg``, moved by the commands the swarm applied."""

    def __init__(self, cfg: WorldConfig) -> None:
        self.cfg = cfg
        self._done = np.full(cfg.swarm.count, DONE_NEVER)  # commands each robot had applied when it reached its goal
        self._start()

    def _start(self) -> None:
        self.core = SwarmCore([AgentParams.from_world(self.cfg, 0)], xp=ONE)
        self._plans = [self._plan()]  # (psi, U_e, W_c, half width) after k commands
        self._moves = [False]  # whether that plan has moved off the start's (direction, goal line, centre line)
        self._t = -math.inf
        self._commands: list[tuple[float, str]] = []  # what it was told
        self._overrides: list[tuple[float, OverrideKind]] = []

    def _plan(self) -> tuple[float, float, float, float]:
        c = self.core
        s = float(c.spacing)
        reach = lattice.reach(c.count, lattice.SHAPES[int(c.shape)], int(c.columns) or None)  # type: ignore[arg-type]
        return float(c.psi), float(c.end_u), float(c.centre_w), reach * s + s / 2

    @property
    def applied(self) -> int:
        """Commands applied so far."""
        return len(self._plans) - 1

    def _at(self, t: float) -> float:
        self._t = max(self._t, float(t))  # (the core's plan moves on with time: never backwards)
        self.core.on_tick(self._t)  # a sequence begun may have expired since
        return self._t

    def follow(self, commands: list[tuple[float, str]], overrides: list[tuple[float, OverrideKind]]) -> None:
        """The commands the swarm applied, ``(t, gesture)`` in the order applied (t: s on the run's
        clock), and the overrides, ``(t, "stop" | "resume")``: the console's e-stops and Resumes,
        in the order given: the plans after each, in time order (at one instant a command before
        an override). Computed again from the start when what was told before changes (a robot's
        state says when the swarm applied a command) or something new comes before it; else only
        the new ones."""
        def new() -> list[tuple[float, int, str]]:
            return sorted([(t, 0, g) for t, g in commands[len(self._commands):]] + [(t, 1, o) for t, o in overrides[len(self._overrides):]],
                          key=lambda e: e[:2])  # (a stable sort: commands in the order applied)
        if commands[:len(self._commands)] != self._commands or overrides[:len(self._overrides)] != self._overrides or \
                any(t < self._t for t, _, _ in new()):
            self._start()
        for t, kind, what in new():
            if kind == 1:  # an override: as the robots take it (no command of the sequence)
                (self.core.on_estop if what == "stop" else self.core.on_resume)(self._at(t))
                continue
            self.core.on_gesture(what, self._at(t))
            plan = self._plan()
            self._plans.append(plan)
            self._moves.append(plan[:3] != self._plans[0][:3])
        self._commands, self._overrides = list(commands), list(overrides)

    def done(self, robot: int, applied: int) -> None:
        """``robot`` reached its goal having applied ``applied`` commands: later ones do not move its goal."""
        if 0 <= robot < len(self._done):
            self._done[robot] = min(self._done[robot], applied)

    def reached(self, poses: np.ndarray) -> np.ndarray:
        """Which robots of ``poses`` ``(N, >= 2)`` have reached the goal (see the module's docstring)."""
        world = self.cfg.reached(poses)
        if self.cfg.goal is not None or not any(self._moves):
            return world
        k = np.minimum(self._done, self.applied)  # each robot's plan
        psi, end, centre, half = np.asarray(self._plans)[k].T
        c, s = np.cos(psi), np.sin(psi)
        x, y = poses[:, 0], poses[:, 1]
        there = (x * c + y * s >= end - self.cfg.goal_tolerance) & (np.abs(y * c - x * s - centre) <= half)
        return np.where(np.asarray(self._moves)[k], there, world)

    def describe(self) -> dict:
        """The goal now: the world's region, or the plan's goal line (``moved``: the swarm's
        commands moved it off the world's), facing ``heading_deg``, through ``through`` (its point
        nearest the origin, m), the lanes ``half_width_m`` either side of ``centre`` (its point
        on the plan's centre line), after ``commands`` commands."""
        if self.cfg.goal is not None:
            return {"kind": "region", "x": list(self.cfg.goal.x), "y": list(self.cfg.goal.y)}
        psi, end, centre, half = self._plans[-1]
        c, s = math.cos(psi), math.sin(psi)
        out = {"kind": "line", "heading_deg": round(math.degrees(psi), 3), "through": [round(end * c, 4), round(end * s, 4)],
               "commands": self.applied, "moved": self._moves[-1]}
        if out["moved"]:
            out |= {"centre": [round(end * c - centre * s, 4), round(end * s + centre * c, 4)], "half_width_m": round(half, 4)}
        return out
