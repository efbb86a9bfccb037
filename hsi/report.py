"""One report of a run: every figure of a run's summary, of its recording's summary
(``hsi replay``) and of the console's panels, folded from the run's messages one at a time.

    report = RunReport(Setup.of(cfg))        # or Setup.from_map(the world's map), or Setup() (nothing known)
    report.feed(key, msg)                    # GestureEvent, Override (the e-stop, the Resume), RobotState, Decision, HandShown,
                                             # Gossip, Odom, OdomBatch, WorldStatus: anything else is ignored
    report.tick(t, poses)                    # the world's own poses at a tick, instead of its Odom messages
    report.figures()                         # the figures, JSON-ready (at the end of the run)

Who feeds it: the live run (``hsi run``, `hsi.nodes.run`) and the world process (``hsi world``,
`hsi.nodes.world`) feed it the messages their recorder hears (`hsi.nodes.report.Recorder`) and
the world's ticks and statuses as the world makes them; ``hsi replay`` (`hsi.console.recording.
summarise_recording`) feeds it every message of ``run.mcap``; the console (`hsi.console.state.
SwarmView`) every message it hears or replays. The same messages give the same figures, bit for
bit (``tests/test_report.py``).

The figures (docs/architecture.md, "The report of a run", has them too):

| figure | from | how |
|---|---|---|
| outcome (`hsi.outcome`): success, reached, collisions (by kind), min clearance, sim time, ``ended`` | the world's latest `WorldStatus` | as the world judged it (`hsi.swarm.goal`) |
| ``gestures``, ``gesture_events`` | `GestureEvent` | each event once (`GestureLog`), in the order heard; onboard: the biggest group's sequence |
| ``state_messages``, ``refused_odometry``, ``safety`` | `RobotState` | states heard; per robot its largest count of refused odometry; its latest interventions |
| ``perception``, ``applied_sequences``, ``sequences_agree``, ``unknown_sequences`` | `Decision`, else `RobotState` | each robot's commands by height (its decisions), else the operator's events as many as its latest state says it applied, when their digest is the one it gives |
| ``decision_latency_s`` | `Decision`, `HandShown` | per height: the hand's first frame of the gesture to the last robot applying it |
| ``agreement`` (onboard) | `Gossip`, `Decision`, `RobotState` | messages and votes per robot per s; rounds after the first; each robot's fault as its state says it |
| ``swarm_metrics`` | odometry ticks, `RobotState`, the commands | `hsi.world.metrics` |
| ``goal`` (with a judge) | the commands the swarm applied | `hsi.swarm.goal` |

The rules that decide who holds the majority are here too, for ``hsi status`` and the console:
`majority` (a value strictly more common than any other), `Held` (which value each robot holds),
`sequence_majority` and `grammar_majority`. Pure: no bus, no clock, no I/O.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from statistics import median
from typing import Protocol

import numpy as np

from hsi.config import WorldConfig
from hsi.messages import Decision, GestureEvent, Gossip, HandShown, Message, Odom, OdomBatch, Override, RobotState, WorldStatus
from hsi.outcome import outcome, ranges
from hsi.swarm.consensus import digest
from hsi.swarm.gesture_log import GestureLog
from hsi.transport import Keys
from hsi.world.metrics import Acts, Command, SlotLayout, SwarmMetrics, Ticks, command_events


# -- who holds the majority -------------------------------------------------------------------
def majority(counts: Counter) -> object | None:
    """The most common value of ``counts``, when it is strictly more common than any other (a
    tie, or nothing, has no majority)."""
    top = counts.most_common(2)
    if not top or (len(top) == 2 and top[0][1] == top[1][1]):
        return None
    return top[0][0]


class Held:
    """Which value each robot holds now (its latest say), and how many robots hold each."""

    def __init__(self) -> None:
        self.of: dict[int, object] = {}
        self.counts: Counter = Counter()

    def set(self, robot: int, value: object) -> None:
        if robot in self.of:
            old = self.of[robot]
            self.counts[old] -= 1
            if not self.counts[old]:
                del self.counts[old]
        self.of[robot] = value
        self.counts[value] += 1

    def majority(self) -> object | None:
        return majority(self.counts)


def sequence_majority(states: dict[int, dict]) -> dict:
    """The command sequence most robots hold: ``sequence``, the digest strictly more robots' latest
    states (`RobotState` as JSON, by robot) give than any other (None: a tie), and ``decided``,
    its count of commands (None without a majority)."""
    held, counts = Held(), {}
    for robot, st in states.items():
        held.set(robot, st.get("sequence", ""))
        counts[st.get("sequence", "")] = st.get("decided", 0)
    return _sequence_of(held, counts)


def _sequence_of(held: Held, counts: dict[str, int]) -> dict:
    top = held.majority()
    return {"sequence": None, "decided": None} if top is None else {"sequence": top, "decided": counts[top]}


def grammar_majority(states: dict[int, dict]) -> dict:
    """Which grammar each robot runs, from its state's ``grammar`` digest: ``majority`` (strictly
    more robots than any other; None for a tie), ``held`` (robots per digest) and ``another``
    (the robots whose digest differs from the majority's, by id; none without a majority)."""
    held = Counter(st.get("grammar", "") for st in states.values())
    top = majority(held)
    another = sorted(r for r, st in states.items() if top is not None and st.get("grammar", "") != top)
    return {"majority": top, "held": dict(sorted(held.items())), "another": another}


def applied_sequences(sequences: dict[int, list[str] | str | None]) -> list[dict]:
    """Robots grouped by the command sequence they applied, the biggest group first (a tie: the
    group of the lowest robot id first): ``{"robots": "0-2,5", "sequence": [...]}``, or for a
    robot whose sequence is known only by a digest that is not the operator's events',
    ``{"robots": ..., "sequence": None, "other": "digest ..."}``; robots that said nothing
    (None) are in no group."""
    groups: dict[tuple[str, ...] | str, list[int]] = {}
    for r in sorted(sequences):
        seq = sequences[r]
        if seq is not None:
            groups.setdefault(seq if isinstance(seq, str) else tuple(seq), []).append(r)
    return [{"robots": ranges(rs), "sequence": list(seq)} if not isinstance(seq, str) else
            {"robots": ranges(rs), "sequence": None, "other": seq}
            for seq, rs in sorted(groups.items(), key=lambda kv: -len(kv[1]))]


# -- what the report is told of the run -----------------------------------------------------
@dataclass(frozen=True)
class Setup:
    """What a run's messages do not say: the swarm's size and formation, the cruise speed, the
    perception and whether the robots' safety filters are on (None: not known; the messages'
    majority for the perception)."""

    robots: int | None = None
    formation: SlotLayout | None = None
    cruise_speed: float | None = None
    perception: str | None = None
    safety: bool | None = None

    @classmethod
    def of(cls, cfg: WorldConfig) -> "Setup":
        s = cfg.swarm
        return cls(robots=s.count, formation=SlotLayout.of(s.count, s.formation, s.columns, spacing=s.spacing,
                                                           row_pitch=s.row_pitch),
                   cruise_speed=cfg.robot.v0, perception=cfg.perception.mode, safety=cfg.robot.safety.enabled)

    @classmethod
    def from_map(cls, world_map: dict) -> "Setup":
        """From the world's map (`hsi.world.loop.map_config`; older recordings' maps hold no formation)."""
        n, f = world_map.get("robots"), world_map.get("formation")
        n = n if isinstance(n, int) and n > 0 else None
        known = {"perception": world_map.get("perception"), "safety": world_map.get("safety")}
        if n is None or not f:
            return cls(robots=n, **known)
        return cls(robots=n, formation=SlotLayout.of(n, f["shape"], f["columns"], spacing=f["spacing"], row_pitch=f["row_pitch"]),
                   cruise_speed=f["v0"], **known)


class Goal(Protocol):
    """A judge of the run's goal that follows the swarm's commands (`hsi.swarm.goal.PlannedGoal`)."""

    def follow(self, commands: list[tuple[float, str]], overrides: list[tuple[float, str]]) -> None: ...
    def done(self, robot: int, applied: int) -> None: ...
    def reached(self, poses: np.ndarray) -> np.ndarray: ...
    def describe(self) -> dict: ...


WORLD_LAG = 10
"""Ticks a report fed the world's own ticks (`RunReport.tick`) holds back before it computes
them (`SwarmMetrics`' ``lag``): the world hands its ticks over at once, the robots' states come
over the bus a little later. Messages fed in the order they were heard need none (``lag=0``)."""


class RunReport:
    """The figures of one run, fed message by message (see the module's docstring).

    ``goal``: the judge of the goal, told the commands the swarm applied (None: the world's
    verdict, as its statuses say it, is all). ``lag``: `WORLD_LAG` for a report fed the world's
    ticks. ``heights``: keep only the newest that many heights of applied commands (a console
    that runs for hours; None: all)."""

    def __init__(self, setup: Setup = Setup(), *, keys: Keys = Keys(), goal: Goal | None = None, lag: int = 0,
                 heights: int | None = None) -> None:
        self.setup, self.keys, self.goal, self._keep = setup, keys, goal, heights
        self.log = GestureLog()
        self.events: list[GestureEvent] = []  # each once, in the order heard
        self.overrides: list[tuple[float, str]] = []  # the console's e-stops and Resumes: (stamp, "stop" | "resume")
        self._override_ids: set[tuple[str, str, int]] = set()  # (kind, source, seq) heard: a repeat is the same override
        self.latest: dict[int, dict] = {}  # robot -> its latest state (`RobotState` as JSON, its stamp as "t", "kind": "state")
        self._answers: dict[int, dict] = {}  # robot -> what it answered it applied, at the end (`answered`)
        self.state_messages = 0
        self._refused: dict[int, int] = {}  # robot -> the most odometry it said it refused
        self._acts = Acts()
        self.sequences = Held()  # robot -> its sequence digest (its latest state)
        self._decided_of: dict[str, int] = {}  # digest -> its count of commands
        self._perceptions: Counter[str] = Counter()
        self.applied: dict[int, dict[int, str]] = {}  # robot -> height -> the command it applied (its Decisions)
        self.heights: dict[int, Counter[str]] = {}  # height -> the commands robots applied there, one per robot
        self._first_seen: dict[int, tuple[float, str]] = {}  # height -> the earliest `seen` of its decisions, and its command
        self._applied_at: dict[tuple[int, str], tuple[float, float]] = {}  # (height, command) -> first and last stamp applied
        self.rounds_after_the_first = 0
        self.hand: list[tuple[float, str]] = []  # what the operator's hand showed, at each change
        self.gossip = self.votes = 0
        self.status: WorldStatus | None = None  # the world's latest
        self.metrics = SwarmMetrics(setup.formation, lag=lag) if setup.formation is not None else None
        self._ticks = Ticks(setup.robots) if setup.robots is not None else None
        self._commands: tuple[tuple, list[Command]] | None = None  # (what they were computed from, the commands)
        self._said_at: dict[int, float] = {}  # height -> when the swarm applied its command (the first robot to say so)
        self._by: dict[int, float] = {}  # height -> when the first robot said it had applied it, or more
        self._by_upto = 0  # heights in ``_by``
        self._said: dict[int, str] = {}  # height -> the command a state said was applied there
        self._told: tuple = ([], [])  # what the goal was told last

    # -- feeding ---------------------------------------------------------------------------
    def feed(self, key: str, msg: Message) -> None:
        if isinstance(msg, RobotState):
            self._state(msg)
        elif isinstance(msg, (Odom, OdomBatch)):
            self._odometry(msg)
        elif isinstance(msg, Override):
            self._override(key, msg)
        elif isinstance(msg, GestureEvent):
            if key == self.keys.estop:  # an e-stop in the shape older senders published
                self._override(key, Override(stamp=msg.stamp, seq=msg.seq, source="gesture-event"))
            elif self.log.add(msg):
                self.events.append(msg)
                self._tell_goal()
        elif isinstance(msg, Decision):
            if self.keys.robot_of(key) == msg.robot:  # (a decision on another robot's key is nobody's)
                self._decision(msg)
        elif isinstance(msg, WorldStatus):
            self.status = msg
        elif isinstance(msg, HandShown):
            if not self.hand or self.hand[-1][1] != msg.gesture:
                self.hand.append((msg.stamp, msg.gesture))
        elif isinstance(msg, Gossip):
            self.gossip += 1
            self.votes += len(msg.votes)

    def set_up(self, setup: Setup) -> None:
        """The setup, when it comes after some messages (a console that hears the world's map
        late): the metrics begin with the next complete tick, every robot's latest state as the
        one it holds."""
        had = self.setup.formation is not None
        self.setup = setup
        if not had and setup.formation is not None:
            self.metrics = SwarmMetrics(setup.formation, lag=0)
            for st in sorted(self.latest.values(), key=lambda st: st["t"]):
                self.metrics.state(st["t"], st["robot"], st["spacing"], slot=st["slot"], formation=st["formation"],
                                   heading=st["heading"])
        if self._ticks is None and setup.robots is not None:
            self._ticks = Ticks(setup.robots)

    def sequence_majority(self) -> dict:
        """`sequence_majority` of the robots' latest states (kept as they come: no pass over the robots)."""
        return _sequence_of(self.sequences, self._decided_of)

    def answered(self, states: dict[int, RobotState]) -> None:
        """What each robot answers, at the end, that it has applied (the state it serves): its
        sequence is then known from its answer, not from the last state it published (a command
        that changed nothing in its state, or came once it was done, publishes none)."""
        self._answers = {r: {"decided": st.decided, "sequence": st.sequence} for r, st in states.items()}

    def tick(self, t: float, poses: np.ndarray) -> None:
        """The world's poses ``(N, 3)`` at its tick ``t``, as its odometry says them (kept, not copied)."""
        if self.metrics is not None:
            self.metrics.tick(t, poses)

    def reached(self, poses: np.ndarray) -> np.ndarray | None:
        """Which robots have reached the goal, as the judge says (None without one)."""
        return None if self.goal is None else self.goal.reached(poses)

    def _state(self, msg: RobotState) -> None:
        st = {"t": msg.stamp, "kind": "state", **msg.model_dump(mode="json", exclude={"stamp"})}
        robot = msg.robot
        first_done = msg.mode.value == "done" and (self.latest.get(robot) or {}).get("mode") != "done"
        self.latest[robot] = st
        self.state_messages += 1
        self._refused[robot] = max(self._refused.get(robot, 0), msg.rejected_odom)
        self._acts.state(msg.stamp, robot, st["mode"], msg.cohesion_step, msg.cause)
        self.sequences.set(robot, msg.sequence)
        self._decided_of[msg.sequence] = msg.decided
        self._perceptions[msg.perception] += 1
        if self.metrics is not None:
            self.metrics.state(msg.stamp, robot, msg.spacing, slot=msg.slot, formation=msg.formation, heading=msg.heading)
        if msg.decided and msg.last_decision is not None:
            self._said.setdefault(msg.decided - 1, msg.last_decision)
        said = False
        if msg.decided and msg.cause == msg.last_decision and msg.decided - 1 not in self._said_at:
            self._said_at[msg.decided - 1] = msg.stamp  # its state changed with the command it applied last: then
            said = True
        if msg.decided > self._by_upto:  # it has applied this many commands by now
            for k in range(self._by_upto, msg.decided):
                self._by[k] = msg.stamp
            self._by_upto, said = msg.decided, True
        if said:
            self._tell_goal()
        if first_done and self.goal is not None:
            self.goal.done(robot, msg.decided)

    def _decision(self, d: Decision) -> None:
        self._perceptions[d.perception] += 1
        self.rounds_after_the_first += d.round > 0
        mine = self.applied.setdefault(d.robot, {})
        if d.height not in mine:
            mine[d.height] = d.gesture
            self.heights.setdefault(d.height, Counter())[d.gesture] += 1
            if self._keep is not None:
                while len(mine) > self._keep:
                    mine.pop(min(mine))
                while len(self.heights) > self._keep:
                    self.heights.pop(min(self.heights))
        if d.height not in self._first_seen or d.seen < self._first_seen[d.height][0]:
            self._first_seen[d.height] = (d.seen, d.gesture)
        first, last = self._applied_at.get((d.height, d.gesture), (d.stamp, d.stamp))
        self._applied_at[(d.height, d.gesture)] = (min(first, d.stamp), max(last, d.stamp))
        if d.stamp < self._said_at.get(d.height, float("inf")):
            self._said_at[d.height] = d.stamp
            self._tell_goal()

    def _odometry(self, msg: Odom | OdomBatch) -> None:
        if self._ticks is None or self.metrics is None:
            return
        samples = ([(msg.stamp, msg.robot, msg.x, msg.y, msg.theta)] if isinstance(msg, Odom) else
                   zip([msg.stamp] * len(msg.robot), msg.robot, msg.x, msg.y, msg.theta, strict=True))
        for sample in samples:
            if (done := self._ticks.add(*sample)) is not None:
                self.metrics.tick(*done)

    # -- the commands the swarm applied, for the goal ---------------------------------------
    def swarm_command(self, height: int) -> str | None:
        """The swarm's command at ``height``: the operator's event there (every robot applies the
        operator's events, in order), else the one most robots' decisions applied there, else
        the one a robot's state said it applied there; None: not known yet."""
        if self.events:
            return self.events[height].gesture if height < len(self.events) else self._said.get(height)
        if (c := self.heights.get(height)) is not None:
            return c.most_common(1)[0][0]
        return self._said.get(height)

    def swarm_commands(self) -> list[tuple[float, str]]:
        """The commands the swarm applied, in order, with their times: when the first robot said it
        applied each (its decision; or its state, when the state changed with it: cause and last
        decision the command, its count the command's), else the operator's event's stamp (a
        command that changed no robot's state), else when the first robot said it had applied
        it or more; up to the first whose command or time is not known yet. Times never go back
        (a command is applied after the one before it)."""
        out: list[tuple[float, str]] = []
        k = 0
        while (g := self.swarm_command(k)) is not None:
            t = self._said_at.get(k, self.events[k].stamp if k < len(self.events) else self._by.get(k))
            if t is None:
                break
            out.append((max(t, out[-1][0]) if out else t, g))
            k += 1
        return out

    def _override(self, key: str, msg: Override) -> None:
        """An e-stop or a Resume, once (a repeat, the same source and seq, is the same one, as the
        robots take it), for the goal: the robots stop or go whatever their grammar says."""
        kind = "stop" if key == self.keys.estop else "resume" if key == self.keys.resume else None
        if kind is None or (kind, msg.source, msg.seq) in self._override_ids:
            return
        self._override_ids.add((kind, msg.source, msg.seq))
        self.overrides.append((msg.stamp, kind))
        self._tell_goal()

    def _tell_goal(self) -> None:
        """Tell the goal the commands the swarm applied and the overrides, when they changed."""
        if self.goal is None:
            return
        told = (self.swarm_commands(), list(self.overrides))
        if told != self._told:
            self.goal.follow(*told)
            self._told = told

    # -- figures ---------------------------------------------------------------------------
    @property
    def gestures(self) -> list[str]:
        return [e.gesture for e in self.events]

    def commands(self) -> list[Command]:
        """The commands some robot acted on (`hsi.world.metrics.commands`): at the gesture events'
        stamps, or without events (onboard perception) at each decision's earliest ``seen``."""
        key = (len(self.events), len(self._acts.acts), len(self._first_seen))
        if self._commands is None or self._commands[0] != key:
            events = command_events([(e.stamp, e.gesture) for e in self.events],
                                    [(h, seen, g) for h, (seen, g) in self._first_seen.items()])
            self._commands = (key, self._acts.commands(events))
        return self._commands[1]

    def perception(self) -> str:
        if self.setup.perception is not None:
            return self.setup.perception
        return "onboard" if self._perceptions["onboard"] > self._perceptions["central"] else "central"

    def robot_ids(self) -> list[int]:
        if self.setup.robots is not None:
            return list(range(self.setup.robots))
        return sorted(set(self.latest) | set(self.applied))

    def robot_sequences(self) -> dict[int, list[str] | str | None]:
        """Each robot's applied commands, in order: its `Decision` messages by height when robots
        publish them; else the operator's events, as many as its answer (`answered`), else its
        latest state, says it applied, when their digest is the one it gives ("digest ..." when
        it is not; None: it said nothing)."""
        if self.applied:
            return {r: [h[k] for k in sorted(h)] for r, h in ((r, self.applied.get(r, {})) for r in self.robot_ids())}
        events, out = self.gestures, {}
        for r in self.robot_ids():
            st = self._answers.get(r) or self.latest.get(r)
            if st is None:
                out[r] = None
            else:
                seq = events[: st["decided"]]
                out[r] = seq if digest(seq) == st["sequence"] else f"digest {st['sequence']}"
        return out

    def latencies(self, sequences: dict[int, list[str]]) -> list[float]:
        """s per decision: from the first frame of the hand showing its gesture (the latest change
        of the hand to it before the first robot applied it) to the last robot applying it."""
        longest = max(sequences.values(), key=len, default=[])
        out = []
        for height, gesture in enumerate(longest):
            if (at := self._applied_at.get((height, gesture))) is None:
                continue
            onsets = [t for t, g in self.hand if g == gesture and t <= at[0]]
            if onsets:
                out.append(at[1] - max(onsets))
        return out

    def sim_time_s(self) -> float:
        return self.status.sim_time_s if self.status is not None else 0.0

    def safety(self) -> dict:
        """What the robots' safety filters did (`hsi.swarm.safety`), as each robot's latest state
        says: commands changed, by robot, and how much speed they took off or added in all."""
        latest = self.latest
        by_robot = {str(r): latest[r].get("interventions", 0) for r in sorted(latest)}
        total = sum(by_robot.values())
        minutes, n = self.sim_time_s() / 60.0, self.setup.robots or max(len(latest), 1)
        return {
            "on": self.setup.safety,
            "interventions": total,
            "interventions_by_robot": {r: k for r, k in by_robot.items() if k},
            "intervention_dv": round(sum(st.get("intervention_dv", 0.0) for st in latest.values()), 4),
            "interventions_per_robot_per_min": round(total / n / minutes, 3) if minutes > 0 else 0.0,
        }

    def perception_figures(self) -> dict:
        """Who decided what: the perception, each robot's applied sequence, grouped, whether they
        agree (None while some robot said nothing), the decision latency and (onboard) the agreement."""
        seqs = self.robot_sequences()
        groups = applied_sequences(seqs)
        unknown = [r for r, s in seqs.items() if s is None]
        lat = self.latencies({r: s for r, s in seqs.items() if isinstance(s, list)})
        out = {
            "perception": self.perception(),
            "sequences_agree": None if unknown else len(groups) == 1,
            "applied_sequences": groups,
            "decision_latency_s": {"median": round(median(lat), 3), "max": round(max(lat), 3)} if lat else None,
        }
        if unknown:
            out["unknown_sequences"] = ranges(unknown)  # robots that did not say what they applied
        if out["perception"] == "onboard":
            n, sim = max(self.setup.robots or len(seqs), 1), self.sim_time_s()
            out["agreement"] = {
                "faulty": {str(r): st["faulty"] for r, st in sorted(self.latest.items()) if st.get("faulty")},
                "messages_per_robot_per_s": round(self.gossip / n / sim, 3) if sim else 0.0,
                "votes_per_robot_per_s": round(self.votes / n / sim, 3) if sim else 0.0,
                "rounds_after_the_first": self.rounds_after_the_first,
            }
        return out

    def outcome(self) -> dict:
        """The outcome (`hsi.outcome`) from the world's latest status, and ``ended`` (it was its
        final one); {} before any status."""
        s = self.status
        if s is None:
            return {}
        return outcome(reached=s.reached, collisions=s.collisions, robot_wall=s.robot_wall, robot_robot=s.robot_robot,
                       boundary=s.boundary, min_clearance=s.min_clearance, sim_time_s=s.sim_time_s) | {"ended": s.final}

    def swarm_metrics(self, t0: float | None = None) -> dict | None:
        """`SwarmMetrics.summary` over the ticks, with every command's response; times since
        ``t0`` (None: the first tick); None without the formation."""
        if self.metrics is None:
            return None
        if self._ticks is not None:  # the end: the last odometry tick is complete (no newer stamp will come)
            if (done := self._ticks.flush()) is not None:
                self.metrics.tick(*done)
            self._ticks = None
        self.metrics.finish()
        first = self.metrics.series["t"][0] if self.metrics.series["t"] else 0.0
        return self.metrics.summary(self.commands(), cruise_speed=self.setup.cruise_speed or 0.0,
                                    t0=first if t0 is None else t0)

    def figures(self, *, t0: float | None = None) -> dict:
        """Every figure of the run (the module's docstring), JSON-ready: call it at the end (the
        last odometry tick is complete only then); ``t0``: the world's start on the run's clock
        (None: the first tick)."""
        out = self.outcome()
        out |= {"gestures": self.gestures, "gesture_events": len(self.events),
                "robots": self.setup.robots if self.setup.robots is not None else len(self.robot_ids()),
                "state_messages": self.state_messages,
                "refused_odometry": {str(r): k for r, k in sorted(self._refused.items())},
                "safety": self.safety()}
        if (m := self.swarm_metrics(t0)) is not None:
            out["swarm_metrics"] = m
        out |= self.perception_figures()
        if out["perception"] == "onboard" and out["applied_sequences"]:  # nobody recognised for the swarm: what it agreed on
            out["gestures"] = out["applied_sequences"][0]["sequence"] or []
        if self.goal is not None:
            out["goal"] = self.goal.describe()
        return out
