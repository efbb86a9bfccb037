"""Worlds that need the extended grammar (issue 19, part 3): blocks (walls in any direction) and
a goal region in the world config, and the corridor, whose default plan turns the swarm at its
corner (with the paper's grammar the same plan cannot: the negative control)."""

import asyncio

import numpy as np
import pytest

from hsi.config import ConfigError, TransportConfig, WorldConfig, load_grammar, load_world, with_grammar
from hsi.messages import RobotState
from hsi.nodes.run import RunOptions, run
from hsi.world.draw import Canvas
from hsi.world.lidar import Lidar
from hsi.world.sim import World

PAPER = load_grammar("paper")


def world_with(name: str, **changes) -> WorldConfig:
    """``name``'s world with top-level fields replaced, validated again (as a file would be)."""
    data = load_world(name).model_dump() | changes
    return WorldConfig.model_validate(data)


# -- the config ------------------------------------------------------------------------------
def test_the_corridor_names_its_grammar_and_its_blocks_are_wall_boxes():
    cfg = load_world("corridor")
    assert cfg.grammar == load_grammar("extended") and cfg.goal is not None
    assert len(cfg.wall_boxes()) == 4 and cfg.wall_boxes() == [b.box for b in cfg.blocks]
    assert load_world("testbed3").grammar == PAPER  # a world that names none runs the paper's


@pytest.mark.parametrize("changes, message", [
    ({"blocks": [{"x": [1.0, 0.5], "y": [0, 1]}]}, "x_low < x_high"),
    ({"blocks": [{"x": [5.0, 7.0], "y": [0, 1]}]}, "inside the arena"),
    ({"blocks": [{"x": [0.4, 0.6], "y": [0.5, 0.7]}]}, "overlaps robot 0's start"),
    ({"goal": {"x": [2.35, 3.55], "y": [2.8, 5.5]}}, "goal region"),
    ({"goal": {"x": [4.0, 5.0], "y": [1.0, 2.0]}}, "lies inside block 3"),
    ({"grammar": "nonesuch"}, "unknown grammar 'nonesuch'"),
])
def test_a_world_whose_blocks_goal_or_grammar_cannot_work_is_refused(changes, message):
    with pytest.raises(ValueError, match=message):
        world_with("corridor", **changes)


def test_a_world_file_with_a_bad_block_says_so_in_one_line(tmp_path):
    text = (load_world.__globals__["world_path"]("corridor")).read_text().replace("x = [3.55, 6.0]", "x = [3.55, 6.5]")
    (tmp_path / "bad.toml").write_text(text)
    with pytest.raises(ConfigError, match=r"bad.toml: .*block 3 .* inside the arena") as e:
        load_world(tmp_path / "bad.toml")
    assert "\n" not in str(e.value)


def test_reached_is_past_the_goal_line_without_a_region_and_inside_the_region_with_one():
    line, region = load_world("testbed3"), load_world("corridor")
    poses = np.array([[1.93, 9.0, 0.0], [1.91, 0.0, 0.0], [2.5, 1.0, 0.0]])
    assert line.reached(poses).tolist() == (poses[:, 0] >= 2.0 - 0.08).tolist() == [True, False, True]
    poses = np.array([[3.0, 3.0, 0.0], [3.0, 2.73, 0.0], [3.0, 2.71, 0.0], [3.62, 3.0, 0.0], [3.64, 3.0, 0.0], [5.9, 1.2, 0.0]])
    assert region.reached(poses).tolist() == [True, True, False, True, False, False]


def test_the_robots_scanners_see_the_blocks():
    """Robot 2 starts at (0.5, 1.8) facing +x: the inner corner's block begins 1 m ahead."""
    cfg = load_world("corridor")
    world = World(cfg)
    poses = world.reset(seed=0)
    ranges = Lidar(world, cfg.robot.lidar, seed=0).ranges(poses, noise=False)
    assert ranges[2, 0] == pytest.approx(1.5 - poses[2, 0], abs=1e-3)
    world.close()


def test_the_drawing_shows_the_blocks_and_the_goal_region():
    cfg = load_world("corridor")
    c = Canvas(cfg)
    assert tuple(c.background[c.px(5.0, 2.0)[::-1]]) == (40, 40, 40)  # a block: filled
    assert tuple(c.background[c.px(3.0, 4.0)[::-1]]) == (215, 240, 215)  # the goal region: shaded
    assert tuple(c.background[c.px(3.0, 2.0)[::-1]]) == (255, 255, 255)  # the corridor: free


# -- the runs (memory transport, label eyes, the safety filter on) ----------------------------------
def run_world(cfg: WorldConfig):
    last: dict[int, RobotState] = {}

    async def listen(bus, keys, clock):
        inbox = bus.subscribe({keys.state("*"): RobotState}, maxsize=1 << 16)
        while True:
            _, st = await inbox.get()
            last[st.robot] = st

    summary = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), components=(listen,))))
    return summary, last


@pytest.mark.parametrize("agents", ["coroutine"])
def test_the_corridor_plan_contracts_turns_at_the_corner_and_reaches_the_goal(agents):
    cfg = load_world("corridor")
    assert cfg.robot.safety.enabled
    summary, states = run_world(cfg)
    assert summary["success"] and summary["collisions"] == 0 and all(summary["reached"])
    assert all(st.heading == pytest.approx(np.pi / 2) for st in states.values())  # turned left, all of them
    assert summary["sim_time_s"] < 60


def test_with_the_papers_grammar_the_corridor_plan_cannot_turn_and_fails():
    """The negative control: Ok L is no rule of the paper's grammar; the line drives on along +x
    into the first leg's end wall (x = 3.55 m), where the safety filter stops it short."""
    cfg = with_grammar(load_world("corridor"), PAPER)
    summary, states = run_world(cfg)
    assert not summary["success"] and not any(summary["reached"]) and summary["collisions"] == 0
    assert summary["sim_time_s"] == pytest.approx(cfg.time_limit_s)
    for st in states.values():
        assert st.heading == 0.0 and 3.2 < st.x < 3.55 - cfg.robot.radius and st.y < 1.8


def test_the_sprint_plan_speeds_up_and_beats_the_time_limit():
    cfg = load_world("sprint")
    assert cfg.grammar == load_grammar("extended")
    summary, states = run_world(cfg)
    assert summary["success"] and summary["collisions"] == 0
    assert summary["sim_time_s"] < cfg.time_limit_s - 3
    assert all(st.speed == pytest.approx(cfg.robot.max_v) for st in states.values())  # x 1.5, capped at max_v


def test_with_the_papers_grammar_the_sprint_plan_keeps_its_speed_and_runs_out_of_time():
    """The negative control: L L is no rule of the paper's grammar; at v0 the line is still
    more than a metre short of the goal line when the time runs out (it needs about 43 s)."""
    cfg = with_grammar(load_world("sprint"), PAPER)
    summary, states = run_world(cfg)
    assert not summary["success"] and not any(summary["reached"]) and summary["collisions"] == 0
    assert summary["sim_time_s"] == pytest.approx(cfg.time_limit_s)
    assert all(st.speed == cfg.robot.v0 for st in states.values())
    assert summary["path_length_m"] < cfg.swarm.goal_x - cfg.swarm.start_x - 1.0  # (the mean path)
