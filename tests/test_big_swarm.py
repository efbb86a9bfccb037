"""Big swarms in a 2D formation: the field's block succeeds with its plan, and cohesion moved
every row (memory transport, label eyes: fast). The gate's runs are made once for the module
(`gate_runs`) and once for the session (`memory_run`, shared with tests/test_safety_runs.py)."""

import asyncio
import json

import pytest

from hsi.config import TransportConfig, load_world
from hsi.nodes.run import RunOptions, run


@pytest.mark.slow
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


def both_kernels(cfg, out) -> dict:
    """The run of ``cfg`` with each kind of agents, (summary, each robot's states) by kind."""
    runs = {}
    for agents in ("coroutine", "vector"):
        folder = out / agents
        s = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), agents=agents, out=folder,
                                       video=False, record=False)))
        states = [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]
        runs[agents] = (s, states_by_robot([e for e in states if e.get("kind") == "state"]))
    return runs


@pytest.fixture(scope="module")
def gate_runs(tmp_path_factory):
    """The gate's own plan, run once with each kind of agents (64 robots: seconds each)."""
    return both_kernels(load_world("gate"), tmp_path_factory.mktemp("gate"))


@pytest.mark.slow
@pytest.mark.xdist_group("gate-runs")  # one worker makes the gate's runs for both tests
def test_the_gate_needs_the_contracted_block(gate_runs):
    ok, _ = gate_runs["coroutine"]
    assert ok["success"], {k: ok[k] for k in ("collisions", "collisions_by_kind", "min_clearance_m", "sim_time_s")}
    assert ok["gestures"][:4] == ["Peace", "Palm", "Fist", "C"]


@pytest.mark.slow
@pytest.mark.xdist_group("gate-peace")  # its run is tests/test_safety_runs.py's negative control's: one worker runs both
def test_the_gate_without_cohesion_stops_the_outer_lanes_at_the_wall(memory_run):
    # the negative control: no C (and no safety filter); the vector kernel runs the coroutines' run (below)
    s = memory_run("gate", plan="0:Peace", safety=False, agents="vector")
    assert not s["success"]
    assert s["collisions_by_kind"]["robot_wall"] > 0
    # the four outer lanes (rank +-2.5 and +-3.5: 4 lanes x 8 rows) cannot pass; the four inner ones do
    assert sum(s["reached"]) <= 64 - 4 * 8 + 4


def states_by_robot(rows):
    """Each robot's states in the order it published them (robots publish independently)."""
    by = {}
    for r in rows:
        by.setdefault(r["robot"], []).append(r)
    return by


def assert_the_same_run(runs: dict, cfg) -> None:
    """The whole loop with every robot in the kernel: the same summary (but the message counts:
    one batch per tick instead of one message per robot), and every robot's states the same."""
    (a, sa), (b, sb) = runs["coroutine"], runs["vector"]
    differ = {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)}
    assert differ == {"agents", "delivered_messages", "wall_time_s", "out"}, {k: (a.get(k), b.get(k)) for k in differ}
    assert sa == sb and len(sa) == cfg.swarm.count
    assert a["success"]


@pytest.mark.slow
@pytest.mark.parametrize("world, robots", [("testbed3", None), ("testbed1", None), ("field", 30), ("field", 200)])
def test_the_vector_kernel_runs_the_same_run(world, robots, tmp_path):
    cfg = load_world(world, robots=robots)
    assert_the_same_run(both_kernels(cfg, tmp_path), cfg)


@pytest.mark.slow
@pytest.mark.xdist_group("gate-runs")
def test_the_vector_kernel_runs_the_same_gate_run(gate_runs):
    assert_the_same_run(gate_runs, load_world("gate"))


async def test_the_vector_kernel_refuses_what_it_cannot_run():
    cfg = load_world("testbed3")
    for net in (TransportConfig(kind="memory", delay_s=0.2), TransportConfig(kind="memory", loss=0.1), TransportConfig(kind="zenoh")):
        with pytest.raises(ValueError, match="--agents coroutine"):
            await run(RunOptions(world=cfg, transport=net, agents="vector"))


async def test_a_vector_runs_recording_holds_its_batches_and_robots(tmp_path):
    from hsi.console.recording import summarise_recording

    cfg = load_world("field", robots=12).model_copy(update={"time_limit_s": 5.0})
    s = await run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), agents="vector", out=tmp_path, video=False))
    rec = summarise_recording(tmp_path / "run.mcap")
    assert rec["robots"] == 12
    assert rec["messages"]["odom_batch"] == s["ticks"] and rec["messages"]["cmd_vel_batch"] >= s["ticks"] - 1
    assert "odom" not in rec["messages"]  # no per-robot odometry in a vector run


