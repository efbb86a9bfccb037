"""The run report: what a run showed (the recorder), its summary, and its output files.

    summary.json   the summary (`summarise`): the outcome (`hsi.outcome`: success, collisions,
                   clearance, time), gestures, message counts, the swarm metrics (`hsi.world.metrics`)
    events.jsonl   every gesture, state change, presence change and collision, one time axis
    trajectory.png the top-down picture; run.mp4 the run seen from above (up to 60 robots)
    metrics.png    spread, centroid speed, polarization and formation error over time, the commands marked

Shared by ``hsi run`` (`hsi.nodes.run`) and ``hsi world`` (`hsi.nodes.world`).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from hsi.config import WorldConfig
from hsi.messages import Decision, GestureEvent, Gossip, HandShown, RobotState
from hsi.outcome import outcome as run_outcome
from hsi.swarm.gesture_log import GestureLog
from hsi.transport import Bus, Keys
from hsi.world.metrics import Command, Formation, SwarmMetrics, command_events, commands
from hsi.world.node import Outcome
from hsi.world.sim import World


def swarm_metrics(cfg: WorldConfig) -> SwarmMetrics:
    """The accumulator of a run's swarm metrics in world ``cfg``'s formation: the world node feeds it
    every tick (`hsi.world.node.run_world`'s ``metrics``), the recorder the robots' states."""
    s = cfg.swarm
    return SwarmMetrics(Formation.of(s.count, s.formation, s.columns, spacing=s.spacing, row_pitch=s.row_pitch))


@dataclass
class Recorder:
    """Keeps what the run's gesture and state messages said, for the summary and the logs."""

    gestures: list[dict] = field(default_factory=list)  # in the order they arrived, each once
    states: list[dict] = field(default_factory=list)
    log: GestureLog = field(default_factory=GestureLog)
    decisions: list[dict] = field(default_factory=list)  # every command each robot applied (`Decision`)
    hand: list[dict] = field(default_factory=list)  # what the scripted hand showed, at each change (`HandShown`)
    gossip: int = 0  # agreement messages (onboard perception)
    votes: int = 0  # votes in them (own and relayed)
    metrics: SwarmMetrics | None = None  # told every robot's spacing as its states say it (`swarm_metrics`)

    async def run(self, bus: Bus, keys: Keys) -> None:
        inbox = bus.subscribe({keys.gesture: GestureEvent, keys.state("*"): RobotState, keys.decision("*"): Decision,
                               keys.hand: HandShown, keys.vote("*"): Gossip}, maxsize=1 << 16)
        try:
            async for _, msg in inbox:
                if isinstance(msg, GestureEvent):
                    if not self.log.add(msg):
                        continue  # a repeat
                    self.gestures.append({"t": msg.stamp, "kind": "gesture", **msg.model_dump(exclude={"stamp"})})
                elif isinstance(msg, RobotState):
                    self.states.append({"t": msg.stamp, "kind": "state", **msg.model_dump(mode="json", exclude={"stamp"})})
                    if self.metrics is not None:
                        self.metrics.state(msg.stamp, msg.robot, msg.spacing, slot=msg.slot, formation=msg.formation,
                                           heading=msg.heading)
                elif isinstance(msg, Decision):
                    self.decisions.append({"t": msg.stamp, "kind": "decision", **msg.model_dump(mode="json", exclude={"stamp"})})
                elif isinstance(msg, HandShown):
                    if not self.hand or self.hand[-1]["gesture"] != msg.gesture:
                        self.hand.append({"t": msg.stamp, "kind": "hand", "gesture": msg.gesture})
                else:
                    self.gossip += 1
                    self.votes += len(msg.votes)
        finally:
            inbox.close()


def refused_odometry(recorder: Recorder) -> dict[str, int]:
    """Per robot, the odometry its agent refused as implausible (its latest state says)."""
    latest: dict[str, int] = {}
    for st in recorder.states:
        latest[str(st["robot"])] = max(latest.get(str(st["robot"]), 0), st.get("rejected_odom", 0))
    return latest


def safety_summary(cfg: WorldConfig, recorder: Recorder, sim_time_s: float) -> dict:
    """What the robots' safety filters did (`hsi.swarm.safety`), as each robot's latest state
    says (a state goes out at every change of mode, and at most once a second for a new count):
    commands changed, by robot, and how much speed they took off or added in all."""
    latest: dict[int, dict] = {}
    for st in recorder.states:
        latest[st["robot"]] = st
    by_robot = {str(r): latest[r].get("interventions", 0) for r in sorted(latest)}
    total = sum(by_robot.values())
    minutes = sim_time_s / 60.0
    return {
        "on": cfg.robot.safety.enabled,
        "interventions": total,
        "interventions_by_robot": {r: n for r, n in by_robot.items() if n},
        "intervention_dv": round(sum(st.get("intervention_dv", 0.0) for st in latest.values()), 4),
        "interventions_per_robot_per_min": round(total / cfg.swarm.count / minutes, 3) if minutes > 0 else 0.0,
    }


def run_commands(recorder: Recorder) -> list[Command]:
    """The commands the robots acted on (`hsi.world.metrics.commands`): at the gesture events'
    stamps, or without events (onboard perception) at each decision's earliest ``seen``."""
    events = command_events([(g["t"], g["gesture"]) for g in recorder.gestures],
                            [(d["height"], d["seen"], d["gesture"]) for d in recorder.decisions])
    return commands(events, sorted(recorder.states, key=lambda st: st["t"]))


def summarise(cfg: WorldConfig, world: World, outcome: Outcome, recorder: Recorder, buses: list[Bus], *, started: float) -> dict:
    """The run's summary: what the JSON line of ``hsi run`` and ``hsi world`` holds."""
    m = world.metrics
    return {
        "world": cfg.name,
        **run_outcome(reached=outcome.reached, collisions=m.collisions, robot_wall=m.robot_wall, robot_robot=m.robot_robot,
                      boundary=m.boundary, min_clearance=m.min_clearance, sim_time_s=outcome.sim_time_s),
        "path_length_m": round(sum(outcome.path_m) / len(outcome.path_m), 4) if outcome.path_m else 0.0,
        "actuator_violations": m.actuator,
        "refused_commands": {"absurd": outcome.refused_commands, "non_finite": m.non_finite},
        "refused_odometry": refused_odometry(recorder),
        "safety": safety_summary(cfg, recorder, outcome.sim_time_s),
        "wall_time_s": round(time.perf_counter() - started, 3),
        "gestures": [g["gesture"] for g in recorder.gestures],
        "robots": cfg.swarm.count,
        "dropped_messages": {"invalid": sum(sum(b.stats.invalid.values()) for b in buses),
                             "overflow": sum(sum(b.stats.overflow.values()) for b in buses)},
        "lost_messages": sum(b.stats.lost for b in buses),
        "delivered_messages": sum(b.stats.delivered for b in buses),
        "late_ticks": outcome.late_ticks,
        "ticks": len(outcome.times),
        "state_messages": len(recorder.states),
        **({"swarm_metrics": recorder.metrics.summary(run_commands(recorder), cruise_speed=cfg.robot.v0, t0=outcome.t0)}
           if recorder.metrics is not None else {}),
    }


def write_outputs(out: Path, cfg: WorldConfig, outcome: Outcome, recorder: Recorder, world: World, summary: dict,
                  *, video: bool = False) -> None:
    """``trajectory.png``, ``metrics.png`` (with the recorder's swarm metrics), ``events.jsonl``,
    ``summary.json``, and with ``video`` (and at most 60 robots) ``run.mp4``."""
    from hsi.world.draw import draw_metrics, draw_run, save_png, write_video

    out.mkdir(parents=True, exist_ok=True)
    # messages carry stamps on the run's clock (Unix time on the wall clock); the world counts
    # from its start: one time axis, seconds since the world started
    on_clock = recorder.gestures + recorder.states + outcome.presence
    events = [e | {"t": round(e["t"] - outcome.t0, 4)} for e in on_clock] + world.metrics.events
    events.sort(key=lambda e: e["t"])
    with (out / "events.jsonl").open("w") as f:
        for e in events:
            f.write(json.dumps(e) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    save_png(out / "trajectory.png", draw_run(cfg, outcome.trajectory, recorder.states, world.metrics.events))
    if recorder.metrics is not None and recorder.metrics.series["t"]:
        recorder.metrics.finish()
        series = recorder.metrics.series | {"t": [t - outcome.t0 for t in recorder.metrics.series["t"]]}
        marks = [(c.t - outcome.t0, c.gesture) for c in run_commands(recorder)]
        save_png(out / "metrics.png", draw_metrics(series, marks, title=f"{cfg.name}: {cfg.swarm.count} robots"))
    if video and cfg.swarm.count <= 60 and len(outcome.times) > 1:
        gestures = [e for e in events if e["kind"] == "gesture"]
        write_video(out / "run.mp4", cfg, outcome.trajectory, outcome.times, gestures, world.metrics.events)


def default_out(world: str) -> Path:
    return Path("runs") / f"{world}-{datetime.now():%Y%m%d-%H%M%S}"
