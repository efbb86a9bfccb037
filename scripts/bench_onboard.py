"""Benchmark onboard perception (`--perception onboard`): every robot its own eyes, and the
swarm's agreement on one command sequence (`hsi.swarm.consensus`).

    python scripts/bench_onboard.py [--sections accuracy,agreement,latency,faults,worlds] [--quick]
                                    [--jobs 2] [--json runs/bench_onboard.json] [--code DIR] [--rescore JSON]

``--code DIR`` imports hsi from DIR (e.g. ``git clone --shared . /tmp/snap``: one commit) rather
than from this checkout, for a measurement of one commit while the checkout is being edited;
the JSON records the commit and any file under hsi/, configs/, weights/ that differs from it.

``accuracy``: the field world with the robots standing still (a timed plan of 8 gestures drawn
by the seed from Palm, Fist, C, L, Ok, no gesture twice in a row, no Peace: nobody moves), for
N = 3, 10, 30, 100 and three view-noise levels (`NOISE`). Per shown gesture *instance* (the
hand changing to a gesture): a robot is right when its first own sighting (its `obs` votes)
stamped in [onset, next onset) is that gesture, wrong when it is another one, missed when there
is none. The swarm is right on an instance when the decided sequence (the biggest group of
robots with one sequence) holds it in place: the longest common subsequence of the shown and
the decided sequence; decided gestures outside it are wrong decisions. Per (N, noise): the
mean robot's accuracy (over robots and runs), the worst and the best robot's (per run, then
the mean over runs), and the swarm's; how many robots had the hand in sight in any frame, how
many were right on a shown gesture against the evidence the agreement needs (more than a third
of the robots, `hsi.swarm.consensus.weak`); and a robot's accuracy by its distance to the hand.

``agreement``: share of seeded runs in which every robot applied the same sequence
(``sequences_agree``): 50 runs at N = 10 at the middle noise level, and 50 more with 10 % of
the messages lost; a 15 s timed plan that drives the grammar (Peace, Palm, Fist C, Peace,
Palm, Fist L, Peace: the robots move). A disagreement is told apart as a prefix (some robots
one decision behind when the run stopped) or a conflict (two different gestures at a height);
and how much of the shown sequence was decided (its LCS with the decided one).

``latency``: decision latency (from the hand's first frame showing a gesture to the LAST robot
applying it; the summary's definition, per decision) at N = 30: onboard at the low and the
middle noise level against central perception (the operator's one camera, rendered frames);
the median over every decision of every run, the 90th percentile and the max; messages and
votes per robot per second. Target: onboard median <= 0.5 s on the simulated clock.

``faults``: N = 10 with K = 1, 2, 3 faulty robots and N = 30 with K = 1, 3, 6, 9
(`hsi.swarm.faults`: alternately a camera stuck on Fist and a liar) on the accuracy section's
plans at the low noise level: are the honest robots' sequences the K = 0 run's (same seed,
same plan)? How many decisions each made, how many honest robots had the hand in sight against
the evidence needed, and the heights that needed more than one round.

``worlds``: testbed1, testbed2, testbed3 with the rendered hand and with real silhouettes
(``$HSI_DATA`` or ``../shared/datasets/silhouettes``), and the field at N = 30 and N = 100 (time
limit `FIELD_LIMIT_S`), onboard and, for reference, central; each with its own plan: success,
collisions, agreement, the decided sequence against what was shown.

Every run is on the memory transport, in a pool of ``--jobs`` (at most 2) worker processes;
deterministic for its seed, except with message loss (the world then does not wait for the
agents, `hsi.nodes.run`: those runs may depend on the machine's load). A table per section is
printed; the JSON holds every run (what the hand showed, every robot's sightings, the
decisions' latencies). ``--rescore JSON`` scores and prints a saved JSON's runs again, running
nothing.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import json
import logging
import os
import platform
import random
import statistics
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CODE = ROOT  # where hsi is imported from (--code: a snapshot, e.g. a clone of one commit)
sys.path.insert(0, str(ROOT))

NOISE = {  # name -> (camera_noise: share of salt-and-pepper pixels, camera_roll_deg: roll's standard deviation)
    "low": (0.01, 3.0),  # the default PerceptionConfig
    "mid": (0.15, 25.0),  # about the most the robots' classifier shrugs off at HEAD 90ec434 (a few misses)
    "high": (0.4, 45.0),  # a robot then misses or misreads a good share of the gestures
}
VOCAB = ("Palm", "Fist", "C", "L", "Ok")
AGREE_PLAN = "@0.5:Peace,Palm,Fist,C,Peace,Palm,Fist,L,Peace"
AGREE_TIME_S = 15.0
FIELD_LIMIT_S = 240.0  # the field's own limit is 600 s; a swarm that has not started by then never does


def still_plan(seed: int, k: int = 8) -> str:
    """A timed plan of ``k`` gestures drawn by ``seed`` (no Peace, none twice in a row), from 0.5 s."""
    rng, out = random.Random(seed), []
    while len(out) < k:
        g = rng.choice(VOCAB)
        if not out or g != out[-1]:
            out.append(g)
    return "@0.5:" + ",".join(out)


def still_time(k: int = 8) -> float:
    return 0.5 + k * 1.4 + 1.8  # each gesture 1 s + 0.4 s of gap (Operator defaults), then time to decide the last


# -- one run, in a worker process -----------------------------------------------------------
def one_run(spec: dict) -> dict:
    """A run as ``spec`` says (world, robots, plan, time_limit_s, perception, noise, faulty, seed,
    loss, frames): the summary's figures, what the hand showed, each robot's own sightings, the
    decisions, the per-decision latencies."""
    logging.basicConfig(level=logging.ERROR)
    from hsi.config import TransportConfig, load_world, with_perception
    from hsi.messages import CameraFrame, Decision, Gossip, HandShown
    from hsi.report import RunReport, Setup
    from hsi.nodes.run import RunOptions, run

    cfg = load_world(spec["world"], robots=spec.get("robots"), plan=spec.get("plan"))
    if spec.get("time_limit_s"):
        cfg = cfg.model_copy(update={"time_limit_s": spec["time_limit_s"]})
    seed = spec["seed"]
    kw: dict = {}
    if spec["perception"] == "onboard":
        from hsi.nodes.onboard import onboard_options

        noise, roll = NOISE[spec.get("noise", "low")]
        cfg = with_perception(cfg, "onboard", camera_noise=noise, camera_roll_deg=roll)
        frames = None
        if spec.get("frames"):
            from hsi.vision.dataset import find_data_dir

            frames = str(find_data_dir(os.environ.get("HSI_DATA") or ROOT.parent / "shared" / "datasets" / "silhouettes"))
        kw["onboard"] = onboard_options(cfg, faulty=spec.get("faulty", 0), seed=seed, frames=frames)
    else:
        from hsi.vision.eyes import make_eyes

        cfg = with_perception(cfg, "central", publish_decisions=True)  # (the decisions and the hand on the bus: the latency)
        kw["eyes"] = lambda: make_eyes("render", seed=seed)
        kw["operator_label"] = "rendered frames"
    hand: list[tuple[float, str]] = []
    obs: dict[int, dict[str, tuple[float, str]]] = {}
    decisions: list[dict] = []
    frames_seen: dict[int, list[int]] = {}  # robot -> [frames with the hand in sight, frames]
    report = RunReport(Setup(robots=cfg.swarm.count))  # (the decisions and the hand: the per-decision latencies)

    async def collect(bus, keys, clock) -> None:
        wanted = {keys.vote("*"): Gossip, keys.hand: HandShown, keys.decision("*"): Decision}
        if spec.get("watch_cameras"):
            wanted[keys.camera("*")] = CameraFrame
        inbox = bus.subscribe(wanted, maxsize=1 << 18)
        try:
            async for key, m in inbox:
                if isinstance(m, (HandShown, Decision)):
                    report.feed(key, m)
                if isinstance(m, CameraFrame):
                    c = frames_seen.setdefault(m.robot, [0, 0])
                    c[0] += not m.seen
                    c[1] += 1
                elif isinstance(m, HandShown):
                    if not hand or hand[-1][1] != m.gesture:
                        hand.append((m.stamp, m.gesture))
                elif isinstance(m, Decision):
                    decisions.append({"robot": m.robot, "t": m.stamp, "height": m.height, "gesture": m.gesture, "round": m.round})
                else:
                    for v in m.votes:
                        if v.kind == "obs" and v.robot == m.robot:  # its own sighting (sent again while a decision is open)
                            obs.setdefault(v.robot, {})[v.sig] = (v.stamp, v.gesture)
        finally:
            inbox.close()

    t0 = time.perf_counter()
    s = asyncio.run(run(RunOptions(world=cfg, transport=TransportConfig(kind="memory", loss=spec.get("loss", 0.0)),
                                   seed=seed, components=(collect,), **kw)))
    wall = time.perf_counter() - t0
    lat = report.latencies({r: seq for r, seq in report.robot_sequences().items() if isinstance(seq, list)})
    keep = ("success", "collisions", "sim_time_s", "sequences_agree", "applied_sequences", "decision_latency_s", "agreement",
            "lost_messages")
    place = cfg.operator_place
    return spec | {k: s.get(k) for k in keep} | {
        "robots": cfg.swarm.count, "wall_s": round(wall, 2), "hand": hand,
        "start_distance_m": [round(((cfg.start_x(i) - place.x) ** 2 + (cfg.start_y(i) - place.y) ** 2) ** 0.5, 3)
                             for i in range(cfg.swarm.count)],
        "in_sight_share": {str(r): round(a / b, 4) for r, (a, b) in sorted(frames_seen.items()) if b},
        "sightings": {str(r): sorted(v.values()) for r, v in sorted(obs.items())},
        "latencies_s": [round(x, 4) for x in lat],
        "rounds_by_height": sorted({d["height"]: max(e["round"] for e in decisions if e["height"] == d["height"])
                                    for d in decisions}.items()),
    }


def run_all(specs: list[dict], jobs: int, label: str) -> list[dict]:
    """Every spec in ``jobs`` processes (the biggest swarms first), in the specs' order."""
    order = sorted(range(len(specs)), key=lambda i: -(specs[i].get("robots") or 3))
    out: list[dict | None] = [None] * len(specs)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(jobs) as pool:
        futures = {i: pool.submit(one_run, specs[i]) for i in order}
        for done, i in enumerate(order, 1):
            out[i] = futures[i].result()
            print(f"  [{label}] {done}/{len(specs)} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    return out  # type: ignore[return-value]


# -- scoring ---------------------------------------------------------------------------------
def instances(hand: list) -> list[tuple[float, str]]:
    """Each change of the hand to a gesture: (onset, gesture)."""
    return [(t, g) for t, g in hand if g != "None"]


def robot_score(sightings: list, shown: list[tuple[float, str]]) -> dict:
    """Right / wrong / missed over the shown instances (first sighting stamped in [onset, next onset)),
    and the sightings that were not the first of their window."""
    right = wrong = missed = extra = 0
    for i, (onset, g) in enumerate(shown):
        end = shown[i + 1][0] if i + 1 < len(shown) else float("inf")
        mine = [x for x in sightings if onset <= x[0] < end]
        if not mine:
            missed += 1
        elif mine[0][1] == g:
            right += 1
        else:
            wrong += 1
        extra += max(0, len(mine) - 1)
    return {"right": right, "wrong": wrong, "missed": missed, "extra": extra}


def lcs(a: list[str], b: list[str]) -> int:
    m = [[0] * (len(b) + 1) for _ in range(len(a) + 1)]
    for i in range(len(a)):
        for j in range(len(b)):
            m[i + 1][j + 1] = m[i][j] + 1 if a[i] == b[j] else max(m[i][j + 1], m[i + 1][j])
    return m[len(a)][len(b)]


def decided(run: dict) -> list[str]:
    groups = run["applied_sequences"] or [{"sequence": []}]
    return groups[0]["sequence"]


def swarm_score(run: dict) -> dict:
    shown = [g for _, g in instances(run["hand"])]
    dec = decided(run)
    m = lcs(shown, dec)
    return {"shown": len(shown), "right": m, "wrong_decisions": len(dec) - m}


def parse_ranges(text: str) -> list[int]:
    out = []
    for part in filter(None, text.split(",")):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def by_robot(run: dict) -> dict[int, list[str]]:
    return {r: g["sequence"] for g in run["applied_sequences"] for r in parse_ranges(g["robots"])}


def conflict(run: dict) -> bool:
    """Two robots that applied different gestures at one height (not merely one behind the other)."""
    seqs = [g["sequence"] for g in run["applied_sequences"]]
    return any(a[: len(b)] != b[: len(a)] for i, a in enumerate(seqs) for b in seqs[i + 1:])


def pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def quantile(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")


# -- sections --------------------------------------------------------------------------------
def accuracy(quick: bool, jobs: int, runs: list[dict] | None = None) -> tuple[dict, list[dict]]:
    from hsi.swarm.consensus import weak

    seeds = {3: 2, 10: 2, 30: 1} if quick else {3: 5, 10: 5, 30: 3, 100: 2}
    noises = ("low", "high") if quick else tuple(NOISE)
    specs = [{"section": "accuracy", "world": "field", "robots": n, "plan": still_plan(s), "time_limit_s": still_time(),
              "perception": "onboard", "noise": z, "seed": s, "watch_cameras": True}
             for n, k in seeds.items() for z in noises for s in range(k)]
    runs = run_all(specs, jobs, "accuracy") if runs is None else runs  # (or the runs of a saved JSON: --rescore)
    rows = []
    bands: dict[tuple[str, int], list[int]] = {}  # (noise, metre band of the start distance) -> [right, robot-instances]
    for n in seeds:
        for z in noises:
            mine = [r for r in runs if r["robots"] == n and r["noise"] == z]
            per_robot, best, worst, sw, right_per_instance, in_sight, sighted = [], [], [], [], [], [], []
            counts = {"right": 0, "wrong": 0, "missed": 0, "extra": 0}
            for r in mine:
                shown = instances(r["hand"])
                scores = [robot_score(r["sightings"].get(str(i), []), shown) for i in range(n)]
                r["robot_scores"] = scores
                r["swarm_score"] = swarm_score(r)
                acc = [x["right"] / len(shown) for x in scores]
                per_robot += acc
                best.append(max(acc))
                worst.append(min(acc))
                sw.append(r["swarm_score"])
                right_per_instance.append(sum(x["right"] for x in scores) / len(shown))
                seeing = [r["in_sight_share"].get(str(i), 0.0) > 0 for i in range(n)]
                in_sight.append(sum(seeing))
                sighted += [a for a, yes in zip(acc, seeing) if yes]
                for x in scores:
                    for k in counts:
                        counts[k] += x[k]
                for i, x in enumerate(scores):
                    if not seeing[i]:
                        continue
                    band = bands.setdefault((z, int(r["start_distance_m"][i])), [0, 0])
                    band[0] += x["right"]
                    band[1] += len(shown)
            robot_instances = sum(len(instances(r["hand"])) for r in mine) * n
            rows.append({"robots": n, "noise": z, "camera_noise": NOISE[z][0], "camera_roll_deg": NOISE[z][1], "seeds": len(mine),
                         "instances": sum(x["shown"] for x in sw),
                         "robot_mean": statistics.mean(per_robot),
                         "robot_in_sight_mean": statistics.mean(sighted) if sighted else None, "robot_worst": statistics.mean(worst),
                         "robot_best": statistics.mean(best),
                         "robot_wrong": counts["wrong"] / robot_instances, "robot_missed": counts["missed"] / robot_instances,
                         "robot_extra_per_instance": counts["extra"] / robot_instances,
                         "robots_in_sight": statistics.mean(in_sight), "robots_right_per_instance": statistics.mean(right_per_instance),
                         "evidence_needed": weak(n),
                         "swarm": sum(x["right"] for x in sw) / sum(x["shown"] for x in sw),
                         "swarm_wrong_decisions": sum(x["wrong_decisions"] for x in sw),
                         "agree": sum(bool(r["sequences_agree"]) for r in mine),
                         "bad_seeds": [r["seed"] for r, x in zip(mine, sw) if x["right"] < x["shown"] or x["wrong_decisions"]],
                         "wall_s_per_run": statistics.mean(r["wall_s"] for r in mine)})
    by_distance = [{"noise": z, "from_m": d, "to_m": d + 1, "robot_instances": c[1], "right": c[0] / c[1]}
                   for (z, d), c in sorted(bands.items(), key=lambda kv: (list(NOISE).index(kv[0][0]), kv[0][1]))]
    return {"rows": rows, "by_distance": by_distance}, runs


def agreement(quick: bool, jobs: int, runs: list[dict] | None = None) -> tuple[list[dict], list[dict]]:
    k = 6 if quick else 50
    specs = [{"section": "agreement", "world": "field", "robots": 10, "plan": AGREE_PLAN, "time_limit_s": AGREE_TIME_S,
              "perception": "onboard", "noise": "mid", "seed": s, "loss": loss} for loss in (0.0, 0.1) for s in range(k)]
    runs = run_all(specs, jobs, "agreement") if runs is None else runs  # (or the runs of a saved JSON: --rescore)
    rows = []
    shown = AGREE_PLAN.split(":", 1)[1].split(",")
    for loss in (0.0, 0.1):
        mine = [r for r in runs if r["loss"] == loss]
        for r in mine:
            r["conflict"] = conflict(r)
            r["decided_as_shown"] = decided(r) == shown and r["sequences_agree"]
        sequences = collections.Counter(" ".join(decided(r)) for r in mine)
        rows.append({"robots": 10, "noise": "mid", "loss": loss, "runs": len(mine),
                     "decided_per_shown": sum(lcs(shown, decided(r)) for r in mine) / (len(shown) * len(mine)),
                     "wrong_decisions": sum(len(decided(r)) - lcs(shown, decided(r)) for r in mine),
                     "sequences": sequences.most_common(),
                     "agree": sum(bool(r["sequences_agree"]) for r in mine),
                     "prefix_only": sum(not r["sequences_agree"] and not r["conflict"] for r in mine),
                     "conflicts": sum(r["conflict"] for r in mine),
                     "as_shown": sum(r["decided_as_shown"] for r in mine),
                     "disagreeing_seeds": [r["seed"] for r in mine if not r["sequences_agree"]],
                     "not_as_shown_seeds": [r["seed"] for r in mine if not r["decided_as_shown"]],
                     # (the summary's: this bench's own log of the hand is on the lossy network, the run's recorder is not)
                     "latency_median_s": statistics.median([r["decision_latency_s"]["median"] for r in mine if r["decision_latency_s"]]
                                                           or [float("nan")]),
                     "latency_max_s": max([r["decision_latency_s"]["max"] for r in mine if r["decision_latency_s"]] or [float("nan")]),
                     "wall_s_per_run": statistics.mean(r["wall_s"] for r in mine)})
    return rows, runs


def latency(quick: bool, jobs: int, runs: list[dict] | None = None) -> tuple[list[dict], list[dict]]:
    k = 2 if quick else 5
    variants = [("onboard", "low"), ("onboard", "mid"), ("central", None)]
    specs = [{"section": "latency", "world": "field", "robots": 30, "plan": still_plan(s), "time_limit_s": still_time(),
              "perception": p, "noise": z, "seed": s} for p, z in variants for s in range(k)]
    runs = run_all(specs, jobs, "latency") if runs is None else runs  # (or the runs of a saved JSON: --rescore)
    rows = []
    for p, z in variants:
        mine = [r for r in runs if r["perception"] == p and r.get("noise") == z]
        lat = [x for r in mine for x in r["latencies_s"]]
        ag = [r["agreement"] for r in mine if r["agreement"]]
        rows.append({"robots": 30, "perception": p, "noise": z, "runs": len(mine), "decisions": len(lat),
                     "shown": sum(len(instances(r["hand"])) for r in mine),
                     "median_s": statistics.median(lat), "p90_s": quantile(lat, 0.9), "max_s": max(lat),
                     "messages_per_robot_per_s": statistics.mean(a["messages_per_robot_per_s"] for a in ag) if ag else None,
                     "votes_per_robot_per_s": statistics.mean(a["votes_per_robot_per_s"] for a in ag) if ag else None,
                     "agree": sum(bool(r["sequences_agree"]) for r in mine),
                     "wall_s_per_run": statistics.mean(r["wall_s"] for r in mine)})
    return rows, runs


def faults(quick: bool, jobs: int, runs: list[dict] | None = None) -> tuple[list[dict], list[dict]]:
    from hsi.swarm.consensus import weak

    cases = ({10: ((0, 1, 3), 1), 30: ((0, 3, 9), 1)} if quick else {10: ((0, 1, 2, 3), 3), 30: ((0, 1, 3, 6, 9), 2)})
    specs = [{"section": "faults", "world": "field", "robots": n, "plan": still_plan(s), "time_limit_s": still_time(),
              "perception": "onboard", "noise": "low", "faulty": kf, "seed": s, "watch_cameras": True}
             for n, (ks, seeds) in cases.items() for kf in ks for s in range(seeds)]
    runs = run_all(specs, jobs, "faults") if runs is None else runs  # (or the runs of a saved JSON: --rescore)
    base = {(r["robots"], r["seed"]): r for r in runs if r["faulty"] == 0}
    rows = []
    for n, (ks, seeds) in cases.items():
        for kf in ks:
            mine = [r for r in runs if r["robots"] == n and r["faulty"] == kf]
            for r in mine:
                ref = decided(base[(n, r["seed"])])
                bad = {int(x) for x in (r["agreement"] or {}).get("faulty", {})}
                honest = {i: q for i, q in by_robot(r).items() if i not in bad}
                r["honest_unchanged"] = all(q == ref for q in honest.values())
                r["honest_agree"] = len({tuple(q) for q in honest.values()}) == 1
                r["swarm_score"] = swarm_score(r)
                r["extra_round_heights"] = sum(1 for _, rnd in r["rounds_by_height"] if rnd > 0)
                r["honest_in_sight"] = sum(1 for i in range(n) if i not in bad and r["in_sight_share"].get(str(i), 0.0) > 0)
            lat = [x for r in mine for x in r["latencies_s"]]
            rows.append({"robots": n, "faulty": kf, "runs": len(mine), "evidence_needed": weak(n),
                         "honest_in_sight": [r["honest_in_sight"] for r in mine],
                         "k0_decided": [len(decided(base[(n, r["seed"])])) for r in mine],
                         "honest_decided": [statistics.median(len(q) for i, q in by_robot(r).items()
                                                              if str(i) not in (r["agreement"] or {}).get("faulty", {})) for r in mine],
                         "kinds": sorted({k for r in mine for k in (r["agreement"] or {}).get("faulty", {}).values()}),
                         "unchanged": sum(r["honest_unchanged"] for r in mine), "honest_agree": sum(r["honest_agree"] for r in mine),
                         "swarm": sum(r["swarm_score"]["right"] for r in mine) / sum(r["swarm_score"]["shown"] for r in mine),
                         "wrong_decisions": sum(r["swarm_score"]["wrong_decisions"] for r in mine),
                         "extra_round_heights": sum(r["extra_round_heights"] for r in mine),
                         "heights": sum(len(r["rounds_by_height"]) for r in mine),
                         "rounds_after_the_first": sum((r["agreement"] or {}).get("rounds_after_the_first", 0) for r in mine),
                         "latency_median_s": statistics.median(lat) if lat else None, "latency_max_s": max(lat) if lat else None,
                         "changed_seeds": [r["seed"] for r in mine if not r["honest_unchanged"]]})
    return rows, runs


def worlds(quick: bool, jobs: int, runs: list[dict] | None = None) -> tuple[list[dict], list[dict]]:
    specs = [{"section": "worlds", "world": w, "perception": "onboard", "noise": "low", "seed": 0, "frames": fr}
             for w in ("testbed1", "testbed2", "testbed3") for fr in (False, True)]
    specs += [{"section": "worlds", "world": "field", "robots": n, "perception": p, "noise": "low", "seed": 0, "frames": False,
               "time_limit_s": FIELD_LIMIT_S} for n in ((30,) if quick else (30, 100)) for p in ("onboard", "central")]
    runs = run_all(specs, jobs, "worlds") if runs is None else runs  # (or the runs of a saved JSON: --rescore)
    rows = []
    for r in runs:
        shown = [g for _, g in instances(r["hand"])]
        rows.append({"world": r["world"], "robots": r["robots"], "perception": r["perception"],
                     "hand": "real silhouettes" if r["frames"] else "rendered",
                     "success": r["success"], "collisions": r["collisions"], "sim_time_s": r["sim_time_s"],
                     "agree": r["sequences_agree"], "shown": shown, "decided": decided(r), "as_shown": decided(r) == shown,
                     "latency": r["decision_latency_s"], "messages_per_robot_per_s": (r["agreement"] or {}).get("messages_per_robot_per_s"),
                     "wall_s": r["wall_s"]})
    return rows, runs


# -- tables ----------------------------------------------------------------------------------
def print_accuracy(table: dict) -> None:
    print("\n| N | view noise (salt & pepper, roll sd) | seeds | instances | robot mean | worst robot | best robot | "
          "robot wrong | robot missed | robots with the hand in sight | their mean | robots right per instance / evidence needed | "
          "swarm | swarm wrong decisions | runs agreeing |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in table["rows"]:
        print(f"| {r['robots']} | {r['noise']} ({r['camera_noise']:g}, {r['camera_roll_deg']:g}°) | {r['seeds']} | {r['instances']} | "
              f"{pct(r['robot_mean'])} | {pct(r['robot_worst'])} | {pct(r['robot_best'])} | {pct(r['robot_wrong'])} | "
              f"{pct(r['robot_missed'])} | {r['robots_in_sight']:.1f} | "
              f"{pct(r['robot_in_sight_mean']) if r['robot_in_sight_mean'] is not None else '–'} | {r['robots_right_per_instance']:.1f} / {r['evidence_needed']} | "
              f"**{pct(r['swarm'])}** | {r['swarm_wrong_decisions']} | {r['agree']}/{r['seeds']} |")
    noises = list(dict.fromkeys(b["noise"] for b in table["by_distance"]))
    dists = sorted({b["from_m"] for b in table["by_distance"]})
    cell = {(b["noise"], b["from_m"]): b for b in table["by_distance"]}
    print("\nthe accuracy of a robot with the hand in sight, by its distance to the hand (all N pooled; robot-instances in brackets)\n")
    print("| distance | " + " | ".join(noises) + " |")
    print("|---|" + "---|" * len(noises))
    for d in dists:
        row = [f"{pct(cell[(z, d)]['right'])} ({cell[(z, d)]['robot_instances']})" if (z, d) in cell else "–" for z in noises]
        print(f"| {d}-{d + 1} m | " + " | ".join(row) + " |")


def seeds_text(seeds: list[int], most: int = 8) -> str:
    if not seeds:
        return "–"
    return ", ".join(map(str, seeds[:most])) + (f", … ({len(seeds)})" if len(seeds) > most else "")


def print_agreement(rows: list[dict]) -> None:
    print("\n| N | noise | message loss | runs | all robots the same sequence | one robot behind (prefix) | conflicts | "
          "decided = shown | shown gestures decided (LCS) | wrong decisions | latency (median of the runs' medians / max) | "
          "seeds not agreeing | seeds not as shown |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['robots']} | {r['noise']} | {r['loss']:.0%} | {r['runs']} | **{r['agree']}/{r['runs']}** | {r['prefix_only']} | "
              f"{r['conflicts']} | {r['as_shown']}/{r['runs']} | {pct(r['decided_per_shown'])} | {r['wrong_decisions']} | "
              f"{r['latency_median_s']:.3f} / {r['latency_max_s']:.3f} s | {seeds_text(r['disagreeing_seeds'])} | "
              f"{seeds_text(r['not_as_shown_seeds'])} |")
    print(f"\nshown: {' '.join(AGREE_PLAN.split(':', 1)[1].split(','))}; decided (runs):")
    for r in rows:
        print(f"- loss {r['loss']:.0%}: " + "; ".join(f"{seq or '(nothing)'} ({k})" for seq, k in r["sequences"]))


def print_latency(rows: list[dict]) -> None:
    print("\n| N | perception | noise | runs | decisions / shown | latency median | p90 | max | messages /robot/s | votes /robot/s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        m = f"{r['messages_per_robot_per_s']:.2f}" if r["messages_per_robot_per_s"] is not None else "–"
        v = f"{r['votes_per_robot_per_s']:.2f}" if r["votes_per_robot_per_s"] is not None else "–"
        print(f"| {r['robots']} | {r['perception']} | {r['noise'] or '–'} | {r['runs']} | {r['decisions']}/{r['shown']} | "
              f"**{r['median_s']:.3f} s** | {r['p90_s']:.3f} s | {r['max_s']:.3f} s | {m} | {v} |")


def print_faults(rows: list[dict]) -> None:
    print("\n| N | K faulty | kinds | runs | honest decisions = K 0's | decisions: honest / K 0 (per run) | honest robots agree | "
          "honest robots with the hand in sight (per run) / evidence needed | swarm right | wrong decisions | "
          "heights with >1 round / heights | rounds after the first (robot-decisions) | latency median / max |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        yes = "yes" if r["unchanged"] == r["runs"] else f"**no** (seeds {r['changed_seeds']})"
        lat = f"{r['latency_median_s']:.3f} / {r['latency_max_s']:.3f} s" if r["latency_median_s"] is not None else "–"
        print(f"| {r['robots']} | {r['faulty']} | {', '.join(r['kinds']) or '–'} | {r['runs']} | {yes} ({r['unchanged']}/{r['runs']}) | "
              f"{', '.join(f'{h:g}/{k}' for h, k in zip(r['honest_decided'], r['k0_decided']))} | {r['honest_agree']}/{r['runs']} | {', '.join(map(str, r['honest_in_sight']))} / {r['evidence_needed']} | {pct(r['swarm'])} | {r['wrong_decisions']} | {r['extra_round_heights']}/{r['heights']} | "
              f"{r['rounds_after_the_first']} | {lat} |")


def print_worlds(rows: list[dict]) -> None:
    print("\n| world | N | perception | hand | success | collisions | sim time | agree | decided = shown | latency median / max | "
          "messages /robot/s | wall |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        lat = f"{r['latency']['median']:.3f} / {r['latency']['max']:.3f} s" if r["latency"] else "–"
        shown = "yes" if r["as_shown"] else f"no: {' '.join(r['decided'])} (shown {' '.join(r['shown'])})"
        msgs = f"{r['messages_per_robot_per_s']:.2f}" if r["messages_per_robot_per_s"] is not None else "–"
        print(f"| {r['world']} | {r['robots']} | {r['perception']} | {r['hand']} | {r['success']} | {r['collisions']} | {r['sim_time_s']:.1f} s | "
              f"{r['agree']} | {shown} | {lat} | {msgs} | {r['wall_s']:.0f} s |")


def code_version(root: Path) -> dict:
    """The commit hsi runs from, and the files under hsi/ that differ from it (a measurement of
    a checkout with uncommitted changes is one of no commit)."""
    def git(*a: str) -> str:
        try:
            return subprocess.run(["git", "-C", str(root), *a], capture_output=True, text=True, timeout=30).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            return ""
    return {"root": str(root), "commit": git("rev-parse", "HEAD") or None,
            "changed": [line[3:] for line in git("status", "--porcelain", "--", "hsi", "configs", "weights").splitlines()]}


SECTIONS = {"accuracy": (accuracy, print_accuracy), "agreement": (agreement, print_agreement), "latency": (latency, print_latency),
            "faults": (faults, print_faults), "worlds": (worlds, print_worlds)}


def main() -> None:
    global CODE
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", default=",".join(SECTIONS))
    ap.add_argument("--quick", action="store_true", help="fewer seeds and sizes (to try it)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (at most 2)")
    ap.add_argument("--json", type=Path, default=ROOT / "runs/bench_onboard.json")
    ap.add_argument("--rescore", type=Path, default=None, help="no runs: score and print the runs saved in this JSON again "
                    "(its sections, its --quick), writing --json")
    ap.add_argument("--code", type=Path, default=None, help="import hsi from this folder instead of this checkout (a "
                    "snapshot of one commit, e.g. git clone --shared . /tmp/snap, while the checkout is being edited)")
    args = ap.parse_args()
    if args.code is not None:
        CODE = args.code.resolve()
        sys.path.insert(0, str(CODE))  # (the workers are forked from here: they import the same)
    import hsi

    if Path(hsi.__file__).resolve().parents[1] != CODE:
        ap.error(f"hsi imports from {hsi.__file__}, not from {CODE}")
    sections = [s for s in args.sections.split(",") if s]
    unknown = [s for s in sections if s not in SECTIONS]
    if unknown:
        ap.error(f"unknown sections {unknown}: use {','.join(SECTIONS)}")
    jobs = max(1, min(2, args.jobs))
    result: dict = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count()}, "quick": args.quick,
                    "code": code_version(CODE), "command": " ".join(sys.argv),
                    "noise_levels": {k: {"camera_noise": a, "camera_roll_deg": b} for k, (a, b) in NOISE.items()}}
    saved = None
    if args.rescore is not None:
        saved = json.loads(args.rescore.read_text())
        result |= {k: saved[k] for k in ("machine", "quick", "code", "command") if k in saved}
        sections = [s for s in sections if s in saved] if args.sections == ap.get_default("sections") else sections
    args.json.parent.mkdir(parents=True, exist_ok=True)
    for name in sections:
        compute, show = SECTIONS[name]
        t0 = time.perf_counter()
        if saved is not None:
            rows, runs = compute(saved.get("quick", False), jobs, saved[name]["runs"])
            wall = saved[name]["wall_s"]
        else:
            rows, runs = compute(args.quick, jobs)
            wall = time.perf_counter() - t0
        result[name] = (rows if isinstance(rows, dict) else {"rows": rows}) | {"wall_s": round(wall, 1), "runs": runs}
        show(rows)
        print(f"({name}: {len(runs)} runs, {wall:.0f} s wall with {jobs} processes)", flush=True)
        args.json.write_text(json.dumps(result, indent=1) + "\n")  # after every section: a later one may be long
    print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
