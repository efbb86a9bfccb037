"""One report of a run (`hsi.report`): the fold, message by message, on messages made here; and
real runs whose live summary, whose recording (``hsi replay``) and the console fed that recording
give the same figures, bit for bit. Then the goal a run is judged by (`hsi.swarm.goal`) on real
runs: plaza's own turning plan succeeds; robots that do not follow the turn fail."""

import asyncio
import json
import math

import numpy as np
import pytest

from hsi.config import TransportConfig, load_grammar, load_world, with_grammar, with_perception
from hsi.console.recording import read_recording, summarise_recording
from hsi.console.replay import feed
from hsi.console.state import SwarmView
from hsi.messages import Decision, GestureEvent, HandShown, Mode, Override, RobotState, WorldStatus
from hsi.nodes.run import RunOptions, run
from hsi.nodes.status import who_decided
from hsi.report import Held, RunReport, Setup, applied_sequences, sequence_majority
from hsi.swarm.consensus import digest
from hsi.swarm.goal import PlannedGoal

EXTENDED = load_grammar("extended")


def event(gesture, t, seq, source="op"):
    return GestureEvent(gesture=gesture, stamp=t, seq=seq, source=source)


def state(robot, t, decided, applied=None, *, mode=Mode.MOVING, cause="Peace", step=0, **kw):
    applied = applied if applied is not None else ["Peace"] * decided
    return RobotState(robot=robot, stamp=t, mode=mode, cohesion_step=step, spacing=0.6, waypoint=0, x=0, y=0, cause=cause,
                      decided=decided, sequence=digest(applied[:decided]), last_decision=applied[decided - 1] if decided else None,
                      **kw)


class Told:
    """A goal that notes what the report tells it."""

    def __init__(self):
        self.commands, self.overrides, self.done_robots = [], [], {}

    def follow(self, commands, overrides):
        self.commands, self.overrides = list(commands), list(overrides)

    def done(self, robot, applied):
        self.done_robots[robot] = applied

    def reached(self, poses):
        return np.zeros(len(poses), bool)

    def describe(self):
        return {"kind": "told"}


# -- the fold -------------------------------------------------------------------------------
def test_gestures_once_each_and_the_estop_is_no_gesture():
    r = RunReport()
    for e in (event("Peace", 0.0, 0), event("Palm", 1.0, 1), event("Palm", 1.0, 1), event("Peace", 2.0, 0, "console-1")):
        r.feed("hsi/gesture", e)
    r.feed("hsi/estop", Override(stamp=3.0, seq=0, source="console-1"))
    for repeat in range(3):  # the console sends each Resume three times: one Resume
        r.feed("hsi/resume", Override(stamp=4.0, seq=0, source="console-1"))
    r.feed("hsi/estop", event("Palm", 5.0, 1, "script"))  # an e-stop in the old shape still stops
    assert r.gestures == ["Peace", "Palm", "Peace"] and r.overrides == [(3.0, "stop"), (4.0, "resume"), (5.0, "stop")]
    assert r.figures()["gesture_events"] == 3


def test_the_goal_follows_a_resume_as_the_robots_do(tmp_path):
    """Stopped at 1 s by the console, resumed by it at 2 s (no gesture), turned left at 3 s:
    the goal a run is judged by is the turned one. Without the Resume the swarm stands still
    and the turn moves nothing."""
    plaza = with_grammar(load_world("plaza"), load_grammar("extended"))
    told = [(0.0, "Peace"), (3.0, "Ok"), (3.5, "L")]
    resumed, held = PlannedGoal(plaza), PlannedGoal(plaza)
    resumed.follow(told, [(1.0, "stop"), (2.0, "resume")])
    held.follow(told, [(1.0, "stop")])
    start = PlannedGoal(plaza).describe()
    assert resumed.describe()["heading_deg"] != pytest.approx(start["heading_deg"])
    assert held.describe()["through"] != pytest.approx(resumed.describe()["through"])


def test_each_robots_sequence_from_its_latest_state_and_the_events():
    r = RunReport(Setup(robots=4))
    plan = ["Peace", "Palm", "Fist", "C"]
    for k, g in enumerate(plan):
        r.feed("hsi/gesture", event(g, k, k))
    r.feed("hsi/robot/0/state", state(0, 4.0, 4, plan))
    r.feed("hsi/robot/1/state", state(1, 4.0, 4, plan))
    r.feed("hsi/robot/2/state", state(2, 4.0, 2, ["Peace", "L"]))  # other commands than the operator's
    # robot 3 says nothing
    f = r.figures()
    assert f["applied_sequences"] == [{"robots": "0-1", "sequence": plan},
                                      {"robots": "2", "sequence": None, "other": f"digest {digest(['Peace', 'L'])}"}]
    assert f["sequences_agree"] is None and f["unknown_sequences"] == "3"
    r.answered({3: state(3, 5.0, 4, plan)})  # asked at the end: robot 3 applied all four
    assert r.figures()["applied_sequences"][0] == {"robots": "0-1,3", "sequence": plan}


