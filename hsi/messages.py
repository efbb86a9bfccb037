"""Wire messages: frozen pydantic models, JSON-encoded on the bus.

Which key carries which message, and how often: the key space's one table, `hsi.transport.keys`.

Everything is SI: metres, seconds, radians; ``stamp`` is seconds on the sender's clock
(simulated time in a simulated run, Unix time in a real-time run).

What validates is bounded: every number is finite (``NaN`` and ``Infinity`` are refused, so
none reaches the world or a controller), integers are bounded (a robot id up to
`MAX_ROBOT_ID`, a sequence number below 2**53), strings have a maximum length, unknown fields
are refused; on the wire a number must be a JSON number (`hsi.transport.base` validates
strictly). Whether a finite value is *plausible* (a pose inside the arena, a speed the robot
can reach) is not the message's business: see `hsi.swarm.plausible`.
"""

from __future__ import annotations

import math
from enum import Enum
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from hsi import Gesture
from hsi.lattice import Shape

MAX_ROBOT_ID = 999_999
"""Robot ids are 0..MAX_ROBOT_ID (a swarm config allows at most 100 000 robots)."""
MAX_SEQ = 2**53 - 1  # exact as a JSON number anywhere



class Message(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    def encode(self) -> bytes:
        return self.model_dump_json().encode()


class GestureEvent(Message):
    """A gesture the operator showed, after debouncing: one event per deliberate gesture."""

    gesture: Gesture
    stamp: float = Field(description="s, when the gesture was recognised")
    seq: int = Field(ge=0, le=MAX_SEQ, description="counts events from one operator, from 0")
    confidence: float = Field(1.0, ge=0.0, le=1.0)
    source: str = Field("", max_length=64, description="the operator's id, new at every start")


class Override(Message):
    """The person in charge overriding the grammar: on ``hsi/estop`` every robot stops, on
    ``hsi/resume`` every robot not done goes, whatever gestures the grammar names and whatever
    the perception (the console's two buttons). The key says which: an access control grants
    keys, not payloads. A repeat (the same ``source`` and ``seq``) is the same override.

    Unknown fields are ignored, not refused: a stop must not fail on its payload's shape, and an
    e-stop in the shape older senders published on ``hsi/estop`` (a `GestureEvent`) still stops."""

    model_config = ConfigDict(frozen=True, extra="ignore", allow_inf_nan=False)

    stamp: float = Field(description="s, when it was given (the run's clock, as the sender knows it)")
    seq: int = Field(ge=0, le=MAX_SEQ, description="counts the sender's overrides, from 0")
    source: str = Field("", max_length=64, description="who gave it, e.g. console-<id>")


class Odom(Message):
    """Where a robot is: pose in the world frame, as measured (simulator or overhead camera)."""

    robot: int = Field(ge=0, le=MAX_ROBOT_ID)
    stamp: float
    x: float = Field(description="m")
    y: float = Field(description="m")
    theta: float = Field(description="rad, heading, 0 = +x, counter-clockwise positive")
    v: float = Field(0.0, description="m/s, measured forward speed")
    omega: float = Field(0.0, description="rad/s, measured turn rate")


class CmdVel(Message):
    """A velocity command for one robot's base (unicycle: forward speed and turn rate)."""

    robot: int = Field(ge=0, le=MAX_ROBOT_ID)
    stamp: float = Field(description="s, the stamp of the Odom this command answers")
    v: float = Field(description="m/s")
    omega: float = Field(description="rad/s")


MAX_BATCH = 100_000
"""Robots in one batch message: a swarm config allows at most 100 000 robots."""

RobotId = Annotated[int, Field(ge=0, le=MAX_ROBOT_ID)]


class _Batch(Message):
    """Columns of equal length, one entry per robot (a robot id may appear more than once)."""

    robot: list[RobotId] = Field(max_length=MAX_BATCH)

    @model_validator(mode="after")
    def _columns_agree(self):
        n = len(self.robot)
        if any(len(v) != n for k, v in self if k != "robot" and isinstance(v, list)):
            raise ValueError(f"every column must hold {n} entries, one per robot")
        return self


class OdomBatch(_Batch):
    """`Odom` of many robots at one tick, as columns: what the vectorised agent kernel
    (`hsi.swarm.kernel`) reads, one message per tick instead of one per robot."""

    stamp: float = Field(description="s, the tick's stamp (every entry's Odom.stamp)")
    x: list[float] = Field(max_length=MAX_BATCH, description="m")
    y: list[float] = Field(max_length=MAX_BATCH, description="m")
    theta: list[float] = Field(max_length=MAX_BATCH, description="rad")
    v: list[float] = Field(max_length=MAX_BATCH, description="m/s, measured")
    omega: list[float] = Field(max_length=MAX_BATCH, description="rad/s, measured")


class CmdVelBatch(_Batch):
    """`CmdVel` of many robots, as columns, in the order they were decided (a later entry for
    the same robot replaces an earlier one, as a later CmdVel would)."""

    stamp: list[float] = Field(max_length=MAX_BATCH, description="s, per entry: the stamp of the odometry it answers")
    v: list[float] = Field(max_length=MAX_BATCH, description="m/s")
    omega: list[float] = Field(max_length=MAX_BATCH, description="rad/s")


SCAN_BEAMS_MAX = 4096


def _ranges_ok(ranges: bytes, beams: int | None = None) -> np.ndarray:
    """The float32 ranges of a scan's bytes, checked: finite and >= 0 (0.0: no return)."""
    if len(ranges) % 4:
        raise ValueError(f"ranges must be float32 values (4 bytes each), got {len(ranges)} bytes")
    a = np.frombuffer(ranges, dtype="<f4")
    if beams is not None and len(a) % beams:
        raise ValueError(f"ranges must hold a multiple of {beams} values, got {len(a)}")
    if not np.isfinite(a).all() or (a < 0).any():
        raise ValueError("every range must be finite and >= 0 (0.0 means no return)")
    return a


class Scan(Message):
    """One revolution of a robot's laser scanner in the robot's frame (sensor_msgs/LaserScan's
    fields that matter here): beam ``k`` looks ``angle_min + k * angle_increment`` rad
    counter-clockwise from the heading and reads ``ranges[k]`` m, or 0.0 for no return (nothing
    between ``range_min`` and ``range_max``, as the LDS-01's ROS driver publishes). ``ranges`` are
    little-endian float32 (base64 in JSON)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, ser_json_bytes="base64", val_json_bytes="base64")

    robot: int = Field(ge=0, le=MAX_ROBOT_ID)
    stamp: float = Field(description="s, when the revolution was taken")
    angle_min: float = Field(0.0, ge=-2 * math.pi, le=2 * math.pi, description="rad")
    angle_increment: float = Field(2 * math.pi / 360, gt=0, le=2 * math.pi, description="rad")
    range_min: float = Field(0.12, ge=0, le=1000.0, description="m")
    range_max: float = Field(3.5, gt=0, le=1000.0, description="m")
    ranges: bytes = Field(max_length=4 * SCAN_BEAMS_MAX, description="float32 m per beam, 0.0 = no return")

    @model_validator(mode="after")
    def _check(self):
        _ranges_ok(self.ranges)
        if not len(self.ranges):
            raise ValueError("a scan needs at least one beam")
        return self

    @property
    def array(self) -> np.ndarray:
        """The ranges as a read-only float32 array."""
        return np.frombuffer(self.ranges, dtype="<f4")


class ScanBatch(Message):
    """`Scan` of many robots taken at one tick, every one with the same beams (the vectorised
    kernel's wire): ``ranges`` holds ``len(robot) * beams`` float32 values, robot by robot; or,
    with ``index``, only the beams that read a return (most read 0.0: nothing near), ``index``
    saying which (little-endian uint32 ``entry * beams + beam``, ascending) and ``ranges`` their
    readings, in that order: a robot with nothing near costs its id."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, ser_json_bytes="base64", val_json_bytes="base64")

    robot: list[RobotId] = Field(max_length=MAX_BATCH)
    stamp: float
    beams: int = Field(ge=1, le=SCAN_BEAMS_MAX)
    angle_min: float = Field(0.0, ge=-2 * math.pi, le=2 * math.pi)
    angle_increment: float = Field(2 * math.pi / 360, gt=0, le=2 * math.pi)
    range_min: float = Field(0.12, ge=0, le=1000.0)
    range_max: float = Field(3.5, gt=0, le=1000.0)
    ranges: bytes = Field(max_length=4 * SCAN_BEAMS_MAX * MAX_BATCH)
    index: bytes | None = Field(None, max_length=4 * SCAN_BEAMS_MAX * MAX_BATCH,
                                description="uint32 entry * beams + beam of each value of ranges (None: ranges holds every beam)")

    @model_validator(mode="after")
    def _check(self):
        if self.index is None:
            if len(_ranges_ok(self.ranges, self.beams)) != len(self.robot) * self.beams:
                raise ValueError(f"ranges must hold {self.beams} values for each of the {len(self.robot)} robots")
            return self
        r = _ranges_ok(self.ranges)
        if len(self.index) != 4 * len(r):
            raise ValueError("index must hold one uint32 for each value of ranges")
        at = np.frombuffer(self.index, dtype="<u4")
        if len(at) and (at[-1] >= len(self.robot) * self.beams or (np.diff(at.astype(np.int64)) <= 0).any()):
            raise ValueError(f"index must ascend, below {len(self.robot)} robots x {self.beams} beams")
        return self

    @property
    def returns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(entry, beam, range)`` of every beam that reads a return, in order (entry: the
        position in ``robot``; range: float32 m)."""
        r = np.frombuffer(self.ranges, dtype="<f4")
        if self.index is None:
            entry, beam = np.nonzero(r.reshape(len(self.robot), self.beams))
            return entry, beam, r.reshape(len(self.robot), self.beams)[entry, beam]
        at, beams = np.frombuffer(self.index, dtype="<u4"), np.uint32(self.beams)
        entry = at // beams  # (uint32 by a uint32 scalar: numpy's fast division, 20 times divmod's speed on intp)
        return entry.astype(np.intp), (at - entry * beams).astype(np.intp), r

    @property
    def array(self) -> np.ndarray:
        """``(robots, beams)`` float32 (read-only when the batch holds every beam)."""
        if self.index is None:
            return np.frombuffer(self.ranges, dtype="<f4").reshape(len(self.robot), self.beams)
        out = np.zeros(len(self.robot) * self.beams, dtype=np.float32)
        out[np.frombuffer(self.index, dtype="<u4")] = np.frombuffer(self.ranges, dtype="<f4")
        return out.reshape(len(self.robot), self.beams)


Perception = Literal["central", "onboard"]


class Mode(str, Enum):
    STOPPED = "stopped"  # waiting for Peace (the start state, and after Palm)
    ARMED = "armed"  # stopped, a rule's sequence begun (the paper's: Fist seen, the next C or L changes cohesion)
    MOVING = "moving"  # following waypoints towards the goal
    DONE = "done"  # reached the last waypoint
    STALE = "stale"  # odometry (or, with the safety filter, the scan) too old: holding still until it returns


class RobotState(Message):
    """A robot agent's sequence-machine and controller state, published on change."""

    robot: int = Field(ge=0, le=MAX_ROBOT_ID)
    stamp: float
    mode: Mode
    cohesion_step: int = Field(ge=-10_000, le=10_000, description="net C minus L steps applied so far")
    spacing: float = Field(description="m, the lateral spacing this robot is holding")
    waypoint: int = Field(ge=0, le=1_000_000, description="index of the waypoint being tracked")
    x: float = Field(description="m, pose when the state was published")
    y: float = Field(description="m")
    cause: str = Field("", max_length=64, description="what caused the change, e.g. the gesture")
    rejected_odom: int = Field(0, ge=0, le=MAX_SEQ, description="odometry messages this agent refused as implausible so far (`hsi.swarm.plausible`)")
    interventions: int = Field(0, ge=0, le=MAX_SEQ, description="commands the safety filter changed so far (`hsi.swarm.safety`)")
    intervention_dv: float = Field(0.0, ge=0, description="m/s, how much the safety filter changed the speed, summed over its interventions")
    target: tuple[float, float] | None = Field(None, description="m, the waypoint being tracked when the state was published")
    expires: float | None = Field(None, allow_inf_nan=False,
                                  description="s on the robot's clock when the sequence begun expires (armed only, or moving with a sequence begun)")
    armed: list[Gesture] = Field(default_factory=list, max_length=8, description="the gestures of the sequence begun, so far (empty: none)")
    grammar: str = Field("", max_length=16, description="digest of the grammar it runs (`hsi.grammar_file.Grammar.digest`): every robot of a swarm must show the same")
    heading: float = Field(0.0, allow_inf_nan=False, description="rad, the swarm's direction of travel as this robot plans it (0: +x, the start; counter-clockwise)")
    speed: float = Field(0.0, ge=0, allow_inf_nan=False, description="m/s, its forward speed (v0, or as speed rules changed it)")
    formation: Shape = Field("line", description="the formation's shape it holds its place in")
    slot: int | None = Field(None, ge=0, le=MAX_ROBOT_ID, description="the place of the formation it holds, "
                             "`hsi.lattice.place(slot, N, formation)`, turned by ``heading`` (None: its id, as at the start)")
    perception: Perception = Field("central", description="who decides its commands: the operator's recogniser, or the swarm's agreement on what every robot saw")
    decided: int = Field(0, ge=0, le=MAX_SEQ, description="commands applied so far (gestures of the grammar, in order)")
    last_decision: Gesture | None = Field(None, description="the latest command applied")
    sequence: str = Field("", max_length=16, description="digest of every command applied so far, in order (`hsi.swarm.consensus.digest`): equal digests, equal sequences")
    vote: Gesture | None = Field(None, description="onboard: the latest gesture its own camera saw")
    faulty: str = Field("", max_length=16, description="onboard in simulation: the fault injected into this robot (``stuck``, ``liar``), else empty")


class Decision(Message):
    """A command a robot applied, on ``hsi/robot/<id>/decision``: the ``height``-th of its
    sequence (from 0). With central perception it is the operator's gesture event; with onboard
    perception the swarm's agreed decision (`hsi.swarm.consensus`), with who saw it."""

    robot: int = Field(ge=0, le=MAX_ROBOT_ID)
    stamp: float = Field(description="s on the robot's clock, when it applied the command")
    height: int = Field(ge=0, le=MAX_SEQ, description="its place in the robot's sequence, from 0")
    gesture: Gesture
    seen: float = Field(description="s, when the gesture was seen: the event's stamp, or the latest sighting in the agreement's evidence")
    round: int = Field(0, ge=0, le=1_000_000, description="onboard: the agreement's round that decided it (0 unless a proposer failed)")
    voters: list[RobotId] = Field(default_factory=list, max_length=MAX_BATCH, description="onboard: the robots whose sightings decided it")
    perception: Perception = "central"


VoteKind = Literal["obs", "proposal", "prevote", "precommit"]


class Vote(Message):
    """One signed message of the swarm's agreement (`hsi.swarm.consensus`, onboard perception).

    | kind        | says                                                                 |
    |-------------|----------------------------------------------------------------------|
    | `obs`       | robot ``robot``'s own camera saw ``gesture`` at ``stamp`` (confidence) |
    | `proposal`  | the proposer of (``height``, ``round``) proposes ``gesture`` with ``evidence`` (obs votes) |
    | `prevote`   | first vote on the proposal ``value`` (its id) or nil (``value`` None)  |
    | `precommit` | second vote: ``value`` or nil                                         |

    ``sig`` is the robot's Ed25519 signature (base64) over every other field (`hsi.swarm.signing`),
    so a relayed vote cannot be altered by whoever relays it."""

    kind: VoteKind
    robot: int = Field(ge=0, le=MAX_ROBOT_ID, description="who signed it")
    stamp: float = Field(description="s, when it was seen (obs) or sent")
    height: int = Field(0, ge=0, le=MAX_SEQ, description="the decision's place in the sequence, from 0 (obs: 0)")
    round: int = Field(0, ge=0, le=10_000)
    gesture: Gesture | None = Field(None, description="obs and proposal: the gesture; votes: the value's gesture, None for nil")
    value: str | None = Field(None, max_length=32, description="proposal and votes: the value's id (hex), None for nil")
    confidence: float = Field(1.0, ge=0.0, le=1.0)
    valid_round: int = Field(-1, ge=-1, le=10_000, description="proposal: the round the value was last seen valid in (-1: none)")
    evidence: list[Vote] = Field(default_factory=list, max_length=1024, description="proposal: the obs votes of the robots that saw it")
    sig: str = Field("", max_length=128, description="base64 Ed25519 signature")


class Gossip(Message):
    """What a robot sends on ``hsi/robot/<id>/vote`` (onboard perception): its own new votes
    and the ones it relays for others, with where it is (for a simulated radio range) and the
    height it is deciding (a neighbour behind it is sent the certificates it lacks)."""

    robot: int = Field(ge=0, le=MAX_ROBOT_ID)
    stamp: float
    height: int = Field(ge=0, le=MAX_SEQ, description="the next decision it has not made")
    x: float | None = Field(None, description="m, where the sender is (its odometry), if it knows")
    y: float | None = None
    votes: list[Vote] = Field(default_factory=list, max_length=8192)


class Certificate(Message):
    """Proof of a decision: the proposal and the precommits of more than two thirds of the robots
    for it, every one signed; what a robot that missed a decision fetches (``hsi/robot/<id>/decisions``)."""

    height: int = Field(ge=0, le=MAX_SEQ)
    proposal: Vote
    precommits: list[Vote] = Field(max_length=MAX_BATCH)


class CameraFrame(Message):
    """A simulated robot camera's frame (onboard perception), on ``hsi/robot/<id>/camera``: a
    greyscale JPEG, or empty bytes for a frame with nothing in it (no hand in sight)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False, ser_json_bytes="base64", val_json_bytes="base64")

    robot: int = Field(ge=0, le=MAX_ROBOT_ID)
    stamp: float
    width: int = Field(ge=1, le=4096)
    height: int = Field(ge=1, le=4096)
    jpeg: bytes = Field(b"", max_length=1 << 20)
    seen: str = Field("", max_length=16, description="why the hand is not in the frame (range, fov, occluded), empty when it is")


class HandShown(Message):
    """What the simulated operator's hand shows, on ``hsi/operator/hand`` at every change (and
    every 0.2 s): the robots' simulated cameras draw it (onboard perception)."""

    stamp: float
    gesture: Gesture
    x: float = Field(description="m, where the operator stands")
    y: float
    facing: float = Field(description="rad, the direction the palm faces")


class WorldStatus(Message):
    """The world's counters, published on ``hsi/world/status`` once per odometry tick (10 Hz on
    the run's clock) and once more when the run ends (``final``): for the console and the recording."""

    stamp: float = Field(description="s on the run's clock")
    sim_time_s: float = Field(ge=0, description="s since the world started")
    collisions: int = Field(ge=0, description="contacts begun so far: robot-wall + robot-robot + boundary")
    robot_wall: int = Field(0, ge=0)
    robot_robot: int = Field(0, ge=0)
    boundary: int = Field(0, ge=0)
    min_clearance: float | None = Field(None, description="m, smallest body clearance so far; None before the first measure")
    reached: list[bool] = Field(default_factory=list, description="per robot: it has reached the goal (the world's goal, "
                                "moved by the turns and returns the swarm applied: hsi.swarm.goal)")
    new_collisions: list[tuple[float, float]] = Field(
        default_factory=list, description="m, (x, y) where each contact counted since the previous status began")
    final: bool = Field(False, description="the run has ended; these are its totals")


Fraction = Annotated[float, Field(ge=-1.0, le=2.0)]
"""A position as a fraction of a frame's width or height (0..1 inside it; a landmark may be
extrapolated a little past the edge, the eyes clip it to -1..2)."""
HAND_LANDMARKS = 21
"""MediaPipe's hand landmarks: 0 the wrist; 1-4 the thumb, 5-8 the index, 9-12 the middle, 13-16
the ring and 17-20 the little finger, each from its base to its tip."""


class HandSeen(Message):
    """The hand that landmark eyes found in a frame (`EyesView.hand`), in fractions of the frame."""

    points: list[tuple[Fraction, Fraction]] = Field(min_length=HAND_LANDMARKS, max_length=HAND_LANDMARKS,
                                                    description="the 21 landmarks (`HAND_LANDMARKS`' order), (x, y) "
                                                    "fractions of the frame's width and height, y down")
    box: list[tuple[Fraction, Fraction]] = Field(min_length=4, max_length=4, description="the corners, in order, of the "
                                                 "rotated crop the landmark model read (fractions of the frame)")
    right: float = Field(ge=0.0, le=1.0, description="probability that it is a right hand")
    tracked: bool = Field(False, description="found from the previous frame's hand, without the palm detector")


class EyesView(Message):
    """What the operator's eyes make of the latest frame, on ``hsi/operator/eyes`` at most 15 times
    a second (of the run's clock), only while a console is up (``hsi/alive/console``).

    ``reason`` says why a frame gave no command (`hsi.vision.prediction`): ``no_hand`` (none in
    view), ``uncertain`` / ``ambiguous`` (a hand, but the model is unsure: the frame votes for
    nothing), ``two_blobs`` (silhouettes: two hands, or a hand and a face), ``unknown_shape``
    (landmarks: a hand shape outside the vocabulary); empty when it named a gesture, or when the
    silhouette CNN said None itself."""

    stamp: float = Field(description="s on the operator's clock, when the frame was taken")
    probs: dict[str, float] = Field(default_factory=dict, description="per-class probability, 0..1 (empty for label eyes)")
    predicted: str = Field("None", description="this frame's most probable label")
    candidate: str = Field("None", description="the label with most votes in the filter's window")
    votes: int = Field(0, ge=0, description="votes for the candidate in the filter's window")
    needed: int = Field(1, ge=1, description="votes a label needs to dominate (the filter's min_votes)")
    window: int = Field(1, ge=1, description="frames in the filter's window")
    held: str = Field("None", description="the label the filter holds (its latest event, or None)")
    shown: str = Field("", description="what the scripted hand shows (empty for a live hand)")
    reason: str = Field("", max_length=32, pattern=r"^[a-z_]*$", description="why this frame gave no command "
                        "(see above); empty when it named one")
    recognizer: Literal["", "silhouette", "landmarks"] = Field("", description="what read the frame "
                                                                 "(`hsi.config.Recognizer`); empty for label eyes")
    hand: HandSeen | None = Field(None, description="landmark eyes: the hand found in this frame; None: no hand, or "
                                  "silhouette eyes")
