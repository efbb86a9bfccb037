"""Cohesion: the lateral place of each robot in the formation, and how C and L change it.

The paper (Section III) gives, for three robots with centre y_c and step ``y_offset``,
``y_n = y_i - y_offset`` above the centre, ``y_i + y_offset`` below it, ``y_i`` for the middle
robot (C; signs reversed for L). We generalise it to N robots by holding a lateral *spacing*
``s`` between neighbours: robot i of N sits at ``y_c + rank_i * s`` with
``rank_i = i - (N - 1) / 2``, and each step changes ``s`` by ``y_offset``. For three robots
this is exactly the paper's rule. ``s`` is clamped to ``[min_spacing, max_spacing]``, so robots
never cross the centreline, never come closer than a safe spacing and never leave the arena
(the bound comes with the robot's parameters: `hsi.config.max_spacing`).

Both functions take row values (`hsi.swarm.rows`: arrays of N robots, or one robot's numbers).
"""

from __future__ import annotations

from hsi.swarm.grammar import Action
from hsi.swarm.rows import MANY, Rows


def lateral_target(rank, centre_y, spacing):
    """y (m) of the robot with signed ``rank`` in a formation of the given spacing."""
    return centre_y + rank * spacing


def next_spacing(spacing, action: Action, y_offset: float, lo: float, hi, xp: Rows = MANY):
    """One cohesion step: CLOSER shrinks the spacing by ``y_offset``, FARTHER widens it (``hi``:
    a bound, or each row's)."""
    if action is Action.CLOSER:
        spacing = spacing - y_offset
    elif action is Action.FARTHER:
        spacing = spacing + y_offset
    return xp.minimum(xp.maximum(spacing, lo), xp.maximum(hi, lo))
