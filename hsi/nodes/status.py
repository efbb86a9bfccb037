"""``hsi status``: who is up, what each robot last said, the gestures and the e-stops and
Resumes so far (as the consoles and the robots keep them); with onboard perception also who decided what (`who_decided`: each robot's perception, applied commands,
last decision, sequence digest, own sighting and fault, and the robots whose digest differs from
the majority's) and which grammar each robot runs (`hsi.report.grammar_majority`: the robots
whose grammar digest differs from the majority's run "another grammar")."""

from __future__ import annotations

import asyncio
import json
import time

from hsi.clock import WallClock
from hsi.config import TransportConfig
from hsi.messages import RobotState
from hsi.swarm.gesture_log import GestureLog
from hsi.swarm.override_log import OverrideLog
from hsi.nodes.common import node_bus
from hsi.report import grammar_majority, sequence_majority
from hsi.transport import Keys


def who_decided(states: dict[int, dict]) -> dict:
    """Who decided what, from each robot's state (`RobotState` as JSON, by robot id).

    ``majority``: the sequence digest most robots hold (strictly more than any other; None for a
    tie) and its count of commands. Per robot: its perception, ``decided`` (commands applied),
    ``last_decision``, ``sequence`` (digest), ``vote`` (its own latest sighting), ``faulty``, and
    ``disagrees``: its digest differs from the majority's. ``why`` says how: ``"another sequence"``
    (as many commands, other ones: no lag explains it), ``"behind"`` or ``"ahead"`` (a robot
    still applying a decision, or one cut off). ``disagree``: those robots, by id. Per robot
    also ``grammar`` (its grammar's digest) and ``another_grammar`` (it differs from the
    majority's, `hsi.report.grammar_majority`, which the report holds under ``grammars``). The
    majorities are the run report's rules (`hsi.report`), as the console decides them."""
    held = grammar_majority(states)
    top = sequence_majority(states)
    majority, count = top["sequence"], top["decided"]
    robots = {}
    for robot, st in sorted(states.items()):
        differs = majority is not None and st.get("sequence", "") != majority
        decided = st.get("decided", 0)
        why = "" if not differs else "behind" if decided < count else "ahead" if decided > count else "another sequence"
        robots[robot] = {"perception": st.get("perception", "central"), "decided": decided, "last_decision": st.get("last_decision"),
                         "sequence": st.get("sequence", ""), "vote": st.get("vote"), "faulty": st.get("faulty", ""),
                         "disagrees": differs, "why": why, "grammar": st.get("grammar", ""),
                         "another_grammar": robot in held["another"]}
    return {"majority": {"sequence": majority, "decided": count}, "robots": robots,
            "disagree": [r for r, p in robots.items() if p["disagrees"]], "grammars": held}


def status_lines(report: dict) -> list[str]:
    """The report for a person, line by line (what ``hsi status`` prints without ``--json``)."""
    lines = [f"up: {', '.join(report['alive']) or 'nobody'}"]
    decided = report.get("decided") or who_decided(report["states"])
    for robot, st in sorted(report["states"].items(), key=lambda kv: int(kv[0])):
        lines.append(f"  robot {robot}: {st['mode']}, cohesion step {st['cohesion_step']}, spacing {st['spacing']:.2f} m, "
                     f"at ({st['x']:.2f}, {st['y']:.2f}) m, last cause {st['cause']}")
        p = decided["robots"].get(robot) or decided["robots"].get(int(robot))
        if p is None:
            continue
        seen = f"saw {p['vote'] or '-'}, " if p["perception"] == "onboard" else ""
        lines.append(f"    {p['perception']} perception: {seen}applied {p['decided']}"
                     + (f" (last {p['last_decision']})" if p["last_decision"] else "")
                     + f", sequence {p['sequence'] or '-'}" + (f", faulty ({p['faulty']})" if p["faulty"] else "")
                     + (f"  DISAGREES ({p['why']}: {p['decided']} commands, the majority {decided['majority']['decided']})"
                        if p["disagrees"] else ""))
        if p.get("another_grammar"):
            lines.append(f"    ANOTHER GRAMMAR: it runs {p['grammar'] or '(none said)'}, "
                         f"the majority {decided['grammars']['majority'] or '(none said)'}")
    lines.append(f"gestures so far: {' '.join(report['gestures']) or '(none)'}")
    if overrides := report.get("overrides"):
        shown = overrides[-SHOWN_OVERRIDES:]
        lines.append("e-stops and Resumes: " + ("" if len(shown) == len(overrides) else f"({len(overrides) - len(shown)} earlier) ")
                     + ", ".join(f"{'e-stop' if o['kind'] == 'stop' else 'Resume'} from {o['source'] or '?'} at {o['stamp']:.2f} s"
                                 for o in shown))
    if report["states"]:
        g = decided.get("grammars")
        if g is not None:
            held = ", ".join(f"{d or '(none said)'} ({n})" for d, n in g["held"].items())
            lines.append(f"grammar: every robot runs {g['majority'] or '(none said)'}" if len(g["held"]) == 1 else
                         f"grammars: no majority ({held})" if g["majority"] is None else
                         f"grammars: the majority runs {g['majority'] or '(none said)'}; robot{'s' if len(g['another']) > 1 else ''} "
                         f"{', '.join(map(str, g['another']))} run{'' if len(g['another']) > 1 else 's'} another grammar ({held})")
        m = decided["majority"]
        odd = decided["disagree"]
        lines.append("sequences: " + ("no majority (as many robots hold one sequence as another)" if m["sequence"] is None else
                                      f"the majority holds {m['sequence'] or '(none)'} ({m['decided']} commands)")
                     + (f"; robot{'s' if len(odd) > 1 else ''} {', '.join(map(str, odd))} disagree{'' if len(odd) > 1 else 's'}"
                        if odd else "; every robot agrees" if m["sequence"] is not None else ""))
    if report.get("denied") is not None:
        d = report["denied"]
        roles = ", ".join(f"{role} {n}" for role, n in sorted(d["by_role"].items())) or "nobody"
        last = d.get("last") or {}
        lines.append(f"hub denied {d['total']} attempts ({roles})" + (f"; last: {last.get('role')} {last.get('message')} on {last.get('key')}" if last else ""))
    return lines


