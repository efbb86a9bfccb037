import asyncio

import pytest

from hsi.clock import WallClock
from hsi.config import AgentParams, load_world, with_safety
from hsi.messages import CmdVel, GestureEvent, Mode, Odom, RobotState
from hsi.swarm.agent import run_agent
from hsi.swarm.core import MODES
from hsi.swarm.waypoints import point
from hsi.transport import Keys, MemoryHub
from tests.swarm.test_kernel import BY_HAND, drive, one_robot
from tests.waiting import stopped, until


@pytest.fixture
def params():
    """The lower outer robot (y = 0.65) without its safety filter: these are the grammar's and
    the controller's tests (the filter's, with scans, are in test_safety.py)."""
    return AgentParams.from_world(with_safety(load_world("testbed3"), False), 0)


def odom(x, y=0.65, theta=0.0, stamp=0.0):
    return Odom(robot=0, stamp=stamp, x=x, y=y, theta=theta)


def at(a, x, y=0.65):
    """The robot's core hears it at ``(x, y)``, 0.1 s after its last odometry: its command."""
    return drive(a, odom(x, y, stamp=a.odom_stamp + 0.1 if a.has_pose else 0.0))


def mode(a) -> Mode:
    return MODES[a.modes]


def path(a) -> list[tuple[float, float]]:
    return [(point(a.path_x, a.path_dx, k), point(a.path_y, a.path_dy, k)) for k in range(a.m + 1)]


def test_params_come_from_the_world(params):
    assert params.rank == -1 and params.centre_y == pytest.approx(1.25)
    assert params.spacing == pytest.approx(0.6) and params.y_offset == pytest.approx(0.3)


def test_starts_stopped_and_moves_on_peace(params):
    a = one_robot(params)
    assert mode(a) is Mode.STOPPED
    assert at(a, 0.5) == (0.0, 0.0)
    a.on_gesture("Peace", 0.0)
    v, omega = at(a, 0.5)
    assert v > 0 and omega == pytest.approx(0.0, abs=1e-6)


def test_palm_stops_and_cohesion_moves_the_lateral_target(params):
    a = one_robot(params, BY_HAND)
    a.on_gesture("Peace", 0.0)
    at(a, 0.9)
    for g in ("Palm", "Fist", "C"):
        a.on_gesture(g, 0.0)
    assert mode(a) is Mode.STOPPED and at(a, 0.9) == (0.0, 0.0)
    assert a.cohesion_step == 1 and a.spacing == pytest.approx(0.3)
    # new waypoints start where the robot stands and lie at y = 1.25 - 0.3
    assert path(a)[0] == pytest.approx((0.9, 0.95)) and path(a)[-1] == pytest.approx((2.0, 0.95))
    a.on_gesture("Peace", 0.0)
    v, omega = at(a, 0.9)
    assert omega > 0  # turns left, towards the centre


def test_clamped_steps_are_not_counted(params):
    a = one_robot(params)
    for g in ("Fist", "C", "Fist", "C"):  # the second C would go below min_spacing
        a.on_gesture(g, 0.0)
    assert a.cohesion_step == 1 and a.spacing == pytest.approx(0.3)


def test_done_at_the_goal(params):
    a = one_robot(params, BY_HAND)
    a.on_gesture("Peace", 0.0)
    for x, y in path(a)[:-1]:  # drive it along its waypoints
        assert at(a, x, y)[0] > 0
    assert at(a, 1.99) == (0.0, 0.0)
    assert mode(a) is Mode.DONE
    a.on_gesture("Fist", 0.0)
    assert mode(a) is Mode.DONE


def test_odometry_the_robot_cannot_have_produced_gets_no_command(params):
    """The gate is the core's: a jump of a metre in a tenth of a second is refused (no command
    at all, not a stop), counted in the state, and the next plausible pose is answered again."""
    a = one_robot(params)
    a.on_gesture("Peace", 0.0)
    assert at(a, 0.5)[0] > 0
    assert at(a, 1.5) is None and a.state(0, 0.2).rejected_odom == 1
    assert at(a, 0.51)[0] > 0


