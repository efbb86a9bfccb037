"""The ``hsi`` command line: parses arguments, loads configs, calls one node function each.

Bad input (an unknown world, a malformed plan, an invalid config value) ends with one line on
stderr and exit code 2, never a traceback. The network options of the standalone processes are
declared once (`NetworkOptions`) and validated once (`hsi.config.TransportConfig`).
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import importlib.util
import inspect
import json
import logging
import re
import sys
import typing
from pathlib import Path
from typing import Annotated, Callable, Optional

import typer
from typer import Abort, BadParameter
from typer._click.exceptions import ClickException, MissingParameter  # (typer exports no name for these)
from pydantic import ValidationError

from hsi.config import (Agents, ConfigError, OnOff, Perception, Recognizer, Ros2Config, ScriptedEyes, Silhouette, TransportConfig,
                        Transport, Trigger, load_grammar)
from hsi.nodes.scenario import EyesChoice, WorldOverrides, announce, console_options, world_config
from hsi.operator.plan import PlanError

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


# -- options renamed so that each name means one thing on every command (docs/running.md) ------
def old_spelling(flag: str):
    """An option's former name, still accepted (hidden from --help); `renamed` reads it."""
    return typer.Option(None, flag, hidden=True)


def renamed(command: str, old: str, new: str, old_value, new_value, new_default):
    """The option's value, given in its new spelling or in its ``old`` one (which then prints a
    one-line note on stderr: ``note: --frames N on hsi track is now --count N``); both is an error."""
    if old_value is None:
        return new_value
    print(f"note: {old} on hsi {command} is now {new}", file=sys.stderr)
    if new_value != new_default:
        raise UserError(f"{old.split()[0]} is the old name of {new.split()[0]}: give {new.split()[0]} alone")
    return old_value


# -- the network options, declared once ------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class NetworkOptions:
    """How a process reaches the others; becomes a `TransportConfig` (validated there)."""

    connect: Annotated[Optional[list[str]], typer.Option(
        "--connect", help="zenoh endpoint to connect to, repeatable (default for all but the hub: tcp/127.0.0.1:7447)")] = None
    listen: Annotated[Optional[list[str]], typer.Option(
        "--listen", help="zenoh endpoint to listen on, repeatable (default for the hub: tcp/127.0.0.1:7447)")] = None
    zenoh_config: Annotated[Optional[Path], typer.Option("--zenoh-config", help="a zenoh JSON5 config file, used as written")] = None
    mode: Annotated[Optional[str], typer.Option(
        "--mode", help="zenoh mode: peer, client or router (default: router for the hub, client otherwise)")] = None
    prefix: Annotated[str, typer.Option("--prefix", help="key prefix")] = "hsi"
    delay: Annotated[float, typer.Option("--delay", help="s of delay added to every message received (fault injection)")] = 0.0
    loss: Annotated[float, typer.Option("--loss", help="fraction of received messages dropped, 0..1 (fault injection)")] = 0.0
    secure: Annotated[Optional[Path], typer.Option(
        "--secure", help="a testbed's key folder (hsi keys init): mutual TLS with this process's role's certificate, "
                         "client mode, tls/ endpoints (default tls/127.0.0.1:7447); the hub enforces access control")] = None

    def transport(self, kind: str = "zenoh") -> TransportConfig:
        try:
            return TransportConfig(kind=kind, connect=self.connect or None, listen=self.listen or None,
                                   zenoh_config=self.zenoh_config, mode=self.mode, prefix=self.prefix,
                                   delay_s=self.delay, loss=self.loss, secure=self.secure)
        except ValidationError as e:
            err = e.errors()[0]
            where = str(err["loc"][0]) if err["loc"] else "secure"  # the model's own check is about --secure
            field = {"delay_s": "delay", "loss": "loss", "zenoh_config": "zenoh-config"}.get(where, where)
            raise UserError(f"--{field}: {err['msg'].removeprefix('Value error, ')}") from None


_NET_HINTS = typing.get_type_hints(NetworkOptions, include_extras=True)