SHOWN_OVERRIDES = 5
"""The newest e-stops and Resumes ``hsi status`` prints (``--json`` has every one)."""


async def status_node(net: TransportConfig, *, duration_s: float = 2.0) -> dict:
    """Who is up and what each robot says: the liveliness tokens present, each agent's current
    state (asked for, then any change within ``duration_s``), the operator's gesture log, who
    decided what (`who_decided`, under ``decided``), and with a secure hub how many attempts its
    access control denied, by role."""
    clock, keys = WallClock(), Keys(net.prefix)
    bus = await node_bus(net, hub=False, clock=clock, wait_s=5.0, role="status")
    try:
        alive: dict[str, bool] = {}
        states: dict[int, dict] = {}
        tokens = bus.watch_presence(keys.alive("**"))
        inbox = bus.subscribe({keys.state("*"): RobotState})
        log_replies = await bus.query(keys.gesture_log, timeout_s=1.0)
        # the e-stops and Resumes, as the consoles and the robots keep them (`hsi.swarm.override_log`)
        override_replies = [*await bus.query(keys.override_log, timeout_s=1.0), *await bus.query(keys.overrides("*"), timeout_s=1.0)]
        denied = None  # a secure hub's count of what its access control denied (None: no secure hub)
        for payload in await bus.query(keys.hub_denied, timeout_s=1.0):
            try:
                report = json.loads(payload)
            except ValueError:
                continue
            if isinstance(report, dict) and isinstance(report.get("total"), int) and isinstance(report.get("by_role"), dict):
                denied = {"total": report["total"], "by_role": report["by_role"], "last": report.get("last")}
        for payload in await bus.query(keys.state("*"), timeout_s=1.0):  # every agent's current state
            try:
                st = RobotState.model_validate_json(payload)
                states[st.robot] = st.model_dump(mode="json")
            except ValueError:
                pass
        deadline = time.monotonic() + duration_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                async with asyncio.timeout(min(left, 0.1)):
                    await asyncio.sleep(0.05)
            except TimeoutError:
                pass
            while (item := tokens.get_nowait()) is not None:
                alive[item[1].key.removeprefix(keys.alive("")).strip("/")] = item[1].alive
            while (item := inbox.get_nowait()) is not None:
                states[item[1].robot] = item[1].model_dump(mode="json")
        gestures = [e.gesture for e in GestureLog.from_replies(log_replies)[0].in_order()]
        overrides = [{"kind": kind, "stamp": o.stamp, "source": o.source, "seq": o.seq}
                     for kind, o in OverrideLog.from_replies(override_replies)[0].in_order()]
        return {"alive": sorted(k for k, up in alive.items() if up), "states": states, "gestures": gestures,
                "overrides": overrides, "decided": who_decided(states), "denied": denied}
    finally:
        await bus.close()
