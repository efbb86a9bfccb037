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
from pydantic import ValidationError

from hsi.config import ConfigError, TransportConfig, load_world
from hsi.operator.plan import PlanError, parse_plan
from hsi.transport.keys import Keys
from hsi.transport.wire import NativeWire, SplitWire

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
        files = ["trajectory.png", *(["run.mp4"] if (Path(s["out"]) / "run.mp4").exists() else []), "events.jsonl", "summary.json"]
        print(f"  wrote {s['out']}/{', '.join(files)}")


FRAMES = typer.Option(None, "--frames", help="real silhouettes for the scripted hand: subfolders by label, or dataset file names")
WEIGHTS = typer.Option(None, "--weights", help="classifier weights [default: weights/gesture_squeezenet.pt]")
SILHOUETTE = typer.Option("threshold", "--silhouette", help="for a camera: threshold (the paper's black background) or background (subtraction of the empty scene, learnt from the first 30 frames)")
TRIGGER = typer.Option(None, "--trigger", help="plan steps fire on the swarm's 'mean' progress or on the 'last' robot's")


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
    operator: str = typer.Option("scripted", help="scripted (the world's plan), camera:N or video:FILE (a real hand, in real time)"),
    eyes: str = typer.Option("render", help="how the scripted operator's hand is seen: render (frames through the CNN) or label (no vision)"),
    frames: Optional[Path] = FRAMES, weights: Optional[Path] = WEIGHTS, silhouette: str = SILHOUETTE,
    trigger: Optional[str] = TRIGGER,
    out: Optional[Path] = typer.Option(None, help="output folder [default: runs/<world>-<timestamp>]"),
    no_out: bool = typer.Option(False, "--no-out", help="write no files"),
    video: bool = typer.Option(True, "--video/--no-video", help="also write run.mp4, the run seen from above (up to 60 robots)"),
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
    if eyes not in ("render", "label"):
        raise UserError(f"unknown eyes {eyes!r}; use render or label")
    _check_silhouette(silhouette)
    if frames is not None and not frames.is_dir():
        raise UserError(f"--frames: not a folder: {frames}")
    cfg = _with_trigger(load_world(world, robots=robots, plan=plan, robot=robot), trigger)
    parse_plan(cfg.plan)
    seen_as = f"real frames from {frames}" if frames else "rendered frames" if eyes == "render" else "labels"
    live, label = None, f"scripted, {seen_as}"
    if operator != "scripted":
        from hsi.vision.sources import SourceError, open_source

        try:
            source = open_source(operator)
        except SourceError as e:
            raise UserError(str(e)) from None
        live, label = (source, _make_eyes("live", None, weights, source.fps, silhouette=silhouette)), operator
    the_eyes = _make_eyes("frames" if frames else eyes, frames, weights, cfg.operator.fps, seed) if live is None else None
    opts = RunOptions(
        world=cfg, transport=TransportConfig(kind=transport), realtime=realtime, seed=seed, delay_s=delay, loss=loss,
        eyes=lambda: the_eyes, operator_label=label, live=live, video=video,
        out=None if no_out else (out or default_out(cfg.name)),
    )
    summary = asyncio.run(run_app(opts))
    _print_summary(summary)
    if as_json:
        print(json.dumps(summary))


# -- the deployment: one process per part, over zenoh ----------------------------------------
def _net(connect, listen, zenoh_config, mode, prefix, delay, loss) -> TransportConfig:
    if delay < 0 or not 0 <= loss < 1:
        raise UserError("--delay must be >= 0 and --loss in [0, 1)")
    if zenoh_config is not None and not Path(zenoh_config).is_file():
        raise UserError(f"zenoh config file not found: {zenoh_config}")
    if mode not in (None, "peer", "client", "router"):
        raise UserError(f"unknown zenoh mode {mode!r}; use peer, client or router")
    for endpoint in (connect or []) + (listen or []):
        if "/" not in endpoint:
            raise UserError(f"bad zenoh endpoint {endpoint!r}: use e.g. tcp/127.0.0.1:7447")
    try:
        return TransportConfig(kind="zenoh", connect=connect or None, listen=listen or None,
                               zenoh_config=zenoh_config, mode=mode, prefix=prefix, delay_s=delay, loss=loss)
    except ValidationError as e:
        err = e.errors()[0]
        raise UserError(f"--{err['loc'][0]}: {err['msg']}") from None


