"""What the console shows, as one pure aggregate: feed it messages, ask it for a snapshot.

    view = SwarmView()
    view.feed(key, msg)        # a GestureEvent, Odom, OdomBatch, RobotState, WorldStatus, EyesView, Presence,
                               # or (onboard perception) Decision, Gossip, CameraFrame, HandShown
    view.snapshot()            # a JSON-ready dict: what the page draws, at most 10 times a second

No bus, no clock, no I/O: the live console (`hsi.console.server`) and the replay of a recording
(`hsi.console.replay`) feed the same view. Time is the run's clock as the messages say it (the
newest stamp seen), so a simulated run shows simulated seconds.

The figures (the majority's sequence, the commands applied at each height, the swarm metrics,
the commands and their response times) are the run's report's (`hsi.report.RunReport`, fed
every message the view is fed): the console shows what ``summary.json`` and ``hsi replay`` say.

Perception (`perception` of each robot's snapshot): what the robot says of its own eyes and
decisions: its own latest sighting (``sees``: its state's ``vote``; ``said``: the newest
sighting it signed in its gossip, which a lying robot makes differ), the commands it applied
(``decided``, its last `Decision`), its sequence digest and its injected fault. A robot stands
out (``sequence_differs``) when its digest differs from the majority's (the digest strictly
more robots hold than any other: `hsi.report.sequence_majority`, as ``hsi status`` says it) at
the same count, or when a command it applied differs from the one most robots applied at that
height (its `Decision` messages); and (``lags``) when its count has been behind the majority's
for `LAG_S` or more of the run's clock (robots apply each decision within a few hundred ms of
each other; a robot cut off from the agreement falls behind and stays there).

Grammar (``grammar`` of the snapshot; issue 19): every robot must run the same grammar. The
active one is the grammar the console was given (``--grammar``, or the run's), else the digest
most robots' states say; a robot whose state's ``grammar`` digest differs from it runs
``another_grammar`` (drawn red, as a robot whose commands differ). With the grammar's rules the
console shows them, and for an armed robot (a sequence begun, its state's ``armed``) the
sequences that can still complete (``open``: `hsi.grammar_file.Grammar.open_after`).

Swarm metrics (``metrics`` of the snapshot; `hsi.world.metrics`, as the report computes them):
the spread, lateral spread, polarization, formation error and centroid speed of the latest
complete odometry tick (a tick is complete when a newer stamp arrives), and the latest command's
response time (``response``: a Palm, Peace, C or L some robot's state acted on, its
``response_s`` None until it has covered 90 % of the change asked for). They need the world's
map (its formation and cruise speed): they begin with the first tick after it (None before).
"""

from __future__ import annotations

import json
from collections import Counter, deque
from dataclasses import dataclass, field

from hsi.grammar_file import Grammar
from hsi.messages import (CameraFrame, Decision, EyesView, GestureEvent, Gossip, HandShown, Message, Odom, OdomBatch, Override,
                          RobotState, WorldStatus)
from hsi.report import RunReport, Setup, majority
from hsi.swarm.gesture_log import GestureLog
from hsi.transport import Keys
from hsi.transport.base import Presence

TRAIL = 200  # points kept per robot for its trail
TRAIL_STEP = 0.02  # m a robot moves before its trail gets a new point
LAG_S = 2.0
"""s of the run's clock a robot's count of applied commands may stay behind the majority's
count before it is shown as lagging."""
HEIGHTS = 512  # applied commands remembered per robot (and heights across the swarm), to compare sequences


def _rule(rule) -> dict:
    """A grammar's rule as the page shows it: its sequence, behaviour, when, and its arguments."""
    args = rule.model_dump(mode="json", exclude={"sequence", "behaviour", "when"})
    return {"sequence": list(rule.sequence), "behaviour": rule.behaviour, "when": rule.when,
            "args": {k: v for k, v in args.items() if v is not None}}


@dataclass
class RobotView:
    pose: tuple[float, float, float] | None = None  # m, m, rad
    trail: deque = field(default_factory=lambda: deque(maxlen=TRAIL))
    state: dict | None = None  # the robot's latest RobotState, as JSON
    decision: dict | None = None  # its latest Decision (highest height), as the page shows it
    said: dict | None = None  # the newest sighting it signed in its own gossip: gesture, t, confidence
    gossip: int = 0  # its gossip messages heard
    camera: dict | None = None  # its latest camera frame's description (t, seen, visible, bytes); the JPEG is the server's


