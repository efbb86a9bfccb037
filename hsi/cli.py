"""The ``hsi`` command line: parses arguments, loads configs, calls the ``run`` functions.

Bad input (an unknown world, a malformed plan, an invalid config value) ends with one line on
stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import asyncio
import importlib.util
import json
import logging
import sys
from pathlib import Path
from typing import Optional

import typer

from hsi.config import ConfigError, TransportConfig, load_world
from hsi.operator.plan import PlanError, parse_plan

app = typer.Typer(
    help="Steer a swarm of robots with a sequence of hand gestures.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)


@app.callback()
def _root() -> None:
    """Steer a swarm of robots with a sequence of hand gestures."""


class UserError(Exception):
    """Anything the user can fix; printed as one line."""


def _logging(verbose: bool) -> None:
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")


def _print_summary(s: dict) -> None:
    ok = "SUCCESS" if s["success"] else "FAILED"
    reached = sum(s["reached"])
    print(f"{s['world']}: {ok}: {reached}/{len(s['reached'])} robots reached the goal, {s['collisions']} collisions, "
          f"min clearance {s['min_clearance_m']:.3f} m")
    print(f"  simulated {s['sim_time_s']:.1f} s in {s['wall_time_s']:.2f} s wall ({s['transport']} transport, seed {s['seed']})")
    print(f"  gestures: {' '.join(s['gestures']) or '(none)'}")
    if s.get("out"):
        print(f"  wrote {s['out']}/trajectory.png, events.jsonl, summary.json")


@app.command()
def run(
    world: str = typer.Option("testbed3", "--world", "-w", help="a world name from configs/worlds, or a .toml path"),
    plan: Optional[str] = typer.Option(None, help='override the world\'s plan, e.g. "0:Peace;0.3:Palm,Fist,C,Peace"'),
    transport: str = typer.Option("zenoh", help="memory (in-process, deterministic) or zenoh (loopback sessions)"),
    realtime: bool = typer.Option(False, "--realtime", help="run on the wall clock instead of the fast simulated clock"),
    seed: int = typer.Option(0, help="seed of the world's start-pose noise"),
    robots: Optional[int] = typer.Option(None, help="swarm size (the field world scales to any N)"),
    delay: float = typer.Option(0.0, help="s of delay added to every message received (fault injection)"),
    loss: float = typer.Option(0.0, help="fraction of received messages dropped, 0..1 (fault injection)"),
    robot: Optional[str] = typer.Option(None, help="robot profile from configs/robots (e.g. burger-slow-network) or a .toml"),
    out: Optional[Path] = typer.Option(None, help="output folder [default: runs/<world>-<timestamp>]"),
    no_out: bool = typer.Option(False, "--no-out", help="write no files"),
    as_json: bool = typer.Option(False, "--json", help="print the summary as one JSON object on the last line"),
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """Run a world with its robots and the scripted operator to the end, and summarise it."""
    from hsi.app import RunOptions, default_out
    from hsi.app import run as run_app

    _logging(verbose)
    if transport not in ("memory", "zenoh"):
        raise UserError(f"unknown transport {transport!r}; use memory or zenoh")
    if robots is not None and robots < 1:
        raise UserError("--robots must be at least 1")
    if delay < 0 or not 0 <= loss < 1:
        raise UserError("--delay must be >= 0 and --loss in [0, 1)")
    cfg = load_world(world, robots=robots, plan=plan, robot=robot)
    parse_plan(cfg.plan)
    opts = RunOptions(
        world=cfg, transport=TransportConfig(kind=transport), realtime=realtime, seed=seed, delay_s=delay, loss=loss,
        out=None if no_out else (out or default_out(cfg.name)),
    )
    summary = asyncio.run(run_app(opts))
    _print_summary(summary)
    if as_json:
        print(json.dumps(summary))


def _register_optional() -> None:
    """Commands whose modules may be absent from a partial install."""
    if importlib.util.find_spec("hsi.vision.cli") is not None:
        from hsi.vision.cli import register

        register(app)


_register_optional()


def main() -> None:
    try:
        app()
    except (UserError, ConfigError, PlanError, ConnectionError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
