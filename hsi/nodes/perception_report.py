"""What a run's perception decided, for its summary: who recognised the gestures, the command
sequence each robot applied (grouped: robots with the same sequence together), whether they all
agree, and how long each command took from the hand's first frame to the last robot applying it."""

from __future__ import annotations

from statistics import median

from hsi.config import WorldConfig
from hsi.nodes.report import Recorder


def ranges(ids: list[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``"0-2,5"``."""
    out, ids = [], sorted(ids)
    i = 0
    while i < len(ids):
        j = i
        while j + 1 < len(ids) and ids[j + 1] == ids[j] + 1:
            j += 1
        out.append(str(ids[i]) if i == j else f"{ids[i]}-{ids[j]}")
        i = j + 1
    return ",".join(out)


def sequences(cfg: WorldConfig, recorder: Recorder, *, vector: bool = False) -> dict[int, list[str]]:
    """Each robot's applied commands, in order: its `Decision` messages by height; with the
    vectorised kernel (one core applies every event to every robot), the events it heard."""
    n = cfg.swarm.count
    if vector:
        events = [g["gesture"] for g in recorder.gestures]
        return {r: list(events) for r in range(n)}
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


def perception_summary(cfg: WorldConfig, recorder: Recorder, sim_time_s: float, *, vector: bool = False,
                       faulty: dict[int, str] | None = None) -> dict:
    seqs = sequences(cfg, recorder, vector=vector)
    groups: dict[tuple[str, ...], list[int]] = {}
    for r, seq in seqs.items():
        groups.setdefault(tuple(seq), []).append(r)
    lat = latencies(recorder, seqs)
    n = max(cfg.swarm.count, 1)
    out = {
        "perception": cfg.perception.mode,
        "sequences_agree": len(groups) == 1,
        "applied_sequences": [{"robots": ranges(rs), "sequence": list(seq)}
                              for seq, rs in sorted(groups.items(), key=lambda kv: -len(kv[1]))],
        "decision_latency_s": {"median": round(median(lat), 3), "max": round(max(lat), 3)} if lat else None,
    }
    if cfg.perception.mode == "onboard":
        out["agreement"] = {
            "faulty": {str(r): k for r, k in sorted((faulty or {}).items())},
            "messages_per_robot_per_s": round(recorder.gossip / n / sim_time_s, 3) if sim_time_s else 0.0,
            "votes_per_robot_per_s": round(recorder.votes / n / sim_time_s, 3) if sim_time_s else 0.0,
            "rounds_after_the_first": sum(1 for d in recorder.decisions if d.get("round", 0) > 0),
        }
    return out
