"""The hub's access control, derived from the key space in one place.

`needs` is the whole table: what each role does on the bus, as verbs on key expressions built
from `Keys` (and the ROS 2 profile's keys), nothing written twice. `zenoh_acl` turns it into
zenoh 1.10's ``access_control`` configuration for the hub: one subject per role (matched by the
certificate's common name under mutual TLS), default deny, and exactly the zenoh messages each
verb needs, seen from the hub (ingress: from the client; egress: to it):

| verb    | what the role does                   | zenoh messages allowed                                           |
|---------|--------------------------------------|------------------------------------------------------------------|
| `put`   | publishes on the key                 | ingress put; egress declare_subscriber of every subscription the |
|         |                                      | policy grants on an intersecting key (trap 1 of the platform notes: |
|         |                                      | a publisher that never hears of a subscriber drops its puts)     |
| `sub`   | subscribes to the key                | ingress declare_subscriber; egress put                           |
| `serve` | answers queries on the key           | ingress declare_queryable and reply; egress query of every       |
|         |                                      | intersecting query the policy grants                             |
| `query` | asks the key                         | ingress query; egress reply                                      |
| `token` | holds a liveliness token on the key  | ingress liveliness_token                                         |
| `watch` | watches liveliness tokens on the key | ingress declare_liveliness_subscriber and liveliness_query;      |
|         |                                      | egress liveliness_token and reply                                |

A key added to `Keys` and used by some component must be given a writer and a reader here, or
the secure profile denies it: `tests/security/test_acl.py` fails for any member of `Keys` that
this table does not use, but for those in `NOT_SECURE`, which no role may use on purpose.

The roles (certificate common names, `hsi.security.keys`):

| role        | may                                                                                  |
|-------------|--------------------------------------------------------------------------------------|
| `operator`  | publish gestures and the Resume (`Keys.resume`: the only role that may; the operator process itself resumes with its grammar's resume gesture), serve the gesture log; watch robots' presence and odometry (its progress trigger); publish what its eyes see while a console is up; publish what the simulated hand shows (`Keys.hand`, onboard perception); serve its grammar's digest (`Keys.grammar`), the only role that may |
| `robot-<N>` | publish its own cmd_vel (native and ROS 2), state and decisions, serve its state; subscribe to gestures, the emergency stop and the Resume, its own odometry and its own laser scan; read the gesture log and the override logs of the consoles and the other robots (`Keys.override_log`, `Keys.overrides`: of which it replays only the e-stops here, so no console can start it that way either), serve its own. Onboard perception: publish only its own vote key, subscribe to every robot's vote key and to its own camera, serve its own commit certificates (`Keys.decisions`) and ask everyone's; ask the operator's grammar (`Keys.grammar`): with another grammar it holds still |
| `world`     | publish odometry and laser scans (native and ROS 2) and its status, serve its map; subscribe to every cmd_vel; record gestures, the e-stop and the Resume, states, decisions, votes and the hand; in simulation play every robot's camera (publish every `camera` key, hearing the odometry and the hand) |
| `tracker`   | publish odometry                                                                     |
| `console`   | read everything, hold its token; publish only on the emergency-stop key (`Keys.estop`), on which every robot stops whatever the payload says: the key, not the payload, carries the authority (an ACL cannot read payloads); its Resume (`Keys.resume`) is denied: a console can stop the swarm, never start it; serve its override log (`Keys.override_log`) |
| `status`    | read only: presence, robot states, the gesture log and the override logs, the hub's denial count, the operator's grammar |
| `hub`       | the hub's own session: hold its token, serve its denial count                       |
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Literal

import zenoh

from hsi.security.keys import FIXED_ROLES, check_role, robot_of_role, robot_role
from hsi.transport.keys import Keys
from hsi.transport.ros2 import Ros2Profile

Verb = Literal["put", "sub", "serve", "query", "token", "watch"]


@dataclass(frozen=True)
class Grant:
    verb: Verb
    key: str  # a zenoh key expression


NOT_SECURE = frozenset({"odom_batch", "cmd_vel_batch", "scan_batch"})
"""Members of `Keys` that the secure profile denies to every role: the vectorised kernel's
batches (`hsi.swarm.kernel`), which run in one process on the in-process bus only; a secure
swarm is one agent per robot, each with its own certificate."""


def needs(role: str, keys: Keys, ros2: Ros2Profile | None = Ros2Profile()) -> tuple[Grant, ...]:
    """Everything ``role`` does on the bus: the one table of the secure profile.

    ``ros2``: the ROS 2 profile whose ``tb3_N/...`` keys robots and the world may use (None: no
    ROS 2 keys at all)."""
    check_role(role)
    g = Grant
    robot = robot_of_role(role)
    if robot is not None:
        grants = [
            g("token", keys.alive("robot", robot)),
            g("sub", keys.gesture), g("sub", keys.estop), g("sub", keys.resume), g("query", keys.gesture_log),
            g("query", keys.override_log), g("query", keys.overrides("*")),  # the e-stops and Resumes so far, replayed when it starts
            g("serve", keys.overrides(robot)),  # ... those it heard, for a peer that restarts
            g("sub", keys.odom(robot)), g("sub", keys.scan(robot)),  # its own scanner, for the safety filter
            g("put", keys.cmd_vel(robot)),
            g("put", keys.state(robot)), g("serve", keys.state(robot)),
            g("put", keys.decision(robot)),  # each command it applies (both perceptions)
            # onboard perception: its own votes out, everyone's in; its own camera; the certificates
            g("put", keys.vote(robot)), g("sub", keys.vote("*")), g("sub", keys.camera(robot)),
            g("serve", keys.decisions(robot)), g("query", keys.decisions("*")),
            g("query", keys.grammar),  # the operator's grammar: with another one it holds still
        ]
        if ros2 is not None:
            grants += [g("put", ros2.cmd_vel_key(robot)), g("sub", ros2.odom_key(robot)),  # --ros2, --ros2-odom
                       g("sub", ros2.scan_key(robot))]
        return tuple(grants)
    if role == "operator":
        return (
            g("token", keys.alive("operator")), g("watch", keys.alive("robot", "*")),
            g("put", keys.gesture), g("put", keys.resume), g("serve", keys.gesture_log), g("serve", keys.grammar),
            g("sub", keys.odom("*")),  # the scripted operator's progress trigger watches the swarm
            # what its eyes see, for a console, published only while one is up
            g("watch", keys.alive("console")), g("put", keys.operator_eyes), g("put", keys.operator_frame),
            g("put", keys.hand),  # what the simulated hand shows, for the robots' simulated cameras
        )
    if role == "world":
        grants = [
            g("token", keys.alive("world")), g("watch", keys.alive("robot", "*")),
            g("sub", keys.cmd_vel("*")), g("put", keys.odom("*")), g("put", keys.scan("*")),
            g("sub", keys.gesture), g("sub", keys.state("*")),  # its recorder, for the run's summary
            g("sub", keys.estop), g("sub", keys.resume),  # (... whose goal follows the overrides as the robots do)
            g("sub", keys.decision("*")), g("sub", keys.vote("*")), g("sub", keys.hand),  # (... and for onboard perception's)
            g("put", keys.world_status), g("serve", keys.world_config),  # counters and the map, for a console
            # the simulated robots' cameras (onboard perception): where each robot is, and the hand above
            g("put", keys.camera("*")), g("sub", keys.odom("*")),
        ]
        if ros2 is not None:  # `hsi world --ros2` plays the robots' bridges
            grants += [g("sub", ros2.cmd_vel_key(None)), g("put", ros2.odom_key(None)), g("put", ros2.scan_key(None))]
        return tuple(grants)
    if role == "tracker":
        return g("token", keys.alive("tracker")), g("put", keys.odom("*"))
    if role == "hub":
        return g("token", keys.alive("hub")), g("serve", keys.hub_denied)
    reads = (
        g("watch", keys.alive("**")), g("sub", keys.state("*")),
        g("query", keys.gesture_log), g("query", keys.state("*")), g("query", keys.hub_denied), g("query", keys.grammar),
        g("query", keys.override_log), g("query", keys.overrides("*")),  # the e-stops and Resumes so far
    )
    if role == "status":
        return reads
    assert role == "console", role
    everything = [g("sub", f"{keys.prefix}/**")]
    if ros2 is not None:
        everything += [g("sub", ros2.cmd_vel_key(None)), g("sub", ros2.odom_key(None)), g("sub", ros2.scan_key(None))]
    return (*reads, *everything, g("token", keys.alive("console")), g("query", keys.world_config),
            g("put", keys.estop), g("serve", keys.override_log))


def roles_for(robots: Iterable[int]) -> list[str]:
    """Every fixed role and ``robot-<id>`` for each robot id."""
    return [*FIXED_ROLES, *(robot_role(r) for r in sorted(set(robots)))]


def _meets(a: str, b: str) -> bool:
    return zenoh.KeyExpr(a).intersects(zenoh.KeyExpr(b))


def messages(role: str, table: dict[str, tuple[Grant, ...]]) -> dict[tuple[str, str], list[str]]:
    """``(flow, zenoh message) -> key expressions`` allowed to ``role``, given every role's grants."""
    every = [gr for grants in table.values() for gr in grants]
    subscriptions = sorted({gr.key for gr in every if gr.verb == "sub"})
    queries = sorted({gr.key for gr in every if gr.verb == "query"})
    out: dict[tuple[str, str], list[str]] = {}

    def allow(flow: str, message: str, key: str) -> None:
        keys = out.setdefault((flow, message), [])
        if key not in keys:
            keys.append(key)

    for gr in table[role]:
        k = gr.key
        if gr.verb == "put":
            allow("ingress", "put", k)
            for s in subscriptions:
                if _meets(s, k):
                    allow("egress", "declare_subscriber", s)
        elif gr.verb == "sub":
            allow("ingress", "declare_subscriber", k)
            allow("egress", "put", k)
        elif gr.verb == "serve":
            allow("ingress", "declare_queryable", k)
            allow("ingress", "reply", k)
            for q in queries:
                if _meets(q, k):
                    allow("egress", "query", q)
        elif gr.verb == "query":
            allow("ingress", "query", k)
            allow("egress", "reply", k)
        elif gr.verb == "token":
            allow("ingress", "liveliness_token", k)
        elif gr.verb == "watch":
            allow("ingress", "declare_liveliness_subscriber", k)
            allow("ingress", "liveliness_query", k)
            allow("egress", "liveliness_token", k)
            allow("egress", "reply", k)
    return out


def zenoh_acl(robots: Iterable[int], keys: Keys = Keys(), ros2: Ros2Profile | None = Ros2Profile()) -> dict:
    """The hub's ``access_control`` config (a dict for ``insert_json5``): default deny, one
    subject per role of a testbed with these robot ids."""
    roles = roles_for(robots)
    table = {role: needs(role, keys, ros2) for role in roles}
    rules, subjects, policies = [], [], []
    for role in roles:
        ids = []
        for (flow, message), key_exprs in sorted(messages(role, table).items()):
            rule_id = f"{role}/{flow}/{message}"
            rules.append({"id": rule_id, "permission": "allow", "flows": [flow], "messages": [message],
                          "key_exprs": key_exprs})
            ids.append(rule_id)
        subjects.append({"id": role, "cert_common_names": [role]})
        policies.append({"id": role, "rules": ids, "subjects": [role]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}
