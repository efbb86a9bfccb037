"""Onboard perception end to end (``--perception onboard``): every robot's own simulated camera,
its own ONNX classifier and filter, and the swarm's agreement, on the in-process bus with a
real pymunk world. Each case of issue 18's agreement: robots that see nothing follow, faulty
robots change nothing, lost messages never split the swarm, a radio range is crossed by
relays, a robot that starts late fetches the decisions."""

from __future__ import annotations

import asyncio

import pytest

from hsi.config import TransportConfig, load_world, with_perception
from hsi.messages import CameraFrame, Gossip
from hsi.nodes.onboard import onboard_options
from hsi.nodes.run import RunOptions, run
from hsi.operator.plan import parse_plan
from hsi.swarm.consensus import faults_tolerated
from hsi.vision.dataset import find_data_dir

pytestmark = pytest.mark.slow  # whole runs, every robot rendering its camera and running its eyes: seconds each


def shown(plan: str) -> list[str]:
    """The gestures a plan shows, in order: what every robot must apply."""
    return [g for step in parse_plan(plan) for g in step.gestures]


def onboard_run(cfg, *, faulty=0, seed=0, loss=0.0, frames=None, components=()):
    opts = RunOptions(world=cfg, transport=TransportConfig(kind="memory", loss=loss), seed=seed, components=components,
                      onboard=onboard_options(cfg, faulty=faulty, seed=seed, frames=frames))
    return asyncio.run(run(opts))


def still(world: str, robots: int, plan: str, limit_s: float, **perception):
    """A world whose robots stand still (no Peace in the plan) while the hand shows ``plan``."""
    cfg = with_perception(load_world(world, robots=robots, plan=plan), "onboard", **perception)
    return cfg.model_copy(update={"time_limit_s": limit_s})


STILL_PLAN = "@0.5:Fist,C,Palm,Ok,L"


@pytest.mark.parametrize("world", ["testbed3", "testbed1"])
def test_testbeds_succeed_with_every_robot_seeing_for_itself(world):
    cfg = with_perception(load_world(world), "onboard")
    s = onboard_run(cfg)
    assert s["success"] and s["collisions"] == 0
    assert s["perception"] == "onboard" and s["sequences_agree"]
    assert s["applied_sequences"] == [{"robots": "0-2", "sequence": shown(cfg.plan)}]
    assert s["gestures"] == shown(cfg.plan)


def test_real_silhouettes_through_every_robots_camera():
    cfg = with_perception(load_world("testbed3"), "onboard")
    s = onboard_run(cfg, frames=str(find_data_dir()))
    assert s["success"] and s["sequences_agree"]
    assert s["applied_sequences"][0]["sequence"] == shown(cfg.plan)


def test_robots_that_cannot_see_the_hand_follow_the_ones_that_can():
    # a 4 x 3 block and a hand held low (0.3 m): the rows behind have a robot in the line of
    # sight; the four robots in front see it, and four suffice (evidence)
    cfg = still("field", 12, STILL_PLAN, 9.0, evidence=4)
    low = cfg.operator_place.model_copy(update={"hand_height_m": 0.3})
    cfg = cfg.model_copy(update={"operator_at": low})
    hidden: dict[int, set[str]] = {}

    async def watch(bus, keys, clock):
        inbox = bus.subscribe({keys.camera("*"): CameraFrame}, maxsize=1 << 14)
        async for _, f in inbox:
            hidden.setdefault(f.robot, set()).add(f.seen)

    s = onboard_run(cfg, components=(watch,))
    never = [r for r, why in hidden.items() if "" not in why]  # the hand was never in their frame
    assert never and all(hidden[r] == {"occluded"} for r in never)
    assert s["sequences_agree"] and s["applied_sequences"][0]["sequence"] == shown(STILL_PLAN)


@pytest.mark.parametrize("n", [4, 10])
def test_faulty_robots_below_a_third_change_nothing(n):
    k = faults_tolerated(n)
    cfg = still("field", n, STILL_PLAN, 9.0)
    s = onboard_run(cfg, faulty=k, seed=2)
    kinds = s["agreement"]["faulty"]
    assert len(kinds) == k and (k < 2 or set(kinds.values()) == {"stuck", "liar"})
    honest = [g for g in s["applied_sequences"]]
    assert s["sequences_agree"], honest  # the faulty robots apply what the swarm decides too
    assert s["applied_sequences"][0]["sequence"] == shown(STILL_PLAN)


@pytest.mark.parametrize("seed", [0, 1])
def test_lost_messages_never_split_the_swarm(seed):
    cfg = still("field", 10, STILL_PLAN, 10.0)
    s = onboard_run(cfg, seed=seed, loss=0.2)
    assert s["lost_messages"] > 0
    assert s["sequences_agree"] and s["applied_sequences"][0]["sequence"] == shown(STILL_PLAN)


def test_votes_cross_a_radio_range_by_relays():
    # 0.6 m apart in a 4 x 3 block: within 0.7 m a robot hears only its neighbours in a row or column
    cfg = still("field", 12, STILL_PLAN, 9.0, radio_range_m=0.7)
    relayed: set[int] = set()

    async def watch(bus, keys, clock):
        inbox = bus.subscribe({keys.vote("*"): Gossip}, maxsize=1 << 14)
        async for _, g in inbox:
            relayed.update(g.robot for v in g.votes if v.robot != g.robot)

    s = onboard_run(cfg, components=(watch,))
    assert relayed  # some robot passed on votes of others
    assert s["sequences_agree"] and s["applied_sequences"][0]["sequence"] == shown(STILL_PLAN)


def test_central_perception_reports_the_same_fields():
    cfg = load_world("testbed3")
    s = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"))))
    assert s["perception"] == "central" and s["sequences_agree"]
    assert s["applied_sequences"] == [{"robots": "0-2", "sequence": shown(cfg.plan)}]
    assert "agreement" not in s
