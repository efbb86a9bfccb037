"""N robots in one decision core, fed as the kernel feeds it (batches, `on_odom_batch`), decide
as N cores of one robot each (`hsi.rows.ONE`, fed as `run_agent` feeds it): the same commands,
states, refusals and publications, bit for bit. There is one copy of the rules (`hsi.swarm.core`);
what this proves is that a robot's decisions do not depend on the rows beside it, nor on how
they are held (`hsi.swarm.rows`: numpy arrays of N in the kernel, one robot's numbers in an
agent), nor on which driver feeds it (row lookup, batches that name a robot twice).

Two kinds of inputs: recorded ones (every gesture and odometry message of real runs of the
field and testbed3, with the receiver's clock at each) and hostile ones drawn by hypothesis
(jumps, replays, stale gaps, poses outside the arena, any gesture, e-stop or resume at any
time), with and without the latency prediction.
"""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsi import GESTURES
from hsi.config import AgentParams, TransportConfig, load_world
from hsi.messages import GestureEvent, Odom, Scan, ScanBatch
from hsi.nodes.run import RunOptions, run
from hsi.geometry import hypot_exact
from hsi.swarm.core import SwarmCore
from hsi.swarm.kernel import RowOf, take_scans
from hsi.swarm.plausible import Limits
from hsi.swarm.rows import ONE, by_occurrence

# -- one input to both ------------------------------------------------------------------------


def predicting(p: AgentParams) -> AgentParams:
    return p.model_copy(update={"controller": p.controller.model_copy(update={"predict_latency": True})})


BY_HAND = Limits(arena=None, max_speed=100.0)
"""A gate that lets a test move a robot by hand, faster than it drives (the gate is tested in
`tests/security/test_plausible.py` and, through the agent, in `test_agent_hardening.py`)."""


def one_robot(params: AgentParams, limits: Limits | None = None) -> SwarmCore:
    """The core of one robot, as its agent holds it (`hsi.swarm.agent.run_agent`)."""
    return SwarmCore([params], limits, ONE)


def drive(core: SwarmCore, o: Odom, now: float | None = None) -> tuple[float, float] | None:
    """One robot's odometry, as its agent hands it to the core: its command, None when the gate refused it."""
    admitted, v, omega = core.on_odom(True, o.x, o.y, o.theta, o.stamp, o.stamp if now is None else now)
    return (float(v), float(omega)) if admitted else None


def sense(core: SwarmCore, s: Scan) -> bool:
    """One robot's laser scan, as its agent hands it to the core."""
    return core.on_scan(True, s.array, s.stamp, s.angle_min, s.angle_increment, s.range_min, s.range_max)


