"""A run's summary (`hsi.nodes.report.summarise`) as ``hsi run`` and ``hsi world`` print it: a few
lines for a person, then, if asked, the whole summary as one JSON line, the last."""

from __future__ import annotations

import json
from pathlib import Path

from hsi.outcome import describe


def print_summary(s: dict, as_json: bool = False) -> None:
    """The summary for a person, then (with ``as_json``) as one JSON line, the last."""
    print(f"{s['world']}: {describe(s)}")
    print(f"  simulated {s['sim_time_s']:.1f} s in {s['wall_time_s']:.2f} s wall ({s['transport']} transport, seed {s['seed']})")
    if s.get("perception") == "onboard":
        a = s["agreement"]
        groups = s["applied_sequences"]
        print(f"  onboard perception: every robot its own eyes; the swarm agreed on "
              f"{' '.join(groups[0]['sequence']) or '(nothing)'}" + ("" if s["sequences_agree"] else
              f" (robots {groups[0]['robots']}; {len(groups) - 1} other sequence(s): see applied_sequences)"))
        lat = s.get("decision_latency_s")
        print(f"  {a['messages_per_robot_per_s']:g} agreement messages per robot per s" +
              (f", decisions {lat['median'] * 1000:.0f} ms after the gesture's first frame (median; last robot)" if lat else "") +
              (f", faulty robots {', '.join(f'{r} ({k})' for r, k in a['faulty'].items())}" if a["faulty"] else ""))
    else:
        print(f"  gestures: {' '.join(s['gestures']) or '(none)'}")
    refused = {k: v for k, v in s.get("refused_odometry", {}).items() if v}
    commands = {k: v for k, v in s.get("refused_commands", {}).items() if v}
    if refused or commands:
        print("  refused as implausible: " + ", ".join(
            [*(f"robot {r}'s odometry {n}x" for r, n in sorted(refused.items())), *(f"{n} {k} commands" for k, n in commands.items())]))
    if (safe := s.get("safety")) is not None:
        print(f"  safety filter: {'on' if safe['on'] else 'off'}" + (
            f", changed {safe['interventions']} commands ({safe['interventions_per_robot_per_min']:g} per robot per minute)" if safe["on"] else ""))
    if s.get("denied") is not None:
        roles = ", ".join(f"{role} {n}" for role, n in sorted(s["denied"]["by_role"].items()))
        print(f"  secure: the hub denied {s['denied']['total']} attempts" + (f" ({roles})" if roles else ""))
    if s.get("out"):
        files = ["trajectory.png", *[f for f in ("run.mp4", "run.mcap") if (Path(s["out"]) / f).exists()], "events.jsonl", "summary.json"]
        print(f"  wrote {s['out']}/{', '.join(files)}")
    if as_json:
        print(json.dumps(s))