async def test_a_vector_recording_has_pose_channels_and_replays_with_robots(tmp_path):
    """The batches of a vector run are read through the same table as every other kind: each
    robot gets its Foxglove pose and twist channels, and the replay's console draws the robots
    where the last batch put them."""
    import json

    from hsi.console.recording import read_recording
    from hsi.console.replay import Player, feed
    from hsi.console.server import Console

    cfg = load_world("field", robots=6).model_copy(update={"time_limit_s": 3.0})
    s = await run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), agents="vector", out=tmp_path, video=False))
    records = read_recording(tmp_path / "run.mcap")
    topics = {r.topic for r in records}
    for i in range(6):
        assert {f"/hsi/robot/{i}/pose", f"/hsi/robot/{i}/twist"} <= topics, i
    batches = [json.loads(r.data) for r in records if r.topic == "/hsi/swarm/odom"]
    poses = [json.loads(r.data) for r in records if r.topic == "/hsi/robot/4/pose"]
    assert len(poses) == len(batches) == s["ticks"]
    last, k = batches[-1], batches[-1]["robot"].index(4)
    assert poses[-1]["pose"]["position"]["x"] == last["x"][k] and poses[-1]["pose"]["position"]["y"] == last["y"][k]

    console = Console()
    player = Player(records)
    feed(console, player.advance(1e9))  # the whole recording, as the replay plays it
    assert player.done
    snap = console.view.snapshot()
    assert [r["id"] for r in snap["robots"]] == list(range(6))
    drawn = {r["id"]: r["pose"][:2] for r in snap["robots"]}
    for j, robot in enumerate(last["robot"]):
        assert drawn[robot] == [round(last["x"][j], 4), round(last["y"][j], 4)], robot


async def test_a_live_console_follows_a_vector_run():
    """The console on the bus of a vector run (no --console refusal any more): it hears the
    batches and draws every robot."""
    from hsi.console.server import Console, ConsoleOptions, run_console

    consoles = []

    async def component(bus, keys, clock):
        consoles.append(Console(ConsoleOptions(port=0), keys))
        await run_console(bus, keys, clock, consoles[-1])

    cfg = load_world("field", robots=5).model_copy(update={"time_limit_s": 2.0})
    s = await run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), agents="vector", components=(component,)))
    view = consoles[0].view
    assert sorted(view.robots) == list(range(5)) and all(r.pose is not None for r in view.robots.values())
    assert view.counts["odom_batch"] >= s["ticks"] - 1 and view.t is not None


async def test_the_world_takes_a_command_batch_entry_by_entry():
    """Each robot's last entry wins (as its last CmdVel would); robots beyond the world and absurd
    commands are counted and ignored; the batch answers the tick."""
    import asyncio

    import numpy as np

    from hsi.clock import SimClock
    from hsi.messages import CmdVelBatch, OdomBatch
    from hsi.transport import Keys, MemoryHub
    from hsi.world.loop import run_world
    from hsi.world.sim import World

    cfg = load_world("testbed3").model_copy(update={"time_limit_s": 0.1})
    hub, keys, clock = MemoryHub(), Keys(), SimClock()
    world_bus, kernel_bus = hub.bus(), hub.bus()
    heard = kernel_bus.subscribe({keys.odom_batch: OdomBatch})
    world = World(cfg)

    async def answer():
        _, odom = await heard.get()
        kernel_bus.put(keys.cmd_vel_batch, CmdVelBatch(robot=[0, 1, 0, 2, 7, 1], stamp=[odom.stamp] * 6,
                                                      v=[0.2, 0.1, 0.0, 0.05, 0.1, 99.0], omega=[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))

    task = asyncio.create_task(answer())
    out = await run_world(world, world_bus, keys, clock, seed=0, batch=True, answer_wait_s=5.0)
    await task
    assert out.late_ticks == 0 and out.refused_commands == 1  # robot 1's 99 m/s; robot 7 is not in the world
    assert world_bus.stats.invalid[keys.cmd_vel_batch] == 1
    moved = out.trajectory[-1] - out.trajectory[0]
    assert abs(moved[0, 2]) > 0.05 and abs(moved[0, 0]) < 1e-3  # robot 0 turned on the spot: its last entry
    assert moved[1, 0] > 0.005 and moved[2, 0] > 0.0  # robot 1 kept its sane 0.1 m/s
    assert np.isfinite(out.trajectory).all()


@pytest.mark.slow
def test_without_numba_a_big_swarm_runs_on_numpy_alone():
    """numba is the ``sim`` extra (a robot's Raspberry Pi does without it): a process that cannot
    import it runs 300 robots with the safety filter, their scans and their crowd on numpy, to the
    goal, and never tries to load it."""
    import subprocess
    import sys

    script = ("import sys; sys.modules['numba'] = None\n"  # (import numba raises ImportError, as where it is not installed)
              "from hsi.cli import main\n"
              "sys.argv = ['hsi', 'run', '--world', 'field', '--robots', '300', '--agents', 'vector', '--transport', 'memory',"
              " '--eyes', 'label', '--no-out', '--json']\n"
              "try:\n    main()\nexcept SystemExit as e:\n    code = e.code\n"
              "print('loaded:', sorted(m for m in sys.modules if m.startswith(('numba', 'llvmlite', 'hsi.world.cast', 'hsi.swarm.judge'))"
              " and sys.modules[m] is not None))\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout[out.stdout.index("{"):out.stdout.rindex("}") + 1])
    assert summary["success"] and summary["collisions"] == 0 and summary["safety"]["on"] and summary["safety"]["interventions"] > 0
    assert out.stdout.strip().splitlines()[-1] == "loaded: []"
