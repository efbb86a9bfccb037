"""What Foxglove shows of a run, kept up to date from the bus and given out at a fixed rate:
`FoxgloveView.feed` takes every message as it arrives (its key and JSON payload, or the
operator's JPEG), `FoxgloveView.take` the messages due at the run's time ``t``, as
``(topic, foxglove message)`` (`hsi.foxglove.scene` says the topics).

The scene, the transforms and the image go out at most `RATE_HZ` times a second of the run's
clock (the world's entities once a second: they change only when the goal moves), every new scan
of the chosen robots (all for N <= `SCANS`, else robots 0..`SCANS`-1) at its own rate, the log as
it comes. The robots' part of the scene is encoded with numpy (`hsi.foxglove.wire`): the same
message as the SDK's objects make, five times faster at 10 000 robots. Both the live server (`hsi.foxglove.live`) and the recording (`hsi.console.recording`)
use one view: the same channels in both.
"""

from __future__ import annotations

import base64
import math

import numpy as np
from foxglove.messages import LogLevel

from hsi.foxglove import scene as fx
from hsi.foxglove import wire
from hsi.transport import Keys

RATE_HZ = 10.0
"""Scenes, transforms and images per second of the run's clock."""
WORLD_HZ = 1.0
"""The world's own entities (arena, walls, goal) per second: a late viewer sees them within a second."""
SCANS = 12
"""Robots whose laser scans are shown: all up to this many, else the first this many."""


