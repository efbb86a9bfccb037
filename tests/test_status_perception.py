"""``hsi status`` says who decided what (issue 18): per robot its perception, applied commands,
last decision, sequence digest, own sighting and fault; robots whose digest differs from the
majority's are flagged."""

import asyncio
import json

import pytest

from hsi.config import TransportConfig
from hsi.messages import Mode, Override, RobotState
from hsi.nodes.status import status_lines, status_node, who_decided
from hsi.swarm.override_log import OverrideLog
from hsi.transport import Keys
from hsi.transport.zenoh_bus import ZenohBus, free_port, zenoh_config
from tests.processes import hsi_processes, status_when
from tests.waiting import stopped, wait_for

K = Keys()


def state(robot, decided, sequence, *, vote=None, faulty="", last="Peace", perception="onboard"):
    return RobotState(robot=robot, stamp=1.0, mode=Mode.MOVING, cohesion_step=0, spacing=0.6, waypoint=0, x=0.5, y=0.5 * robot,
                      cause="Peace", perception=perception, decided=decided, sequence=sequence, vote=vote, faulty=faulty,
                      last_decision=last if decided else None)


def states(*rows):
    return {s.robot: s.model_dump(mode="json") for s in rows}


def test_a_robot_with_another_sequence_and_one_behind_disagree_with_the_majority():
    d = who_decided(states(state(0, 5, "aaaa", vote="Palm"), state(1, 5, "aaaa", faulty="stuck", vote="Fist"),
                           state(2, 5, "bbbb"), state(3, 3, "cccc", last="Fist")))
    assert d["majority"] == {"sequence": "aaaa", "decided": 5}
    assert d["disagree"] == [2, 3]
    assert (d["robots"][2]["why"], d["robots"][3]["why"]) == ("another sequence", "behind")
    assert d["robots"][1] == {"perception": "onboard", "decided": 5, "last_decision": "Peace", "sequence": "aaaa", "vote": "Fist",
                              "faulty": "stuck", "disagrees": False, "why": "", "grammar": "", "another_grammar": False}
    assert d["robots"][3]["last_decision"] == "Fist"


def test_a_tie_has_no_majority_and_flags_nobody():
    d = who_decided(states(state(0, 2, "aaaa"), state(1, 2, "bbbb")))
    assert d["majority"]["sequence"] is None and d["disagree"] == []
    assert not any(p["disagrees"] for p in d["robots"].values())


def test_the_lines_a_person_reads():
    report = {"alive": ["robot/0", "robot/1", "robot/2"], "gestures": [], "denied": None,
              "states": states(state(0, 5, "aaaa", vote="Palm"), state(1, 5, "aaaa", faulty="liar"), state(2, 4, "dddd"))}
    report = json.loads(json.dumps(report | {"decided": who_decided(report["states"])}))  # as `hsi status --json` prints it
    lines = status_lines(report)
    assert "    onboard perception: saw Palm, applied 5 (last Peace), sequence aaaa" in lines
    assert any(line.startswith("    onboard perception: saw -, applied 5") and "faulty (liar)" in line for line in lines)
    assert any("DISAGREES (behind: 4 commands, the majority 5)" in line for line in lines)
    assert lines[-1] == "sequences: the majority holds aaaa (5 commands); robot 2 disagrees"
    central = {"alive": [], "gestures": ["Peace"], "states": states(state(0, 1, "p1", perception="central"))}
    assert "    central perception: applied 1 (last Peace), sequence p1" in status_lines(central)


def test_the_estops_and_resumes_a_person_reads_the_newest_five():
    stops = [{"kind": "stop" if i % 2 == 0 else "resume", "stamp": float(i), "source": "console-ab", "seq": i} for i in range(7)]
    lines = status_lines({"alive": [], "gestures": ["L"], "states": {}, "overrides": stops})
    assert lines[-1] == ("e-stops and Resumes: (2 earlier) e-stop from console-ab at 2.00 s, Resume from console-ab at 3.00 s, "
                         "e-stop from console-ab at 4.00 s, Resume from console-ab at 5.00 s, e-stop from console-ab at 6.00 s")
    assert not any("e-stops" in line for line in status_lines({"alive": [], "gestures": [], "states": {}, "overrides": []}))


