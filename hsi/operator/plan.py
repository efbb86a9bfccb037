"""Scripted plans: ``X:G1,G2,...;X:...``.

When the swarm's progress along the direction of travel first reaches ``X`` metres from the
start line, the operator shows ``G1, G2, ...`` in order. Progress is the robots' mean, or that of
the robot furthest behind (the operator's ``trigger``: `hsi.config.Operator`). Steps run in the order written and
their distances may not decrease. Gesture names are matched without regard to case.
"""

from __future__ import annotations

from dataclasses import dataclass

from hsi import GESTURES

_CANON = {g.lower(): g for g in GESTURES if g != "None"}


class PlanError(ValueError):
    pass


@dataclass(frozen=True)
class PlanStep:
    at: float  # m of progress from the start line (mean or last robot, as the operator's trigger says)
    gestures: tuple[str, ...]


def parse_plan(text: str) -> list[PlanStep]:
    steps: list[PlanStep] = []
    for chunk in (c.strip() for c in text.split(";")):
        if not chunk:
            continue
        at_text, sep, gestures_text = chunk.partition(":")
        if not sep:
            raise PlanError(f"plan step {chunk!r} needs the form X:G1,G2 (e.g. 0.3:Palm,Fist,C,Peace)")
        try:
            at = float(at_text)
        except ValueError:
            raise PlanError(f"plan step {chunk!r}: {at_text.strip()!r} is not a distance in metres") from None
        if not at >= 0 or at == float("inf"):
            raise PlanError(f"plan step {chunk!r}: the distance must be a finite number >= 0")
        names = [g.strip() for g in gestures_text.split(",")]
        unknown = [g for g in names if g.lower() not in _CANON]
        if unknown:
            raise PlanError(f"plan step {chunk!r}: unknown gesture {unknown[0]!r}; use {', '.join(_CANON.values())}")
        if steps and at < steps[-1].at:
            raise PlanError(f"plan step {chunk!r}: distances must not decrease ({at} < {steps[-1].at})")
        steps.append(PlanStep(at, tuple(_CANON[g.lower()] for g in names)))
    if not steps:
        raise PlanError("the plan is empty; give at least one step, e.g. 0:Peace")
    return steps


def format_plan(steps: list[PlanStep]) -> str:
    return ";".join(f"{s.at:g}:{','.join(s.gestures)}" for s in steps)
