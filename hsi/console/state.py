"""What the console shows, as one pure aggregate: feed it messages, ask it for a snapshot.

    view = SwarmView()
    view.feed(key, msg)        # a GestureEvent, Odom, OdomBatch, RobotState, WorldStatus, EyesView or Presence
    view.snapshot()            # a JSON-ready dict: what the page draws, at most 10 times a second

No bus, no clock, no I/O: the live console (`hsi.console.server`) and the replay of a recording
(`hsi.console.replay`) feed the same view. Time is the run's clock as the messages say it (the
newest stamp seen), so a simulated run shows simulated seconds.
"""

from __future__ import annotations

import json
from collections import Counter, deque
from dataclasses import dataclass, field

from hsi.messages import EyesView, GestureEvent, Message, Odom, OdomBatch, RobotState, WorldStatus
from hsi.swarm.gesture_log import GestureLog
from hsi.transport import Keys
from hsi.transport.base import Presence

TRAIL = 200  # points kept per robot for its trail
TRAIL_STEP = 0.02  # m a robot moves before its trail gets a new point


@dataclass
class RobotView:
    pose: tuple[float, float, float] | None = None  # m, m, rad
    trail: deque = field(default_factory=lambda: deque(maxlen=TRAIL))
    state: dict | None = None  # the robot's latest RobotState, as JSON


class SwarmView:
    """The console's picture of the swarm, built from the messages it has seen."""

    def __init__(self, keys: Keys = Keys()) -> None:
        self.keys = keys
        self.t: float | None = None  # s, newest stamp seen on the run's clock
        self.robots: dict[int, RobotView] = {}
        self.gestures: list[dict] = []  # each event once, in arrival order
        self._log = GestureLog()  # de-duplication by (source, seq)
        self.status: dict | None = None  # the world's latest WorldStatus
        self.eyes: dict | None = None
        self.presence: dict[str, bool] = {}  # role ("world", "operator", "robot/0", ...) -> up
        self.collisions: list[dict] = []  # where and when the collision counter went up
        self.map: dict | None = None  # the world's map config (arena, walls, goal)
        self.counts: Counter[str] = Counter()  # messages seen per kind
        self.dropped = 0  # messages the console itself dropped (its inbox overflowed)
        self.frame_stamp: float | None = None

    def _clock(self, stamp: float) -> None:
        if self.t is None or stamp > self.t:
            self.t = stamp

    def _pose(self, robot: int, x: float, y: float, theta: float) -> None:
        r = self.robots.setdefault(robot, RobotView())
        r.pose = (x, y, theta)
        if not r.trail or abs(x - r.trail[-1][0]) + abs(y - r.trail[-1][1]) >= TRAIL_STEP:
            r.trail.append((round(x, 3), round(y, 3)))

    def feed(self, key: str, msg: Message) -> None:
        if isinstance(msg, Odom):
            self._pose(msg.robot, msg.x, msg.y, msg.theta)
            self._clock(msg.stamp)
            self.counts["odom"] += 1
        elif isinstance(msg, OdomBatch):  # the vectorised kernel's wire: every robot at one tick
            for robot, x, y, theta in zip(msg.robot, msg.x, msg.y, msg.theta, strict=True):
                self._pose(robot, x, y, theta)
            self._clock(msg.stamp)
            self.counts["odom_batch"] += 1
        elif isinstance(msg, RobotState):
            self.robots.setdefault(msg.robot, RobotView()).state = msg.model_dump(mode="json")
            self._clock(msg.stamp)
            self.counts["state"] += 1
        elif isinstance(msg, GestureEvent):
            self.counts["gesture"] += 1
            if self._log.add(msg):
                self.gestures.append({"gesture": msg.gesture, "t": msg.stamp, "source": msg.source, "seq": msg.seq,
                                      "confidence": round(msg.confidence, 3)})
        elif isinstance(msg, WorldStatus):
            for x, y in msg.new_collisions:
                self.collisions.append({"t": msg.stamp, "x": x, "y": y})
            self.status = msg.model_dump(mode="json")
            self._clock(msg.stamp)
            self.counts["status"] += 1
        elif isinstance(msg, EyesView):
            self.eyes = msg.model_dump(mode="json")
            self.counts["eyes"] += 1
        elif isinstance(msg, Presence):
            role = msg.key.removeprefix(self.keys.alive("")).strip("/")
            self.presence[role] = msg.alive

    def disagreeing(self) -> list[int]:
        """Robots whose (mode, cohesion step) differs from the majority's ("done" robots agree with anyone)."""
        held = {i: (r.state["mode"], r.state["cohesion_step"]) for i, r in self.robots.items()
                if r.state is not None and r.state["mode"] != "done"}
        if len(held) < 2:
            return []
        majority, _ = Counter(held.values()).most_common(1)[0]
        return sorted(i for i, h in held.items() if h != majority)

    def snapshot(self) -> dict:
        """Everything the page draws, JSON-ready."""
        odd = set(self.disagreeing())
        robots = []
        for i in sorted(self.robots):
            r = self.robots[i]
            st = r.state or {}
            left = None
            if st.get("mode") == "armed" and st.get("expires") is not None and self.t is not None:
                left = round(max(0.0, st["expires"] - self.t), 2)
            robots.append({"id": i, "pose": r.pose and [round(v, 4) for v in r.pose], "trail": list(r.trail),
                           "state": st or None, "armed_left_s": left, "disagrees": i in odd})
        return {
            "type": "state", "t": self.t, "robots": robots, "gestures": self.gestures[-40:],
            "gesture_count": len(self.gestures), "status": self.status, "eyes": self.eyes,
            "presence": dict(sorted(self.presence.items())), "collisions": self.collisions[-50:], "map": self.map,
            "counts": dict(self.counts), "dropped": self.dropped,
        }

    def snapshot_json(self) -> str:
        return json.dumps(self.snapshot(), separators=(",", ":"))