class Pair:
    """N cores of one robot each (the agents') and one `SwarmCore` of the same robots, fed the same inputs."""

    def __init__(self, cfg, predict: bool = False, compiled: bool = False) -> None:
        params = [AgentParams.from_world(cfg, i) for i in range(cfg.swarm.count)]
        params = [predicting(p) for p in params] if predict else params
        limits = Limits.from_world(cfg)
        self.agents = [one_robot(p, limits) for p in params]
        self.kernel = SwarmCore(params, limits)
        self.kernel.safety.compiled = compiled  # (a crowd's points judged compiled, `hsi.swarm.judge`)
        self.row_of = RowOf(self.kernel.robots)
        self.compared = 0

    def gesture(self, gesture: str, now: float) -> None:
        expected = [a.on_gesture(gesture, now) for a in self.agents]
        assert self.kernel.on_gesture(gesture, now).tolist() == expected
        self.tick(now)

    def estop(self, now: float) -> None:
        expected = [a.on_estop(now) for a in self.agents]
        assert self.kernel.on_estop(now).tolist() == expected == [True] * len(self.agents)  # every robot is sent a stop
        self.tick(now)

    def resume(self, now: float) -> None:
        expected = [a.on_resume(now) for a in self.agents]
        assert self.kernel.on_resume(now).tolist() == expected
        self.tick(now)

    def odom(self, robots: list[int], xs, ys, thetas, stamp: float, now: float) -> dict:
        """A tick's odometry (``robots`` may repeat): each entry in order, as each agent hears it."""
        expected = {}
        for r, x, y, th in zip(robots, xs, ys, thetas):
            expected.setdefault(r, []).append(drive(self.agents[r], Odom(robot=r, stamp=stamp, x=x, y=y, theta=th), now))
        ids = np.array(robots, dtype=np.int64)  # (rows: row i is robot i)
        ok, v, w = self.kernel.on_odom_batch(ids, *(np.asarray(c, dtype=float) for c in (xs, ys, thetas)),
                                             np.full(len(ids), stamp), now)
        got = {}
        for robot, admitted, cv, cw in zip(ids.tolist(), ok.tolist(), v.tolist(), w.tolist()):
            got.setdefault(robot, []).append((cv, cw) if admitted else None)
        assert got == expected
        self.tick(now)
        return expected

    def scan(self, robots: list[int], ranges: np.ndarray, stamp: float, now: float) -> None:
        """One tick's laser scans (``ranges``: one row per entry), as each agent hears its own
        and the kernel the batch."""
        for r, row in zip(robots, ranges):
            assert sense(self.agents[r], Scan(robot=r, stamp=stamp, ranges=np.asarray(row, dtype="<f4").tobytes()))
        batch = ScanBatch(robot=robots, stamp=stamp, beams=ranges.shape[1], ranges=np.asarray(ranges, dtype="<f4").tobytes())
        assert take_scans(self.kernel, self.row_of, batch)
        self.tick(now)

    def tick(self, now: float) -> None:
        expected = [a.on_tick(now) for a in self.agents]  # (changed, to be stopped)
        changed, stop = self.kernel.on_tick(now)
        assert list(zip(changed.tolist(), stop.tolist())) == expected
        self.same_states(now)

    def same_states(self, now: float) -> None:
        assert self.kernel.due(now).tolist() == [a.due(now) for a in self.agents]  # the same states published
        for i, a in enumerate(self.agents):
            assert self.kernel.state(i, now) == a.state(0, now), f"robot {i}"
            assert self.kernel.safety.gate.refused_of(i) == a.safety.gate.refused_of(0)
            assert self.kernel.safety.interventions[i] == a.safety.interventions
        rows = np.arange(len(self.agents))  # every row's state read at once: the same messages
        assert self.kernel.states(rows[::-1], now) == [a.state(0, now) for a in self.agents[::-1]]
        self.compared += 1


# -- recorded inputs --------------------------------------------------------------------------


def record(world: str, robots: int | None, seconds: float) -> tuple[object, list]:
    """Every gesture and odometry message of a run, with the receiving clock's time."""
    cfg = load_world(world, robots=robots).model_copy(update={"time_limit_s": seconds})
    heard: list = []

    async def listen(bus, keys, clock):
        inbox = bus.subscribe({keys.gesture: GestureEvent, keys.odom("*"): Odom, keys.scan("*"): Scan}, maxsize=1 << 20)
        while True:
            _, msg = await inbox.get()
            heard.append((clock.now(), msg))

    asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), components=(listen,))))
    return cfg, heard


@pytest.mark.parametrize("world, robots, seconds", [("testbed3", None, 30.0), ("field", 12, 40.0)])
def test_recorded_runs_give_the_same_commands_and_states(world, robots, seconds):
    cfg, heard = record(world, robots, seconds)
    pair, seen = Pair(cfg), set()
    pending: list = []  # one tick's odometry (or scans), handed over together

    def flush():
        if pending and isinstance(pending[0][1], Scan):
            pair.scan([o.robot for _, o in pending], np.array([o.array for _, o in pending]), pending[0][1].stamp, pending[0][0])
        elif pending:
            pair.odom([o.robot for _, o in pending], [o.x for _, o in pending], [o.y for _, o in pending],
                      [o.theta for _, o in pending], pending[0][1].stamp, pending[0][0])
        pending.clear()

    for now, msg in heard:
        if isinstance(msg, GestureEvent):
            flush()
            if (msg.source, msg.seq) not in seen:  # the agents drop repeats before their grammar
                seen.add((msg.source, msg.seq))
                pair.gesture(msg.gesture, now)
        else:
            if pending and (msg.stamp != pending[0][1].stamp or now != pending[0][0] or type(msg) is not type(pending[0][1])):
                flush()
            pending.append((now, msg))
    flush()
    gestures = {g for _, m in heard if isinstance(m, GestureEvent) for g in [m.gesture]}
    assert {"Peace", "Palm", "Fist", "C", "L"} <= gestures  # the plan was shown: cohesion both ways
    assert pair.kernel.cohesion_step.tolist() == [a.cohesion_step for a in pair.agents]
    assert pair.compared > 100
    assert any(a.index > 0 for a in pair.agents)  # the robots drove
    assert sum(a.safety.interventions for a in pair.agents) > 0  # and their safety filters acted


