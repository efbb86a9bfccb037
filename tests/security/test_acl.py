"""The secure profile's table: every key of the key space has its writer and its reader, each
role gets what the issue lists and nothing of another robot's."""

import zenoh

from hsi.security.acl import NOT_SECURE, messages, needs, roles_for, zenoh_acl
from hsi.transport.keys import Keys
from hsi.transport.ros2 import Ros2Profile

K = Keys()
ROLES = roles_for([0, 1, 2])
WRITE, READ = {"put", "serve", "token"}, {"sub", "query", "watch"}


class Spy:
    """A `Keys` that remembers which of its members were used."""

    def __init__(self) -> None:
        self.keys, self.used = Keys(), set()

    def __getattr__(self, name):
        self.used.add(name)
        return getattr(self.keys, name)


def meets(a, b):
    return zenoh.KeyExpr(a).intersects(zenoh.KeyExpr(b))


def test_every_member_of_the_key_space_is_in_the_table():
    """A key added to `Keys` fails here until `hsi.security.acl.needs` grants it."""
    spy = Spy()
    for role in ROLES:
        needs(role, spy)
    # every member builds a key, but the prefix, the parsers (robot_of, robot_of_token...) and the
    # table of which message kind a key carries (kind, kinds)
    members = {n for n in dir(Keys) if not n.startswith(("_", "robot_of")) and n not in ("prefix", "kind", "kinds")}
    assert members - NOT_SECURE <= spy.used, f"not in the secure profile: {sorted(members - NOT_SECURE - spy.used)}"
    assert not NOT_SECURE & spy.used  # and those left out on purpose are given to nobody


def test_the_kernels_batches_are_denied_to_every_role():
    batches = [getattr(K, name) for name in NOT_SECURE]
    for role in ROLES:
        if role == "console":
            continue  # it reads everything under the prefix, and a batch it hears is only read
        for g in needs(role, K):
            assert not any(meets(g.key, key) for key in batches), (role, g)
    assert all(g.verb in READ for g in needs("console", K) if any(meets(g.key, key) for key in batches))


def test_every_key_written_is_read_by_someone_and_every_key_read_is_written():
    table = {r: needs(r, K) for r in ROLES}
    grants = [g for gs in table.values() for g in gs]
    for g in grants:
        if g.verb in WRITE:
            other = {"put": "sub", "serve": "query", "token": "watch"}[g.verb]
            assert any(h.verb == other and meets(h.key, g.key) for h in grants), g
        else:
            other = {"sub": "put", "query": "serve", "watch": "token"}[g.verb]
            assert any(h.verb == other and meets(h.key, g.key) for h in grants), g


def concrete_writes(role):
    return [g for g in needs(role, K) if g.verb in WRITE]


def test_a_robot_writes_only_its_own_keys():
    for g in concrete_writes("robot-1"):
        assert "*" not in g.key and ("/1/" in g.key or g.key.startswith("tb3_1/") or g.key.endswith("/1")), g
    for other in (0, 2):
        for key in (K.cmd_vel(other), K.odom(other), K.state(other), f"tb3_{other}/cmd_vel", K.gesture, K.estop):
            assert not any(meets(g.key, key) for g in concrete_writes("robot-1")), key
    assert not any(meets(g.key, K.odom(1)) for g in concrete_writes("robot-1"))  # not even its own odometry


def test_onboard_a_robot_votes_and_decides_only_as_itself_hears_every_vote_and_sees_only_its_own_camera():
    """Issue 18: each robot publishes only its own vote and decision keys, subscribes to every
    robot's vote key and its own camera, serves its own certificates and asks everyone's."""
    mine = needs("robot-1", K)
    puts = [g.key for g in mine if g.verb == "put"]
    for other in (0, 2):
        for key in (K.vote(other), K.decision(other), K.camera(other), K.decisions(other)):
            assert not any(meets(p, key) for p in puts), key
    assert K.vote(1) in puts and K.decision(1) in puts
    assert not any(meets(p, K.camera(1)) or meets(p, K.hand) for p in puts)  # it sees; it does not draw
    subs = [g.key for g in mine if g.verb == "sub"]
    assert K.vote("*") in subs and K.camera(1) in subs
    assert not any(meets(s, K.camera(0)) or meets(s, K.camera(2)) for s in subs)  # no other robot's view
    assert [g.key for g in mine if g.verb == "serve" and "decisions" in g.key] == [K.decisions(1)]
    assert K.decisions("*") in [g.key for g in mine if g.verb == "query"]
    # the world plays every camera (and hears the hand it draws); the operator shows the hand
    assert ("put", K.camera("*")) in {(g.verb, g.key) for g in needs("world", K)}
    assert ("sub", K.hand) in {(g.verb, g.key) for g in needs("world", K)}
    assert ("put", K.hand) in {(g.verb, g.key) for g in needs("operator", K)}
    for role in ROLES:  # nobody else draws a camera frame or shows the hand
        if role not in ("world", "operator"):
            assert not any(g.verb == "put" and (meets(g.key, K.camera("*")) or meets(g.key, K.hand)) for g in needs(role, K)), role


