"""The console's picture of onboard perception (pure: `hsi.console.state.SwarmView`): what each
robot saw, said and decided, and which robot stands out (issue 18)."""

from hsi.console.state import LAG_S, SwarmView
from hsi.messages import CameraFrame, Decision, Gossip, HandShown, Mode, Odom, RobotState, Vote


def state(robot, decided, sequence, *, stamp=1.0, vote=None, perception="onboard", faulty="", mode=Mode.MOVING):
    return RobotState(robot=robot, stamp=stamp, mode=mode, cohesion_step=0, spacing=0.6, waypoint=0, x=0, y=0,
                      perception=perception, decided=decided, sequence=sequence, vote=vote, faulty=faulty,
                      last_decision="Peace" if decided else None)


def tick(view, t):
    """The run's clock moves on (any stamped message does it: odometry here)."""
    view.feed("hsi/robot/0/odom", Odom(robot=0, stamp=t, x=0, y=0, theta=0))


def of(view, robot):
    return next(r for r in view.snapshot()["robots"] if r["id"] == robot)


def test_a_robot_whose_digest_differs_at_the_same_count_stands_out():
    v = SwarmView()
    for i, digest in enumerate(["aaaa", "aaaa", "bbbb", "aaaa"]):
        v.feed(f"hsi/robot/{i}/state", state(i, 5, digest))
    assert v.majority() == {"decided": 5, "sequence": "aaaa"}
    snap = v.snapshot()
    assert [r["perception"]["sequence_differs"] for r in snap["robots"]] == [False, False, True, False]
    assert [r["perception_odd"] for r in snap["robots"]] == [False, False, True, False]
    assert snap["sequences"]["odd"] == [2] and snap["sequences"]["agree"] is False
    assert snap["perception"] == "onboard"


def test_a_tie_has_no_majority_and_singles_nobody_out():
    v = SwarmView()
    for i, digest in enumerate(["aaaa", "aaaa", "bbbb", "bbbb"]):
        v.feed(f"hsi/robot/{i}/state", state(i, 3, digest))
    assert v.majority()["sequence"] is None
    snap = v.snapshot()
    assert snap["sequences"]["odd"] == [] and snap["sequences"]["agree"] is False  # they differ; who is wrong is not known


def test_a_command_applied_against_the_majority_at_its_height_stands_out_even_at_another_count():
    v = SwarmView()
    sequences = {0: ["Peace", "Palm", "Fist", "C"], 1: ["Peace", "Palm", "Fist", "C"], 2: ["Peace", "Palm", "Fist", "L", "Peace"]}
    for robot, seq in sequences.items():
        for h, g in enumerate(seq):
            v.feed(f"hsi/robot/{robot}/decision", Decision(robot=robot, stamp=1.0 + h, height=h, gesture=g, seen=h,
                                                           voters=[0, 1, 2], perception="onboard"))
    p = v.perception(2)
    assert p["sequence_differs"] and p["differs_at"] == [3]
    assert p["decided"] == 5 and p["last"]["gesture"] == "Peace" and p["last"]["height"] == 4
    assert p["last"]["voters"] == [0, 1, 2] and p["last"]["voter_count"] == 3
    assert not v.perception(0)["sequence_differs"] and not v.perception(1)["sequence_differs"]
    # robot 2 alone at height 4: no one to differ from there
    assert v.perception(0)["differs_at"] == []


def test_a_robot_that_stays_behind_the_most_common_count_lags_after_LAG_S():
    v = SwarmView()
    for i in range(3):
        v.feed(f"hsi/robot/{i}/state", state(i, 3, "c3", stamp=5.0))
    v.feed("hsi/robot/0/state", state(0, 4, "c4", stamp=10.0))
    v.feed("hsi/robot/1/state", state(1, 4, "c4", stamp=10.0))  # the most common count is 4 from t = 10
    tick(v, 10.0 + LAG_S / 2)
    p = v.perception(2)
    assert p["lag_s"] == LAG_S / 2 and not p["lags"]
    assert not of(v, 2)["perception_odd"]  # a robot a moment behind is not singled out
    assert not p["sequence_differs"]  # (a digest at another count is no disagreement)
    tick(v, 10.0 + LAG_S + 0.5)
    assert v.perception(2)["lags"] and v.perception(2)["lag_s"] == LAG_S + 0.5
    assert of(v, 2)["perception_odd"] and v.snapshot()["sequences"]["odd"] == [2]
    assert v.perception(0)["lag_s"] is None  # the majority lags nobody
    v.feed("hsi/robot/2/state", state(2, 4, "c4", stamp=13.0))  # it caught up (fetched the certificates)
    assert v.perception(2)["lag_s"] is None and not v.perception(2)["lags"]