# -- hostile inputs ---------------------------------------------------------------------------

coord = st.floats(-2.0, 12.0, allow_nan=False)
step = st.one_of(
    st.tuples(st.just("gesture"), st.sampled_from(GESTURES), st.floats(0.0, 8.0)),
    st.tuples(st.sampled_from(["estop", "resume"]), st.floats(0.0, 8.0)),
    st.tuples(st.just("tick"), st.floats(0.0, 8.0)),
    st.tuples(st.just("scan"), st.lists(st.integers(0, 3), min_size=1, max_size=5), st.integers(0, 2**16), st.floats(-1.0, 1.0),
              st.floats(0.0, 3.0)),
    st.tuples(st.just("odom"), st.lists(st.tuples(st.integers(0, 3), coord, coord, st.floats(-4.0, 4.0)), min_size=1, max_size=6),
              st.floats(-1.0, 1.0), st.floats(0.0, 8.0)),
)


def play(pair: Pair, steps: list) -> None:
    """Hostile inputs (`step`), in order, to both sides of ``pair``."""
    now = 0.0
    for s in steps:
        if s[0] == "gesture":
            now += s[2]
            pair.gesture(s[1], now)
        elif s[0] in ("tick", "estop", "resume"):
            now += s[1]
            getattr(pair, s[0])(now)
        elif s[0] == "scan":  # obstacles anywhere from inside the margin to beyond reach, and no returns
            _, robots, seed, skew, dt = s
            now += dt
            rng = np.random.default_rng(seed)
            ranges = np.where(rng.random((len(robots), 360)) < 0.3, rng.uniform(0.05, 3.6, (len(robots), 360)), 0.0)
            pair.scan(robots, ranges, now + skew, now)
        else:
            _, entries, skew, dt = s
            now += dt
            r, x, y, th = (list(c) for c in zip(*entries))
            pair.odom(r, x, y, th, now + skew, now)


@settings(deadline=None)
@given(st.lists(step, max_size=40), st.booleans(), st.booleans())
def test_any_inputs_give_the_same_decisions(steps, predict, compiled):
    play(Pair(load_world("field", robots=4), predict, compiled), steps)


def neighbours(poses: np.ndarray) -> np.ndarray:
    """A crude scan of each robot: the beam nearest the bearing of each other robot reads the
    distance to it, less its radius."""
    ranges = np.zeros((len(poses), 360))
    for i, (x, y, th) in enumerate(poses):
        for j, (u, w, _) in enumerate(poses):
            if i != j:
                beam = round(np.degrees(np.arctan2(w - y, u - x) - th)) % 360
                ranges[i, beam] = np.hypot(u - x, w - y) - 0.105
    return ranges


@pytest.mark.parametrize("predict, compiled", [(False, False), (True, False), (False, True)])
def test_a_drive_to_the_goal_gives_the_same_commands_all_the_way(predict, compiled):
    """Robots that follow their own commands (unicycle steps) through two cohesion steps to the
    goal; with ``predict``, their odometry arrives 0.3 s late and each steers from the pose it
    predicts from the commands it sent; with ``compiled``, the kernel judges its points as a
    crowd's are (`hsi.swarm.judge`)."""
    cfg = load_world("field", robots=9)
    pair = Pair(cfg, predict, compiled)
    poses = np.array([[a.start_x, a.path_y, 0.0] for a in pair.agents])  # (on the start line: waypoint 0)
    pair.gesture("Peace", 0.0)
    plan = {30: ("Palm", "Fist", "C", "Peace"), 120: ("Palm", "Fist", "L", "Peace")}
    lag = 0.3 if predict else 0.0
    for k in range(1, 1200):
        now = k * 0.1
        for g in plan.get(k, ()):
            pair.gesture(g, now)
        if k % 2 == 1:  # the scanner at 5 Hz: one robot's neighbours within reach (the others, as points)
            pair.scan(list(range(9)), neighbours(poses), now - lag, now)
        answers = pair.odom(list(range(9)), poses[:, 0].tolist(), poses[:, 1].tolist(), poses[:, 2].tolist(), now - lag, now)
        v, w = np.array([answers[r][0] for r in range(9)]).T  # (every pose here is plausible)
        poses[:, 0] += v * np.cos(poses[:, 2]) * 0.1
        poses[:, 1] += v * np.sin(poses[:, 2]) * 0.1
        poses[:, 2] += w * 0.1
        if pair.kernel.done.all():
            break
    assert pair.kernel.done.all() and all(a.done for a in pair.agents)
    assert pair.kernel.cohesion_step.tolist() == [0] * 9  # closer, then farther again


