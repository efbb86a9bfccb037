"""Whole runs with the safety filter (`hsi.swarm.safety`): random gestures (``--plan fuzz:SEED``)
never make a robot hit anything with the filter on, and do with it off (so the fuzz is a real
threat); the paper's negative controls still fail to reach the goal, now without a collision.
More seeds, and the figures, in ``scripts/bench_safety.py``. Runs come from the session's
`memory_run` (tests/conftest.py): the gate's negative control without the filter is
tests/test_big_swarm.py's too."""

import pytest

from hsi.config import load_world


def collisions(s: dict) -> int:
    return s["collisions"]


@pytest.mark.slow
@pytest.mark.parametrize("world", ["testbed1", "testbed2", "testbed3"])
def test_random_gestures_never_collide_with_the_filter_and_do_without_it(memory_run, world):
    seeds = range(4)
    on = [memory_run(world, f"fuzz:{s}", seed=s) for s in seeds]
    assert [collisions(s) for s in on] == [0] * len(on), [s["gestures"] for s in on]
    assert all(s["safety"]["on"] for s in on)
    off = [memory_run(world, f"fuzz:{s}", seed=s, safety=False) for s in seeds]
    assert sum(collisions(s) for s in off) > 0  # the same gestures, unfiltered, hit something
    assert not any(s["safety"]["on"] for s in off) and all(s["safety"]["interventions"] == 0 for s in off)


@pytest.mark.slow
@pytest.mark.parametrize("world, robots", [("gate", None), ("field", 100)])
def test_random_gestures_never_collide_in_the_big_swarms(memory_run, world, robots):
    s = memory_run(world, "fuzz:1", robots=robots, agents="vector", seed=1)
    assert collisions(s) == 0 and s["safety"]["interventions"] > 0


@pytest.mark.slow
@pytest.mark.parametrize("robot, delay_s", [(None, 0.5), ("burger-slow-network", 0.5)])
def test_random_gestures_never_collide_over_a_slow_network(memory_run, robot, delay_s):
    """Every message half a second late (a 1 s control loop): the filter lowers its rate for
    the latency it measures, and still no robot touches anything."""
    for seed in (0, 1):
        s = memory_run("testbed3", f"fuzz:{seed}", seed=seed, robot=robot, delay_s=delay_s)
        assert collisions(s) == 0, (seed, s["gestures"])


@pytest.mark.slow
# (the gate's run without the filter is also tests/test_big_swarm.py's: one worker makes it for both)
@pytest.mark.parametrize("world", ["testbed2", "testbed3", pytest.param("gate", marks=pytest.mark.xdist_group("gate-peace"))])
def test_the_negative_controls_fail_without_a_collision_and_collide_without_the_filter(memory_run, world):
    agents = "vector" if world == "gate" else "coroutine"
    on = memory_run(world, "0:Peace", agents=agents)
    assert not on["success"] and collisions(on) == 0 and on["safety"]["interventions"] > 0
    off = memory_run(world, "0:Peace", agents=agents, safety=False)
    assert not off["success"] and collisions(off) > 0  # the paper's: the outer robots hit the wall


@pytest.mark.parametrize("world", ["testbed1", "testbed2", "testbed3"])
def test_the_right_gestures_still_succeed_with_the_filter(memory_run, world):
    s = memory_run(world, load_world(world).plan)
    assert s["success"] and collisions(s) == 0 and s["safety"]["on"]