def network_options(*names: str) -> Callable:
    """Give a command the named `NetworkOptions` (all when none are named), passed to it as one
    validated `TransportConfig` in its ``net`` argument."""
    chosen = [f for f in dataclasses.fields(NetworkOptions) if not names or f.name in names]

    def decorate(command: Callable) -> Callable:
        sig = inspect.signature(command, eval_str=True)
        params = [p for name, p in sig.parameters.items() if name != "net"]
        params += [inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default, annotation=_NET_HINTS[f.name])
                   for f in chosen]

        @functools.wraps(command)
        def wrapper(*args, **kwargs):
            options = NetworkOptions(**{f.name: kwargs.pop(f.name) for f in chosen})
            return command(*args, net=options.transport(), **kwargs)

        wrapper.__signature__ = sig.replace(parameters=params)
        wrapper.__annotations__ = {p.name: p.annotation for p in params}
        return wrapper

    return decorate


# -- options shared by the operator's commands -----------------------------------------------
FRAMES = typer.Option(None, "--frames", help="real silhouettes for the scripted hand: subfolders by label, or dataset file names")
WEIGHTS = typer.Option(None, "--weights", help="classifier weights: .pt (torch) or .onnx (onnxruntime, no torch; hsi export) "
                       "(default: $HSI_WEIGHTS, else weights/gesture_squeezenet.pt)")
SILHOUETTE = typer.Option(Silhouette.THRESHOLD, "--silhouette", help="for a camera: threshold (the paper's black background) or background (subtraction of the empty scene, learnt from the first 30 frames)")
RECOGNIZER = typer.Option(None, "--recognizer", case_sensitive=False, help="what reads a camera's or a recording's frames: "
                          "silhouette (the paper's CNN on black-and-white silhouettes) or landmarks (hand landmarks, for colour frames "
                          "of an ordinary room); default: landmarks for a camera or colour pictures, silhouette for greyscale ones")
TRACKING = typer.Option(True, "--tracking/--no-tracking", help="landmarks: follow the hand from frame to frame (the palm detector "
                        "runs only when the hand is lost), or detect it in every frame")
TRIGGER = typer.Option(None, "--trigger", help="plan steps fire on the swarm's 'mean' progress or on the 'last' robot's")
ROS2 = typer.Option(False, "--ros2", help="talk to ROS 2 TurtleBot3s through zenoh-bridge-ros2dds (tb3_N/cmd_vel, tb3_N/odom, CDR)")
DISTRO = typer.Option("humble", "--ros2-distro", help="humble (Twist) or jazzy (TwistStamped)")
NAMESPACE = typer.Option("tb3_{id}", "--ros2-namespace", help="the robots' ROS namespace, {id} = robot id")
VERBOSE = typer.Option(False, "--verbose", "-v")
AS_JSON = typer.Option(False, "--json", help="print the summary as one JSON object on the last line")
CONSOLE = typer.Option(False, "--console", help="also serve the operator's console (a web page) in this process, and print its URL")
CONSOLE_AT = typer.Option("127.0.0.1:8765", "--console-listen", help="HOST:PORT of the console's page (port 0: any free port)")
FOXGLOVE = typer.Option(None, "--foxglove", help="HOST:PORT or PORT (host 127.0.0.1): serve the swarm live to Foxglove or "
                        "Lichtblick (ws://HOST:PORT, docs/foxglove.md); port 0: any free port")
FOXGLOVE_INSECURE = typer.Option(False, "--foxglove-insecure", help="with --secure, serve --foxglove anyway (its WebSocket "
                                 "has no authentication)")
PERCEPTION = typer.Option(None, "--perception", help="central: the operator's camera and classifier decide for every robot "
                          "(the paper's, the default); onboard: every robot sees the hand with its own camera and the swarm agrees")
FAULTY = typer.Option(0, "--faulty", help="onboard: K robots faulty (alternately a camera stuck on Fist and a liar), drawn by the seed")
RADIO = typer.Option(None, "--radio-range", help="onboard, m: a robot hears only robots this near; votes are relayed robot to robot")


SAFETY = typer.Option(None, "--safety", help="on (the default of every robot profile): each robot's safety filter keeps it off walls "
                      "and other robots from its own laser scan; off: the commands go to the wheels as the controller made them")


GRAMMAR = typer.Option(None, "--grammar", help="the gesture grammar every robot runs: a name from configs/grammars or a .toml "
                       "(default: paper, the paper's: Palm stops, Peace resumes, Fist C closer, Fist L farther)")


def _ros2(enabled: bool, distro: str, namespace: str) -> Ros2Config | None:
    if not enabled:
        return None
    try:
        return Ros2Config(distro=distro, namespace=namespace)
    except ValidationError as e:
        raise UserError(f"--ros2-distro: {e.errors()[0]['msg']}") from None