# -- the parts -------------------------------------------------------------------------------


def test_hypot_exact_is_math_hypot_where_it_matters():
    """Where numpy's hypot and math.hypot differ (by an ulp), a bound lying on the exact value
    is compared as math.hypot would: the entry is recomputed. Far from the bound numpy's value
    is kept (only entries near it cost a Python call)."""
    import math

    rng = np.random.default_rng(0)
    dx, dy = rng.normal(size=200_000), rng.normal(size=200_000)
    exact = np.array([math.hypot(a, b) for a, b in zip(dx, dy)])
    fast = np.hypot(dx, dy)
    differ = np.flatnonzero(fast != exact)
    assert differ.size > 0  # else this machine's numpy cannot show the ulp this guards against
    d, e = dx[differ], dy[differ]
    bound = exact[differ]  # a comparison bound exactly on the true distance
    got = hypot_exact(d, e, bound)
    assert (got == bound).all()  # bit for bit math.hypot where it lies within 1e-9 of the bound
    assert ((got <= bound) == np.array([math.hypot(a, b) <= c for a, b, c in zip(d, e, bound)])).all()
    assert not ((fast[differ] <= bound) == (got <= bound)).all()  # numpy alone decides some of them otherwise
    far = hypot_exact(d, e, bound + 1.0)
    assert (far == fast[differ]).all()  # away from the bound: numpy's value, not recomputed


def test_by_occurrence_keeps_each_robots_order():
    groups = by_occurrence(np.array([3, 1, 3, 3, 1, 0]))
    assert [g.tolist() for g in groups] == [[0, 1, 5], [2, 4], [3]]


def test_a_core_refuses_robots_that_do_not_share_its_parameters():
    cfg = load_world("testbed3")
    params = [AgentParams.from_world(cfg, i) for i in range(3)]
    with pytest.raises(ValueError, match="share"):
        SwarmCore([params[0], params[1].model_copy(update={"y_offset": 0.2})])
    with pytest.raises(ValueError, match="share"):
        SwarmCore([params[0], predicting(params[1])])
    with pytest.raises(ValueError, match="twice"):
        SwarmCore([params[0], params[0]])
    with pytest.raises(ValueError, match="at least one"):
        SwarmCore([])


def test_a_rule_changed_in_its_one_place_changes_both_paths(monkeypatch):
    """The cohesion step is written once (`cohesion.next_spacing`): a different rule there is
    what a robot's own process and the kernel both do."""
    from hsi.swarm import cohesion

    rule = cohesion.next_spacing
    monkeypatch.setattr(cohesion, "next_spacing", lambda s, action, off, lo, hi, xp: rule(s, action, 2 * off, lo, hi, xp))
    cfg = load_world("field", robots=9)
    pair = Pair(cfg)
    before = [a.spacing for a in pair.agents]
    for g in ("Fist", "L"):
        pair.gesture(g, 1.0)  # (each agent and the kernel compared after every step)
    p = AgentParams.from_world(cfg, 0)
    assert all(s + 2 * p.y_offset < p.max_spacing for s in before)  # (not clamped: the step shows)
    assert [a.spacing for a in pair.agents] == [s + 2 * p.y_offset for s in before]
    assert pair.kernel.spacing.tolist() == [a.spacing for a in pair.agents]


async def test_a_predicting_swarm_runs_the_same_run_on_both_paths():
    """``predict_latency`` (the slow-network profile) is no longer the agents' alone: the kernel
    takes it, and a whole run with it gives the same summary robot by robot and in the kernel.
    (On the simulated clock odometry arrives at its stamp, so the predicted pose is the pose
    itself; the prediction over late odometry is compared above, in the drive and the hostile
    inputs.)"""
    cfg = load_world("testbed3")
    cfg = cfg.model_copy(update={"robot": cfg.robot.model_copy(update={"predict_latency": True})})
    runs = [await run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), agents=agents))
            for agents in ("coroutine", "vector")]
    differ = {k for k in runs[0].keys() | runs[1].keys() if runs[0].get(k) != runs[1].get(k)}
    assert differ <= {"agents", "delivered_messages", "wall_time_s", "out"}, differ
    assert runs[0]["success"]
