"""Scripted plans: ``X:G1,G2,...;X:...``, ``@T:G1,...``, or ``fuzz:SEED``.

When the swarm's progress along the direction of travel first reaches ``X`` metres from the
start line, the operator shows ``G1, G2, ...`` in order. Progress is the robots' mean, or that of
the robot furthest behind (the operator's ``trigger``: `hsi.config.Operator`). A step written
``@T:...`` is shown ``T`` seconds after the operator starts instead, whatever the robots do.
Steps run in the order written and their distances (and times) may not decrease. Gesture names
are matched without regard to case.

``fuzz:SEED`` is a plan of random gesture sequences at random times (`fuzz_plan`): every
gesture, alone and in chains, cohesion steps one way or the other up to three times over,
stops and resumes. It is the safety filter's test: whatever it shows, no robot may hit
anything (`hsi.swarm.safety`).
"""

from __future__ import annotations

import random
from dataclasses import dataclass

from hsi import GESTURES
from hsi.grammar_file import Grammar

_CANON = {g.lower(): g for g in GESTURES if g != "None"}


class PlanError(ValueError):
    pass


@dataclass(frozen=True)
class PlanStep:
    at: float  # m of progress from the start line (mean or last robot, as the operator's trigger says); s with `timed`
    gestures: tuple[str, ...]
    timed: bool = False  # `at` is seconds since the operator started


FUZZ_HORIZON_S = 120.0
"""s: how long a fuzzed plan goes on showing gestures (past it, the hand stays down)."""


def fuzz_plan(seed: int, horizon_s: float = FUZZ_HORIZON_S, grammar: Grammar | None = None) -> list[PlanStep]:
    """Random gesture sequences at random times, the same for the same seed: ``Peace`` at 0,
    then until ``horizon_s``, 0.3 to 3 s apart, any of: one gesture (any of the vocabulary),
    one to three cohesion steps the same way (``Fist,C`` or ``Fist,L`` each), with or without
    ``Palm`` before and ``Peace`` after, a lone ``C`` or ``L`` (no ``Fist``: ignored by the
    grammar), ``Palm`` or ``Peace``. With a ``grammar`` (`hsi.grammar_file`) its rules' sequences
    take the cohesion steps' place, its stop and resume gestures Palm's and Peace's, the last
    gesture of one of its rules the lone C's or L's (the paper's grammar gives the same plans)."""
    rng = random.Random(seed)
    vocabulary = sorted(_CANON.values())
    rules = [r.sequence for r in grammar.rules] if grammar is not None else [("Fist", "C"), ("Fist", "L")]
    stop, resume = (grammar.stop, grammar.resume) if grammar is not None else ("Palm", "Peace")
    lone = list(dict.fromkeys(r[-1] for r in rules))

    def chain() -> tuple[str, ...]:
        kind = rng.random()
        if kind < 0.45 and rules:
            core = rng.choice(rules) * rng.randint(1, 3)
            return ((stop,) if rng.random() < 0.5 else ()) + core + ((resume,) if rng.random() < 0.7 else ())
        if kind < 0.65:
            return (rng.choice((stop, resume, resume)),)
        if kind < 0.8 and lone:
            return (rng.choice(lone),)
        return (rng.choice(vocabulary),)

    steps, t = [PlanStep(0.0, (resume,), True)], rng.uniform(0.3, 3.0)
    while t < horizon_s:
        gestures = chain()
        steps.append(PlanStep(round(t, 2), gestures, True))
        t += 1.4 * len(gestures) + rng.uniform(0.3, 3.0)
    return steps


def is_fuzz(text: str) -> bool:
    """Whether a plan's text is ``fuzz:SEED``."""
    return text.strip().lower().startswith("fuzz:")


def parse_plan(text: str, *, horizon_s: float = FUZZ_HORIZON_S, grammar: Grammar | None = None) -> list[PlanStep]:
    """The steps of a plan's text (`PlanError` with a one-line message for a bad one);
    ``horizon_s`` is how long a ``fuzz:SEED`` plan goes on, ``grammar`` what it draws from."""
    fuzz, sep, seed = text.strip().partition(":")
    if sep and fuzz.strip().lower() == "fuzz":
        try:
            return fuzz_plan(int(seed), horizon_s, grammar)
        except ValueError:
            raise PlanError(f"plan {text!r}: fuzz needs an integer seed, e.g. fuzz:7") from None
    steps: list[PlanStep] = []
    for chunk in (c.strip() for c in text.split(";")):
        if not chunk:
            continue
        at_text, sep, gestures_text = chunk.partition(":")
        if not sep:
            raise PlanError(f"plan step {chunk!r} needs the form X:G1,G2 (e.g. 0.3:Palm,Fist,C,Peace)")
        timed = at_text.strip().startswith("@")
        try:
            at = float(at_text.strip().removeprefix("@"))
        except ValueError:
            raise PlanError(f"plan step {chunk!r}: {at_text.strip()!r} is not a distance in metres (or @ and seconds)") from None
        if not at >= 0 or at == float("inf"):
            raise PlanError(f"plan step {chunk!r}: the distance must be a finite number >= 0")
        names = [g.strip() for g in gestures_text.split(",")]
        unknown = [g for g in names if g.lower() not in _CANON]
        if unknown:
            raise PlanError(f"plan step {chunk!r}: unknown gesture {unknown[0]!r}; use {', '.join(_CANON.values())}")
        earlier = [st.at for st in steps if st.timed == timed]
        if earlier and at < earlier[-1]:
            raise PlanError(f"plan step {chunk!r}: {'times' if timed else 'distances'} must not decrease ({at} < {earlier[-1]})")
        steps.append(PlanStep(at, tuple(_CANON[g.lower()] for g in names), timed))
    if not steps:
        raise PlanError("the plan is empty; give at least one step, e.g. 0:Peace")
    return steps


def format_plan(steps: list[PlanStep]) -> str:
    return ";".join(f"{'@' if s.timed else ''}{s.at:g}:{','.join(s.gestures)}" for s in steps)
