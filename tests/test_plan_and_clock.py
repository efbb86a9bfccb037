import asyncio

import numpy as np
import pytest

from hsi.clock import SimClock
from hsi.operator.plan import PlanError, PlanStep, format_plan, parse_plan
from hsi.operator.scripted import GestureSchedule
from tests.waiting import stopped


def test_parse_a_plan():
    steps = parse_plan("0:Peace; 0.3:palm,FIST,c,Peace ;1.3:Palm,Fist,L,Peace;")
    assert steps == [
        PlanStep(0.0, ("Peace",)),
        PlanStep(0.3, ("Palm", "Fist", "C", "Peace")),
        PlanStep(1.3, ("Palm", "Fist", "L", "Peace")),
    ]
    assert parse_plan(format_plan(steps)) == steps


@pytest.mark.parametrize("text", ["", ";", "Peace", "0:", "0:Peace,,Palm", "-1:Peace", "nan:Peace", "inf:Peace", "0:None", "2:Peace;1:Palm"])
def test_bad_plans_are_refused(text):
    with pytest.raises(PlanError):
        parse_plan(text)


def test_the_hand_holds_each_gesture_then_drops():
    hand = GestureSchedule(hold_s=1.0, gap_s=0.5)
    hand.show(("Palm", "Fist"))
    seen = [hand.at(t / 10) for t in range(0, 40)]
    assert seen[:10] == ["Palm"] * 10
    assert seen[10:15] == ["None"] * 5
    assert seen[15:25] == ["Fist"] * 10
    assert set(seen[25:]) == {"None"} and not hand.busy


async def test_sim_clock_lets_woken_tasks_finish_before_time_moves_on():
    clock, log = SimClock(), []

    async def ticker(name, period):
        t = 0.0
        while True:
            t += period
            await clock.sleep_until(t)
            log.append((name, t, clock.now()))

    tasks = [asyncio.create_task(ticker("a", 0.25)), asyncio.create_task(ticker("b", 0.1))]
    await asyncio.sleep(0)
    for k in range(1, 6):
        await clock.advance_to(k * 0.1)
        # everything due by now has run, and nothing later
        assert max(t for _, t, _ in log) <= k * 0.1 + 1e-9
        assert [t for n, t, _ in log if n == "b"][-1] == pytest.approx(k * 0.1)
    assert [round(t, 2) for n, t, _ in log if n == "a"] == [0.25, 0.5]
    await stopped(*tasks)


async def test_sim_clock_does_not_hang_on_a_task_blocked_elsewhere(caplog):
    clock = SimClock(settle_timeout_s=0.2)

    async def blocker():
        await clock.sleep_until(0.1)
        await asyncio.Event().wait()  # never returns to the clock

    task = asyncio.create_task(blocker())
    await asyncio.sleep(0)
    async with asyncio.timeout(2.0):
        with caplog.at_level("WARNING", logger="hsi.clock"):
            await clock.advance_to(0.2)
    assert clock.now() == pytest.approx(0.2)
    assert "still busy" in caplog.text  # the run goes on, but not silently: it is no longer exactly repeatable
    await stopped(task)


def test_a_fuzzed_plan_is_random_gestures_at_random_times_the_same_for_a_seed():
    from hsi.operator.plan import fuzz_plan, is_fuzz

    assert parse_plan("fuzz:7", horizon_s=60) == parse_plan("FUZZ:7", horizon_s=60) == fuzz_plan(7, 60)
    assert fuzz_plan(7, 60) != fuzz_plan(8, 60) and is_fuzz(" fuzz:7") and not is_fuzz("0:Peace")
    steps = [s for seed in range(10) for s in fuzz_plan(seed, 120)]
    assert all(s.timed for s in steps) and steps[0].gestures == ("Peace",) and steps[0].at == 0.0
    shown = {g for s in steps for g in s.gestures}
    assert shown == {"C", "Fist", "L", "Ok", "Palm", "Peace"}  # every gesture of the vocabulary
    assert any(s.gestures.count("C") >= 2 for s in steps) and any(s.gestures == ("L",) for s in steps)  # chains, and lone ones
    for seed in range(10):
        times = [s.at for s in fuzz_plan(seed, 120)]
        assert times == sorted(times) and times[-1] < 120 and len(times) > 10
    assert parse_plan(format_plan(fuzz_plan(3, 60))) == fuzz_plan(3, 60)  # (written out as @T: steps)


def test_a_timed_step_is_read_and_written_back():
    steps = parse_plan("0:Peace;@2.5:Palm;1:Fist")
    assert [(s.at, s.timed) for s in steps] == [(0.0, False), (2.5, True), (1.0, False)]
    assert format_plan(steps) == "0:Peace;@2.5:Palm;1:Fist"


async def test_a_timed_step_fires_at_its_time_whatever_the_robots_did():
    """Palm at 3 s: shown then (recognised after the filter's few frames), though the robots have
    not gone far; they stop and never reach the goal."""
    from hsi.config import TransportConfig, load_world
    from hsi.messages import GestureEvent
    from hsi.nodes.run import RunOptions, run

    heard = []

    async def listen(bus, keys, clock):
        inbox = bus.subscribe({keys.gesture: GestureEvent})
        while True:
            _, e = await inbox.get()
            heard.append((e.gesture, e.stamp))

    cfg = load_world("testbed3", plan="0:Peace;@3:Palm").model_copy(update={"time_limit_s": 15.0})
    s = await run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), components=(listen,)))
    palm = min(t for g, t in heard if g == "Palm")
    assert 3.0 <= palm < 3.5 and s["gestures"] == ["Peace", "Palm"] and not s["success"]


def test_the_operators_sightings_keep_a_dicts_order_and_last_value():
    """The scripted operator's bookkeeping of where robots were first and last seen, in arrays,
    against the dict it replaced: the same travelled distances, in the same order, for batches
    with repeats and out of order, and single sightings between them."""
    import random

    from hsi.operator.scripted import Sightings

    rng = random.Random(4)
    n = 40
    seen, latest, first = Sightings(n), {}, {}
    for _ in range(200):
        if rng.random() < 0.5:
            ids = [rng.randrange(n) for _ in range(rng.randrange(1, 12))]
            xs = [rng.uniform(-5, 5) for _ in ids]
            seen.add(np.array(ids), np.array(xs))
        else:
            ids, xs = [rng.randrange(n)], [rng.uniform(-5, 5)]
            seen.add_one(ids[0], xs[0])
        for r, x in zip(ids, xs):
            latest[r] = x
            first.setdefault(r, x)
        assert seen.count == len(latest)
        assert seen.travelled() == [latest[i] - first[i] for i in latest]
    assert seen.count == n