def test_decisions_on_another_robots_key_are_nobodys_and_the_latency_runs_from_the_hand():
    r = RunReport(Setup(robots=2))
    r.feed("hsi/operator/hand", HandShown(stamp=0.5, gesture="Peace", x=0, y=0, facing=0))
    r.feed("hsi/operator/hand", HandShown(stamp=0.7, gesture="Peace", x=0, y=0, facing=0))  # no change: no onset
    for robot, t in ((0, 1.1), (1, 1.4)):
        r.feed(f"hsi/robot/{robot}/decision", Decision(robot=robot, stamp=t, height=0, gesture="Peace", seen=1.0))
    r.feed("hsi/robot/0/decision", Decision(robot=1, stamp=1.2, height=1, gesture="L", seen=1.0))  # not robot 0's key
    f = r.figures()
    assert f["applied_sequences"] == [{"robots": "0-1", "sequence": ["Peace"]}] and f["sequences_agree"]
    assert f["decision_latency_s"] == {"median": 0.9, "max": 0.9}  # 1.4 (the last robot) - 0.5 (the hand's first frame)


def test_the_outcome_is_the_worlds_latest_status():
    r = RunReport()
    assert "success" not in r.figures()
    r.feed("hsi/world/status", WorldStatus(stamp=1.0, sim_time_s=1.0, collisions=0, reached=[True, False], min_clearance=0.2))
    r.feed("hsi/world/status", WorldStatus(stamp=2.0, sim_time_s=2.0, collisions=1, robot_wall=1, reached=[True, True],
                                           min_clearance=0.123456, final=True))
    f = r.figures()
    assert (f["success"], f["reached"], f["collisions"], f["min_clearance_m"], f["sim_time_s"], f["ended"]) == \
        (False, [True, True], 1, 0.1235, 2.0, True)


def test_the_goal_is_told_the_commands_at_the_times_the_robots_applied_them():
    """The operator's event's stamp until a robot's state, changed with the command, says when it
    applied it; a command no robot's state changed with keeps the event's stamp; the e-stops."""
    told = Told()
    r = RunReport(Setup(robots=2), goal=told)
    r.feed("hsi/gesture", event("Peace", 0.0, 0))
    assert told.commands == [(0.0, "Peace")]
    r.feed("hsi/robot/1/state", state(1, 0.1, 1))
    r.feed("hsi/robot/0/state", state(0, 0.2, 1))
    assert told.commands == [(0.1, "Peace")]  # the first robot's time
    plan = ["Peace", "Ok", "L"]
    r.feed("hsi/gesture", event("Ok", 1.0, 1))
    r.feed("hsi/gesture", event("L", 2.0, 2))
    r.feed("hsi/robot/0/state", state(0, 2.1, 3, plan, cause="L"))  # its state did not change with Ok (say)
    assert told.commands == [(0.1, "Peace"), (1.0, "Ok"), (2.1, "L")]
    r.feed("hsi/estop", event("Palm", 3.0, 0, "console-1"))
    r.feed("hsi/robot/0/state", state(0, 9.0, 3, plan, mode=Mode.DONE, cause="goal"))
    assert told.overrides == [(3.0, "stop")] and told.done_robots == {0: 3}
    assert told.commands[-1] == (2.1, "L")  # (a state for another reason says nothing of when)


def test_a_state_heard_before_the_operators_event_names_its_command():
    told = Told()
    r = RunReport(Setup(robots=1), goal=told)
    r.feed("hsi/robot/0/state", state(0, 0.1, 1, ["Peace"]))  # (the recorder heard the robot first)
    r.feed("hsi/robot/0/state", state(0, 1.1, 2, ["Peace", "Palm"], cause="Palm"))
    assert told.commands == [(0.1, "Peace"), (1.1, "Palm")]  # its last decision, at its stamp
    r.feed("hsi/gesture", event("Peace", 0.0, 0))
    assert told.commands == [(0.1, "Peace"), (1.1, "Palm")]  # the event agrees