AGENTS = typer.Option("coroutine", "--agents", help="coroutine: one agent per robot, as deployed (default); "
                     "vector: every robot in one vectorised kernel, the same decisions, for big swarms")


# -- hsi run: everything in one process ------------------------------------------------------
@app.command()
@network_options("delay", "loss", "secure")
def run(
    world: str = typer.Option("testbed3", "--world", "-w", help="a world name from configs/worlds, or a .toml path"),
    plan: Optional[str] = typer.Option(None, help='override the world\'s plan, e.g. "0:Peace;0.3:Palm,Fist,C,Peace"'),
    transport: Transport = typer.Option(Transport.ZENOH, help="memory (in-process, deterministic) or zenoh (loopback sessions)"),
    realtime: Optional[bool] = typer.Option(None, "--realtime/--fast", help="run on the wall clock instead of the fast simulated clock (default: fast, but real time with --console)"),
    seed: int = typer.Option(0, help="seed of the world's start-pose noise"),
    robots: Optional[int] = typer.Option(None, help="swarm size (the field world scales to any N)"),
    robot: Optional[str] = typer.Option(None, help="robot profile from configs/robots (e.g. burger-slow-network) or a .toml"),
    source: str = typer.Option("scripted", "--source", help="scripted (the world's plan), camera:N or video:FILE (a real hand, in real time)"),
    operator: Optional[str] = old_spelling("--operator"),
    eyes: ScriptedEyes = typer.Option(ScriptedEyes.RENDER, help="how the scripted operator's hand is seen: render (frames through the CNN) or label (no vision)"),
    frames: Optional[Path] = FRAMES, weights: Optional[Path] = WEIGHTS, silhouette: Silhouette = SILHOUETTE,
    recognizer: Optional[Recognizer] = RECOGNIZER, tracking: bool = TRACKING,
    trigger: Optional[Trigger] = TRIGGER,
    out: Optional[Path] = typer.Option(None, help="output folder (default: runs/<world>-<timestamp>)"),
    no_out: bool = typer.Option(False, "--no-out", help="write no files"),
    video: bool = typer.Option(True, "--video/--no-video", help="also write run.mp4, the run seen from above (up to 60 robots)"),
    agents: Agents = AGENTS, safety: Optional[OnOff] = SAFETY, grammar: Optional[str] = GRAMMAR,
    perception: Optional[Perception] = PERCEPTION, faulty: int = FAULTY, radio_range: Optional[float] = RADIO,
    console: bool = CONSOLE, console_listen: str = CONSOLE_AT,
    foxglove: Optional[str] = FOXGLOVE, foxglove_insecure: bool = FOXGLOVE_INSECURE,
    as_json: bool = AS_JSON, verbose: bool = VERBOSE,
    *, net: TransportConfig,
) -> None:
    """Run a world with its robots and the scripted operator to the end, and summarise it.

    Every run with an output folder also writes run.mcap (every message, for Foxglove and
    `hsi replay`). With --console or --foxglove the run goes in real time (unless --fast) so that a
    person can watch it; the process still ends with the run."""
    from hsi.nodes.report import default_out
    from hsi.nodes.run import run as run_in_process
    from hsi.nodes.scenario import run_options
    from hsi.nodes.summary import print_summary

    _logging(verbose)
    source = renamed("run", "--operator SPEC", "--source SPEC", operator, source, "scripted")
    overrides = WorldOverrides(robots=robots, plan=plan, robot=robot, trigger=trigger, safety=safety, grammar=grammar,
                               perception=perception, radio_range=radio_range)
    cfg = world_config(world, overrides, check_plan=True)
    opts = run_options(cfg, net, transport=transport, source=source, agents=agents, faulty=faulty, seed=seed,
                       choice=EyesChoice(eyes=eyes, frames=frames, weights=weights, silhouette=silhouette, recognizer=recognizer,
                                         tracking=tracking),
                       realtime=realtime, video=video, out=None if no_out else (out or default_out(cfg.name)),
                       console=console_listen if console else None, foxglove=foxglove, foxglove_insecure=foxglove_insecure)
    print_summary(asyncio.run(run_in_process(opts)), as_json)


async def _beside(main, other):
    """``main``'s result, with ``other`` (if any) running beside it until ``main`` ends."""
    if other is None:
        return await main
    task = asyncio.ensure_future(other)
    try:
        return await main
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)