def test_what_a_robot_saw_and_what_it_said_to_the_others():
    v = SwarmView()
    v.feed("hsi/robot/1/state", state(1, 2, "c2", vote="Fist", faulty="liar"))
    own = Vote(kind="obs", robot=1, stamp=2.0, gesture="Palm", confidence=0.8)
    relayed = Vote(kind="obs", robot=0, stamp=3.0, gesture="C")  # robot 0's, relayed by robot 1: not robot 1's sighting
    v.feed("hsi/robot/1/vote", Gossip(robot=1, stamp=3.0, height=2, votes=[own, relayed]))
    v.feed("hsi/robot/2/vote", Gossip(robot=1, stamp=4.0, height=2, votes=[own.model_copy(update={"gesture": "L", "stamp": 4.0})]))
    p = v.perception(1)
    assert p["sees"] == "Fist" and p["faulty"] == "liar"  # its own state: what its camera saw
    assert p["said"] == {"gesture": "Palm", "t": 2.0, "confidence": 0.8}  # what it signed for the others
    assert p["gossip"] == 1  # gossip on robot 2's key claiming to be robot 1's is not robot 1's
    assert not p["said_differs"]  # its state (t = 1) is older than the sighting it signed (t = 2): no telling
    v.feed("hsi/robot/1/state", state(1, 2, "c2", vote="Fist", faulty="liar", stamp=2.5))
    assert v.perception(1)["said_differs"]  # its camera saw Fist (as of 2.5 s), it told the others Palm (at 2 s)
    v.feed("hsi/robot/1/state", state(1, 2, "c2", vote="Palm", stamp=3.0))
    assert not v.perception(1)["said_differs"]
    assert v.counts["vote"] == 2


def test_a_decision_or_a_frame_on_another_robots_key_says_nothing_of_either():
    v = SwarmView()
    v.feed("hsi/robot/0/decision", Decision(robot=1, stamp=1.0, height=0, gesture="L", seen=0.5))
    v.feed("hsi/robot/0/camera", CameraFrame(robot=1, stamp=1.0, width=160, height=120, jpeg=b"\xff\xd8"))
    assert v.robots == {} and v.counts["decision"] == 1 and v.counts["camera"] == 1


def test_camera_frames_and_the_hand():
    v = SwarmView()
    v.feed("hsi/robot/2/camera", CameraFrame(robot=2, stamp=1.5, width=160, height=120, jpeg=b"\xff\xd8" + b"x" * 98))
    v.feed("hsi/robot/1/camera", CameraFrame(robot=1, stamp=1.5, width=160, height=120, seen="occluded"))
    v.feed("hsi/operator/hand", HandShown(stamp=1.4, gesture="Palm", x=3.0, y=1.25, facing=3.14))
    assert v.perception(2)["camera"] == {"t": 1.5, "seen": "", "visible": True, "bytes": 100, "width": 160, "height": 120}
    assert v.perception(1)["camera"]["visible"] is False and v.perception(1)["camera"]["seen"] == "occluded"
    assert v.snapshot()["hand"] == {"gesture": "Palm", "t": 1.4}


def test_central_perception_says_so_and_singles_nobody_out_when_all_agree():
    v = SwarmView()
    for i in range(3):
        v.feed(f"hsi/robot/{i}/state", state(i, 4, "c4", perception="central"))
    snap = v.snapshot()
    assert snap["perception"] == "central"
    assert snap["sequences"] == {"majority": {"decided": 4, "sequence": "c4"}, "agree": True, "odd": []}
    assert all(r["perception"]["sees"] is None for r in snap["robots"])