class SwarmView:
    """The console's picture of the swarm, built from the messages it has seen."""

    def __init__(self, keys: Keys = Keys(), grammar: Grammar | None = None) -> None:
        self.keys = keys
        self.grammar = grammar  # the swarm's grammar as the console was told it (None: the robots' majority)
        self.report = RunReport(keys=keys, heights=HEIGHTS)  # every figure (its setup: the world's map, when it comes)
        self.t: float | None = None  # s, newest stamp seen on the run's clock
        self.robots: dict[int, RobotView] = {}
        self.gestures: list[dict] = []  # each event once, in arrival order
        self._log = GestureLog()  # de-duplication by (source, seq)
        self._overrides: set[tuple[str, str, int]] = set()  # (key, source, seq) of the e-stops and Resumes listed
        self.status: dict | None = None  # the world's latest WorldStatus
        self.eyes: dict | None = None
        self.presence: dict[str, bool] = {}  # role ("world", "operator", "robot/0", ...) -> up
        self.collisions: list[dict] = []  # where and when the collision counter went up
        self._map: dict | None = None  # the world's map config (arena, walls, goal)
        self.counts: Counter[str] = Counter()  # messages seen per kind
        self.dropped = 0  # messages the console itself dropped (its inbox overflowed)
        self.frame_stamp: float | None = None
        self.hand: dict | None = None  # what the simulated hand shows (onboard perception)
        self._reached: dict[int, float] = {}  # count k -> when (the run's clock) the majority's count first reached k

    @property
    def map(self) -> dict | None:
        return self._map

    @map.setter
    def map(self, world_map: dict | None) -> None:
        """The world's map; the first one sets the report up (the swarm, its formation, cruise speed)."""
        if world_map is not None and self._map is None:
            self.report.set_up(Setup.from_map(world_map))
        self._map = world_map

    def _clock(self, stamp: float) -> None:
        if self.t is None or stamp > self.t:
            self.t = stamp

    def _robot(self, robot: int) -> RobotView:
        """``robot``'s view, made when first needed (not one made and dropped a message, as
        ``setdefault`` would: a view holds a deque)."""
        r = self.robots.get(robot)
        if r is None:
            r = self.robots[robot] = RobotView()
        return r

    def _pose(self, robot: int, x: float, y: float, theta: float) -> None:
        r = self._robot(robot)
        r.pose = (x, y, theta)
        if not r.trail or abs(x - r.trail[-1][0]) + abs(y - r.trail[-1][1]) >= TRAIL_STEP:
            r.trail.append((round(x, 3), round(y, 3)))

    def metrics(self) -> dict:
        """The swarm metrics now (see the module's docstring), JSON-ready."""
        out: dict = {"robots": sum(r.pose is not None for r in self.robots.values()), "spread_m": None, "lateral_spread_m": None,
                     "polarization": None, "formation_error_m": None, "centroid_speed_mps": None, "response": None}
        m = self.report.metrics
        latest = m.latest() if m is not None else None
        if latest is not None:
            out |= {k: None if latest[k] is None else round(latest[k], 4) for k in
                    ("spread_m", "lateral_spread_m", "polarization", "formation_error_m", "centroid_speed_mps")}
        commands = self.report.commands()
        if commands:
            c = commands[-1]
            out["response"] = {"gesture": c.gesture, "t": c.t, "robots": c.robots, "response_s": None}
            if latest is not None:
                (out["response"],) = m.responses([c], cruise_speed=self.report.setup.cruise_speed or 0.0)
        return out

    def feed(self, key: str, msg: Message) -> None:
        self.report.feed(key, msg)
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
            r = self._robot(msg.robot)
            r.state = msg.model_dump(mode="json")
            self._clock(msg.stamp)
            self._note_majority()
            self.counts["state"] += 1
        elif isinstance(msg, Decision):
            self._decision(key, msg)
        elif isinstance(msg, Gossip):
            self.counts["vote"] += 1
            if self.keys.robot_of(key) == msg.robot:  # (gossip on another robot's key says nothing of that robot)
                r = self._robot(msg.robot)
                r.gossip += 1
                own = [v for v in msg.votes if v.kind == "obs" and v.robot == msg.robot and v.gesture is not None]
                for v in own:
                    if r.said is None or v.stamp >= r.said["t"]:
                        r.said = {"gesture": v.gesture, "t": v.stamp, "confidence": round(v.confidence, 3)}
                self._clock(msg.stamp)
        elif isinstance(msg, CameraFrame):
            self.counts["camera"] += 1
            if self.keys.robot_of(key) == msg.robot:
                self._robot(msg.robot).camera = {
                    "t": msg.stamp, "seen": msg.seen, "visible": bool(msg.jpeg), "bytes": len(msg.jpeg),
                    "width": msg.width, "height": msg.height}
        elif isinstance(msg, HandShown):
            self.hand = {"gesture": msg.gesture, "t": msg.stamp}
            self.counts["hand"] += 1
        elif isinstance(msg, GestureEvent):
            self.counts["gesture"] += 1
            if self._log.add(msg):
                self.gestures.append({"gesture": msg.gesture, "t": msg.stamp, "source": msg.source, "seq": msg.seq,
                                      "confidence": round(msg.confidence, 3)})
        elif isinstance(msg, Override):  # the e-stop or the Resume: no gesture, listed with them by its kind (estop, resume)
            kind = self.keys.kind(key).name
            self.counts[kind] += 1
            if (key, msg.source, msg.seq) not in self._overrides:
                self._overrides.add((key, msg.source, msg.seq))
                self.gestures.append({"gesture": kind, "t": msg.stamp, "source": msg.source, "seq": msg.seq, "confidence": 1.0})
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

    def _decision(self, key: str, msg: Decision) -> None:
        self.counts["decision"] += 1
        if self.keys.robot_of(key) != msg.robot:
            return  # a decision on another robot's key says nothing of either
        r = self._robot(msg.robot)
        self._clock(msg.stamp)
        if r.decision is None or msg.height >= r.decision["height"]:
            r.decision = {"gesture": msg.gesture, "height": msg.height, "t": msg.stamp, "seen": msg.seen, "round": msg.round,
                          "voters": msg.voters[:12], "voter_count": len(msg.voters), "perception": msg.perception}

    def _note_majority(self) -> None:
        """When the majority's count of applied commands first reached each value (for lags)."""
        common = self.majority()["decided"]
        if common is None or self.t is None:
            return
        for k in range(common, 0, -1):
            if k in self._reached:
                break
            self._reached[k] = self.t

    def majority(self) -> dict:
        """The sequence digest most robots' states hold (None when tied) and its count of
        commands (`hsi.report.sequence_majority`)."""
        return self.report.sequence_majority()

    def _height_majorities(self) -> dict[int, str | None]:
        """Height -> the command most robots applied there (None: a tie), for the heights where
        robots applied different commands (elsewhere nobody differs from anybody)."""
        return {h: majority(c) for h, c in self.report.heights.items() if len(c) > 1}

    def perception(self, robot: int, majority: dict | None = None, heights: dict[int, str | None] | None = None) -> dict | None:
        """What ``robot`` says it saw and decided, and whether it stands out (the module's
        docstring). ``majority`` and ``heights``: `majority` and `_height_majorities`, when the
        caller has them already (a snapshot asks once for every robot)."""
        r = self.robots.get(robot)
        if r is None:
            return None
        majority = self.majority() if majority is None else majority
        heights = self._height_majorities() if heights is None else heights
        st = r.state or {}
        decided = st.get("decided")
        if r.decision is not None:
            decided = max(decided or 0, r.decision["height"] + 1)
        differs = bool(st) and majority["sequence"] is not None and st["decided"] == majority["decided"] \
            and st["sequence"] != majority["sequence"]
        applied = self.report.applied.get(robot, {})
        wrong = sorted(h for h, m in heights.items() if m is not None and applied.get(h, m) != m)
        lag = None
        if st and majority["decided"] is not None and st["decided"] < majority["decided"] and self.t is not None:
            lag = round(max(0.0, self.t - self._reached.get(st["decided"] + 1, self.t)), 3)
        # what it told the others differs from what its camera saw, as of its state (a state older
        # than the sighting it signed says nothing of that sighting)
        said_differs = bool(st) and r.said is not None and st.get("vote") is not None and st["stamp"] >= r.said["t"] \
            and r.said["gesture"] != st["vote"]
        return {
            "mode": st.get("perception"), "sees": st.get("vote"), "said": r.said, "said_differs": said_differs, "decided": decided, "last": r.decision,
            "sequence": st.get("sequence"), "faulty": st.get("faulty") or "", "gossip": r.gossip, "camera": r.camera,
            "sequence_differs": differs or bool(wrong), "differs_at": wrong[:8], "lag_s": lag,
            "lags": lag is not None and lag >= LAG_S,
        }

    def disagreeing(self) -> list[int]:
        """Robots whose (mode, cohesion step) differs from the majority's ("done" robots agree with anyone)."""
        held = {i: (r.state["mode"], r.state["cohesion_step"]) for i, r in self.robots.items()
                if r.state is not None and r.state["mode"] != "done"}
        if len(held) < 2:
            return []
        majority, _ = Counter(held.values()).most_common(1)[0]
        return sorted(i for i, h in held.items() if h != majority)

    def active_grammar(self) -> dict:
        """The grammar the swarm is to run: ``digest`` (the console's grammar's, else the one most
        robots' states say: None for a tie), ``name``, ``stop``, ``resume``, ``arm_timeout_s`` and
        ``rules`` (None without the console's grammar: only its digest is known), ``given``
        (the console holds its rules), ``held`` (robots per digest) and ``another`` (the robots
        whose digest differs from the active one, by id)."""
        held = Counter(r.state.get("grammar", "") for r in self.robots.values() if r.state is not None)
        g = self.grammar
        digest = g.digest if g is not None else majority(held)
        another = sorted(i for i, r in self.robots.items()
                         if r.state is not None and digest is not None and r.state.get("grammar", "") != digest)
        out = {"given": g is not None, "digest": digest, "held": dict(sorted(held.items())), "another": another,
               "name": None, "stop": None, "resume": None, "arm_timeout_s": None, "rules": None}
        if g is not None:
            out |= {"name": g.name or None, "stop": g.stop, "resume": g.resume, "arm_timeout_s": g.arm_timeout_s,
                    "rules": [_rule(r) for r in sorted(g.rules, key=lambda r: r.sequence)]}
        return out

    def open_sequences(self, robot: int) -> list[dict] | None:
        """The rules ``robot`` can still complete from the sequence it has begun (its state's
        ``armed``), each with the gestures still to show (``next``); None when it has begun none,
        or when the console does not hold the robot's grammar (none given, or it runs another)."""
        r = self.robots.get(robot)
        st = r.state if r is not None else None
        if not st or not st.get("armed") or self.grammar is None or st.get("grammar", "") not in ("", self.grammar.digest):
            return None
        shown = tuple(st["armed"])
        return [_rule(rule) | {"next": list(rule.sequence[len(shown):])} for rule in self.grammar.open_after(shown)]

    def snapshot(self) -> dict:
        """Everything the page draws, JSON-ready."""
        odd = set(self.disagreeing())
        grammar = self.active_grammar()
        another = set(grammar["another"])
        majority, heights = self.majority(), self._height_majorities()
        robots, modes = [], Counter()
        for i in sorted(self.robots):
            r = self.robots[i]
            st = r.state or {}
            left = None
            if st.get("mode") == "armed" and st.get("expires") is not None and self.t is not None:
                left = round(max(0.0, st["expires"] - self.t), 2)
            seen = self.perception(i, majority, heights)
            if st.get("perception"):
                modes[st["perception"]] += 1
            robots.append({"id": i, "pose": r.pose and [round(v, 4) for v in r.pose], "trail": list(r.trail),
                           "state": st or None, "armed_left_s": left, "disagrees": i in odd, "perception": seen,
                           "perception_odd": bool(seen["sequence_differs"] or seen["lags"]),
                           "another_grammar": i in another, "open": self.open_sequences(i)})
        digests = {r["perception"]["sequence"] for r in robots if r["state"] is not None}
        return {
            "perception": max(sorted(modes), key=lambda m: modes[m]) if modes else None,
            "sequences": {"majority": majority, "agree": len(digests) <= 1,
                          "odd": [r["id"] for r in robots if r["perception_odd"]]},
            "hand": self.hand, "grammar": grammar,
            "type": "state", "t": self.t, "robots": robots, "gestures": self.gestures[-40:],
            "gesture_count": len(self.gestures), "status": self.status, "eyes": self.eyes,
            "presence": dict(sorted(self.presence.items())), "collisions": self.collisions[-50:], "map": self.map,
            "counts": dict(self.counts), "dropped": self.dropped, "metrics": self.metrics(),
        }

    def snapshot_json(self) -> str:
        return json.dumps(self.snapshot(), separators=(",", ":"))
