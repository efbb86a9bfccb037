"""Typed configuration: one pydantic model per component, loaded from TOML with clear errors.

Worlds live in ``configs/worlds/<name>.toml`` and robot profiles in ``configs/robots/<name>.toml``
(the paper's "parameter files"). Every field carries its unit. `load_world` is the one entry
point; it raises `ConfigError` with a one-line message for anything wrong.
"""

from __future__ import annotations

import functools
import json
import math
import os
import tomllib
from enum import Enum
from pathlib import Path
from typing import Literal

import numpy as np

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from hsi import formation as lattice
from hsi import grammar_file
from hsi.grammar_file import Grammar

REPO_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = Path(os.environ.get("HSI_CONFIGS", REPO_ROOT / "configs"))


class ConfigError(ValueError):
    """Bad user input: a missing file, a malformed TOML or an invalid value (one-line message)."""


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


def with_perception(cfg: "WorldConfig", mode: str, **fields: object) -> "WorldConfig":
    """``cfg`` with ``--perception`` ``mode`` (and any `PerceptionConfig` field overridden)."""
    return cfg.model_copy(update={"perception": cfg.perception.model_copy(update={"mode": mode, **fields})})


def with_grammar(cfg: "WorldConfig", grammar: Grammar) -> "WorldConfig":
    """``cfg`` with every robot running ``grammar`` (``--grammar``)."""
    return cfg.model_copy(update={"grammar": grammar})


def with_safety(cfg: "WorldConfig", on: bool) -> "WorldConfig":
    """``cfg`` with its robots' safety filter on or off (``--safety``)."""
    robot = cfg.robot.model_copy(update={"safety": cfg.robot.safety.model_copy(update={"enabled": on})})
    return cfg.model_copy(update={"robot": robot})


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


def _interval(v: tuple[float, float], axis: str) -> tuple[float, float]:
    if not v[0] < v[1]:
        raise ValueError(f"{axis} = [{v[0]}, {v[1]}] must have {axis}_low < {axis}_high")
    return v


class Box(Frozen):
    """An axis-aligned box, ``x = [x0, x1]`` by ``y = [y0, y1]`` (m), each low end below its high end."""

    x: tuple[float, float] = Field(description="m, (x_low, x_high)")
    y: tuple[float, float] = Field(description="m, (y_low, y_high)")

    @field_validator("x", "y")
    @classmethod
    def _ordered(cls, v: tuple[float, float], info) -> tuple[float, float]:
        return _interval(v, info.field_name)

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

    count: int = Field(3, ge=1, le=10000)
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


class Place(Frozen):
    """Where the operator stands, and where the palm faces (onboard perception: the robots'
    cameras see the hand from there)."""

    x: float = Field(description="m")
    y: float = Field(description="m")
    facing_deg: float = Field(180.0, description="degrees, the direction the palm faces (180: towards -x, the start line)")
    hand_height_m: float = Field(1.2, gt=0, le=3.0, description="m, how high the hand is held (a robot hides it only where "
                                 "the sight line runs below the robot's top)")


class Recognizer(str, Enum):
    """What reads a camera's frames (``--recognizer``; `hsi.vision.recognizer`): the paper's CNN on
    black-and-white silhouettes, or hand landmarks on colour frames of an ordinary room. Here, not
    in the vision package, so that the command line can offer the choice without importing it."""

    SILHOUETTE = "silhouette"
    LANDMARKS = "landmarks"


# The command line's other choices (typer validates them; the models keep their Literal fields,
# which these enums' values equal: ``Perception.ONBOARD == "onboard"``).
class Transport(str, Enum):
    """``hsi run --transport``: in-process and deterministic, or zenoh sessions on loopback."""

    MEMORY = "memory"
    ZENOH = "zenoh"


class ScriptedEyes(str, Enum):
    """``--eyes``: how the scripted operator's hand is seen: rendered frames through the
    classifier, or its labels as they are (no vision)."""

    RENDER = "render"
    LABEL = "label"


class Silhouette(str, Enum):
    """``--silhouette``: for a camera, the paper's threshold (black background) or the subtraction
    of the empty scene (learnt from the first 30 frames)."""

    THRESHOLD = "threshold"
    BACKGROUND = "background"