@app.command()
def sweep(
    world: str = typer.Option("testbed3", "--world", "-w", help="a world name from configs/worlds, or a .toml path"),
    seeds: str = typer.Option("0..9", "--seeds", help="seeds to run: 0..99 (inclusive), 7, 1,2,5 or a mix"),
    vary: Optional[list[str]] = typer.Option(None, "--vary", help="NAME=V1,V2,... a parameter's values, repeatable: the grid "
                                             "x --seeds; NAME: world, robots, safety, grammar, delay, loss, perception, faulty, "
                                             "trigger, radio_range"),
    cluster: str = typer.Option("local", "--cluster", help="local (a Dask cluster on 127.0.0.1 of --jobs workers), tcp://HOST:PORT "
                                "(a running Dask scheduler) or processes (local processes, no Dask)"),
    robots: Optional[int] = typer.Option(None, help="swarm size (the field world scales to any N)"),
    plan: Optional[str] = typer.Option(None, help="override the world's plan"),
    jobs: int = typer.Option(2, "--jobs", "-j", help="workers of the local cluster (or processes), one run each at a time"),
    agents: Agents = AGENTS, safety: Optional[OnOff] = SAFETY, grammar: Optional[str] = GRAMMAR,
    delay: float = typer.Option(0.0, "--delay", help="s of delay added to every message received (fault injection)"),
    loss: float = typer.Option(0.0, "--loss", help="fraction of received messages dropped, 0..1 (fault injection)"),
    perception: Optional[Perception] = PERCEPTION, faulty: int = FAULTY,
    out: Optional[Path] = typer.Option(None, help="output folder (default: runs/sweep-<world>-<timestamp>); "
                                       "a sweep started again with the same --out runs only what is missing"),
    as_json: bool = AS_JSON,
) -> None:
    """A grid of runs (memory transport, label eyes, simulated clock) on a Dask cluster: runs.csv, summary.json, plots/."""
    from hsi.nodes.report import default_out
    from hsi.nodes.sweep import SweepOptions
    from hsi.nodes.sweep import sweep as run_sweep
    from hsi.sweep.cluster import check_cluster
    from hsi.sweep.grid import Base, parse_seeds, parse_vary

    if jobs < 1:
        raise UserError("--jobs must be at least 1")
    text = lambda v: None if v is None else str(getattr(v, "value", v))  # noqa: E731
    base = Base(world=world, robots=text(robots), plan=plan, safety=text(safety), grammar=grammar, delay=repr(delay),
                loss=repr(loss), perception=text(perception), faulty=str(faulty), agents=Agents(agents).value)
    opts = SweepOptions(base=base, seeds=tuple(parse_seeds(seeds)), vary=parse_vary(vary or []), jobs=jobs,
                        cluster=check_cluster(cluster))
    from hsi.nodes.sweep import plan as plan_runs

    total = len(plan_runs(opts))  # every option of every grid point checked before a worker starts
    folder = out or default_out(f"sweep-{Path(world).stem}")
    points = total // len(opts.seeds)
    summary = _with_progress(lambda on_progress: run_sweep(opts, folder, on_progress), total,
                             f"{Path(world).stem}: {len(opts.seeds)} seeds x {points} grid point{'s' * (points != 1)}")
    clear, done = summary["min_clearance_m"], summary["completion_time_s"]
    lo, hi = summary["success_ci95"]
    print(f"{summary['world']}, {summary['runs']} runs ({points} grid point{'s' * (points != 1)}): success {summary['success_rate']:.0%} "
          f"(95 % CI {lo:.0%}..{hi:.0%}), {summary['runs_with_collisions']} runs with collisions ({summary['collisions']['total']} in all)")
    print(f"  min clearance: p05 {clear['p05']:.3f} m, median {clear['p50']:.3f} m, worst {clear['min']:.3f} m")
    if done:
        print(f"  completion (successful runs): median {done['p50']:.1f} s, worst {done['max']:.1f} s simulated")
    plots = f", plots/ ({len(summary['plots'])} PNG)" if summary["plots"] else ""
    print(f"  wrote {folder}/runs.csv, summary.json{plots}")
    if as_json:
        print(json.dumps({k: v for k, v in summary.items() if k != "plots"}))


