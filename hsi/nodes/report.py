"""The run report on the bus: the recorder that feeds a run's messages into its report
(`hsi.report.RunReport`, where every figure is computed), the summary, and the output files.

    summary.json   the summary (`summarise`): the world's own figures (path length, actuator
                   limits, refused commands, the buses' counters, time) and the report's
                   (`hsi.report`: the outcome, gestures, states, perception, swarm metrics, goal)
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
from hsi.messages import Decision, GestureEvent, Gossip, HandShown, Override, RobotState
from hsi.report import WORLD_LAG, RunReport, Setup
from hsi.swarm.goal import PlannedGoal
from hsi.transport import Bus, Keys
from hsi.world.loop import WorldResult
from hsi.world.sim import World


def run_report(cfg: WorldConfig, keys: Keys) -> RunReport:
    """The report of a run in world ``cfg``: the world node feeds it every tick and status
    (`hsi.world.loop.run_world`'s ``report``), the recorder every message it hears; its judge of
    the goal follows the commands the swarm applied (`hsi.swarm.goal`)."""
    return RunReport(Setup.of(cfg), keys=keys, goal=PlannedGoal(cfg), lag=WORLD_LAG)


@dataclass
class Recorder:
    """Feeds what the run's gesture, e-stop, Resume, state, decision, hand and agreement messages say into
    its report, and keeps every state for the logs and the picture."""

    report: RunReport = field(default_factory=RunReport)
    states: list[dict] = field(default_factory=list)  # every state heard (the report's dicts), in order

    async def run(self, bus: Bus, keys: Keys) -> None:
        inbox = bus.subscribe({keys.gesture: GestureEvent, keys.estop: Override, keys.resume: Override, keys.state("*"): RobotState,
                               keys.decision("*"): Decision, keys.hand: HandShown, keys.vote("*"): Gossip}, maxsize=1 << 16)
        try:
            async for key, msg in inbox:
                self.report.feed(key, msg)
                if isinstance(msg, RobotState):
                    self.states.append(self.report.latest[msg.robot])
        finally:
            inbox.close()


async def final_states(bus, keys, timeout_s: float = 2.0) -> dict[int, RobotState]:
    """Every robot's state as it answers now (each serves its own), by robot (malformed answers ignored)."""
    states = {}
    for payload in await bus.query(keys.state("*"), timeout_s=timeout_s):
        try:
            st = RobotState.model_validate_json(payload)
        except ValueError:
            continue
        states[st.robot] = st
    return states


OUTCOME = ("success", "reached", "collisions", "collisions_by_kind", "min_clearance_m", "sim_time_s", "ended")


def summarise(cfg: WorldConfig, world: World, outcome: WorldResult, recorder: Recorder, buses: list[Bus], *, started: float,
              final: dict[int, RobotState] | None = None) -> dict:
    """The run's summary: what the JSON line of ``hsi run`` and ``hsi world`` holds: the world's
    own figures and the report's (``final``: what every robot answers it applied, at the end)."""
    report = recorder.report
    if final is not None:
        report.answered(final)
    figures = report.figures(t0=outcome.t0)
    m = world.metrics
    return {"world": cfg.name, **{k: figures[k] for k in OUTCOME}} | {
        "path_length_m": round(sum(outcome.path_m) / len(outcome.path_m), 4) if outcome.path_m else 0.0,
        "actuator_violations": m.actuator,
        "refused_commands": {"absurd": outcome.refused_commands, "non_finite": m.non_finite},
        "wall_time_s": round(time.perf_counter() - started, 3),
        "dropped_messages": {"invalid": sum(sum(b.stats.invalid.values()) for b in buses),
                             "overflow": sum(sum(b.stats.overflow.values()) for b in buses)},
        "lost_messages": sum(b.stats.lost for b in buses),
        "delivered_messages": sum(b.stats.delivered for b in buses),
        "late_ticks": outcome.late_ticks,
        "ticks": len(outcome.times),
    } | {k: v for k, v in figures.items() if k not in OUTCOME}


def write_outputs(out: Path, cfg: WorldConfig, outcome: WorldResult, recorder: Recorder, world: World, summary: dict,
                  *, video: bool = False) -> None:
    """``trajectory.png``, ``metrics.png`` (with the recorder's swarm metrics), ``events.jsonl``,
    ``summary.json``, and with ``video`` (and at most 60 robots) ``run.mp4``."""
    from hsi.world.draw import draw_metrics, draw_run, save_png, write_video

    out.mkdir(parents=True, exist_ok=True)
    # messages carry stamps on the run's clock (Unix time on the wall clock); the world counts
    # from its start: one time axis, seconds since the world started
    heard = [{"t": e.stamp, "kind": "gesture", **e.model_dump(exclude={"stamp"})} for e in recorder.report.events]
    on_clock = heard + recorder.states + outcome.presence
    events = [e | {"t": round(e["t"] - outcome.t0, 4)} for e in on_clock] + world.metrics.events
    events.sort(key=lambda e: e["t"])
    with (out / "events.jsonl").open("w") as f:
        for e in events:
            f.write(json.dumps(e) + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    save_png(out / "trajectory.png", draw_run(cfg, outcome.trajectory, recorder.states, world.metrics.events, goal=summary.get("goal")))
    metrics = recorder.report.metrics
    if metrics is not None and metrics.series["t"]:
        metrics.finish()
        series = metrics.series | {"t": [t - outcome.t0 for t in metrics.series["t"]]}
        marks = [(c.t - outcome.t0, c.gesture) for c in recorder.report.commands()]
        save_png(out / "metrics.png", draw_metrics(series, marks, title=f"{cfg.name}: {cfg.swarm.count} robots"))
    if video and cfg.swarm.count <= 60 and len(outcome.times) > 1:
        gestures = [e for e in events if e["kind"] == "gesture"]
        write_video(out / "run.mp4", cfg, outcome.trajectory, outcome.times, gestures, world.metrics.events)


def default_out(world: str) -> Path:
    return Path("runs") / f"{world}-{datetime.now():%Y%m%d-%H%M%S}"