class Perception(str, Enum):
    """``--perception``: the operator's one camera decides (``central``, the paper's) or every robot
    sees the hand and the swarm agrees (``onboard``); `PerceptionConfig.mode`."""

    CENTRAL = "central"
    ONBOARD = "onboard"


class OnOff(str, Enum):
    """``--safety on|off``."""

    ON = "on"
    OFF = "off"


class Trigger(str, Enum):
    """``--trigger``: plan steps fire on the swarm's mean progress or the last robot's; `Operator.trigger`."""

    MEAN = "mean"
    LAST = "last"


class Agents(str, Enum):
    """``--agents``: one coroutine per robot (as deployed) or every robot in one vectorised kernel."""

    COROUTINE = "coroutine"
    VECTOR = "vector"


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
    operator_at: Place | None = Field(None, description="where the operator stands (onboard perception); "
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
    def operator_place(self) -> Place:
        """`operator_at`, or its default: 1 m beyond the goal line of the front row, on the centre line."""
        if self.operator_at is not None:
            return self.operator_at
        return Place(x=self.swarm.goal_x + self.swarm.depth + 1.0, y=self.centre_y)

    def start_y(self, robot: int) -> float:
        return self.centre_y + self.rank(robot) * self.swarm.spacing

    def start_x(self, robot: int) -> float:
        """The robot's row on the start line: the back row on ``start_x``, the others ahead of it."""
        return _ahead(self.swarm.start_x, self.swarm.place(robot), self.swarm.row_pitch)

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


def _read_toml(path: Path) -> dict:
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: {e}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: invalid TOML: not UTF-8 (byte {e.start})") from None
    except OSError as e:  # a folder, no permission...
        raise ConfigError(f"{path}: cannot read: {e.strerror or e}") from None


def _one_line(e: ValidationError, where: str, prefix: str = "") -> ConfigError:
    err = e.errors()[0]
    loc = prefix + ".".join(str(p) for p in err["loc"]) or "(top level)"
    more = f" (and {e.error_count() - 1} more)" if e.error_count() > 1 else ""
    return ConfigError(f"{where}: {loc}: {err['msg']}{more}")


def bad_number(data: object, loc: tuple = (), *, limit: float | None = 1e9) -> tuple[str, float] | None:
    """The dotted field and value of the first number in ``data`` (a model's dump) that is not
    finite or, with ``limit``, is non-zero and outside ``[1/limit, limit]`` in magnitude (a
    metre, second or gain of 1e-300 or 1e300 is a typo, and breaks the physics); else None."""
    if isinstance(data, dict):
        items = data.items()
    elif isinstance(data, (list, tuple)):
        items = enumerate(data)
    else:
        if isinstance(data, float) and (not math.isfinite(data) or limit is not None and data != 0 and not 1 / limit <= abs(data) <= limit):
            return ".".join(map(str, loc)), data
        return None
    for k, v in items:
        if (found := bad_number(v, (*loc, k), limit=limit)) is not None:
            return found
    return None


def _check_numbers(cfg: BaseModel, where: str, prefix: str = "") -> None:
    if (found := bad_number(cfg.model_dump())) is not None:
        field, value = found
        raise ConfigError(f"{where}: {prefix}{field}: {value!r} is not a usable number (finite, and 0 or between 1e-9 and 1e9 in magnitude)")


def grammar_path(name_or_path: str | Path | None = None) -> Path:
    """The file of a grammar given by name (``configs/grammars/<name>.toml``) or by path; None: the paper's."""
    path = Path("paper" if name_or_path is None else name_or_path)
    if path.suffix != ".toml":
        path = CONFIG_DIR / "grammars" / f"{path}.toml"
        if not path.exists():
            known = ", ".join(sorted(p.stem for p in (CONFIG_DIR / "grammars").glob("*.toml")))
            raise ConfigError(f"unknown grammar {str(name_or_path)!r}; known: {known}")
    return path


@functools.lru_cache(maxsize=16)
def _grammar_of(where: str, content: str) -> Grammar:
    try:
        return grammar_file.parse(json.loads(content), where)
    except grammar_file.GrammarError as e:
        raise ConfigError(str(e)) from None


def load_grammar(name_or_path: str | Path | None = None) -> Grammar:
    """The gesture grammar of a file (`hsi.grammar_file`), by name or path; None: the paper's,
    ``configs/grammars/paper.toml``, every robot's default. `ConfigError`, one line, for a bad one."""
    path = grammar_path(name_or_path)
    return _grammar_of(str(path), json.dumps(_read_toml(path), sort_keys=True, default=str))  # (parsed once per content)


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
        cfg = RobotConfig.model_validate(data)
    except ValidationError as e:
        raise _one_line(e, str(path)) from None
    _check_numbers(cfg, str(path))
    return cfg


def world_path(name_or_path: str | Path) -> Path:
    """The file of a world given by name (``configs/worlds/<name>.toml``) or by path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = CONFIG_DIR / "worlds" / f"{name_or_path}.toml"
        if not path.exists():
            raise ConfigError(f"unknown world {str(name_or_path)!r}; known: {', '.join(world_names())}")
    return path


def load_world(
    name_or_path: str | Path, *, robots: int | None = None, plan: str | None = None, robot: str | Path | None = None
) -> WorldConfig:
    """Load a world by name (``configs/worlds/<name>.toml``) or by path.

    ``robots`` overrides the swarm size, ``plan`` the scripted operator's plan, ``robot`` the
    robot profile (a name in ``configs/robots`` or a path; the world's own overrides still apply).
    """
    path = world_path(name_or_path)
    data = _read_toml(path)
    robot_table = data.pop("robot", {})
    if not isinstance(robot_table, dict):
        raise ConfigError(f"{path}: robot: expected a table")
    robot_table = dict(robot_table)
    profile = robot_table.pop("profile", "burger")
    if not isinstance(profile, str):
        raise ConfigError(f"{path}: robot.profile: expected a profile name or a .toml path, got {profile!r}")
    try:
        base = load_robot(robot if robot is not None else profile)
    except ConfigError as e:
        if robot is not None or str(e).startswith(str(Path(profile))):
            raise  # a --robot of the command line, or the profile file's own error: as it is
        raise ConfigError(f"{path}: robot.profile: {e}") from None
    try:  # the world's own overrides: their errors are this file's
        data["robot"] = RobotConfig.model_validate(base.model_dump() | robot_table)
    except ValidationError as e:
        raise _one_line(e, str(path), "robot.") from None
    if robots is not None:
        if not isinstance(data.setdefault("swarm", {}), dict):
            raise ConfigError(f"{path}: swarm: expected a table")
        data["swarm"]["count"] = robots
    if plan is not None:
        data["plan"] = plan
    try:
        cfg = WorldConfig.model_validate(data)
    except ValidationError as e:
        raise _one_line(e, str(path)) from None
    _check_numbers(cfg, str(path))
    return cfg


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


def _ahead(x: float, place: lattice.Place, row_spacing: float) -> float:
    """``x`` moved ahead by the place's distance from the back row (exactly ``x`` for one row)."""
    ahead = place.rows_ahead_of_back
    return x + ahead * row_spacing if ahead else x


def max_spacing(count: int, centre_y: float, width: float, inset: float) -> float:
    """The widest spacing of a line of ``count`` robots centred at ``centre_y`` that keeps every
    robot at least ``inset`` (m) inside an arena ``width`` (m) wide. (A formation of several rows
    passes the count of lattice places across it, ``2 * reach + 1``.)"""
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
    count: int = Field(ge=1, description="robots in the swarm: with the shape, gives this robot's place")
    formation: lattice.Shape = Field("line", description="the formation's shape (hsi.formation)")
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
        return _ahead(self.start_x, self.place, self.row_spacing)

    @property
    def own_goal_x(self) -> float:
        """m, this robot's goal: the goal line, plus its row's distance ahead of the back row."""
        return _ahead(self.goal_x, self.place, self.row_spacing)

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
        agent = AgentParams.model_validate(merged)
    except ValidationError as e:
        raise _one_line(e, str(path)) from None
    _check_numbers(agent, str(path))
    return agent
