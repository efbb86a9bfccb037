"""What a run's perception decided, for its summary: who recognised the gestures, the command
sequence each robot applied (grouped: robots with the same sequence together), whether they all
agree (a robot whose applied events are not the operator's has sequence None), and, when the
robots publish their decisions, how long each command took from the hand's first frame to the
last robot applying it."""

from __future__ import annotations

from statistics import median

from hsi.config import WorldConfig
from hsi.messages import RobotState
from hsi.nodes.report import Recorder
from hsi.outcome import ranges
from hsi.swarm.consensus import digest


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


def sequences(cfg: WorldConfig, recorder: Recorder, final: dict[int, RobotState] | None = None) -> dict[int, list[str] | str | None]:
    """Each robot's applied commands, in order: its `Decision` messages by height when robots
    publish them (`PerceptionConfig.decisions_on_bus`); else the operator's events, as many as
    the robot's final state (``final``) says it applied, when their digest is the one it gives
    ("digest ..." when it is not: a robot that applied other events; None for a robot that
    did not say)."""
    n = cfg.swarm.count
    if not cfg.perception.decisions_on_bus:
        events = [g["gesture"] for g in recorder.gestures]
        out: dict[int, list[str] | str | None] = {}
        for r in range(n):
            st = (final or {}).get(r)
            if st is None:
                out[r] = None  # it did not say
            else:
                seq = events[: st.decided]
                out[r] = seq if digest(seq) == st.sequence else f"digest {st.sequence}"
        return out
    by_robot: dict[int, dict[int, str]] = {r: {} for r in range(n)}
    for d in recorder.decisions:
        if 0 <= d["robot"] < n:
            by_robot[d["robot"]].setdefault(d["height"], d["gesture"])
    return {r: [h[k] for k in sorted(h)] for r, h in by_robot.items()}


def latencies(recorder: Recorder, seqs: dict[int, list[str]]) -> list[float]:
    """s per decision: from the first frame of the hand showing its gesture (the latest change of
    the hand to it before the first robot applied it) to the last robot applying it."""
    longest = max(seqs.values(), key=len, default=[])
    out = []
    for height, gesture in enumerate(longest):
        applied = [d["t"] for d in recorder.decisions if d["height"] == height and d["gesture"] == gesture]
        if not applied:
            continue
        onsets = [h["t"] for h in recorder.hand if h["gesture"] == gesture and h["t"] <= min(applied)]
        if onsets:
            out.append(max(applied) - max(onsets))
    return out


def perception_summary(cfg: WorldConfig, recorder: Recorder, sim_time_s: float, *, final: dict[int, RobotState] | None = None,
                       faulty: dict[int, str] | None = None) -> dict:
    seqs = sequences(cfg, recorder, final)
    groups: dict[tuple[str, ...] | str, list[int]] = {}
    unknown = [r for r, seq in seqs.items() if seq is None]
    for r, seq in seqs.items():
        if seq is not None:
            groups.setdefault(seq if isinstance(seq, str) else tuple(seq), []).append(r)
    lat = latencies(recorder, {r: s for r, s in seqs.items() if isinstance(s, list)})
    n = max(cfg.swarm.count, 1)
    out = {
        "perception": cfg.perception.mode,
        "sequences_agree": None if unknown else len(groups) == 1,
        "applied_sequences": [{"robots": ranges(rs), "sequence": list(seq)} if not isinstance(seq, str) else
                              {"robots": ranges(rs), "sequence": None, "other": seq}
                              for seq, rs in sorted(groups.items(), key=lambda kv: -len(kv[1]))],
        "decision_latency_s": {"median": round(median(lat), 3), "max": round(max(lat), 3)} if lat else None,
    }
    if unknown:
        out["unknown_sequences"] = ranges(unknown)  # robots that did not say what they applied
    if cfg.perception.mode == "onboard":
        out["agreement"] = {
            "faulty": {str(r): k for r, k in sorted((faulty or {}).items())},
            "messages_per_robot_per_s": round(recorder.gossip / n / sim_time_s, 3) if sim_time_s else 0.0,
            "votes_per_robot_per_s": round(recorder.votes / n / sim_time_s, 3) if sim_time_s else 0.0,
            "rounds_after_the_first": sum(1 for d in recorder.decisions if d.get("round", 0) > 0),
        }
    return out
