"""Typed configuration: one pydantic model per component, loaded from TOML with clear errors.

Worlds live in ``configs/worlds/<name>.toml`` and robot profiles in ``configs/robots/<name>.toml``
(the paper's "parameter files"). Every field carries its unit. `load_world` is the one entry
point; it raises `ConfigError` with a one-line message for anything wrong.
"""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

REPO_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = Path(os.environ.get("HSI_CONFIGS", REPO_ROOT / "configs"))


class ConfigError(ValueError):
    """Bad user input: a missing file, a malformed TOML or an invalid value (one-line message)."""


class Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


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
    arm_timeout_s: float = Field(5.0, gt=0, description="s, an armed Fist without C or L expires after this")
    stale_odom_s: float = Field(1.0, gt=0, description="s, the robot holds still when odometry is older than this")

    @model_validator(mode="after")
    def _v0_within_limits(self) -> "RobotConfig":
        if self.v0 > self.max_v:
            raise ValueError(f"v0 = {self.v0} m/s exceeds max_v = {self.max_v} m/s")
        return self


class Arena(Frozen):
    length: float = Field(gt=0, description="m, along x, the direction of travel")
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


class Swarm(Frozen):
    """Where the robots start and where they go; the cohesion behaviour's geometry."""

    count: int = Field(3, ge=1, le=10000)
    start_x: float = Field(description="m, the start line (robots are placed on it)")
    centre_y: float | Literal["auto"] = Field("auto", description="m, lateral centre of the formation")
    spacing: float = Field(gt=0, description="m, initial lateral spacing between neighbours")
    goal_x: float = Field(description="m, the goal line")
    y_offset: float = Field(gt=0, description="m, one cohesion step changes the spacing by this")
    min_spacing: float = Field(0.3, gt=0, description="m, cohesion never brings neighbours closer")
    wall_margin: float = Field(0.05, ge=0, description="m, cohesion keeps outer robots this far inside the arena")
    jitter: float = Field(0.005, ge=0, description="m, std of the seeded start-position noise")


class Operator(Frozen):
    """The scripted operator: how long each gesture is shown."""

    hold_s: float = Field(1.0, gt=0, description="s, each planned gesture is shown this long")
    gap_s: float = Field(0.4, ge=0, description="s, hand out of view between two gestures")
    fps: float = Field(30.0, gt=0, description="frames/s of the (simulated) camera")
    repeat_s: float = Field(1.0, gt=0, description="s between repeats of the latest gesture event (for lossy links)")
    trigger: Literal["mean", "last"] = Field(
        "mean", description="a plan step fires on the swarm's mean progress, or on the progress of the robot furthest behind")


class WorldConfig(Frozen):
    name: str
    description: str = ""
    arena: Arena
    walls: list[Wall] = Field(default_factory=list)
    swarm: Swarm
    robot: RobotConfig = RobotConfig()
    operator: Operator = Operator()
    plan: str = Field("0:Peace", description="the scripted operator's default plan")
    dt: float = Field(0.01, gt=0, le=0.1, description="s, physics step")
    odom_rate: float = Field(10.0, gt=0, description="Hz, odometry and control rate")
    time_limit_s: float = Field(240.0, gt=0, description="s of simulated time before the run ends")
    clearance_every: int = Field(1, ge=1, description="physics steps between two measurements of the minimum clearance")
    goal_tolerance: float = Field(0.08, ge=0, description="m, a robot has reached the goal line within this")

    @property
    def width(self) -> float:
        """Arena width in metres ('auto' resolved)."""
        if self.arena.width != "auto":
            return self.arena.width
        return (self.swarm.count - 1) * self.swarm.spacing + 2.0

    @property
    def centre_y(self) -> float:
        return self.width / 2 if self.swarm.centre_y == "auto" else self.swarm.centre_y

    @property
    def control_steps(self) -> int:
        """Physics steps per odometry/control tick."""
        return max(1, round(1.0 / (self.odom_rate * self.dt)))

    def start_y(self, robot: int) -> float:
        return self.centre_y + self.rank(robot) * self.swarm.spacing

    def rank(self, robot: int) -> float:
        """Signed place in the formation: -1, 0, 1 for three robots (0 is the middle)."""
        return robot - (self.swarm.count - 1) / 2

    def wall_boxes(self) -> list[tuple[float, float, float, float]]:
        """The solid parts of every wall as axis-aligned boxes ``(x0, y0, x1, y1)`` (m)."""
        boxes = []
        for w in self.walls:
            y = 0.0
            for lo, hi in [*w.openings, (self.width, self.width)]:
                if lo > y:
                    boxes.append((w.x - w.thickness / 2, y, w.x + w.thickness / 2, min(lo, self.width)))
                y = max(y, hi)
        return boxes

    @model_validator(mode="after")
    def _geometry(self) -> "WorldConfig":
        s, r = self.swarm, self.robot
        if not 0 < s.start_x < s.goal_x < self.arena.length:
            raise ValueError(f"need 0 < start_x ({s.start_x}) < goal_x ({s.goal_x}) < arena length ({self.arena.length})")
        if s.min_spacing <= 2 * r.radius:
            raise ValueError(f"min_spacing {s.min_spacing} m must exceed a robot's diameter {2 * r.radius} m")
        half = (s.count - 1) / 2 * s.spacing + r.radius
        if self.centre_y - half < 0 or self.centre_y + half > self.width:
            raise ValueError(f"{s.count} robots {s.spacing} m apart do not fit in the arena's width {self.width} m")
        for w in self.walls:
            if not s.start_x < w.x < s.goal_x:
                raise ValueError(f"wall at x = {w.x} m must lie between the start and goal lines")
        if not math.isfinite(self.time_limit_s):
            raise ValueError("time_limit_s must be finite")
        return self


