"""The console's pure parts: the swarm view it draws, and the replay's player."""

import pytest

from hsi.console.recording import Recorded
from hsi.console.replay import Player
from hsi.console.state import SwarmView
from hsi.messages import GestureEvent, Mode, Odom, RobotState, WorldStatus
from hsi.transport.base import Presence


def state(robot, mode, step=0, stamp=1.0, expires=None):
    return RobotState(robot=robot, stamp=stamp, mode=mode, cohesion_step=step, spacing=0.6, waypoint=0, x=0, y=0,
                      expires=expires)


def test_a_robot_that_disagrees_stands_out():
    v = SwarmView()
    for i, (mode, step) in enumerate([(Mode.MOVING, 1), (Mode.MOVING, 1), (Mode.STOPPED, 1), (Mode.MOVING, 0)]):
        v.feed(f"hsi/robot/{i}/state", state(i, mode, step))
    assert v.disagreeing() == [2, 3]
    snap = v.snapshot()
    assert [r["disagrees"] for r in snap["robots"]] == [False, False, True, True]


def test_done_robots_agree_with_anyone_and_two_agreeing_robots_do_not_stand_out():
    v = SwarmView()
    v.feed("hsi/robot/0/state", state(0, Mode.DONE, 1))
    v.feed("hsi/robot/1/state", state(1, Mode.MOVING, 0))
    v.feed("hsi/robot/2/state", state(2, Mode.MOVING, 0))
    assert v.disagreeing() == []


def test_gestures_are_kept_once_each_in_arrival_order():
    v = SwarmView()
    for seq, g in [(0, "Peace"), (1, "Palm"), (1, "Palm"), (0, "Peace")]:
        v.feed("hsi/gesture", GestureEvent(gesture=g, stamp=seq, seq=seq, source="op"))
    v.feed("hsi/gesture", GestureEvent(gesture="Palm", stamp=5, seq=0, source="console-1"))
    assert [g["gesture"] for g in v.snapshot()["gestures"]] == ["Peace", "Palm", "Palm"]
    assert v.counts["gesture"] == 5


def test_armed_seconds_left_count_on_the_runs_clock():
    v = SwarmView()
    v.feed("hsi/robot/0/state", state(0, Mode.ARMED, stamp=10.0, expires=15.0))
    v.feed("hsi/robot/0/odom", Odom(robot=0, stamp=12.5, x=1, y=1, theta=0))
    assert v.t == 12.5
    assert v.snapshot()["robots"][0]["armed_left_s"] == 2.5


def test_collisions_presence_and_status():
    v = SwarmView()
    v.feed("hsi/world/status", WorldStatus(stamp=1, sim_time_s=1, collisions=1, robot_wall=1, new_collisions=[(1.4, 0.7)]))
    v.feed("hsi/world/status", WorldStatus(stamp=2, sim_time_s=2, collisions=1, robot_wall=1))
    v.feed("hsi/alive/robot/3", Presence(key="hsi/alive/robot/3", alive=True))
    v.feed("hsi/alive/world", Presence(key="hsi/alive/world", alive=True))
    v.feed("hsi/alive/world", Presence(key="hsi/alive/world", alive=False))
    snap = v.snapshot()
    assert snap["collisions"] == [{"t": 1, "x": 1.4, "y": 0.7}]
    assert snap["presence"] == {"robot/3": True, "world": False}
    assert snap["status"]["collisions"] == 1


def records(times):
    return [Recorded("/hsi/x", t, b"{}") for t in times]


def test_player_plays_at_its_speed_pauses_and_seeks():
    p = Player(records([10.0, 10.5, 11.0, 12.0, 14.0]), speed=2.0)
    assert [r.t for r in p.advance(0.25)] == [10.0, 10.5]  # 0.5 s of recording in 0.25 s
    p.control({"type": "pause"})
    assert p.advance(5.0) == []
    p.control({"type": "play"})
    p.control({"type": "speed", "value": 1.0})
    assert [r.t for r in p.advance(0.6)] == [11.0]
    assert p.control({"type": "seek", "t": 12.0})
    assert [r.t for r in p.seek(12.0)] == [10.0, 10.5, 11.0, 12.0]
    assert [r.t for r in p.advance(100)] == [14.0] and p.done
    assert p.position()["t"] == 14.0


def test_player_refuses_nonsense():
    with pytest.raises(ValueError):
        Player(records([0.0]), speed=0)
    p = Player(records([0.0, 1.0]))
    p.control({"type": "speed", "value": "fast"})
    p.control({"type": "speed", "value": -1})
    assert p.speed == 1.0
    assert not p.control({"type": "seek", "t": "later"})
    assert [r.t for r in p.seek(-5)] == [0.0]  # clamped to the start