def test_who_holds_the_majority_is_one_rule_for_status_and_the_console():
    """Two robots hold A (5 commands), three hold B, C and D (6 each): A is the digest most robots
    hold. (The console used to take the most common count first, 6, and find no majority there.)"""
    sequences = {0: ("A", 5), 1: ("A", 5), 2: ("B", 6), 3: ("C", 6), 4: ("D", 6)}
    view = SwarmView()
    states = {}
    for robot, (d, n) in sequences.items():
        st = RobotState(robot=robot, stamp=1.0, mode=Mode.MOVING, cohesion_step=0, spacing=0.6, waypoint=0, x=0, y=0,
                        decided=n, sequence=d)
        view.feed(f"hsi/robot/{robot}/state", st)
        states[robot] = st.model_dump(mode="json")
    assert who_decided(states)["majority"] == view.majority() == sequence_majority(states) == {"sequence": "A", "decided": 5}
    assert sequence_majority({r: st for r, st in states.items() if r in (0, 2)})["sequence"] is None  # A, B: a tie
    held = Held()
    for robot, value in enumerate("AABB"):
        held.set(robot, value)
    assert held.majority() is None  # a tie
    held.set(3, "A")  # robot 3 moves over
    assert held.majority() == "A" and held.counts == {"A": 3, "B": 1}


def test_groups_of_robots_with_the_same_sequence_biggest_first_lowest_id_first_on_a_tie():
    """(Robots that said nothing are in no group.)"""
    assert applied_sequences({0: ["Peace"], 1: ["Peace", "L"], 2: ["Peace"], 3: ["Peace"], 4: None, 5: ["Peace", "L"]}) == [
        {"robots": "0,2-3", "sequence": ["Peace"]}, {"robots": "1,5", "sequence": ["Peace", "L"]}]
    assert applied_sequences({0: ["Peace"], 1: ["Peace", "L"]}) == [
        {"robots": "0", "sequence": ["Peace"]}, {"robots": "1", "sequence": ["Peace", "L"]}]  # a tie: robot 0's first


# -- one report: the live run, its recording, the console -----------------------------------------------------
def replayed_into_the_console(path):
    """A console fed ``path`` as ``hsi replay --console`` plays it (the map first, then every record)."""
    from hsi.console.server import Console

    console = Console()
    records = read_recording(path)
    feed(console, [r for r in records if r.topic == "/hsi/world/config"])
    feed(console, records)
    return console.view


@pytest.mark.slow
@pytest.mark.parametrize("decisions, plan", [(True, None), (False, "0:Peace;0.3:Palm,Fist,C,Peace")],
                         ids=["decisions on the bus", "states only"])
def test_the_live_summary_the_recording_and_the_console_give_the_same_figures(tmp_path, decisions, plan):
    """testbed3 (the safety filter on: interventions; with decisions on the bus: the latency).
    Without decisions the plan ends before any robot is done (a robot that is done publishes no
    state for the commands it then counts, so only the run itself, which asks every robot at
    the end, knows them)."""
    cfg = load_world("testbed3", plan=plan)
    cfg = with_perception(cfg, "central", publish_decisions=True) if decisions else cfg
    live = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), out=tmp_path, video=False)))
    replayed = summarise_recording(tmp_path / "run.mcap")
    view = replayed_into_the_console(tmp_path / "run.mcap")
    console = view.report.figures()
    shared = set(live) & set(replayed)
    assert shared >= {"success", "reached", "collisions", "collisions_by_kind", "min_clearance_m", "sim_time_s", "ended",
                      "gestures", "gesture_events", "robots", "state_messages", "refused_odometry", "safety", "swarm_metrics",
                      "perception", "applied_sequences", "sequences_agree", "decision_latency_s"}
    assert {k: replayed[k] for k in shared} == {k: live[k] for k in shared}
    assert {k: console[k] for k in shared} == {k: live[k] for k in shared}
    assert live["success"] and live["swarm_metrics"]["responses"]
    assert (live["decision_latency_s"] is not None) == decisions
    # the console's panel: the last complete tick's metrics, and the latest command's response as the summary has it
    panel = view.snapshot()["metrics"]
    last = live["swarm_metrics"]["responses"][-1]
    assert panel["response"] | {"t": round(panel["response"]["t"], 4)} == last  # (the run's clock starts at 0)
    m = view.report.metrics
    assert panel["spread_m"] == round(m.series["spread_m"][-1], 4) and m.series["t"][-1] == pytest.approx(live["sim_time_s"])


# -- the goal that follows the swarm's commands ------------------------------------------------------
def run_plaza(cfg, tmp_path=None):
    states: dict[int, list[RobotState]] = {}

    async def listen(bus, keys, clock):
        inbox = bus.subscribe({keys.state("*"): RobotState}, maxsize=1 << 16)
        while True:
            _, st = await inbox.get()
            states.setdefault(st.robot, []).append(st)

    s = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory"), components=(listen,), out=tmp_path,
                                   video=False)))
    return s, states