def _with_progress(work, total: int, title: str):
    """``work(on_progress)`` under a progress bar: runs done / left, the rate, the time so far."""
    import time

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    rate = TextColumn("{task.fields[left]} left, {task.fields[rate]}")
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), rate, TimeElapsedColumn(),
                  transient=True) as progress:
        task = progress.add_task(title, total=total, left=total, rate="")
        first: list = []  # (time, runs done) when the workers started: the rate is of this sweep's runs

        def on_progress(p) -> None:
            now = time.monotonic()
            if not first or (p.where and not first[0][2]):
                first[:] = [(now, p.done, p.where)]
            t0, d0, _ = first[0]
            per_s = (p.done - d0) / (now - t0) if now > t0 and p.done > d0 else 0.0
            progress.update(task, completed=p.done, left=p.total - p.done, rate=f"{per_s:.2f} runs/s" if per_s else p.where,
                            description=title)

        return work(on_progress)


# -- the deployment: one process per part, over zenoh ----------------------------------------
@app.command("world")
@network_options()
def world_cmd(
    world: str = typer.Option("testbed3", "--world", "-w", help="a world name or a .toml path"),
    seed: int = typer.Option(0, help="seed of the start-pose noise"),
    robots_wait: float = typer.Option(60.0, "--wait", help="s to wait for every robot agent before starting"),
    ros2: bool = ROS2, ros2_distro: str = DISTRO, ros2_namespace: str = NAMESPACE,
    safety: Optional[OnOff] = SAFETY, grammar: Optional[str] = GRAMMAR,
    perception: Optional[Perception] = PERCEPTION, frames: Optional[Path] = FRAMES,
    out: Optional[Path] = typer.Option(None, help="output folder (default: none)"),
    foxglove: Optional[str] = FOXGLOVE, foxglove_insecure: bool = FOXGLOVE_INSECURE,
    as_json: bool = AS_JSON, verbose: bool = VERBOSE,
    *, net: TransportConfig,
) -> None:
    """The simulator alone: robots' cmd_vel in, odom out; ends when all reach the goal or time runs out.

    The goal follows the commands the swarm applied (a turn or a return moves it), as --grammar
    (the one the robots run) makes them.

    With --perception onboard it also simulates every robot's camera (the hand that hsi operator
    --perception onboard shows, rendered or real --frames), for hsi robot --perception onboard.

    With --ros2 it plays ROS 2 TurtleBot3s (cmd_vel in and odom out on tb3_N/..., CDR) and the
    overhead tracker (odom on hsi/robot/N/odom) at once.
    """
    from hsi.nodes.common import run_until_signalled
    from hsi.nodes.scenario import world_onboard
    from hsi.nodes.summary import print_summary
    from hsi.nodes.world import world_node

    _logging(verbose)
    cfg = world_config(world, WorldOverrides(safety=safety, grammar=grammar, perception=perception))  # (safety on: the world simulates every robot's laser scanner)
    ros = _ros2(ros2, ros2_distro, ros2_namespace)
    onboard = world_onboard(cfg, frames, seed)
    from hsi.nodes.scenario import foxglove_component

    live = () if foxglove is None else (foxglove_component(foxglove, net, insecure=foxglove_insecure),)
    summary = run_until_signalled(world_node(cfg, net, seed=seed, ros2=ros, wait_for_robots_s=robots_wait, out=out, onboard=onboard,
                                             components=live))
    if summary is None:
        print("world: stopped")
        return
    print_summary(summary, as_json)


