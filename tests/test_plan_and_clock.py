import asyncio

import pytest

from hsi.clock import SimClock
from hsi.operator.plan import PlanError, PlanStep, format_plan, parse_plan
from hsi.operator.scripted import Hand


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
    hand = Hand(hold_s=1.0, gap_s=0.5)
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
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)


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
    task.cancel()
    await asyncio.gather(task, return_exceptions=True)
