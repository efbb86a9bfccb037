"""The key space, under a configurable prefix (default ``hsi``), and which message kind each
key carries (`Keys.kind`, `Keys.kinds`): the one table the recorder, the recording's reader,
the console and the replay all read.

| kind            | key                           | message        | rate, and who publishes it                                   |
|-----------------|-------------------------------|----------------|--------------------------------------------------------------|
| `gesture`       | ``hsi/gesture``               | `GestureEvent` | one per debounced gesture (the operator)                     |
| `estop`         | ``hsi/estop``                 | `Override`     | the emergency stop: every robot stops (the console)          |
| `resume`        | ``hsi/resume``                | `Override`     | every robot not done goes (the console's Resume)             |
| `world_status`  | ``hsi/world/status``          | `WorldStatus`  | per odometry tick, and once at the end                       |
| `map`           | ``hsi/world/config``          | JSON           | queryable: the world's config, for the console's map         |
| `grammar`       | ``hsi/grammar``               | JSON           | queryable: the operator's grammar digest                     |
| `eyes`          | ``hsi/operator/eyes``         | `EyesView`     | <= 15 Hz, only while a console is up                         |
| `frame`         | ``hsi/operator/frame``        | JPEG bytes     | <= 15 Hz, only while a console is up                         |
| `odom_batch`    | ``hsi/swarm/odom``            | `OdomBatch`    | the odometry rate, instead of per-robot Odom (``--agents vector``) |
| `cmd_vel_batch` | ``hsi/swarm/cmd_vel``         | `CmdVelBatch`  | one per OdomBatch (``--agents vector``)                      |
| `scan_batch`    | ``hsi/swarm/scan``            | `ScanBatch`    | the scanner's rate, instead of per-robot Scan (``--agents vector``) |
| `odom`          | ``hsi/robot/<id>/odom``       | `Odom`         | the world's odometry rate (10 Hz)                            |
| `cmd_vel`       | ``hsi/robot/<id>/cmd_vel``    | `CmdVel`       | one per Odom received                                        |
| `state`         | ``hsi/robot/<id>/state``      | `RobotState`   | on every change of mode, cohesion or plan (also a queryable) |
| `scan`          | ``hsi/robot/<id>/scan``       | `Scan`         | the laser scanner's rate (5 Hz)                              |
| `decision`      | ``hsi/robot/<id>/decision``   | `Decision`     | one per command the robot applies (both perceptions)         |
| `vote`          | ``hsi/robot/<id>/vote``       | `Gossip`       | onboard perception: what it saw and voted, and what it relays |
| `camera`        | ``hsi/robot/<id>/camera``     | `CameraFrame`  | onboard perception in simulation: its camera, 15 Hz          |
| `hand`          | ``hsi/operator/hand``         | `HandShown`    | what the simulated hand shows, on change (onboard perception) |
| `presence`      | ``hsi/alive/<role>[/<id>]``   | `Presence`     | liveliness, one token per running process (`Bus.watch_presence`) |

Queryables that are no kind of message: ``hsi/gesture/log`` (the operator's events so far, a
JSON list of `GestureEvent`), ``hsi/override/log`` and ``hsi/robot/<id>/overrides`` (the e-stops
and Resumes a console gave and heard, and those a robot heard: `hsi.swarm.override_log`),
``hsi/robot/<id>/decisions`` (the commit certificates a robot holds, a JSON list of
`Certificate`), ``hsi/hub/denied`` (the secure hub's denial count).
Everything is SI and every ``stamp`` is seconds on the sender's clock (`hsi.messages`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from hsi.messages import (CameraFrame, CmdVel, CmdVelBatch, Decision, EyesView, GestureEvent, Gossip, HandShown, Message, Odom,
                          OdomBatch, Override, RobotState, Scan, ScanBatch, WorldStatus)
from hsi.transport.base import Presence


@dataclass(frozen=True)
class Kind:
    """What a key carries: the kind's name, the key expression that covers its keys, and its
    message class (None: raw bytes, the operator's JPEG or the world's map as JSON)."""

    name: str
    expr: str
    message: type[Message] | None

    @property
    def per_robot(self) -> bool:
        return "/robot/*/" in self.expr


ROBOT_KINDS = {"odom": Odom, "cmd_vel": CmdVel, "state": RobotState, "scan": Scan, "decision": Decision, "vote": Gossip,
               "camera": CameraFrame}


@dataclass(frozen=True)
class Keys:
    prefix: str = "hsi"

    @property
    def gesture(self) -> str:
        return f"{self.prefix}/gesture"

    @property
    def gesture_log(self) -> str:
        return f"{self.prefix}/gesture/log"

    @property
    def override_log(self) -> str:
        """Queryable: the e-stops and Resumes a console gave and heard (`hsi.swarm.override_log`),
        what a robot that restarts replays with the gesture log."""
        return f"{self.prefix}/override/log"

    @property
    def world_status(self) -> str:
        return f"{self.prefix}/world/status"

    @property
    def world_config(self) -> str:
        """Queryable: the world's config (arena, walls, goal, robot radius) as JSON."""
        return f"{self.prefix}/world/config"

    @property
    def operator_eyes(self) -> str:
        return f"{self.prefix}/operator/eyes"

    @property
    def operator_frame(self) -> str:
        """JPEG bytes (frame | silhouette side by side), only while a console is up."""
        return f"{self.prefix}/operator/frame"

    @property
    def estop(self) -> str:
        """`Override`: the emergency stop. Any valid message here stops every robot, whatever the
        grammar's stop gesture (the console's only publication in the secure profile: this key
        can mean nothing but stop)."""
        return f"{self.prefix}/estop"

    @property
    def resume(self) -> str:
        """`Override`: every robot not done goes, whatever the grammar's resume gesture (the
        console's Resume; in the secure profile only the operator's role may publish it)."""
        return f"{self.prefix}/resume"

    @property
    def grammar(self) -> str:
        """Queryable: the grammar the operator commands with, JSON ``{"digest": ..., "name": ...}``
        (in the secure profile a robot with another grammar holds still)."""
        return f"{self.prefix}/grammar"

    @property
    def hub_denied(self) -> str:
        """The secure hub's count of access-control denials (a queryable, for ``hsi status``)."""
        return f"{self.prefix}/hub/denied"

    @property
    def odom_batch(self) -> str:
        """`OdomBatch`: every robot's odometry at one tick (the vectorised agent kernel's wire)."""
        return f"{self.prefix}/swarm/odom"

    @property
    def cmd_vel_batch(self) -> str:
        """`CmdVelBatch`: the vectorised agent kernel's commands for every robot it runs."""
        return f"{self.prefix}/swarm/cmd_vel"

    @property
    def scan_batch(self) -> str:
        """`ScanBatch`: every robot's laser scan at one tick (the vectorised agent kernel's wire)."""
        return f"{self.prefix}/swarm/scan"

    def alive(self, role: str, robot: int | str | None = None) -> str:
        return f"{self.prefix}/alive/{role}" + ("" if robot is None else f"/{robot}")

    def odom(self, robot: int | str) -> str:
        return f"{self.prefix}/robot/{robot}/odom"

    def cmd_vel(self, robot: int | str) -> str:
        return f"{self.prefix}/robot/{robot}/cmd_vel"

    def state(self, robot: int | str) -> str:
        return f"{self.prefix}/robot/{robot}/state"

    def scan(self, robot: int | str) -> str:
        return f"{self.prefix}/robot/{robot}/scan"

    def decision(self, robot: int | str) -> str:
        """`Decision`: each command the robot applies."""
        return f"{self.prefix}/robot/{robot}/decision"

    def vote(self, robot: int | str) -> str:
        """`Gossip`: the robot's agreement votes, its own and relayed (onboard perception)."""
        return f"{self.prefix}/robot/{robot}/vote"

    def decisions(self, robot: int | str) -> str:
        """Queryable: the commit certificates the robot holds, a JSON list of `Certificate`."""
        return f"{self.prefix}/robot/{robot}/decisions"

    def overrides(self, robot: int | str) -> str:
        """Queryable: the e-stops and Resumes the robot heard (`hsi.swarm.override_log`), as a
        console serves its own on `override_log`: a robot that restarts learns of an e-stop from
        its peers when no console is up."""
        return f"{self.prefix}/robot/{robot}/overrides"

    def camera(self, robot: int | str) -> str:
        """`CameraFrame`: a simulated robot's camera (onboard perception)."""
        return f"{self.prefix}/robot/{robot}/camera"

    @property
    def hand(self) -> str:
        """`HandShown`: what the simulated operator's hand shows (onboard perception)."""
        return f"{self.prefix}/operator/hand"

    def kinds(self) -> dict[str, Kind]:
        """Every kind of message on the key space, by name (the table in this module's docstring)."""
        return self._kinds

    @cached_property
    def _kinds(self) -> dict[str, Kind]:
        fixed = [("gesture", self.gesture, GestureEvent), ("estop", self.estop, Override), ("resume", self.resume, Override),
                 ("world_status", self.world_status, WorldStatus), ("map", self.world_config, None), ("grammar", self.grammar, None),
                 ("eyes", self.operator_eyes, EyesView), ("frame", self.operator_frame, None),
                 ("odom_batch", self.odom_batch, OdomBatch), ("cmd_vel_batch", self.cmd_vel_batch, CmdVelBatch),
                 ("scan_batch", self.scan_batch, ScanBatch), ("hand", self.hand, HandShown)]
        robot = [(name, f"{self.prefix}/robot/*/{name}", cls) for name, cls in ROBOT_KINDS.items()]
        return {name: Kind(name, expr, cls) for name, expr, cls in
                [*fixed, *robot, ("presence", self.alive("**"), Presence)]}

    def kind(self, key: str) -> Kind | None:
        """The kind of message ``key`` carries, or None for a key outside the table (a recording's
        derived channels, ``.../pose`` and ``.../twist``, among them). The liveliness root
        ``<prefix>/alive`` (a recording's presence channel) is `presence` too."""
        kinds = self._kinds
        exact = self._exact.get(key)
        if exact is not None:
            return exact
        if self.robot_of(key) is not None and key.count("/") == self.prefix.count("/") + 3:
            return kinds.get(key.rsplit("/", 1)[-1]) if key.rsplit("/", 1)[-1] in ROBOT_KINDS else None
        root = self.alive("").rstrip("/")
        if key == root or key.startswith(root + "/"):
            return kinds["presence"]
        return None

    @cached_property
    def _exact(self) -> dict[str, Kind]:
        return {k.expr: k for k in self._kinds.values() if "*" not in k.expr}

    def robot_of_token(self, key: str) -> int | None:
        """The robot id in a robot's liveliness token ``<prefix>/alive/robot/<id>``, or None."""
        return self.robot_of(key.replace(f"{self.prefix}/alive/", f"{self.prefix}/", 1))

    def robot_of(self, key: str) -> int | None:
        """The robot id in ``<prefix>/robot/<id>/...``, or None when the key has none."""
        parts = key[len(self.prefix) + 1 :].split("/") if key.startswith(self.prefix + "/") else []
        # ASCII digits only ("²".isdigit() is true) and at most 6 of them: any key is UTF-8 on the wire
        if len(parts) >= 2 and parts[0] == "robot" and parts[1].isascii() and parts[1].isdigit() and len(parts[1]) <= 6:
            return int(parts[1])
        return None