@app.command("robot")
@network_options()
def robot_cmd(
    robot_id: int = typer.Option(..., "--id", help="this robot's id, 0..N-1"),
    world: str = typer.Option("testbed3", "--world", "-w", help="the world whose parameter files give start, goal, y_offset, gains"),
    params: Optional[Path] = typer.Option(None, "--params", help="a TOML file overriding this robot's parameters"),
    robot_profile: Optional[str] = typer.Option(None, "--robot", help="robot profile from configs/robots or a .toml"),
    ros2: bool = ROS2, ros2_distro: str = DISTRO, ros2_namespace: str = NAMESPACE,
    ros2_odom: bool = typer.Option(False, "--ros2-odom", help="with --ros2, steer by the robot's own tb3_N/odom instead of the tracker's"),
    safety: Optional[OnOff] = SAFETY, grammar: Optional[str] = GRAMMAR,
    perception: Optional[Perception] = PERCEPTION, radio_range: Optional[float] = RADIO,
    source: str = typer.Option("bus", "--source", help="onboard: the robot's camera, camera:N or video:FILE; bus: its simulated "
                               "camera's frames (hsi/robot/<id>/camera)"),
    eyes: Optional[str] = old_spelling("--eyes"),
    weights: Optional[Path] = typer.Option(None, "--weights", help="onboard: the classifier, an .onnx file for silhouettes "
                                           "(hsi export), the landmark classifier for landmarks (default: the shipped ones)"),
    recognizer: Optional[Recognizer] = typer.Option(None, "--recognizer", case_sensitive=False, help="onboard: what reads its "
                                                    "camera, silhouette or landmarks (default: landmarks for camera:N or a colour "
                                                    "video, silhouette for the simulated camera on the bus)"),
    tracking: bool = TRACKING,
    verbose: bool = VERBOSE,
    *, net: TransportConfig,
) -> None:
    """One robot agent: its own grammar and controller (the process for a Raspberry Pi); with
    --perception onboard also its own eyes (silhouettes or hand landmarks, on onnxruntime, no torch)."""
    from hsi.config import load_agent_params
    from hsi.nodes.common import run_until_signalled
    from hsi.nodes.robot import robot_node

    _logging(verbose)
    from hsi.swarm.plausible import Limits

    source = renamed("robot", "--eyes SPEC", "--source SPEC", eyes, source, "bus")
    overrides = WorldOverrides(robot=robot_profile, safety=safety, grammar=grammar, perception=perception, radio_range=radio_range)
    cfg = world_config(world, overrides)  # (safety on: it needs its scan, tb3_N/scan with --ros2)
    agent_params = load_agent_params(cfg, robot_id, params)
    ros = _ros2(ros2, ros2_distro, ros2_namespace)
    if weights is not None and not weights.is_file():
        raise UserError(f"--weights: no such file: {weights}")
    run_until_signalled(robot_node(agent_params, net, ros2=ros, ros2_odom=ros2_odom, seed=robot_id,
                                   limits=Limits.from_world(cfg, max_speed=agent_params.controller.max_v), eyes=source,
                                   weights=None if weights is None else str(weights), recognizer=recognizer, tracking=tracking))
    print(f"robot {robot_id}: stopped")


@app.command("operator")
@network_options()
def operator_cmd(
    world: str = typer.Option("testbed3", "--world", "-w", help="the world whose plan the scripted operator follows"),
    plan: Optional[str] = typer.Option(None, help="override the world's plan"),
    source: str = typer.Option("scripted", help="scripted, camera:N, video:FILE or folder:DIR"),
    eyes: ScriptedEyes = typer.Option(ScriptedEyes.LABEL, help="for the scripted operator: label (no vision), render (rendered frames through the CNN)"),
    frames: Optional[Path] = FRAMES, weights: Optional[Path] = WEIGHTS, silhouette: Silhouette = SILHOUETTE,
    recognizer: Optional[Recognizer] = RECOGNIZER, tracking: bool = TRACKING,
    trigger: Optional[Trigger] = TRIGGER, perception: Optional[Perception] = PERCEPTION, grammar: Optional[str] = GRAMMAR,
    console: bool = CONSOLE, console_listen: str = CONSOLE_AT, verbose: bool = VERBOSE,
    *, net: TransportConfig,
) -> None:
    """The gesture node: a scripted plan or a live camera, through the classifier, onto hsi/gesture.
    With --perception onboard the scripted operator only shows its hand (the robots see it). Its
    --grammar is the one the robots are to run: a fuzz:SEED plan draws from its rules."""
    from hsi.nodes.common import run_until_signalled
    from hsi.nodes.scenario import operator_main

    _logging(verbose)
    cfg = world_config(world, WorldOverrides(plan=plan, trigger=trigger, grammar=grammar, perception=perception), check_plan=True)
    where = console_options(console_listen) if console else None  # every check before any coroutine is made
    main = operator_main(cfg, net, source=source,
                         choice=EyesChoice(eyes=eyes, frames=frames, weights=weights, silhouette=silhouette, recognizer=recognizer,
                                           tracking=tracking))
    beside = None
    if where is not None:
        from hsi.nodes.console import console_node

        beside = console_node(net, where, announce=announce, grammar=cfg.grammar)
    run_until_signalled(_beside(main, beside))
    print("operator: stopped")


