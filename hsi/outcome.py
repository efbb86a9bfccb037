"""A run's outcome: the success rule, the figures every summary of a run holds, and the line a
person reads. One place for all of them:

    succeeded(reached, collisions)    # the rule: every robot reached the goal (as the world judges it:
                                      # hsi.swarm.goal, the world's goal moved by the swarm's turns), and no collision
    outcome(reached=..., ...)         # success, reached, collisions (and by kind), clearance, time
    describe(summary)                 # "SUCCESS: 3/3 robots reached the goal, 0 collisions, min clearance 0.095 m"

The run's report (`hsi.report.RunReport`) takes the figures from the world's latest
`WorldStatus`, which the world hands it in a run and a recording holds for ``hsi replay``;
`hsi.nodes.sweep` reads them from each run's summary; the CLI prints `describe` for ``hsi run``,
``hsi world`` and ``hsi replay``. Pure: no I/O.
"""

from __future__ import annotations

from typing import Sequence


def succeeded(reached: Sequence[bool], collisions: int) -> bool:
    """Success: every robot reached the goal, and nothing touched anything on the way."""
    return all(reached) and collisions == 0


def outcome(*, reached: Sequence[bool], collisions: int, robot_wall: int, robot_robot: int, boundary: int,
            min_clearance: float | None, sim_time_s: float) -> dict:
    """The figures of a run's outcome, as every summary holds them (clearance in m to 0.1 mm,
    None before the first measure; simulated time in s to 1 ms)."""
    return {
        "success": succeeded(reached, collisions),
        "reached": [bool(r) for r in reached],
        "collisions": collisions,
        "collisions_by_kind": {"robot_wall": robot_wall, "robot_robot": robot_robot, "boundary": boundary},
        "min_clearance_m": None if min_clearance is None else round(min_clearance, 4),
        "sim_time_s": round(sim_time_s, 3),
    }


def describe(s: dict) -> str:
    """The outcome in one line, for a person."""
    clearance = "-" if s.get("min_clearance_m") is None else f"{s['min_clearance_m']:.3f}"
    return (f"{'SUCCESS' if s['success'] else 'FAILED'}: {sum(s['reached'])}/{len(s['reached'])} robots reached the goal, "
            f"{s['collisions']} collisions, min clearance {clearance} m")


def ranges(ids: list[int]) -> str:
    """Robot ids as a summary writes a group of them: ``[0, 1, 2, 5]`` -> ``"0-2,5"``."""
    out, ids = [], sorted(ids)
    i = 0
    while i < len(ids):
        j = i
        while j + 1 < len(ids) and ids[j + 1] == ids[j] + 1:
            j += 1
        out.append(str(ids[i]) if i == j else f"{ids[i]}-{ids[j]}")
        i = j + 1
    return ",".join(out)
