"""The behaviours a grammar's rules make (`hsi.grammar_file`), as each robot computes them alone:
from its own pose, its id, N, the formation and the commands it has applied, with no position of
any other robot, as the paper's cohesion is (`hsi.swarm.cohesion`).

**The plan.** Every robot holds the swarm's plan: the direction of travel ``psi`` and the frame
it defines, ``(u, w) = (x cos psi + y sin psi, y cos psi - x sin psi)`` (``u`` along the
direction of travel, ``w`` across it, to the left); the centre line ``w = W_c``; the back row's
end of the leg ``u = U_e``; the formation (shape, spacing ``s``, row pitch ``p``, depth ``D``)
and its own place in it (`hsi.lattice`): its lateral rank ``r_i`` and its distance ahead of the
back row ``a_i``. Its lane is ``w_i = W_c + r_i s``, its goal ``u = U_e + a_i``, and its
waypoints are the paper's along its lane, ``u_k = u_0 + k (U_e + a_i - u_0) / M``
(`hsi.swarm.waypoints`), turned into the world by the frame. At the start ``psi = 0`` (the frame
is the world's, ``u = x``, ``w = y``), ``W_c`` is the centre line and ``U_e`` the goal line: the
paper's waypoints, bit for bit.

**The planned centre** ``C = (B + D/2, W_c)``: ``B``, the plan's back row, starts on the start
line and moves on at the robots' forward speed for as long as the swarm moves (mode moving), up
to the leg's end. It comes from the commands and the times they came alone, so it is the same in
every robot; it runs ahead of the robots by as much as they lag behind the plan (turning on the
spot, waiting for the safety filter), which moves their new places on by the same amount for all.

| behaviour     | the plan after it                                                                  | the robot's way |
|---------------|------------------------------------------------------------------------------------|-----------------|
| cohesion      | ``s -/+ y_offset``, clamped (`hsi.swarm.cohesion`)                                | the paper's: across to its lane, beside it (``u_0 = u_i``) |
| turn(a)       | ``psi + a``; the formation's places turned about ``C``: ``C + R(a) (q - C)``; ``W_c, U_e`` such that ``C`` stays and the leg keeps its remaining length ``U_e - B`` | to its new place, then along its lane |
| speed(f)      | forward speed ``v = min(max(v f, v_min), max_v)`` (`MIN_SPEED`)                   | (unchanged)     |
| formation(k)  | the places of shape ``k`` about ``C`` at the same ``s`` (pitch `hsi.lattice.pitch`; ``s`` no more than the arena allows the new width); ``U_e`` stays: the back row still ends on the goal line | to its new place, then along its lane |
| return        | ``psi`` from ``C`` towards the formation's centre on the start line, the places turned as for a turn; the leg ends with ``C`` there | to its new place, then along its lane |
| hold          | stopped, until the resume gesture                                                  | (stays)         |

**Which place each robot takes** (`assign`): the new places are those of the formation, each
robot takes one, and which one is the same sum in every robot: the old places, as they stand in
the new frame, fill the new rows front first and each row from right to left, so rows go to rows
and lanes to lanes in order. A full block turned by 90 degrees (or 180) is the same lattice:
every robot keeps where it stands and the block turns on the spot, as a squad does; a line
turned by 90 degrees turns as a rigid body (its robots' chords are parallel: none crosses
another); a line turned by more swings the shorter way round. On its way the robot goes first
along its lane to its new row and then across, or, where two robots of one lane go to one row,
first across and then along (``assign``'s way): one axis at a time, robots that keep their order
do not meet. Every function takes row values (`hsi.swarm.rows`), but for `places` and `assign`,
which work on the formation's N places.
"""

from __future__ import annotations

import math

import numpy as np

from hsi.swarm.rows import MANY, Rows

MIN_SPEED = 0.02
"""m/s: ``speed`` never slows a robot below this (a swarm slowed to a stop by repeated commands
would look stopped, not be)."""


def to_frame(x, y, c, s):
    """``(u, w)``: the world's ``(x, y)`` in the frame of the direction ``(c, s) = (cos psi, sin psi)``."""
    return x * c + y * s, y * c - x * s


def to_world(u, w, c, s):
    """``(x, y)``: the frame's ``(u, w)`` in the world."""
    return u * c - w * s, u * s + w * c


def turned(u_c, w_c, end_u, depth, c, s, psi, angle: float, xp: Rows = MANY):
    """The plan turned by ``angle`` (rad, to the left) about the planned centre ``(u_c, w_c)`` (in the frame ``(c, s)``):
    ``(psi', W_c', U_e', C_u')``: the new direction, centre line, back row's end and the centre's
    ``u`` in the new frame; the leg keeps its remaining length."""
    psi2 = psi + angle
    return (psi2, *_moved(u_c, w_c, end_u - (u_c - depth / 2), depth, c, s, xp.cos(psi2), xp.sin(psi2)))