@app.command("track")
@network_options("connect", "listen", "zenoh_config", "mode", "prefix", "secure")
def track_cmd(
    source: str = typer.Option(..., "--source", help="overhead camera (camera:N), video:FILE, image:FILE or folder:DIR"),
    calib: Path = typer.Option(..., "--calib", help="calibration file (hsi calibrate; see docs/tracking.md)"),
    rate: float = typer.Option(10.0, "--rate", help="Hz of odometry published (0: as fast as frames come)"),
    count: Optional[int] = typer.Option(None, "--count", help="stop after this many frames"),
    frames_old: Optional[int] = old_spelling("--frames"),
    duration: Optional[float] = typer.Option(None, "--duration", help="stop after this many seconds"),
    as_json: bool = typer.Option(False, "--json", help="print the counts as one JSON object"),
    verbose: bool = VERBOSE,
    *, net: TransportConfig,
) -> None:
    """The overhead-camera node: ArUco markers (one per robot) -> floor poses -> hsi/robot/N/odom."""
    from hsi.nodes.common import run_until_signalled
    from hsi.nodes.tracker import tracker_node
    from hsi.tracker.calibration import Calibration

    _logging(verbose)
    count = renamed("track", "--frames N", "--count N", frames_old, count, None)
    if rate < 0:
        raise UserError("--rate must be >= 0")
    calibration = Calibration.load(calib)  # bad input is a one-line error before any session opens
    from hsi.nodes.scenario import open_frames

    frames = open_frames(source)
    stats = run_until_signalled(tracker_node(frames, calibration, net, rate_hz=rate or None, max_frames=count,
                                             duration_s=duration))
    counts = stats.as_dict() if stats is not None else {}
    print("tracker: " + ", ".join(f"{k} {v}" for k, v in counts.items()) if counts else "tracker: stopped")
    if as_json:
        print(json.dumps(counts))


@app.command("calibrate")
def calibrate_cmd(
    references: Path = typer.Argument(..., help="TOML file of reference points and/or markers (docs/tracking.md)"),
    out: Path = typer.Argument(..., help="calibration file to write (.json or .toml)"),
    image: Optional[Path] = typer.Option(None, "--image", help="a frame of the overhead camera showing the reference markers"),
) -> None:
    """The overhead camera's calibration: fit the pixel -> floor homography that hsi track needs."""
    from hsi.tracker.calibration import calibrate_command

    made = calibrate_command(references, out, image=image)  # a CalibrationError is a one-line error
    print(f"wrote {out}: RMS residual of the fit {made.rms_error_m * 1000:.2f} mm")


@app.command("hub")
@network_options("listen", "zenoh_config", "mode", "prefix", "secure")
def hub_cmd(*, net: TransportConfig) -> None:
    """A zenoh router for a real testbed (where no simulated world is the hub), until Ctrl-C."""
    from hsi.nodes.common import run_until_signalled
    from hsi.nodes.hub import hub_node
    from hsi.transport.session import DEFAULT_ENDPOINT

    where = "as its config file says" if net.zenoh_config and not net.listen else f"on {', '.join(net.listen or [DEFAULT_ENDPOINT])}"
    print(f"hub: listening {where}", flush=True)
    run_until_signalled(hub_node(net))
    print("hub: stopped")


