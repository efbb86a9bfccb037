"""An onboard run with the console, for the browser test: ``python -m tests.console.onboard_console_run``.

testbed3 with four robots, onboard perception (every robot its own simulated camera and ONNX
eyes), the memory transport, real time, the console on an ephemeral port (its URL printed as
``console: URL``, as ``hsi run --console`` prints it). ``--cut R --at T``: robot R's radio fails
at T s of the run's clock: from then on its votes are not sent and the others' are not heard
(its odometry still is). The other three are more than two thirds of four: they go on
deciding; robot R applies nothing more and falls behind, as a person at the console should see.
The summary is printed as one JSON line at the end.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys

import hsi.nodes.run as run_module
from hsi.config import TransportConfig, load_world, with_perception
from hsi.console.server import ConsoleOptions, console_component
from hsi.messages import Gossip
from hsi.nodes.onboard import onboard_options
from hsi.transport.base import decoder_for


class RadioCut:
    """A robot's bus whose radio fails ``at`` s into the run: puts on vote keys are
    dropped and gossip heard is refused (counted invalid) from then on; everything else passes."""

    def __init__(self, bus, clock, at: float) -> None:
        self._bus, self._clock, self._at = bus, clock, clock.now() + at  # (the wall clock of a real-time run is Unix time)

    def __getattr__(self, name):
        return getattr(self._bus, name)

    def _down(self) -> bool:
        return self._clock.now() >= self._at

    def put(self, key, msg, *args, **kwargs):
        if key.endswith("/vote") and self._down():
            return None
        return self._bus.put(key, msg, *args, **kwargs)

    def subscribe(self, topics, **kwargs):
        gossip = decoder_for(Gossip)

        def heard(key, payload):
            if self._down():
                raise ValueError("the radio is down")
            return gossip(key, payload if isinstance(payload, bytes) else payload.encode())

        return self._bus.subscribe({k: heard if v is Gossip else v for k, v in topics.items()}, **kwargs)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--cut", type=int, default=None)
    ap.add_argument("--at", type=float, default=3.0)
    ap.add_argument("--faulty", type=int, default=0)
    ap.add_argument("--fast", action="store_true", help="the simulated clock (a check of the scenario, no browser)")
    a = ap.parse_args()
    original = run_module.run_agent

    def agent(bus, keys, params, clock, **kwargs):
        if params.robot == a.cut:
            bus = RadioCut(bus, clock, a.at)
        return original(bus, keys, params, clock, **kwargs)

    run_module.run_agent = agent
    cfg = with_perception(load_world("testbed3", robots=a.robots), "onboard")
    announce = lambda url: print(f"console: {url}", flush=True)  # noqa: E731
    opts = run_module.RunOptions(world=cfg, transport=TransportConfig(kind="memory"), realtime=not a.fast,
                                 onboard=onboard_options(cfg, faulty=a.faulty),
                                 components=() if a.fast else (console_component(ConsoleOptions(port=0), announce=announce),))
    s = asyncio.run(run_module.run(opts))
    print(json.dumps({k: s[k] for k in ("success", "sequences_agree", "applied_sequences", "sim_time_s") if k in s}), flush=True)
    sys.exit(0)


if __name__ == "__main__":
    main()