def homeward(u_c, w_c, c, s, psi, home_x, home_y, depth, xp: Rows = MANY):
    """The plan of the return, from the planned centre ``(u_c, w_c)`` towards ``(home_x,
    home_y)``, the formation's centre on the start line (world), where the centre arrives:
    ``(psi', W_c', U_e', C_u')``. Home already: the direction stays."""
    x, y = to_world(u_c, w_c, c, s)
    dx, dy = home_x - x, home_y - y
    here = (dx == 0.0) & (dy == 0.0)
    psi2 = xp.where(here, psi, xp.atan2(dy, dx))
    c2, s2 = xp.cos(psi2), xp.sin(psi2)
    far = dx * c2 + dy * s2  # (the distance home: the same sums in every row and in one robot, unlike a hypot)
    return (psi2, *_moved(u_c, w_c, far, depth, c, s, c2, s2))


def _moved(u_c, w_c, length, depth, c, s, c2, s2):
    """``(W_c', U_e', C_u')`` of the plan on the direction ``(c2, s2)`` from the planned centre
    ``(u_c, w_c)`` of the frame ``(c, s)``, its back row ``length`` m from the end."""
    x, y = to_world(u_c, w_c, c, s)
    u2, w2 = to_frame(x, y, c2, s2)
    return w2, u2 - depth / 2 + length, u2


def faster(speed, factor: float, max_v: float, xp: Rows = MANY):
    """``speed`` (m/s) times ``factor``, within ``[MIN_SPEED, max_v]``."""
    return xp.minimum(xp.maximum(speed * factor, MIN_SPEED), max_v)


def places(rank, rows_ahead, depth_rows: int, spacing: float, pitch: float) -> np.ndarray:
    """``(N, 2)``: every place of a formation about its planned centre, ``(a_j - D/2, r_j s)``
    (along, across the direction of travel), from the places' ranks and rows ahead of the back row."""
    rank, rows_ahead = np.asarray(rank, dtype=float), np.asarray(rows_ahead, dtype=float)
    return np.stack([rows_ahead * pitch - depth_rows * pitch / 2, rank * spacing], axis=1)


def assign(old: np.ndarray, new: np.ndarray, new_row: np.ndarray, angle: float) -> tuple[np.ndarray, str]:
    """Which place of the new formation each place of the old one takes, ``pi[j]``, and how the
    robots get there: ``old[j]`` are the old places about the centre in the old frame, ``new[k]``
    the new ones in the new frame (turned by ``angle`` from the old), ``new_row[k]`` the row of
    each (0: the front).

    The old places, as they stand in the new frame, are taken front first (along the new
    direction), as many as the new front row holds, then as many as the next, and so on; in each
    row they take its places from right to left (``w`` rising) in their own order from right to
    left, and two side by side (the same ``w``) in the order the turn swings them (to the left:
    the one ahead goes left). So rows go to rows and lanes to lanes, in order: a block turned by
    90 degrees keeps every robot where it stands (the lattice turned is the lattice: the block
    turns on the spot, as a squad does), a line turned by 90 degrees turns as a rigid body, one
    turned by more swings the shorter way round (a line turned by 180 degrees is the line).

    The way: ``"along"``, every robot first along its lane to its new row, then across to its
    place (no two robots of one lane go to one row: nobody meets on the way); else ``"across"``,
    first across to its new lane, then along it (no two robots of one row go to one lane); else
    ``"straight"``. Positions are compared to a micrometre, so that every robot, computing alone,
    draws the same ties and the same way."""
    c, s = math.cos(angle), math.sin(angle)
    u = np.round(old[:, 0] * c + old[:, 1] * s, 6)  # (R(-angle) old: the old places in the new frame)
    w = np.round(old[:, 1] * c - old[:, 0] * s, 6)
    n, index = len(old), np.arange(len(old))
    front_first = np.lexsort((index, w, -u))
    chunk = np.empty(n, dtype=np.int64)
    chunk[front_first] = np.repeat(np.arange(int(new_row.max()) + 1), np.bincount(new_row))
    old_order = np.lexsort((index, u if angle > 0 else -u, w, chunk))  # (side by side: as the turn swings them)
    new_w = np.round(new[:, 1], 6)
    new_order = np.lexsort((index, new_w, new_row))
    pi = np.empty(n, dtype=np.int64)
    pi[old_order] = new_order
    if _distinct(w, new_row[pi]):
        return pi, "along"
    return pi, "across" if _distinct(u, new_w[pi]) else "straight"


def _distinct(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether no two entries share both ``a`` and ``b``."""
    pairs = np.stack([a, b.astype(float)], axis=1)
    return len(np.unique(pairs, axis=0)) == len(pairs)