@app.command("status")
@network_options("connect", "zenoh_config", "mode", "prefix", "secure")
def status_cmd(
    duration: float = typer.Option(2.0, "--duration", help="s to listen for robot states"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
    *, net: TransportConfig,
) -> None:
    """Who is up (world, operator, robots, tracker), what each robot last said, and the gestures so far."""
    from hsi.nodes.common import run_until_signalled
    from hsi.nodes.status import status_lines, status_node

    if not 0 < duration <= 600:
        raise UserError("--duration must be in (0, 600] s")
    report = run_until_signalled(status_node(net, duration_s=duration))
    if report is None:
        return
    if as_json:
        print(json.dumps(report))
        return
    for line in status_lines(report):
        print(line)


# -- the operator's console ------------------------------------------------------------------
@app.command("console")
@network_options("connect", "zenoh_config", "mode", "prefix", "secure")
def console_cmd(
    console_listen: str = CONSOLE_AT, listen: Optional[str] = old_spelling("--listen"),
    record: Optional[Path] = typer.Option(None, "--record", help="also write everything heard to this MCAP file"),
    grammar: Optional[str] = typer.Option(None, "--grammar", help="the grammar the swarm runs (a name from configs/grammars/ or a file): "
                                          "the page shows its rules and flags robots that run another (default: the robots' majority)"),
    verbose: bool = VERBOSE,
    *, net: TransportConfig,
) -> None:
    """The operator's console: a web page showing what the swarm understood, with an emergency stop."""
    from hsi.nodes.common import run_until_signalled
    from hsi.nodes.console import console_node

    _logging(verbose)
    opts = console_options(renamed("console", "--listen HOST:PORT", "--console-listen HOST:PORT", listen, console_listen,
                                   CONSOLE_AT.default))
    if record is not None and record.is_dir():
        raise UserError(f"--record: {record} is a folder; give a file name such as run.mcap")
    rules = None if grammar is None else load_grammar(grammar)
    run_until_signalled(console_node(net, opts, record=record, announce=announce, grammar=rules))
    print("console: stopped" + (f", wrote {record}" if record else ""))


@app.command("replay")
def replay_cmd(
    file: Path = typer.Argument(..., help="an MCAP recording (run.mcap of `hsi run`, or `hsi console --record`)"),
    console: bool = typer.Option(False, "--console", help="play it back into the console, until Ctrl-C"),
    console_listen: str = CONSOLE_AT, listen: Optional[str] = old_spelling("--listen"),
    speed: float = typer.Option(1.0, "--speed", help="playback speed, > 0 (the page can change it)"),
    prefix: str = typer.Option("hsi", "--prefix", help="key prefix of the recording"),
    as_json: bool = typer.Option(False, "--json", help="print the summary as one JSON object"),
) -> None:
    """Print a recording's summary; with --console, play it back into the console (pause, speed, seek)."""
    from hsi.console.recording import summarise_recording

    listen = renamed("replay", "--listen HOST:PORT", "--console-listen HOST:PORT", listen, console_listen, CONSOLE_AT.default)
    if not file.is_file():
        raise UserError(f"no such recording: {file}")
    if not 0 < speed <= 1000:
        raise UserError("--speed must be in (0, 1000]")
    opts = console_options(listen) if console else None
    try:
        s = summarise_recording(file, prefix)
    except ValueError as e:
        raise UserError(str(e)) from None
    if as_json:
        print(json.dumps(s))
    else:
        counts = ", ".join(f"{k} {v}" for k, v in s["messages"].items())
        print(f"{file}: {s['robots']} robots, {s['duration_s']:.1f} s recorded ({counts})")
        print(f"  gestures: {' '.join(s['gestures']) or '(none)'}")
        if "reached" in s:
            from hsi.outcome import describe

            print(f"  {describe(s)}{'' if s['ended'] else ' (the recording stops before the run ended)'}")
    if opts is not None:
        from hsi.nodes.common import run_until_signalled
        from hsi.nodes.console import replay_node

        run_until_signalled(replay_node(file, opts, speed=speed, prefix=prefix, announce=announce))


def _register_optional() -> None:
    """Commands whose modules may be absent from a partial install."""
    if importlib.util.find_spec("hsi.vision.cli") is not None:
        from hsi.vision.cli import register

        register(app)


_register_optional()
app.add_typer(importlib.import_module("hsi.security.cli").app, name="keys")


def bad_value(e: BadParameter) -> str:
    """A value typer refused (a choice not among an enum's, a number that is none), in one line:
    ``--safety: use on or off, not 'maybe'``."""
    name = max(e.param.opts, key=len) if e.param is not None and getattr(e.param, "opts", None) else "value"
    message = e.message.removeprefix("Value error, ")
    if m := re.fullmatch(r"(.+) is not one of (.+)\.", message):
        choices = [c.strip("'") for c in m.group(2).split(", ")]
        return f"{name}: use {', '.join(choices[:-1])} or {choices[-1]}, not {m.group(1)}"
    return f"{name}: {message}"


def _run_app() -> None:
    """The app as typer would run it, but a refused value is one line (`bad_value`), not a usage box."""
    try:
        code = app(standalone_mode=False)
    except BadParameter as e:
        if isinstance(e, MissingParameter):
            _show(e)
        raise UserError(bad_value(e)) from None
    except ClickException as e:
        _show(e)
    except Abort:
        print("Aborted!", file=sys.stderr)
        sys.exit(1)
    sys.exit(code if isinstance(code, int) else 0)


def _show(e: ClickException) -> None:
    """What typer shows for every other usage error (a missing or unknown option): its usage box."""
    from typer import rich_utils

    rich_utils.rich_format_error(e)
    sys.exit(e.exit_code)


def main() -> None:
    try:
        _run_app()
    except (UserError, ConfigError, PlanError, ConnectionError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except ModuleNotFoundError as e:
        extra = {"torch": "vision", "rosbags": "ros2", "onnxruntime": "onboard", "onnx": "vision"}.get((e.name or "").split(".")[0])
        if extra is None:
            raise
        print(f"error: this needs {e.name}, in the optional '{extra}' extra: pip install -e '.[{extra}]'", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