async def test_agent_on_the_bus_answers_odometry_and_stops_when_it_goes_stale(params):
    params = params.model_copy(update={"controller": params.controller.model_copy(update={"stale_odom_s": 0.2})})
    hub, keys, clock = MemoryHub(), Keys(), WallClock()
    me, world = hub.bus(), hub.bus()
    out = world.subscribe({keys.cmd_vel(0): CmdVel, keys.state(0): RobotState})
    task = asyncio.create_task(run_agent(me, keys, params, clock), name="agent-0")

    seen = []

    async def next_of(kind):
        """The next message of that kind, in order: the ones of other kinds stay for later."""
        async with asyncio.timeout(2.0):
            while True:
                for i, msg in enumerate(seen):
                    if isinstance(msg, kind):
                        return seen.pop(i)
                seen.append((await out.get())[1])

    try:
        assert (await next_of(RobotState)).mode is Mode.STOPPED
        world.put(keys.gesture, GestureEvent(gesture="Peace", stamp=clock.now(), seq=0))
        assert (await next_of(RobotState)).mode is Mode.MOVING
        world.put(keys.odom(0), odom(0.5, stamp=clock.now()))
        assert (await next_of(CmdVel)).v > 0
        # no more odometry: after 0.2 s the agent holds still and says so
        stale = await next_of(RobotState)
        assert stale.mode is Mode.STALE and stale.cause == "odom stale"
        assert (await next_of(CmdVel)).v == 0.0
        world.put(keys.odom(0), odom(0.6, stamp=clock.now()))
        back = await next_of(RobotState)
        assert back.mode is Mode.MOVING and back.cause == "odom back"
        assert (await next_of(CmdVel)).v > 0
    finally:
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task


def events(*gestures, source="op"):
    return [GestureEvent(gesture=g, stamp=float(i), seq=i, source=source) for i, g in enumerate(gestures)]


async def started_agent(hub, keys, params, log_events):
    import json

    operator = hub.bus()
    operator.serve(keys.gesture_log, lambda: json.dumps([e.model_dump() for e in log_events]).encode())
    watch = hub.bus().subscribe({keys.state(0): RobotState})
    task = asyncio.create_task(run_agent(hub.bus(), keys, params, WallClock()), name="agent-0")
    await until(watch.pending, 5, "the agent ready: subscribed, the log read, its first state published", poll_s=0.001)
    return operator, watch, task


async def last_state(hub, keys, watch):
    """The agent's latest state once it has handled everything put before: it takes its inbox in
    order, so once it has answered an odometry put last, it is done with the rest."""
    world = hub.bus()
    answers = world.subscribe({keys.cmd_vel(0): CmdVel})
    stamp = WallClock().now()
    world.put(keys.odom(0), odom(0.5, stamp=stamp))
    await until(lambda: any(a[1].stamp == stamp for a in iter(answers.get_nowait, None)), 5,
                "the answer to the odometry put last", poll_s=0.001)
    answers.close()
    state = None
    while (item := watch.get_nowait()) is not None:
        state = item[1]
    return state


async def test_a_late_robot_replays_the_operators_log(params):
    hub, keys = MemoryHub(), Keys()
    shown = events("Peace", "Palm", "Fist", "C", "Fist", "C", "Peace")
    _, watch, task = await started_agent(hub, keys, params.model_copy(update={"spacing": 1.2}), shown)
    try:
        state = await last_state(hub, keys, watch)
        assert state.mode is Mode.MOVING and state.cohesion_step == 2 and state.cause == "joined"
        assert state.spacing == pytest.approx(0.6)
    finally:
        await stopped(task)


async def test_a_gap_in_the_sequence_is_filled_from_the_log(params):
    hub, keys = MemoryHub(), Keys()
    shown = events("Palm", "Fist", "C")
    served = []  # the operator's log, as it grows
    operator, watch, task = await started_agent(hub, keys, params, served)
    try:
        served.append(shown[0])
        operator.put(keys.gesture, shown[0])
        served.extend(shown[1:])  # Fist is logged, but lost on the way to the robot
        operator.put(keys.gesture, shown[2])
        state = await last_state(hub, keys, watch)
        assert state.cohesion_step == 1 and state.mode is Mode.STOPPED  # Fist was applied before C
    finally:
        await stopped(task)


async def test_without_the_log_a_lost_fist_leaves_cohesion_alone(params):
    hub, keys = MemoryHub(), Keys()
    operator, watch, task = await started_agent(hub, keys, params, [])
    try:
        shown = events("Palm", "Fist", "C")
        operator.put(keys.gesture, shown[0])
        operator.put(keys.gesture, shown[2])  # Fist lost, and the log is empty
        state = await last_state(hub, keys, watch)
        assert state.cohesion_step == 0
    finally:
        await stopped(task)