@pytest.mark.slow
def test_plazas_turning_plan_reaches_the_goal_its_turns_moved():
    """Left at 1 m, right again at 20 s: the plan's back row ends 8 - v0 (t_right - t_left) m
    along x (a turn keeps the leg's remaining length; the leg driven towards +y in between is
    lost), about y = 6 + v0 (t_right - t_left), at the times the robots applied the turns."""
    cfg = with_grammar(load_world("plaza"), EXTENDED)
    s, states = run_plaza(cfg)
    assert s["success"] and all(s["reached"]) and s["collisions"] == 0, s
    assert s["sim_time_s"] < 60  # (the world's old goal line was never reached: the run went to its 240 s limit)
    t_left = min(st.stamp for sts in states.values() for st in sts if st.decided == 3 and st.cause == "L")
    t_right = min(st.stamp for sts in states.values() for st in sts if st.decided == 5 and st.cause == "C")
    v0 = cfg.robot.v0
    g = s["goal"]
    assert g["moved"] and g["heading_deg"] == 0.0
    assert g["through"][0] == pytest.approx(8.0 - v0 * (t_right - t_left), abs=1e-3)
    assert g["centre"][1] == pytest.approx(6.0 + v0 * (t_right - t_left), abs=1e-3)


@pytest.mark.slow
def test_robots_that_do_not_follow_the_turn_have_not_reached_the_goal(tmp_path):
    """The negative control, on real poses: with the paper's grammar the plaza's robots take no
    turn and drive on to the old goal line (a success by that grammar: no command moved its
    goal). Judged by the goal the same commands, at the same times, make with the extended
    grammar (the turns taken), not one of them is there."""
    paper = load_world("plaza")
    s, _ = run_plaza(paper, tmp_path)
    assert s["success"] and not s["goal"]["moved"]
    report = RunReport(Setup.from_map({"robots": 9}), goal=PlannedGoal(with_grammar(paper, EXTENDED)))
    final: dict[int, tuple[float, float, float]] = {}
    for rec in read_recording(tmp_path / "run.mcap"):
        key = rec.topic.removeprefix("/")
        if key.endswith("/odom"):
            o = json.loads(rec.data)
            final[o["robot"]] = (o["x"], o["y"], o["theta"])
        elif key in ("hsi/gesture",) or key.endswith("/state"):
            report.feed(key, (GestureEvent if key == "hsi/gesture" else RobotState).model_validate_json(rec.data))
    poses = np.array([final[i] for i in range(9)])
    assert (poses[:, 0] >= paper.swarm.goal_x - paper.goal_tolerance).all()  # on the old goal line, all of them
    assert report.goal.describe()["moved"] and [c[1] for c in report.swarm_commands()] == ["Peace", "Ok", "L", "Ok", "C"]
    assert not report.reached(poses).any()
    assert math.isclose(report.goal.describe()["heading_deg"], 0.0)


@pytest.mark.slow
def test_a_world_whose_robots_run_another_grammar_judges_them_by_the_turn_they_did_not_take(tmp_path):
    """The negative control as a deployment: the world and the operator run the extended grammar,
    three robot processes the paper's (no secure profile: nobody checks). Ok L turns the plan left
    at 1 m; the robots drive on to the old goal line, where the world's old rule would have
    called them there; the world, judging by the turned plan, says not one of them is."""
    from hsi.transport.zenoh_bus import free_port
    from tests.processes import hsi_processes

    text = (load_world.__globals__["world_path"]("plaza")).read_text()
    for old, new in (('count = 9', 'count = 3'), ('formation = "grid"', 'formation = "line"'),
                     ('plan = "0:Peace;1:Ok,L;@20:Ok,C"', 'plan = "0:Peace;1:Ok,L"'), ("time_limit_s = 240.0", "time_limit_s = 25.0"),
                     ("goal_x = 8.0", "goal_x = 5.5")):  # (the old goal line 2.5 m ahead: a short run)
        assert old in text
        text = text.replace(old, new)
    world_file = tmp_path / "plaza3.toml"
    world_file.write_text(text)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    w = ("--world", str(world_file))
    with hsi_processes(grace_s=5.0) as start:
        world = start("world", *w, "--listen", endpoint, "--json", "--grammar", "extended")
        for i in range(3):
            start("robot", "--id", str(i), *w, "--connect", endpoint, "--grammar", "paper")
        start("operator", *w, "--connect", endpoint, "--grammar", "extended")
        out, err = world.communicate(timeout=180)
    assert world.returncode == 0, err
    s = json.loads(out.strip().splitlines()[-1])
    assert s["gestures"] == ["Peace", "Ok", "L"] and s["goal"]["moved"] and s["goal"]["heading_deg"] == 90.0
    assert not s["success"] and not any(s["reached"]) and s["sim_time_s"] == pytest.approx(25.0, abs=0.2)
    assert s["applied_sequences"] == [{"robots": "0-2", "sequence": ["Peace", "Ok", "L"]}]  # (Ok and L: no rule of theirs)
    assert s["path_length_m"] == pytest.approx(5.5 - 3.0, abs=0.1)  # they drove on, 2.5 m along x, to the old goal line