def _read_toml(path: Path) -> dict:
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: {e}") from None


def _one_line(e: ValidationError, where: str) -> ConfigError:
    err = e.errors()[0]
    loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
    more = f" (and {e.error_count() - 1} more)" if e.error_count() > 1 else ""
    return ConfigError(f"{where}: {loc}: {err['msg']}{more}")


def world_names() -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / "worlds").glob("*.toml"))


def load_robot(name_or_path: str | Path, **overrides: object) -> RobotConfig:
    """A robot profile by name (``configs/robots/<name>.toml``) or path, with field overrides."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = CONFIG_DIR / "robots" / f"{name_or_path}.toml"
        if not path.exists():
            known = ", ".join(sorted(p.stem for p in (CONFIG_DIR / "robots").glob("*.toml")))
            raise ConfigError(f"unknown robot profile {str(name_or_path)!r}; known: {known}")
    data = _read_toml(path) | overrides
    try:
        return RobotConfig.model_validate(data)
    except ValidationError as e:
        raise _one_line(e, str(path)) from None


def load_world(
    name_or_path: str | Path, *, robots: int | None = None, plan: str | None = None, robot: str | Path | None = None
) -> WorldConfig:
    """Load a world by name (``configs/worlds/<name>.toml``) or by path.

    ``robots`` overrides the swarm size, ``plan`` the scripted operator's plan, ``robot`` the
    robot profile (a name in ``configs/robots`` or a path; the world's own overrides still apply).
    """
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = CONFIG_DIR / "worlds" / f"{name_or_path}.toml"
        if not path.exists():
            raise ConfigError(f"unknown world {str(name_or_path)!r}; known: {', '.join(world_names())}")
    data = _read_toml(path)
    robot_table = data.pop("robot", {})
    if not isinstance(robot_table, dict):
        raise ConfigError(f"{path}: robot: expected a table")
    robot_table = dict(robot_table)
    profile = robot_table.pop("profile", "burger")
    data["robot"] = load_robot(robot if robot is not None else profile, **robot_table)
    if robots is not None:
        data.setdefault("swarm", {})["count"] = robots
    if plan is not None:
        data["plan"] = plan
    try:
        return WorldConfig.model_validate(data)
    except ValidationError as e:
        raise _one_line(e, str(path)) from None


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


def max_spacing(count: int, centre_y: float, width: float, inset: float) -> float:
    """The widest spacing of a line of ``count`` robots centred at ``centre_y`` that keeps every
    robot at least ``inset`` (m) inside an arena ``width`` (m) wide."""
    if count < 2:
        return float("inf")
    room = min(centre_y - inset, width - inset - centre_y)
    return max(0.0, 2.0 * room / (count - 1))


class Ros2Config(Frozen):
    """How to reach ROS 2 TurtleBot3s through zenoh-bridge-ros2dds."""

    distro: Literal["humble", "jazzy"] = Field("humble", description="humble: Twist commands; jazzy: TwistStamped")
    namespace: str = Field("tb3_{id}", description="each robot's ROS namespace, {id} = robot id")


class AgentParams(Frozen):
    """Everything one robot agent needs, and nothing about the other robots but the formation's
    shape: its place (rank) in it, the centre line and the spacing bounds. Derived from a world
    config (`from_world`) or read from a per-robot TOML file (``hsi robot --params``)."""

    robot: int = Field(ge=0)
    rank: float = Field(description="signed place in the formation, 0 = middle")
    start_x: float = Field(description="m")
    goal_x: float = Field(description="m, the goal line")
    centre_y: float = Field(description="m, the formation's centre line")
    spacing: float = Field(gt=0, description="m, initial spacing between neighbours")
    y_offset: float = Field(gt=0, description="m, spacing change per cohesion step")
    min_spacing: float = Field(gt=0, description="m")
    max_spacing: float = Field(gt=0, description="m")
    controller: RobotConfig = RobotConfig()

    @classmethod
    def from_world(cls, world: WorldConfig, robot: int) -> "AgentParams":
        if not 0 <= robot < world.swarm.count:
            raise ConfigError(f"robot id {robot} is out of range for {world.name} (0..{world.swarm.count - 1})")
        s = world.swarm
        inset = world.robot.radius + s.wall_margin
        return cls(
            robot=robot,
            rank=world.rank(robot),
            start_x=s.start_x,
            goal_x=s.goal_x,
            centre_y=world.centre_y,
            spacing=s.spacing,
            y_offset=s.y_offset,
            min_spacing=s.min_spacing,
            max_spacing=max(s.spacing, max_spacing(s.count, world.centre_y, world.width, inset)),
            controller=world.robot,
        )


def load_agent_params(world: WorldConfig, robot: int, params_file: str | Path | None = None) -> AgentParams:
    """A robot's parameters from its world, overridden by a per-robot TOML file (any
    `AgentParams` field at the top level; a ``[controller]`` table overrides the robot profile)."""
    params = AgentParams.from_world(world, robot)
    if params_file is None:
        return params
    path = Path(params_file)
    data = _read_toml(path)
    controller = data.pop("controller", {})
    if not isinstance(controller, dict):
        raise ConfigError(f"{path}: controller: expected a table")
    merged = params.model_dump() | data
    merged["controller"] = params.controller.model_dump() | controller
    merged["robot"] = robot
    try:
        return AgentParams.model_validate(merged)
    except ValidationError as e:
        raise _one_line(e, str(path)) from None
