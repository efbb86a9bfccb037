"""Faulty robots for the agreement's tests and benchmarks (``--faulty K``, onboard perception).

Two kinds, as the swarm literature names them: a robot whose camera is broken (`STUCK`: it
always says ``Fist``; the robot follows the protocol with what its camera says) and a robot that
lies on purpose (`liar`: a Byzantine robot; it says it saw gestures it did not, proposes a
gesture nobody saw, and votes nil or for values that do not exist, two different votes in one
round). Neither can change what the other robots decide while fewer than a third are faulty
(`hsi.swarm.consensus`)."""

from __future__ import annotations

import random
from collections.abc import Callable

from hsi.grammar_file import SHOWN
from hsi.messages import Vote

STUCK, LIAR = "stuck", "liar"
KINDS = (STUCK, LIAR)
STUCK_GESTURE = "Fist"
"""What a broken camera always says."""
STUCK_EVERY_S = 1.2
"""How often a broken camera says it again (its filter letting go and taking it again)."""


def liar(rng: random.Random, n: int) -> Callable[[Vote], list[Vote]]:
    """What a lying robot sends instead of each vote it means (`hsi.swarm.consensus.Consensus`'s
    ``lie``); seeded by ``rng``. The votes it returns are signed by the robot's own key."""

    def lie(v: Vote) -> list[Vote]:
        other = rng.choice([g for g in SHOWN if g != v.gesture])
        if v.kind == "obs":
            return [v.model_copy(update={"gesture": other, "sig": ""})]
        if v.kind == "proposal":  # a gesture with no evidence, or with another gesture's
            return [v.model_copy(update={"gesture": other, "evidence": v.evidence[:1], "sig": ""})]
        fake = f"{rng.getrandbits(64):016x}"
        return [v.model_copy(update={"value": None, "gesture": None, "sig": ""}),  # nil, and a value nobody proposed
                v.model_copy(update={"value": fake, "gesture": other, "sig": ""})][:: rng.choice((1, -1))]

    return lie


def faulty_robots(n: int, k: int, seed: int) -> dict[int, str]:
    """Which ``k`` of ``n`` robots are faulty, and how (alternately stuck and liar), for a seed."""
    if not 0 <= k < n:
        raise ValueError(f"--faulty {k}: needs 0 <= K < N = {n}")
    chosen = random.Random(seed).sample(range(n), k)
    return {r: KINDS[j % 2] for j, r in enumerate(sorted(chosen))}