CONNECT = typer.Option(None, "--connect", help="zenoh endpoint to connect to (repeatable) [default for all but world: tcp/127.0.0.1:7447]")
LISTEN = typer.Option(None, "--listen", help="zenoh endpoint to listen on (repeatable) [default for world: tcp/127.0.0.1:7447]")
ZCONF = typer.Option(None, "--zenoh-config", help="a zenoh JSON5 config file, used as written")
MODE = typer.Option(None, "--mode", help="zenoh mode: peer, client or router [default: router for world, client otherwise]")
PREFIX = typer.Option("hsi", "--prefix", help="key prefix")
DELAY = typer.Option(0.0, "--delay", help="s of delay added to every message received")
LOSS = typer.Option(0.0, "--loss", help="fraction of received messages dropped")
ROS2 = typer.Option(False, "--ros2", help="talk to ROS 2 TurtleBot3s through zenoh-bridge-ros2dds (tb3_N/cmd_vel, tb3_N/odom, CDR)")
DISTRO = typer.Option("humble", "--ros2-distro", help="humble (Twist) or jazzy (TwistStamped)")
NAMESPACE = typer.Option("tb3_{id}", "--ros2-namespace", help="the robots' ROS namespace, {id} = robot id")


def _ros2_wire(distro: str, namespace: str):
    from hsi.transport.ros2 import Ros2Wire

    return Ros2Wire.for_distro(distro, namespace=namespace)