def test_a_robots_vote_reaches_every_robot_through_the_hub():
    """Trap 1 of the platform notes for the votes: robot 0's publisher must learn of the other
    robots' subscriptions on every vote key, or its puts are dropped before they leave."""
    table = {r: needs(r, K) for r in ROLES}
    allowed = messages("robot-0", table)
    assert K.vote(0) in allowed[("ingress", "put")] and K.vote(1) not in allowed[("ingress", "put")]
    assert K.vote("*") in allowed[("egress", "declare_subscriber")]
    # ... and the cameras' publisher of every robot's own subscription
    assert {K.camera(0), K.camera(1), K.camera(2)} <= set(messages("world", table)[("egress", "declare_subscriber")])
    assert K.decisions("*") in allowed[("egress", "query")]  # others' questions reach its queryable


def test_each_role_writes_what_the_issue_says():
    def writes(role):
        return {(g.verb, g.key) for g in concrete_writes(role)}

    # issue 11's table, plus what issue 8's console needs: the operator's eyes, the world's status;
    # issue 17's laser scans, which the world plays in simulation; issue 18's onboard perception:
    # the hand (operator), each robot's decisions and votes, the simulated cameras (world)
    assert {k for v, k in writes("operator") if v == "put"} == {K.gesture, K.resume, K.operator_eyes, K.operator_frame, K.hand}
    assert ("serve", K.gesture_log) in writes("operator")
    assert ("serve", K.override_log) in writes("console")  # the e-stops a robot that restarts replays
    assert {k for v, k in writes("robot-0") if v == "put"} == {K.cmd_vel(0), K.state(0), "tb3_0/cmd_vel", K.decision(0), K.vote(0)}
    assert {k for v, k in writes("robot-0") if v == "serve"} == {K.state(0), K.decisions(0), K.overrides(0)}
    assert {k for v, k in writes("world") if v == "put"} == {K.odom("*"), "tb3_$*/odom", K.scan("*"), "tb3_$*/scan", K.world_status,
                                                            K.camera("*")}
    assert {k for v, k in writes("tracker") if v == "put"} == {K.odom("*")}
    assert {k for v, k in writes("console") if v == "put"} == {K.estop}
    assert {v for v, _ in writes("status")} == set()  # read only
    assert ("serve", K.hub_denied) in writes("hub")


def test_without_ros2_no_tb3_key_is_granted():
    for role in ROLES:
        assert not any("tb3" in g.key for g in needs(role, K, ros2=None))
    assert any(g.key == "bot_2/cmd" for g in needs("robot-2", K, Ros2Profile(namespace="bot_{id}", cmd_vel_topic="cmd")))


def test_a_publisher_learns_of_every_subscriber_that_can_hear_it():
    """Trap 1 of the platform notes: egress declare_subscriber on the subscribers' expressions."""
    table = {r: needs(r, K) for r in ROLES}
    allowed = messages("robot-0", table)
    assert {"hsi/robot/*/cmd_vel", "hsi/**"} <= set(allowed[("egress", "declare_subscriber")])  # the world, the console
    assert ("ingress", "put") in allowed and K.cmd_vel(0) in allowed[("ingress", "put")]


def test_the_zenoh_config_is_default_deny_one_subject_per_role():
    acl = zenoh_acl([0, 1, 2])
    assert acl["default_permission"] == "deny" and acl["enabled"] is True
    assert [s["cert_common_names"] for s in acl["subjects"]] == [[r] for r in ROLES]
    assert all(r["permission"] == "allow" for r in acl["rules"])
    ids = {r["id"] for r in acl["rules"]}
    assert all(set(p["rules"]) <= ids for p in acl["policies"])
    conf = zenoh.Config()
    conf.insert_json5("access_control", __import__("json").dumps(acl))  # zenoh accepts it as written
