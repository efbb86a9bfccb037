"""Big swarms in a 2D formation: the field's block succeeds with its plan, and cohesion moved
every row (memory transport, label eyes: fast)."""

from hsi.config import TransportConfig, load_world
from hsi.nodes.run import RunOptions, run


async def test_a_hundred_robots_in_a_block_reach_the_goal_without_collisions():
    world = load_world("field", robots=100)
    s = await run(RunOptions(world=world, transport=TransportConfig(kind="memory")))
    assert s["success"], {k: s[k] for k in ("collisions", "collisions_by_kind", "min_clearance_m", "sim_time_s")}
    assert s["reached"] == [True] * 100 and s["collisions"] == 0
    assert s["gestures"] == ["Peace", "Palm", "Fist", "C", "Peace", "Palm", "Fist", "L", "Peace"]
    # C brought neighbours to min_spacing (0.3 m) apart: clearance 0.3 - 2 * 0.105 = 0.09 m, less the start noise
    assert 0.05 < s["min_clearance_m"] < 0.3 - 2 * world.robot.radius + 0.01
    # a line of 100 would have to move its outermost robot 49.5 * 0.3 m per step; the block's moves 4.5 * 0.3 m,
    # so the run is the 6 m drive, the gestures and two short lateral moves
    assert s["sim_time_s"] < 6.0 / world.robot.v0 + 2 * 4.5 * 0.3 / world.robot.v0 + 40


async def test_the_gate_needs_the_contracted_block():
    world = load_world("gate")
    ok = await run(RunOptions(world=world, transport=TransportConfig(kind="memory")))
    assert ok["success"], {k: ok[k] for k in ("collisions", "collisions_by_kind", "min_clearance_m", "sim_time_s")}
    assert ok["gestures"][:4] == ["Peace", "Palm", "Fist", "C"]


async def test_the_gate_without_cohesion_stops_the_outer_lanes_at_the_wall():
    world = load_world("gate", plan="0:Peace")  # the negative control: no C
    s = await run(RunOptions(world=world, transport=TransportConfig(kind="memory")))
    assert not s["success"]
    assert s["collisions_by_kind"]["robot_wall"] > 0
    # the four outer lanes (rank +-2.5 and +-3.5: 4 lanes x 8 rows) cannot pass; the four inner ones do
    assert sum(s["reached"]) <= 64 - 4 * 8 + 4