@app.command("world")
def world_cmd(
    world: str = typer.Option("testbed3", "--world", "-w", help="a world name or a .toml path"),
    seed: int = typer.Option(0, help="seed of the start-pose noise"),
    robots_wait: float = typer.Option(60.0, "--wait", help="s to wait for every robot agent before starting"),
    ros2: bool = ROS2, ros2_distro: str = DISTRO, ros2_namespace: str = NAMESPACE,
    out: Optional[Path] = typer.Option(None, help="output folder [default: none]"),
    as_json: bool = typer.Option(False, "--json", help="print the summary as one JSON object on the last line"),
    connect: Optional[list[str]] = CONNECT, listen: Optional[list[str]] = LISTEN, zenoh_config: Optional[Path] = ZCONF,
    mode: Optional[str] = MODE, prefix: str = PREFIX, delay: float = DELAY, loss: float = LOSS,
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """The simulator alone: robots' cmd_vel in, odom out; ends when all reach the goal or time runs out.

    With --ros2 it plays ROS 2 TurtleBot3s (cmd_vel in and odom out on tb3_N/..., CDR) and the
    overhead tracker (odom on hsi/robot/N/odom) at once.
    """
    from hsi.processes import run_until_signalled, world_node

    _logging(verbose)
    cfg = load_world(world)
    net = _net(connect, listen, zenoh_config, mode, prefix, delay, loss)
    wire = _ros2_wire(ros2_distro, ros2_namespace) if ros2 else None
    also = NativeWire(Keys(prefix)) if ros2 else None
    summary = run_until_signalled(world_node(cfg, net, seed=seed, wire=wire, also_odom=also, wait_for_robots_s=robots_wait, out=out))
    if summary is None:
        print("world: stopped")
        return
    _print_summary(summary)
    if as_json:
        print(json.dumps(summary))


@app.command("robot")
def robot_cmd(
    robot_id: int = typer.Option(..., "--id", help="this robot's id, 0..N-1"),
    world: str = typer.Option("testbed3", "--world", "-w", help="the world whose parameter files give start, goal, y_offset, gains"),
    params: Optional[Path] = typer.Option(None, "--params", help="a TOML file overriding this robot's parameters"),
    robot_profile: Optional[str] = typer.Option(None, "--robot", help="robot profile from configs/robots or a .toml"),
    ros2: bool = ROS2, ros2_distro: str = DISTRO, ros2_namespace: str = NAMESPACE,
    ros2_odom: bool = typer.Option(False, "--ros2-odom", help="with --ros2, steer by the robot's own tb3_N/odom instead of the tracker's"),
    connect: Optional[list[str]] = CONNECT, listen: Optional[list[str]] = LISTEN, zenoh_config: Optional[Path] = ZCONF,
    mode: Optional[str] = MODE, prefix: str = PREFIX, delay: float = DELAY, loss: float = LOSS,
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """One robot agent: its own grammar and controller (the process for a Raspberry Pi)."""
    from hsi.config import load_agent_params
    from hsi.processes import robot_node, run_until_signalled

    _logging(verbose)
    cfg = load_world(world, robot=robot_profile)
    agent_params = load_agent_params(cfg, robot_id, params)
    net = _net(connect, listen, zenoh_config, mode, prefix, delay, loss)
    wire = None
    if ros2:  # commands to the ROS 2 base; odometry from the overhead tracker unless --ros2-odom
        ros = _ros2_wire(ros2_distro, ros2_namespace)
        wire = ros if ros2_odom else SplitWire(odom=NativeWire(Keys(prefix)), cmd_vel=ros)
    run_until_signalled(robot_node(agent_params, net, wire=wire, seed=robot_id))
    print(f"robot {robot_id}: stopped")


@app.command("operator")
def operator_cmd(
    world: str = typer.Option("testbed3", "--world", "-w", help="the world whose plan the scripted operator follows"),
    plan: Optional[str] = typer.Option(None, help="override the world's plan"),
    source: str = typer.Option("scripted", help="scripted, camera:N, video:FILE or folder:DIR"),
    eyes: str = typer.Option("label", help="for the scripted operator: label (no vision), render (rendered frames through the CNN)"),
    frames: Optional[Path] = FRAMES, weights: Optional[Path] = WEIGHTS, silhouette: str = SILHOUETTE,
    trigger: Optional[str] = TRIGGER,
    connect: Optional[list[str]] = CONNECT, listen: Optional[list[str]] = LISTEN, zenoh_config: Optional[Path] = ZCONF,
    mode: Optional[str] = MODE, prefix: str = PREFIX, delay: float = DELAY, loss: float = LOSS,
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """The gesture node: a scripted plan or a live camera, through the classifier, onto hsi/gesture."""
    from hsi.processes import operator_node, run_until_signalled

    _logging(verbose)
    _check_silhouette(silhouette)
    cfg = _with_trigger(load_world(world, plan=plan), trigger)
    parse_plan(cfg.plan)
    net = _net(connect, listen, zenoh_config, mode, prefix, delay, loss)
    if source == "scripted":
        the_eyes = _make_eyes("frames" if frames else eyes, frames, weights, cfg.operator.fps)
        run_until_signalled(operator_node(cfg, net, the_eyes))
    else:
        from hsi.processes import live_operator_node
        from hsi.vision.sources import open_source

        frames = open_source(source)  # a bad spec: one line, before any session opens
        eyes = _make_eyes("live", None, weights, frames.fps, silhouette=silhouette)
        run_until_signalled(live_operator_node(frames, eyes, net))
    print("operator: stopped")


@app.command("track")
def track_cmd(
    source: str = typer.Option(..., "--source", help="overhead camera index, video file, image or folder of frames"),
    calib: Path = typer.Option(..., "--calib", help="calibration file (python -m hsi.tracker calibrate; see docs/tracking.md)"),
    rate: float = typer.Option(10.0, "--rate", help="Hz of odometry published (0: as fast as frames come)"),
    max_frames: Optional[int] = typer.Option(None, "--frames", help="stop after this many frames"),
    duration: Optional[float] = typer.Option(None, "--duration", help="stop after this many seconds"),
    as_json: bool = typer.Option(False, "--json", help="print the counts as one JSON object"),
    connect: Optional[list[str]] = CONNECT, listen: Optional[list[str]] = LISTEN, zenoh_config: Optional[Path] = ZCONF,
    mode: Optional[str] = MODE, prefix: str = PREFIX,
    verbose: bool = typer.Option(False, "--verbose", "-v"),
) -> None:
    """The overhead-camera node: ArUco markers (one per robot) -> floor poses -> hsi/robot/N/odom."""
    from hsi.processes import run_until_signalled, tracker_node
    from hsi.tracker.calibration import Calibration

    _logging(verbose)
    if rate < 0:
        raise UserError("--rate must be >= 0")
    Calibration.load(calib)  # a bad file is a one-line error before any session opens
    net = _net(connect, listen, zenoh_config, mode, prefix, 0.0, 0.0)
    stats = run_until_signalled(tracker_node(source, calib, net, rate_hz=rate or None, max_frames=max_frames, duration_s=duration))
    counts = stats.as_dict() if stats is not None else {}
    print("tracker: " + ", ".join(f"{k} {v}" for k, v in counts.items()) if counts else "tracker: stopped")
    if as_json:
        print(json.dumps(counts))


@app.command("hub")
def hub_cmd(
    listen: Optional[list[str]] = LISTEN, zenoh_config: Optional[Path] = ZCONF, mode: Optional[str] = MODE,
    prefix: str = PREFIX,
) -> None:
    """A zenoh router for a real testbed (where no simulated world is the hub), until Ctrl-C."""
    from hsi.processes import hub_node, run_until_signalled

    net = _net(None, listen, zenoh_config, mode, prefix, 0.0, 0.0)
    where = "as its config file says" if net.zenoh_config and not net.listen else f"on {', '.join(net.listen or ['tcp/127.0.0.1:7447'])}"
    print(f"hub: listening {where}", flush=True)
    run_until_signalled(hub_node(net))
    print("hub: stopped")


@app.command("status")
def status_cmd(
    duration: float = typer.Option(2.0, "--duration", help="s to listen for robot states"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
    connect: Optional[list[str]] = CONNECT, zenoh_config: Optional[Path] = ZCONF, mode: Optional[str] = MODE,
    prefix: str = PREFIX,
) -> None:
    """Who is up (world, operator, robots, tracker), what each robot last said, and the gestures so far."""
    from hsi.processes import run_until_signalled, status_node

    if not 0 < duration <= 600:
        raise UserError("--duration must be in (0, 600] s")
    net = _net(connect, None, zenoh_config, mode, prefix, 0.0, 0.0)
    report = run_until_signalled(status_node(net, duration_s=duration))
    if report is None:
        return
    if as_json:
        print(json.dumps(report))
        return
    print(f"up: {', '.join(report['alive']) or 'nobody'}")
    for robot, st in sorted(report["states"].items()):
        print(f"  robot {robot}: {st['mode']}, cohesion step {st['cohesion_step']}, spacing {st['spacing']:.2f} m, "
              f"at ({st['x']:.2f}, {st['y']:.2f}) m, last cause {st['cause']}")
    print(f"gestures so far: {' '.join(report['gestures']) or '(none)'}")


def _check_silhouette(silhouette: str) -> None:
    if silhouette not in ("threshold", "background"):
        raise UserError(f"unknown silhouette method {silhouette!r}; use threshold or background")


def _with_trigger(cfg, trigger: Optional[str]):
    if trigger is None:
        return cfg
    if trigger not in ("mean", "last"):
        raise UserError(f"unknown trigger {trigger!r}; use mean or last")
    return cfg.model_copy(update={"operator": cfg.operator.model_copy(update={"trigger": trigger})})


def _make_eyes(kind: str, frames: Optional[Path], weights: Optional[Path], fps: float, seed: int = 0,
               silhouette: str = "threshold"):
    from hsi.operator.eyes import LabelEyes

    if kind == "label":
        return LabelEyes(fps)
    from hsi.vision.eyes import make_eyes

    try:
        return make_eyes(kind, frames_dir=frames, weights=weights, seed=seed, fps=fps, silhouette=silhouette)
    except (ValueError, OSError) as e:
        raise UserError(str(e).splitlines()[0]) from None


def _register_optional() -> None:
    """Commands whose modules may be absent from a partial install."""
    if importlib.util.find_spec("hsi.vision.cli") is not None:
        from hsi.vision.cli import register

        register(app)


_register_optional()
app.add_typer(importlib.import_module("hsi.security.cli").app, name="keys")


def main() -> None:
    try:
        app()
    except (UserError, ConfigError, PlanError, ConnectionError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    except ModuleNotFoundError as e:
        extra = {"torch": "vision", "rosbags": "ros2"}.get((e.name or "").split(".")[0])
        if extra is None:
            raise
        print(f"error: this needs {e.name}, in the optional '{extra}' extra: pip install -e '.[{extra}]'", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        sys.exit(130)
