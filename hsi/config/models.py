"""Typed configuration: one pydantic model per component, every field with its unit.

The files they are read from and the loaders are `hsi.config.loaders`; the geometry the models
share is `hsi.config.geometry`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import numpy as np

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from hsi import lattice
from hsi.config.files import ConfigError
from hsi.config.geometry import ahead_of_back, interval, max_spacing
from hsi.config.grammars import load_grammar
from hsi.grammar_file import Grammar


class Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class LidarConfig(Frozen):
    """Each robot's laser scanner, the TurtleBot3 Burger's LDS-01 by default: ``beams`` bearings,
    ``angle_increment`` apart counter-clockwise from ``angle_min`` (0 = the robot's heading),
    a range between ``range_min`` and ``range_max`` or no return (0.0, as the LDS-01's ROS driver
    publishes), one revolution every ``1 / rate_hz`` s. Simulated ranges carry seeded Gaussian
    noise of ``noise_m`` up to ``noise_knee_m`` and ``noise_fraction`` of the range beyond."""

    beams: int = Field(360, ge=8, le=4096)
    angle_min: float = Field(0.0, description="rad, the first beam's bearing from the heading")
    angle_increment: float = Field(2 * math.pi / 360, gt=0, description="rad between two beams")
    range_min: float = Field(0.12, gt=0, description="m, nearer than this: no return (the blind zone)")
    range_max: float = Field(3.5, gt=0, description="m, farther than this: no return")
    rate_hz: float = Field(5.0, gt=0, description="Hz, revolutions per second")
    noise_m: float = Field(0.01, ge=0, description="m, range noise (std) up to noise_knee_m")
    noise_knee_m: float = Field(0.5, gt=0, description="m")
    noise_fraction: float = Field(0.02, ge=0, description="range noise (std) beyond the knee, as a fraction of the range")

    @model_validator(mode="after")
    def _ranges(self) -> "LidarConfig":
        if not self.range_min < self.range_max:
            raise ValueError(f"range_min {self.range_min} m must be below range_max {self.range_max} m")
        return self


class SafetyConfig(Frozen):
    """The safety filter between each robot's controller and its wheels (`hsi.swarm.safety`)."""

    enabled: bool = Field(True, description="filter every command through the robot's own scan (hsi run --safety on|off)")
    distance: float = Field(0.04, ge=0, description="m, the filter keeps this much free space around the robot's body")
    reach: float = Field(1.0, gt=0, description="m, obstacle points farther than this from where the scan was taken are not considered")
    gamma_max: float = Field(2.0, gt=0, description="1/s, the barrier's fastest decay rate (lowered with latency: gamma <= 1 / (e * tau))")
    stale_scan_s: float = Field(1.0, gt=0, description="s, the robot holds still when its latest scan is older than this (or there is none)")


class RobotConfig(Frozen):
    """A robot profile: body, actuator limits and the waypoint controller's parameters."""

    name: str = "burger"
    radius: float = Field(0.105, gt=0, description="m, footprint radius")
    wheel_separation: float = Field(0.160, gt=0, description="m")
    max_v: float = Field(0.22, gt=0, description="m/s, actuator limit")
    max_omega: float = Field(2.84, gt=0, description="rad/s, actuator limit")
    v0: float = Field(0.15, gt=0, description="m/s, the constant forward speed of the paper's controller")
    kp: float = Field(4.0, gt=0, description="1/s, heading gain: omega = kp * heading error")
    slow_turns: bool = Field(True, description="scale v0 by max(cos(heading error), 0); false = the paper's constant v0")
    predict_latency: bool = Field(False, description="steer from the pose predicted for when the command lands (dead reckoning over the odometry's age)")
    accept_radius: float = Field(0.05, gt=0, description="m, a waypoint counts as reached within this distance")
    waypoints: int = Field(10, ge=1, description="M: waypoints between the robot and the goal line")
    stale_odom_s: float = Field(1.0, gt=0, description="s, the robot holds still when odometry is older than this")
    lidar: LidarConfig = LidarConfig()
    safety: SafetyConfig = SafetyConfig()

    @model_validator(mode="after")
    def _v0_within_limits(self) -> "RobotConfig":
        if self.v0 > self.max_v:
            raise ValueError(f"v0 = {self.v0} m/s exceeds max_v = {self.max_v} m/s")
        return self


class Arena(Frozen):
    length: float = Field(gt=0, description="m, along x, the direction of travel, for a single row (a formation of several rows adds its depth)")
    width: float | Literal["auto"] = Field(description="m, along y; 'auto' fits the swarm (field world)")


class Wall(Frozen):
    """A wall across the arena at ``x`` (from y = 0 to y = width), with openings."""

    x: float = Field(description="m, position of the wall's centreline")
    thickness: float = Field(0.05, gt=0, description="m")
    openings: list[tuple[float, float]] = Field(default_factory=list, description="m, (y_low, y_high) gaps")

    @field_validator("openings")
    @classmethod
    def _ordered(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        for lo, hi in v:
            if not lo < hi:
                raise ValueError(f"opening ({lo}, {hi}) must have y_low < y_high")
        return sorted(v)


class Box(Frozen):
    """An axis-aligned box, ``x = [x0, x1]`` by ``y = [y0, y1]`` (m), each low end below its high end."""

    x: tuple[float, float] = Field(description="m, (x_low, x_high)")
    y: tuple[float, float] = Field(description="m, (y_low, y_high)")

    @field_validator("x", "y")
    @classmethod
    def _ordered(cls, v: tuple[float, float], info) -> tuple[float, float]:
        return interval(v, info.field_name)

    @property
    def box(self) -> tuple[float, float, float, float]:
        return (self.x[0], self.y[0], self.x[1], self.y[1])


class Block(Box):
    """A solid axis-aligned box: a wall in any direction (the sides of an L-shaped corridor),
    with no openings of its own."""


class GoalRegion(Box):
    """The goal as an axis-aligned region: a robot has reached it when its centre lies inside
    (within the world's ``goal_tolerance``). Without it the goal is the line ``x = swarm.goal_x``:
    a robot has reached it once past it."""


class Swarm(Frozen):
    """Where the robots start and where they go; the cohesion behaviour's geometry."""

    count: int = Field(3, ge=1, le=100_000)
    start_x: float = Field(description="m, the start line (robots are placed on it)")
    centre_y: float | Literal["auto"] = Field("auto", description="m, lateral centre of the formation")
    spacing: float = Field(gt=0, description="m, initial lateral spacing between neighbours")
    goal_x: float = Field(description="m, the goal line")
    y_offset: float = Field(gt=0, description="m, one cohesion step changes the spacing by this")
    min_spacing: float = Field(0.3, gt=0, description="m, cohesion never brings neighbours closer")
    wall_margin: float = Field(0.05, ge=0, description="m, cohesion keeps outer robots this far inside the arena")
    jitter: float = Field(0.005, ge=0, description="m, std of the seeded start-position noise")
    formation: lattice.Shape = Field("line", description="line (one row, the paper's), grid (rows and columns), hex (odd rows shifted half a spacing) or wedge (a V pointing ahead)")
    columns: int | None = Field(None, ge=1, description="robots per row of a grid or hex; default ceil(sqrt(count))")
    row_spacing: float | None = Field(None, gt=0, description="m between rows (fixed; cohesion acts across rows); default: spacing (grid), spacing * sqrt(3) / 2 (hex)")

    def place(self, robot: int) -> lattice.Place:
        return lattice.place(robot, self.count, self.formation, self.columns)

    @property
    def reach(self) -> float:
        """The outermost robot's |lateral rank|: it sits ``reach * spacing`` from the centre line."""
        return lattice.reach(self.count, self.formation, self.columns)

    @property
    def row_pitch(self) -> float:
        """m between two rows."""
        if self.row_spacing is not None:
            return self.row_spacing
        return lattice.pitch(self.formation, self.spacing) if self.formation != "line" else self.spacing

    @property
    def depth(self) -> float:
        """m from the back row to the front row."""
        return lattice.depth_rows(self.count, self.formation, self.columns) * self.row_pitch


class Operator(Frozen):
    """The scripted operator: how long each gesture is shown."""

    hold_s: float = Field(1.0, gt=0, description="s, each planned gesture is shown this long")
    gap_s: float = Field(0.4, ge=0, description="s, hand out of view between two gestures")
    fps: float = Field(30.0, gt=0, description="frames/s of the (simulated) camera")
    repeat_s: float = Field(1.0, gt=0, description="s between repeats of the latest gesture event (for lossy links)")
    trigger: Literal["mean", "last"] = Field(
        "mean", description="a plan step fires on the swarm's mean progress, or on the progress of the robot furthest behind")


class OperatorPlace(Frozen):
    """Where the operator stands, and where the palm faces (onboard perception: the robots'
    cameras see the hand from there)."""

    x: float = Field(description="m")
    y: float = Field(description="m")
    facing_deg: float = Field(180.0, description="degrees, the direction the palm faces (180: towards -x, the start line)")
    hand_height_m: float = Field(1.2, gt=0, le=3.0, description="m, how high the hand is held (a robot hides it only where "
                                 "the sight line runs below the robot's top)")


class PerceptionConfig(Frozen):
    """Who recognises the gestures (``--perception``): the operator's one camera and classifier
    (``central``, the paper's), or every robot its own, agreeing by consensus (``onboard``,
    `hsi.swarm.consensus`)."""

    mode: Literal["central", "onboard"] = "central"
    radio_range_m: float | None = Field(None, gt=0, description="m, in simulation a robot hears only robots this near "
                                        "(None: every robot); votes are then relayed robot to robot")
    relay: bool | None = Field(None, description="pass on the votes heard to the robots around, and send again every vote "
                               "of an open decision (None: when radio_range_m is set)")
    resend_s: float = Field(0.5, gt=0, description="s between two sends of a robot's own votes while a decision is open (lossy links)")
    propose_timeout_s: float = Field(0.3, gt=0, description="s a robot waits for a round's proposal (round 0; +per_round_s each round)")
    vote_timeout_s: float = Field(0.2, gt=0, description="s a robot waits for more votes once more than two thirds voted")
    per_round_s: float = Field(0.1, ge=0, description="s added to every timeout per round")
    repeat_gap_s: float = Field(1.0, ge=0, description="s between two sightings of one gesture for them to be two commands in a row")
    evidence: int | None = Field(None, ge=1, description="robots that must have seen a gesture for it to be decided "
                                 "(None: more than a third of them, so that faulty robots below a third can never make a "
                                 "command; fewer lets a deep formation whose back rows cannot see decide, and tolerates "
                                 "evidence - 1 faulty robots)")
    publish_decisions: bool | None = Field(None, description="every robot publishes each command it applies (Decision on "
                                           "hsi/robot/<id>/decision) and the operator what its hand shows (hsi/operator/hand), "
                                           "for the decision latency (None: with onboard perception only)")
    camera_fps: float = Field(15.0, gt=0, description="frames/s of each robot's camera")
    camera_noise: float = Field(0.01, ge=0, le=1, description="share (0..1) of each robot camera's pixels turned to salt "
                                "and pepper, per frame (`hsi.vision.view`)")
    camera_roll_deg: float = Field(3.0, ge=0, description="degrees, standard deviation of each robot camera's roll per frame")
    secret: str = Field("hsi", min_length=1, max_length=64, description="names the swarm: its robots' signing keys derive from it (hsi.swarm.signing)")

    @property
    def decisions_on_bus(self) -> bool:
        return self.mode == "onboard" if self.publish_decisions is None else self.publish_decisions

    @property
    def relays(self) -> bool:
        return self.radio_range_m is not None if self.relay is None else self.relay


class WorldConfig(Frozen):
    name: str
    description: str = ""
    arena: Arena
    walls: list[Wall] = Field(default_factory=list)
    blocks: list[Block] = Field(default_factory=list, description="solid axis-aligned boxes: walls in any direction")
    goal: GoalRegion | None = Field(None, description="the goal as a region (None: the line x = swarm.goal_x)")
    swarm: Swarm
    robot: RobotConfig = RobotConfig()
    operator: Operator = Operator()
    operator_at: OperatorPlace | None = Field(None, description="where the operator stands (onboard perception); "
                                      "None: 1 m beyond the goal line, on the centre line, the palm towards the swarm")
    perception: PerceptionConfig = PerceptionConfig()
    grammar: Grammar = Field(default_factory=lambda: load_grammar(), description="the gesture grammar every robot runs "
                             "(a world file may name one: a name from configs/grammars or a .toml path; --grammar overrides it)")
    plan: str = Field("0:Peace", description="the scripted operator's default plan")
    dt: float = Field(0.01, gt=0, le=0.1, description="s, physics step")
    odom_rate: float = Field(10.0, gt=0, description="Hz, odometry and control rate")
    time_limit_s: float = Field(240.0, gt=0, description="s of simulated time before the run ends")
    clearance_every: int = Field(1, ge=1, description="physics steps between two measurements of the minimum clearance")
    goal_tolerance: float = Field(0.08, ge=0, description="m, a robot has reached the goal line within this")

    @field_validator("grammar", mode="before")
    @classmethod
    def _grammar_by_name(cls, v: object) -> object:
        return load_grammar(v) if isinstance(v, str) else v

    @property
    def width(self) -> float:
        """Arena width in metres ('auto' resolved: the formation with 1 m each side)."""
        if self.arena.width != "auto":
            return self.arena.width
        return 2 * self.swarm.reach * self.swarm.spacing + 2.0

    @property
    def length(self) -> float:
        """Arena length in metres: ``arena.length`` plus the formation's depth (0 for a line)."""
        depth = self.swarm.depth
        return self.arena.length + depth if depth else self.arena.length

    @property
    def centre_y(self) -> float:
        return self.width / 2 if self.swarm.centre_y == "auto" else self.swarm.centre_y

    @property
    def control_steps(self) -> int:
        """Physics steps per odometry/control tick."""
        return max(1, round(1.0 / (self.odom_rate * self.dt)))

    @property
    def operator_place(self) -> OperatorPlace:
        """`operator_at`, or its default: 1 m beyond the goal line of the front row, on the centre line."""
        if self.operator_at is not None:
            return self.operator_at
        return OperatorPlace(x=self.swarm.goal_x + self.swarm.depth + 1.0, y=self.centre_y)

    def start_y(self, robot: int) -> float:
        return self.centre_y + self.rank(robot) * self.swarm.spacing

    def start_x(self, robot: int) -> float:
        """The robot's row on the start line: the back row on ``start_x``, the others ahead of it."""
        return ahead_of_back(self.swarm.start_x, self.swarm.place(robot), self.swarm.row_pitch)

    def rank(self, robot: int) -> float:
        """Signed lateral place in the formation: -1, 0, 1 for three robots in a line (0 is the middle)."""
        return self.swarm.place(robot).rank

    def wall_boxes(self) -> list[tuple[float, float, float, float]]:
        """The solid parts of every wall as axis-aligned boxes ``(x0, y0, x1, y1)`` (m)."""
        boxes = []
        for w in self.walls:
            y = 0.0
            for lo, hi in [*w.openings, (self.width, self.width)]:
                if lo > y:
                    boxes.append((w.x - w.thickness / 2, y, w.x + w.thickness / 2, min(lo, self.width)))
                y = max(y, hi)
        return boxes + [b.box for b in self.blocks]

    def reached(self, poses: np.ndarray) -> np.ndarray:
        """Which robots of ``poses`` (``(N, >= 2)``: x, y, ...) have reached the goal: past the goal
        line ``goal_x`` (less ``goal_tolerance``), or, with a `GoalRegion`, inside it (within the tolerance)."""
        t = self.goal_tolerance
        if self.goal is None:
            return poses[:, 0] >= self.swarm.goal_x - t
        (x0, x1), (y0, y1) = self.goal.x, self.goal.y
        x, y = poses[:, 0], poses[:, 1]
        return (x >= x0 - t) & (x <= x1 + t) & (y >= y0 - t) & (y <= y1 + t)

    @model_validator(mode="after")
    def _geometry(self) -> "WorldConfig":
        s, r = self.swarm, self.robot
        if not 0 < s.start_x < s.goal_x < self.arena.length:
            raise ValueError(f"need 0 < start_x ({s.start_x}) < goal_x ({s.goal_x}) < arena length ({self.arena.length})")
        if s.min_spacing <= 2 * r.radius:
            raise ValueError(f"min_spacing {s.min_spacing} m must exceed a robot's diameter {2 * r.radius} m")
        if s.depth and s.row_pitch <= 2 * r.radius:
            raise ValueError(f"row spacing {s.row_pitch:.3f} m must exceed a robot's diameter {2 * r.radius} m")
        half = s.reach * s.spacing + r.radius
        if self.centre_y - half < 0 or self.centre_y + half > self.width:
            raise ValueError(f"{s.count} robots {s.spacing} m apart do not fit in the arena's width {self.width} m")
        for w in self.walls:
            if not s.start_x + s.depth < w.x < s.goal_x:
                raise ValueError(f"wall at x = {w.x} m must lie between the start line of the front row ({s.start_x + s.depth:g} m) and the goal line")
        L, W = self.length, self.width
        for k, b in enumerate(self.blocks):
            if not (0 <= b.x[0] and b.x[1] <= L and 0 <= b.y[0] and b.y[1] <= W):
                raise ValueError(f"block {k} (x = {list(b.x)}, y = {list(b.y)}) must lie inside the arena (0..{L:g} x 0..{W:g} m)")
            for i in range(s.count):
                dx = max(b.x[0] - self.start_x(i), 0.0, self.start_x(i) - b.x[1])
                dy = max(b.y[0] - self.start_y(i), 0.0, self.start_y(i) - b.y[1])
                if math.hypot(dx, dy) <= r.radius:
                    raise ValueError(f"block {k} (x = {list(b.x)}, y = {list(b.y)}) overlaps robot {i}'s start")
        if (g := self.goal) is not None:
            if not (0 <= g.x[0] and g.x[1] <= L and 0 <= g.y[0] and g.y[1] <= W):
                raise ValueError(f"goal region (x = {list(g.x)}, y = {list(g.y)}) must lie inside the arena (0..{L:g} x 0..{W:g} m)")
            for k, b in enumerate(self.blocks):
                if b.x[0] <= g.x[0] and g.x[1] <= b.x[1] and b.y[0] <= g.y[0] and g.y[1] <= b.y[1]:
                    raise ValueError(f"goal region (x = {list(g.x)}, y = {list(g.y)}) lies inside block {k}: no robot can reach it")
        if not math.isfinite(self.time_limit_s):
            raise ValueError("time_limit_s must be finite")
        return self


class TransportConfig(Frozen):
    """How components reach each other. ``memory``: in-process, deterministic. ``zenoh``: real
    sessions on loopback (in one process, a router hub and one client session per component)."""

    kind: Literal["memory", "zenoh"] = "zenoh"
    prefix: str = Field("hsi", pattern=r"^[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*$", description="key prefix")
    mode: Literal["peer", "client", "router"] | None = Field(
        None, description="zenoh mode of a standalone process; default: router for `hsi world`, client for the others")
    listen: list[str] | None = Field(None, description="zenoh endpoints to listen on, e.g. tcp/127.0.0.1:7447")
    connect: list[str] | None = Field(None, description="zenoh endpoints to connect to")
    zenoh_config: Path | None = Field(None, description="a zenoh JSON5 config file, used as written")
    delay_s: float = Field(0.0, ge=0, description="s, added to every received message (fault injection)")
    loss: float = Field(0.0, ge=0, lt=1, description="fraction of received messages dropped (fault injection)")
    secure: Path | None = Field(None, description="a testbed's key folder (`hsi keys`): mutual TLS, every process its role's certificate, the hub's access control")

    @model_validator(mode="after")
    def _secure(self) -> "TransportConfig":
        if self.secure is None:
            return self
        if not self.secure.is_dir():
            raise ValueError(f"not a key folder: {self.secure} (make one with: hsi keys init {self.secure})")
        if self.kind != "zenoh":
            raise ValueError("needs the zenoh transport")
        if self.zenoh_config is not None:
            raise ValueError("cannot be combined with --zenoh-config (the secure profile writes the whole zenoh config)")
        if self.mode not in (None, "client"):
            raise ValueError(f"needs client mode, not {self.mode} (a peer links to the others directly, around the hub)")
        for endpoint in (self.listen or []) + (self.connect or []):
            if not endpoint.startswith("tls/"):
                raise ValueError(f"needs tls/ endpoints; {endpoint!r} is not (e.g. tls/192.168.1.10:7447)")
        return self

    @field_validator("listen", "connect")
    @classmethod
    def _endpoints(cls, v: list[str] | None) -> list[str] | None:
        for endpoint in v or []:
            if "/" not in endpoint:
                raise ValueError(f"bad zenoh endpoint {endpoint!r}: use e.g. tcp/127.0.0.1:7447")
        return v

    @field_validator("zenoh_config")
    @classmethod
    def _config_file(cls, v: Path | None) -> Path | None:
        if v is not None and not v.is_file():
            raise ValueError(f"zenoh config file not found: {v}")
        return v


class Ros2Config(Frozen):
    """How to reach ROS 2 TurtleBot3s through zenoh-bridge-ros2dds."""

    distro: Literal["humble", "jazzy"] = Field("humble", description="humble: Twist commands; jazzy: TwistStamped")
    namespace: str = Field("tb3_{id}", description="each robot's ROS namespace, {id} = robot id")


class AgentParams(Frozen):
    """Everything one robot agent needs, and nothing about the other robots but the formation's
    shape: its place (rank) in it, the centre line and the spacing bounds. Derived from a world
    config (`from_world`) or read from a per-robot TOML file (``hsi robot --params``)."""

    robot: int = Field(ge=0)
    count: int = Field(ge=1, description="robots in the swarm: with the shape, gives this robot's place")
    formation: lattice.Shape = Field("line", description="the formation's shape (hsi.lattice)")
    columns: int | None = Field(None, ge=1, description="robots per row of a grid or hex; default ceil(sqrt(count))")
    row_spacing: float = Field(0.0, ge=0, description="m between two rows (unused for a line)")
    start_x: float = Field(description="m, the start line of the back row")
    goal_x: float = Field(description="m, the goal line (the back row's goal; rows ahead of it go as much farther)")
    centre_y: float = Field(description="m, the formation's centre line")
    spacing: float = Field(gt=0, description="m, initial spacing between neighbours")
    y_offset: float = Field(gt=0, description="m, spacing change per cohesion step")
    min_spacing: float = Field(gt=0, description="m")
    max_spacing: float = Field(gt=0, description="m")
    controller: RobotConfig = RobotConfig()
    perception: PerceptionConfig = PerceptionConfig()
    grammar: Grammar = Field(default_factory=lambda: load_grammar(), description="the gesture grammar (hsi.grammar_file)")

    @model_validator(mode="after")
    def _in_swarm(self) -> "AgentParams":
        if self.robot >= self.count:
            raise ValueError(f"robot id {self.robot} is out of range for a swarm of {self.count}")
        return self

    @property
    def place(self) -> lattice.Place:
        """This robot's place, from its id, the swarm's size and the shape alone."""
        return lattice.place(self.robot, self.count, self.formation, self.columns)

    @property
    def rank(self) -> float:
        """Signed lateral place in the formation, 0 = middle."""
        return self.place.rank

    @property
    def own_start_x(self) -> float:
        """m, this robot's row on the start line."""
        return ahead_of_back(self.start_x, self.place, self.row_spacing)

    @property
    def own_goal_x(self) -> float:
        """m, this robot's goal: the goal line, plus its row's distance ahead of the back row."""
        return ahead_of_back(self.goal_x, self.place, self.row_spacing)

    @classmethod
    def from_world(cls, world: WorldConfig, robot: int) -> "AgentParams":
        if not 0 <= robot < world.swarm.count:
            raise ConfigError(f"robot id {robot} is out of range for {world.name} (0..{world.swarm.count - 1})")
        s = world.swarm
        inset = world.robot.radius + s.wall_margin
        return cls(
            robot=robot,
            count=s.count,
            formation=s.formation,
            columns=s.columns,
            row_spacing=s.row_pitch if s.depth else 0.0,
            start_x=s.start_x,
            goal_x=s.goal_x,
            centre_y=world.centre_y,
            spacing=s.spacing,
            y_offset=s.y_offset,
            min_spacing=s.min_spacing,
            max_spacing=max(s.spacing, max_spacing(round(2 * s.reach) + 1, world.centre_y, world.width, inset)),
            controller=world.robot,
            perception=world.perception,
            grammar=world.grammar,
        )
