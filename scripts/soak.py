"""Soak: testbed3 as five processes on the wall clock, again and again, a random robot killed
and restarted every minute; every run must succeed and no process may grow.

    python scripts/soak.py [--minutes 30] [--kill-every 60] [--secure] [--json runs/soak.json]

One long-lived hub (``hsi hub``; with ``--secure`` the secure hub, keys made by ``hsi keys`` in a
temporary folder) for the whole soak; for each run a world (a client of that hub), three robot
agents and the scripted operator (``--trigger last``: a restarted robot lags behind). Every
``--kill-every`` seconds of wall time a random robot agent is killed (SIGKILL) and started again
a second later; it rejoins by replaying the operator's log. Each process's resident memory is
sampled every second (a process's children included: the secure hub's router): the table shows
it at the start (5 s in: imported and connected) and at the end of each process, and the hub's
over the whole soak.
"""

from __future__ import annotations

import argparse
import json
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi.transport.zenoh_bus import free_port  # noqa: E402
from procmem import children, rss_mib  # noqa: E402  (scripts/procmem.py, beside this script)




class Proc:
    """A child ``hsi`` process with its memory samples."""

    def __init__(self, name: str, *args: str) -> None:
        self.name, self.started = name, time.monotonic()
        self.p = subprocess.Popen([sys.executable, "-m", "hsi", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.samples: list[tuple[float, float]] = []

    def sample(self) -> None:
        """The process's resident memory, with its children's (the secure hub's router)."""
        if self.p.poll() is None and (r := rss_mib(self.p.pid)) is not None:
            r += sum(rss_mib(c) or 0.0 for c in children(self.p.pid))
            self.samples.append((time.monotonic() - self.started, round(r, 1)))

    def rss(self) -> dict:
        """At the start (the first sample 5 s in, once it has imported and connected), the end, the peak."""
        after = [r for t, r in self.samples if t >= 5.0] or [r for _, r in self.samples[-1:]]
        return {"start": after[0] if after else None, "end": after[-1] if after else None, "peak": max(after, default=None)}

    def stop(self, sig=signal.SIGTERM) -> None:
        if self.p.poll() is None:
            self.p.send_signal(sig)
        try:
            self.p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait(timeout=5)


def _numbered(procs):
    """(how many of the same name came before, process): restarted robots get #1, #2..."""
    seen: dict[str, int] = {}
    for p in procs:
        yield seen.get(p.name, 0), p
        seen[p.name] = seen.get(p.name, 0) + 1


def one_run(endpoint: str, tls: list[str], clock: dict, kill_every: float, rng: random.Random) -> dict:
    world = Proc("world", "world", "--world", "testbed3", "--mode", "client", "--connect", endpoint, "--json", *tls)
    robots = {i: Proc(f"robot-{i}", "robot", "--id", str(i), "--world", "testbed3", "--connect", endpoint, *tls) for i in range(3)}
    operator = Proc("operator", "operator", "--world", "testbed3", "--connect", endpoint, "--trigger", "last", *tls)
    everyone = [world, *robots.values(), operator]
    kills, restarted = [], []
    started = time.monotonic()
    try:
        while world.p.poll() is None:
            if time.monotonic() - started > 180:
                raise TimeoutError("the world did not finish in 180 s")
            for proc in everyone:
                proc.sample()
            if time.monotonic() >= clock["next_kill"]:
                clock["next_kill"] += kill_every
                victim = rng.randrange(3)
                old = robots[victim]
                old.sample()
                old.stop(signal.SIGKILL)
                kills.append({"robot": victim, "t": round(time.monotonic() - started, 1), "rss_mib": old.rss()})
                time.sleep(1.0)
                robots[victim] = Proc(f"robot-{victim}", "robot", "--id", str(victim), "--world", "testbed3",
                                      "--connect", endpoint, *tls)
                everyone.append(robots[victim])
                restarted.append(old)
            time.sleep(1.0)
        out, err = world.p.communicate(timeout=10)
        try:
            summary = json.loads(out.strip().splitlines()[-1])
        except (ValueError, IndexError):
            summary = {"success": False, "error": err.strip().splitlines()[-1:] or ["no summary"]}
    finally:
        for proc in everyone:
            proc.sample()
            proc.stop()
    return {
        "success": bool(summary.get("success")), "wall_s": round(time.monotonic() - started, 1),
        "sim_time_s": summary.get("sim_time_s"), "collisions": summary.get("collisions"), "kills": kills,
        "denied": (summary.get("denied") or {}).get("total"),
        "rss_mib": {f"{p.name}{' (killed)' if p in restarted else ''}{'' if i == 0 else f' #{i}'}": p.rss()
                    for i, p in _numbered(p for p in everyone if p is not world)} | {"world": world.rss()},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--kill-every", type=float, default=60.0, help="s of wall time between two robot kills")
    ap.add_argument("--secure", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=Path("runs/soak.json"))
    args = ap.parse_args()
    rng = random.Random(args.seed)
    tmp = tempfile.TemporaryDirectory()
    tls: list[str] = []
    if args.secure:
        from hsi.security import keys

        keys.init(Path(tmp.name) / "keys", robots=3)
        tls = ["--secure", str(Path(tmp.name) / "keys")]
    endpoint = f"{'tls' if args.secure else 'tcp'}/127.0.0.1:{free_port()}"
    hub = Proc("hub", "hub", "--listen", endpoint, *tls)
    assert hub.p.stdout.readline().startswith("hub: listening")
    deadline = time.monotonic() + 60 * args.minutes
    clock = {"next_kill": time.monotonic() + args.kill_every}
    runs = []
    print(f"soak: testbed3, five processes, {args.minutes:g} min, a robot killed every {args.kill_every:g} s"
          f"{', secure' if args.secure else ''}")
    print(f"{'run':>4}{'ok':>5}{'wall s':>8}{'kills':>7}   RSS MiB start->end: world, robots, operator; hub")
    try:
        while time.monotonic() < deadline:
            r = one_run(endpoint, tls, clock, args.kill_every, rng)
            hub.sample()
            r["hub_rss_mib"] = hub.samples[-1][1] if hub.samples else None
            runs.append(r)
            mem = ", ".join(f"{k} {v['start']}->{v['end']}" for k, v in r["rss_mib"].items())
            print(f"{len(runs):>4}{'yes' if r['success'] else 'NO':>5}{r['wall_s']:>8}{len(r['kills']):>7}   {mem}; hub {r['hub_rss_mib']}",
                  flush=True)
    finally:
        hub.sample()
        hub.stop()
        tmp.cleanup()
    hub_rss = [r for _, r in hub.samples]
    result = {"minutes": args.minutes, "secure": args.secure, "runs": len(runs), "succeeded": sum(r["success"] for r in runs),
              "kills": sum(len(r["kills"]) for r in runs),
              "hub_rss_mib": {"first": hub_rss[0] if hub_rss else None, "last": hub_rss[-1] if hub_rss else None,
                              "peak": max(hub_rss, default=None)},
              "per_run": runs}
    print(f"\n{result['succeeded']}/{result['runs']} runs succeeded, {result['kills']} robots killed and restarted; "
          f"hub RSS {result['hub_rss_mib']['first']} -> {result['hub_rss_mib']['last']} MiB (peak {result['hub_rss_mib']['peak']})")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