# -- issue 19: the active grammar, robots of another, the sequences an armed robot can complete --
def test_the_console_shows_its_grammar_flags_another_and_what_an_armed_robot_can_still_complete():
    from hsi.config import load_grammar

    extended, paper = load_grammar("extended"), load_grammar()
    v = SwarmView(grammar=extended)
    for i in range(3):
        st = state(i, Mode.ARMED if i == 0 else Mode.STOPPED).model_copy(update={"grammar": extended.digest})
        v.feed(f"hsi/robot/{i}/state", st.model_copy(update={"armed": ["Ok"]}) if i == 0 else st)
    v.feed("hsi/robot/3/state", state(3, Mode.ARMED).model_copy(update={"grammar": paper.digest, "armed": ["Fist"]}))
    snap = v.snapshot()
    g = snap["grammar"]
    assert g["given"] and g["digest"] == extended.digest and g["name"] == extended.name
    assert (g["stop"], g["resume"]) == ("Palm", "Peace") and len(g["rules"]) == len(extended.rules)
    assert {"sequence": ["Fist", "C"], "behaviour": "cohesion", "when": "stopped", "args": {"direction": "closer"}} in g["rules"]
    assert g["another"] == [3] and g["held"] == {extended.digest: 3, paper.digest: 1}
    assert [r["another_grammar"] for r in snap["robots"]] == [False, False, False, True]
    opened = snap["robots"][0]["open"]
    assert sorted(tuple(r["sequence"]) for r in opened) == sorted(r.sequence for r in extended.open_after(("Ok",)))
    assert all(r["sequence"][0] == "Ok" and r["next"] == r["sequence"][1:] for r in opened) and opened
    assert snap["robots"][1]["open"] is None  # nothing begun
    assert snap["robots"][3]["open"] is None  # another grammar: the console cannot say what its Fist opens


def test_without_a_grammar_the_console_takes_the_robots_majority_and_knows_no_rules():
    v = SwarmView()
    for i, digest in enumerate(["aaaa", "aaaa", "bbbb"]):
        v.feed(f"hsi/robot/{i}/state", state(i, Mode.ARMED).model_copy(update={"grammar": digest, "armed": ["Fist"]}))
    g = v.snapshot()["grammar"]
    assert (g["given"], g["digest"], g["rules"], g["another"]) == (False, "aaaa", None, [2])
    assert all(r["open"] is None for r in v.snapshot()["robots"])
    tie = SwarmView()
    for i, digest in enumerate(["aaaa", "bbbb"]):
        tie.feed(f"hsi/robot/{i}/state", state(i, Mode.STOPPED).model_copy(update={"grammar": digest}))
    assert tie.snapshot()["grammar"]["digest"] is None and tie.snapshot()["grammar"]["another"] == []


# -- the metrics panel: the swarm metrics now, from the poses and states the view holds ----------
def test_the_metrics_panel_shows_the_swarm_metrics_now_and_the_latest_commands_response():
    import math

    v = SwarmView()
    v.map = {"robots": 3, "formation": {"shape": "line", "columns": None, "spacing": 0.6, "row_pitch": 0.6, "v0": 0.2}}
    assert v.snapshot()["metrics"]["spread_m"] is None
    for i in range(3):
        v.feed(f"hsi/robot/{i}/state", RobotState(robot=i, stamp=0.0, mode=Mode.STOPPED, cohesion_step=0, spacing=0.6,
                                                  waypoint=0, x=0, y=0))
    # the line turned by 90 degrees (travelling along +y), in its turned slots: robot i at x = -(i - 1) * 0.6
    for i in range(3):
        v.feed(f"hsi/robot/{i}/state", RobotState(robot=i, stamp=0.01, mode=Mode.STOPPED, cohesion_step=0, spacing=0.6,
                                                  waypoint=0, x=0, y=0, heading=math.pi / 2, slot=i))
    v.feed("hsi/gesture", GestureEvent(gesture="Peace", stamp=0.05, seq=0, source="op"))
    for i in range(3):  # every robot acts on Peace
        v.feed(f"hsi/robot/{i}/state", RobotState(robot=i, stamp=0.06, mode=Mode.MOVING, cohesion_step=0, spacing=0.6,
                                                  waypoint=0, x=0, y=0, heading=math.pi / 2, slot=i, cause="Peace"))
    for k in range(4):  # ticks 0.1 s apart, the swarm standing still, then driving at 0.2 m/s along +y
        y = 0.0 if k < 2 else 0.02 * (k - 1)
        for i in range(3):
            v.feed(f"hsi/robot/{i}/odom", Odom(robot=i, stamp=k * 0.1, x=-(i - 1) * 0.6, y=y, theta=math.pi / 2))
    m = v.snapshot()["metrics"]
    assert m["robots"] == 3
    assert m["spread_m"] == pytest.approx(0.4) and m["polarization"] == pytest.approx(1.0)
    assert m["formation_error_m"] == pytest.approx(0.0, abs=1e-9)  # held turned: in formation
    assert m["centroid_speed_mps"] == pytest.approx(0.2)  # between the last two complete ticks (0.1 and 0.2)
    r = m["response"]
    assert (r["gesture"], r["robots"], r["metric"]) == ("Peace", 3, "centroid_speed_mps")
    assert r["response_s"] == pytest.approx(0.15)  # the tick at 0.2 reached v0 * 3/3, 0.15 s after the command