class FoxgloveView:
    def __init__(self, keys: Keys, *, rate_hz: float = RATE_HZ, scans: int = SCANS) -> None:
        self.keys = keys
        self.period = 1.0 / rate_hz
        self.scans = scans
        p = "/" + keys.prefix
        self.topics = {"scene": f"{p}/scene", "tf": f"{p}/tf", "image": f"{p}/operator/image", "log": f"{p}/log"}
        self.world_map: dict | None = None
        self.poses: dict[int, tuple[float, float, float]] = {}
        self.batch: tuple | None = None  # the latest OdomBatch's (robot, x, y, theta)
        self.reached: list[bool] | None = None
        self.places: dict[int, tuple[float, float]] = {}
        self.laser: dict[int, tuple] = {}  # robot -> (stamp, angle_min, increment, ranges) not yet given out
        self.jpeg: bytes | None = None
        self.hand: dict | None = None  # the landmarks of the latest picture (landmark eyes), fractions of the frame
        self.logs: list[tuple[float, str, LogLevel]] = []
        self.interventions: dict[int, int] = {}
        self.new_interventions: dict[int, int] = {}
        self.decided: set[int] = set()  # heights whose command was logged (its first robot)
        self.events: set[tuple[str, int]] = set()  # gesture events logged, by (source, seq)
        self._next = -math.inf
        self._next_world = -math.inf

    def laser_topic(self, robot: int) -> str:
        return f"/{self.keys.prefix}/robot/{robot}/laser"

    # -- in -----------------------------------------------------------------------------------
    def feed(self, kind: str, key: str, o: dict | bytes) -> None:
        """One message off the bus: its kind (`hsi.transport.keys`), key and decoded JSON (the
        operator's frame: its JPEG bytes; the map: its dict). Malformed entries raise
        ValueError, KeyError or TypeError, and change nothing the caller relies on."""
        if kind == "map":
            self.world_map = o
            self._next_world = -math.inf
        elif kind == "odom":
            self.poses[int(o["robot"])] = (float(o["x"]), float(o["y"]), float(o["theta"]))
        elif kind == "odom_batch":
            self.batch = (o["robot"], o["x"], o["y"], o["theta"])
        elif kind == "scan":
            r = int(o["robot"])
            if r < self.scans:
                self.laser[r] = (float(o["stamp"]), float(o["angle_min"]), float(o["angle_increment"]),
                                 np.frombuffer(base64.urlsafe_b64decode(o["ranges"]), "<f4"))
        elif kind == "scan_batch":
            beams = int(o["beams"])
            ids = o["robot"]
            rows = [(j, int(r)) for j, r in enumerate(ids) if int(r) < self.scans]
            if rows:
                ranges = np.frombuffer(base64.urlsafe_b64decode(o["ranges"]), "<f4").reshape(len(ids), beams)
                for j, r in rows:
                    self.laser[r] = (float(o["stamp"]), float(o["angle_min"]), float(o["angle_increment"]), ranges[j])
        elif kind == "world_status":
            self.reached = list(o["reached"])
            for x, y in o.get("new_collisions", []):
                self.logs.append((float(o["stamp"]), f"collision at ({x:.2f}, {y:.2f}) m", LogLevel.Warning))
            if o.get("final"):
                self.logs.append((float(o["stamp"]), f"run ended: {sum(self.reached)} of {len(self.reached)} robots at the goal, "
                                                     f"{o['collisions']} collisions", LogLevel.Info))
        elif kind == "state":
            r = int(o["robot"])
            if o.get("target") is not None:
                self.places[r] = (float(o["target"][0]), float(o["target"][1]))
            n = int(o.get("interventions", 0))
            if n > self.interventions.get(r, 0):
                self.new_interventions[r] = self.new_interventions.get(r, 0) + n - self.interventions.get(r, 0)
            self.interventions[r] = n
            applied = int(o.get("decided", 0))  # commands applied so far: the latest is number applied - 1
            if applied > 0 and o.get("last_decision"):
                self._command(float(o["stamp"]), applied - 1, o["last_decision"], r)
        elif kind == "gesture":
            event = (o.get("source", ""), int(o["seq"]))
            if event in self.events:
                return  # the operator repeats its latest event (for robots that lost it): logged once
            self.events.add(event)
            self.logs.append((float(o["stamp"]), f"gesture {o['gesture']} (event {o['seq']}, confidence {float(o['confidence']):.2f})",
                              LogLevel.Info))
        elif kind == "decision":
            self._command(float(o["stamp"]), int(o["height"]), o["gesture"], int(o["robot"]))
        elif kind in ("estop", "resume"):
            level = LogLevel.Warning if kind == "estop" else LogLevel.Info
            self.logs.append((float(o["stamp"]), f"{'emergency stop' if kind == 'estop' else 'resume'} from {o.get('source') or '?'}",
                              level))
        elif kind == "frame":
            self.jpeg = bytes(o)
        elif kind == "eyes":
            self.hand = o.get("hand")  # (the eyes' view goes out just before its picture)

    def _command(self, t: float, height: int, gesture: str, robot: int) -> None:
        """A command applied, logged once: when its first robot applies it (a decision or a state says so)."""
        if height not in self.decided:
            self.decided.add(height)
            self.logs.append((t, f"command {height}: {gesture} applied (robot {robot} first)", LogLevel.Info))

    # -- out ----------------------------------------------------------------------------------
    def current_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every robot's latest pose: ids (N,) and (x, y, theta) rows (N, 3); a batch's entries
        over its robots' single messages."""
        ids = np.fromiter(self.poses, dtype=np.int64, count=len(self.poses))
        rows = np.array(list(self.poses.values()), dtype=float).reshape(-1, 3)
        if self.batch is not None:
            robots, xs, ys, ths = self.batch
            b_ids = np.asarray(robots, dtype=np.int64)
            keep = ~np.isin(ids, b_ids)
            ids = np.concatenate([ids[keep], b_ids])
            rows = np.concatenate([rows[keep], np.column_stack([xs, ys, ths]).astype(float).reshape(-1, 3)])
        return ids, rows

    @property
    def next_at(self) -> float:
        """When (s on the run's clock) the next scene is due."""
        return self._next

    def due(self, t: float) -> bool:
        return t >= self._next or bool(self.logs)

    def take_logs(self) -> list[tuple[str, object]]:
        """The log entries so far (they go out as they come)."""
        out = [(self.topics["log"], fx.log(ts, text, level=level)) for ts, text, level in self.logs]
        self.logs = []
        return out

    def skip(self, t: float) -> list[tuple[str, object]]:
        """What `take` would clear, cleared, and nothing built (nobody watches)."""
        self.laser, self.jpeg, self.new_interventions = {}, None, {}
        self._next = t + self.period - 1e-6
        return []

    def take(self, t: float) -> list[tuple[str, object]]:
        """Every message due at ``t`` (s on the run's clock): the log so far, and when a period
        has passed, the scene, the transforms, the new scans and the newest image."""
        out = self.take_logs()
        if t < self._next:
            return out
        self._next = t + self.period - 1e-6  # (ticks exactly one period apart pass despite rounding)
        poses = self.current_poses()
        radius = float((self.world_map or {}).get("radius", 0.1))
        world = None
        if self.world_map is not None and t >= self._next_world:
            world = fx.world_entities(self.world_map, t)
            self._next_world = t + 1.0 / WORLD_HZ - 1e-6
        ids, rows = poses
        if len(ids) or world or self.places:
            out.append((self.topics["scene"], wire.scene_update(t, ids, rows, radius, reached=self.reached, places_xy=self.places,
                                                                world=world)))
        if self.new_interventions:
            robots = sorted(self.new_interventions)
            shown = ", ".join(map(str, robots[:8])) + (f" and {len(robots) - 8} more" if len(robots) > 8 else "")
            out.append((self.topics["log"], fx.log(t, f"safety: {sum(self.new_interventions.values())} commands changed "
                                                      f"(robots {shown})", level=LogLevel.Warning)))
            self.new_interventions = {}
        near = np.flatnonzero(ids < self.scans)
        scanned = {int(ids[k]): tuple(map(float, rows[k])) for k in near[np.argsort(ids[near])]}
        if scanned:
            out.append((self.topics["tf"], fx.transforms(t, scanned)))
        for r, (ts, a0, inc, ranges) in sorted(self.laser.items()):
            out.append((self.laser_topic(r), fx.laser(ts, r, a0, inc, ranges)))
        self.laser = {}
        if self.jpeg is not None:
            out.append((self.topics["image"], fx.image(t, self.jpeg, self.hand)))
            self.jpeg = None
        return out


SHOWN = {"map", "odom", "odom_batch", "scan", "scan_batch", "world_status", "state", "gesture", "decision", "estop", "resume", "frame",
         "eyes"}
"""The kinds of message the view shows."""