async def test_status_asks_every_robot_over_zenoh_and_flags_the_one_that_disagrees():
    """Three robots serve their states (as agents do) on a zenoh router on 127.0.0.1; robot 2's
    sequence is another one of the same length."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = ZenohBus(zenoh_config("router", listen=[endpoint]))
    robots = [ZenohBus(zenoh_config("client", connect=[endpoint])) for _ in range(3)]
    try:
        for i, (bus, digest) in enumerate(zip(robots, ["aaaa", "aaaa", "bbbb"])):
            said = state(i, 5, digest, vote="L", faulty="liar" if i == 2 else "")
            bus.serve(K.state(i), lambda said=said: said.encode())
            bus.declare_presence(K.alive("robot", i))
        # robot 1 heard an e-stop and a Resume, robot 2 the e-stop only: each once in the report
        heard = [("stop", Override(stamp=2.0, seq=0, source="console-ab")), ("resume", Override(stamp=3.0, seq=1, source="console-ab"))]
        robots[1].serve(K.overrides(1), OverrideLog(heard).encode)
        robots[2].serve(K.overrides(2), OverrideLog(heard[:1]).encode)
        report = await status_node(TransportConfig(connect=[endpoint]), duration_s=0.3)
        for _ in range(20):  # (a queryable declared just now may be a moment from the router)
            if len(report["states"]) == 3 and len(report["overrides"]) == 2:
                break
            report = await status_node(TransportConfig(connect=[endpoint]), duration_s=0.3)
        d = report["decided"]
        assert d["disagree"] == [2] and d["robots"][2]["why"] == "another sequence"
        assert d["robots"][0]["vote"] == "L" and d["robots"][2]["faulty"] == "liar"
        assert set(report["alive"]) == {"robot/0", "robot/1", "robot/2"}
        assert [(o["kind"], o["stamp"]) for o in report["overrides"]] == [("stop", 2.0), ("resume", 3.0)]
    finally:
        for bus in (*robots, router):
            await bus.close()


@pytest.mark.slow
@pytest.mark.xdist_group("onboard-deployments")  # real time, every robot its own camera and eyes: one at a time
def test_status_of_an_onboard_swarm_as_separate_processes():
    """World (the simulated cameras), three robots (their own ONNX eyes) and the operator (the
    hand), onboard perception over zenoh: status shows every robot onboard, deciding, agreeing
    (the smoke world: the wiring)."""
    import zenoh

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with hsi_processes(grace_s=5.0) as start:
        start("world", "--world", "smoke", "--listen", endpoint, "--perception", "onboard", "--json")
        for i in range(3):
            start("robot", "--id", str(i), "--world", "smoke", "--connect", endpoint, "--perception", "onboard")
        # the operator once the world's cameras run (they hear the hand from then on): the hand's
        # opening Peace is shown for 1 s and said again once a second, so cameras that subscribe
        # after its first word never see it and the run never starts (both processes start on the
        # robots' presence: a race of the deployment's start, not of what this test checks)
        frames = []
        status_when(lambda r: "world" in r["alive"], "--connect", endpoint, timeout_s=60)
        session = zenoh.open(zenoh_config("client", connect=[endpoint]))
        try:
            session.declare_subscriber(K.camera("*"), lambda sample: frames.append(1))
            wait_for(lambda: frames, 120, "the world's simulated cameras")
        finally:
            session.close()
        start("operator", "--world", "smoke", "--connect", endpoint, "--perception", "onboard")
        report = status_when(lambda r: len(r["states"]) == 3 and all(st["decided"] >= 2 for st in r["states"].values()),
                             "--connect", endpoint, timeout_s=120)
    d = report["decided"]
    assert all(p["perception"] == "onboard" for p in d["robots"].values())
    assert {p["last_decision"] for p in d["robots"].values()} <= {"Peace", "Palm", "Fist", "C", "L"}
    digests = {p["sequence"] for p in d["robots"].values() if p["decided"] == d["majority"]["decided"]}
    assert len(digests) == 1  # robots at the same count hold the same sequence
    assert [r for r, p in d["robots"].items() if p["why"] == "another sequence"] == []


# -- issue 19: every robot must run the same grammar ---------------------------------------------
def test_a_robot_of_another_grammar_is_flagged_in_the_report_and_the_lines():
    rows = [state(i, 1, "p1", perception="central") for i in range(4)]
    rows = [r.model_copy(update={"grammar": "ffff" if r.robot == 2 else "aaaa"}) for r in rows]
    d = who_decided(states(*rows))
    assert d["grammars"] == {"majority": "aaaa", "held": {"aaaa": 3, "ffff": 1}, "another": [2]}
    assert [r for r, p in d["robots"].items() if p["another_grammar"]] == [2] and d["robots"][2]["grammar"] == "ffff"
    assert d["disagree"] == []  # the same commands: its sequence agrees, its grammar does not
    report = json.loads(json.dumps({"alive": [], "gestures": ["Peace"], "states": states(*rows), "decided": d}))
    lines = status_lines(report)
    assert "    ANOTHER GRAMMAR: it runs ffff, the majority aaaa" in lines
    assert "grammars: the majority runs aaaa; robot 2 runs another grammar (aaaa (3), ffff (1))" in lines
    same = who_decided(states(*[r.model_copy(update={"grammar": "aaaa"}) for r in rows]))
    assert same["grammars"]["another"] == [] and "grammar: every robot runs aaaa" in status_lines(
        {"alive": [], "gestures": [], "states": states(*rows[:1]), "decided": who_decided(states(rows[0]))})
    tie = who_decided(states(rows[0], rows[2]))
    assert tie["grammars"]["majority"] is None and tie["grammars"]["another"] == []
    assert any(line.startswith("grammars: no majority") for line in
               status_lines({"alive": [], "gestures": [], "states": states(rows[0], rows[2])}))


async def test_status_flags_the_real_agent_that_runs_another_grammar_over_zenoh():
    """Three agents (`run_agent`) on a zenoh router on 127.0.0.1: robots 0 and 1 run the paper's
    grammar, robot 2 the extended one; ``hsi status`` (`status_node`) says robot 2 runs another."""
    from hsi.clock import WallClock
    from hsi.config import AgentParams, load_grammar, load_world, with_grammar, with_safety
    from hsi.swarm.agent import run_agent

    world = with_safety(load_world("testbed3"), False)
    paper, extended = load_grammar(), load_grammar("extended")
    assert paper.digest != extended.digest
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = ZenohBus(zenoh_config("router", listen=[endpoint]))
    buses = [ZenohBus(zenoh_config("client", connect=[endpoint])) for _ in range(3)]
    tasks = [asyncio.create_task(run_agent(bus, K, AgentParams.from_world(with_grammar(world, extended if i == 2 else paper), i),
                                           WallClock(), join_timeout_s=0.2)) for i, bus in enumerate(buses)]
    try:
        for _ in range(20):
            report = await status_node(TransportConfig(connect=[endpoint]), duration_s=0.3)
            if len(report["states"]) == 3:
                break
        g = report["decided"]["grammars"]
        assert g == {"majority": paper.digest, "held": dict(sorted({paper.digest: 2, extended.digest: 1}.items())), "another": [2]}
        assert report["decided"]["robots"][2]["another_grammar"] and not report["decided"]["robots"][0]["another_grammar"]
        assert f"    ANOTHER GRAMMAR: it runs {extended.digest}, the majority {paper.digest}" in status_lines(json.loads(json.dumps(report)))
    finally:
        await stopped(*tasks)
        for bus in (*buses, router):
            await bus.close()
