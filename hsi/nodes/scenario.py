"""What a command line asks for, assembled and checked before anything starts: the world with its
overrides, the scripted operator's eyes or a live camera's, onboard perception's options, the
console's address, and the whole of an ``hsi run`` (`run_options`).

Every user error here is a `ConfigError` with a one-line message (the command line prints it and
exits 2); nothing here parses arguments or prints but the one warning it is handed a callback for.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from hsi.config import (Agents, ConfigError, OnOff, Perception, Recognizer, ScriptedEyes, Silhouette, TransportConfig, Transport,
                        Trigger, WorldConfig, load_grammar, load_world, with_grammar, with_perception, with_safety, world_path)
from hsi.config.listening import check_can_listen
from hsi.operator.plan import PlanError, parse_plan


@dataclass(frozen=True)
class WorldOverrides:
    """The command line's changes to a world file (None: the file's own)."""

    robots: int | None = None
    plan: str | None = None
    robot: str | None = None  # a robot profile, by name or path
    trigger: Trigger | None = None
    safety: OnOff | None = None
    grammar: str | None = None  # a grammar, by name or path
    perception: Perception | None = None
    radio_range: float | None = None  # m


def world_config(name: str, o: WorldOverrides = WorldOverrides(), *, check_plan: bool = False) -> WorldConfig:
    """The world ``name`` with the overrides ``o``; with ``check_plan``, its plan parsed now, so that
    a bad one is a one-line error before anything starts."""
    if o.robots is not None and o.robots < 1:
        raise ConfigError("--robots must be at least 1")
    if o.radio_range is not None and o.radio_range <= 0:
        raise ConfigError("--radio-range must be positive (metres)")
    cfg = load_world(name, robots=o.robots, plan=o.plan, robot=o.robot)
    if o.safety is not None:
        cfg = with_safety(cfg, o.safety is OnOff.ON)
    if o.grammar is not None:
        cfg = with_grammar(cfg, load_grammar(o.grammar))
    if o.trigger is not None:
        cfg = cfg.model_copy(update={"operator": cfg.operator.model_copy(update={"trigger": Trigger(o.trigger).value})})
    if check_plan:
        try:
            parse_plan(cfg.plan)
        except PlanError as e:
            if o.plan is not None:
                raise
            raise ConfigError(f"{world_path(name)}: plan: {e}") from None  # the world file's own plan
    if o.perception is not None or o.radio_range is not None:
        extra = {} if o.radio_range is None else {"radio_range_m": o.radio_range}
        mode = cfg.perception.mode if o.perception is None else Perception(o.perception).value
        cfg = with_perception(cfg, mode, **extra)
    return cfg


def console_options(address: str):
    """``HOST:PORT`` -> `hsi.console.server.ConsoleOptions`, the port tried now (a port in use is a
    one-line error here, not a traceback from inside the run)."""
    from hsi.console.server import ConsoleOptions

    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(f"console address {address!r}: use HOST:PORT, e.g. 127.0.0.1:8765")
    host = host.strip("[]")
    check_can_listen(host, int(port), "console", shown=address)
    return ConsoleOptions(host=host, port=int(port))


def announce(url: str) -> None:
    """Where a console is served, on stdout (what a user opens, and what the tests read)."""
    print(f"console: {url}", flush=True)


def one_line(e: Exception) -> ConfigError:
    return ConfigError(str(e).splitlines()[0] if str(e) else type(e).__name__)


def check_folder(frames: Path | None) -> None:
    if frames is not None and not frames.is_dir():
        raise ConfigError(f"--frames: not a folder: {frames}")


@dataclass(frozen=True)
class EyesChoice:
    """How the operator's hand is seen: the scripted hand (rendered, real ``frames``, or labels) or
    a camera's or a recording's frames (``recognizer``, ``silhouette``, ``tracking``)."""

    eyes: ScriptedEyes = ScriptedEyes.RENDER
    frames: Path | None = None  # a folder of real silhouettes for the scripted hand
    weights: Path | None = None
    silhouette: Silhouette = Silhouette.THRESHOLD
    recognizer: Recognizer | None = None
    tracking: bool = True

    @property
    def seen_as(self) -> str:
        """How the scripted hand is seen, in words (the run's operator label)."""
        return f"real frames from {self.frames}" if self.frames else "rendered frames" if self.eyes is ScriptedEyes.RENDER else "labels"


def scripted_eyes(choice: EyesChoice, fps: float, seed: int = 0):
    """The scripted operator's eyes (`hsi.vision.eyes.make_eyes`)."""
    from hsi.vision.eyes import make_eyes

    if choice.recognizer is Recognizer.LANDMARKS:
        raise ConfigError("--recognizer landmarks reads a camera or a recording (--source camera:N, video:FILE, "
                          "folder:DIR); the scripted hand is silhouettes")
    check_folder(choice.frames)
    kind = "frames" if choice.frames else ScriptedEyes(choice.eyes).value
    try:
        return make_eyes(kind, frames_dir=choice.frames, weights=choice.weights, seed=seed, fps=fps,
                         silhouette=Silhouette(choice.silhouette).value)
    except (ValueError, OSError) as e:
        raise one_line(e) from None


def label_eyes(fps: float):
    """Eyes that pass the scripted hand's labels on (no vision)."""
    return scripted_eyes(EyesChoice(eyes=ScriptedEyes.LABEL), fps)


def open_frames(spec: str):
    """A camera or a recording (`hsi.sources.open_source`); a `SourceError` (one line) before any session opens."""
    from hsi.sources import open_source
    from hsi.vision.render import HandRenderer  # (only for render:...)

    return open_source(spec, hand=HandRenderer)


def camera_eyes(frames, choice: EyesChoice):
    """The eyes for a camera or a recording (`hsi.nodes.operator.live_eyes`)."""
    from hsi.nodes.operator import live_eyes

    try:
        return live_eyes(frames, recognizer=choice.recognizer, weights=None if choice.weights is None else str(choice.weights),
                         silhouette=Silhouette(choice.silhouette).value, tracking=choice.tracking)
    except (ValueError, OSError) as e:
        frames.close()
        raise one_line(e) from None


def check_agents(agents: Agents, net: TransportConfig, *, live: bool = False) -> None:
    """`hsi.nodes.run.check_agents` (the one check of --agents), before anything is opened."""
    from hsi.nodes.run import check_agents as check

    try:
        check(Agents(agents).value, net, live=live)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def warn(message: str) -> None:
    print(f"warning: {message}", file=sys.stderr)


def run_options(cfg: WorldConfig, net: TransportConfig, *, transport: Transport, source: str, choice: EyesChoice,
                agents: Agents, faulty: int, seed: int, realtime: bool | None, video: bool, out: Path | None,
                console: str | None, foxglove: str | None = None, foxglove_insecure: bool = False,
                on_warning: Callable[[str], None] = warn):
    """The whole of an ``hsi run`` (`hsi.nodes.run.RunOptions`): ``source`` ``scripted`` (the world's
    plan, seen as ``choice`` says, or by every robot with onboard perception) or a camera or a
    recording; ``console``: the console's ``HOST:PORT``, or None for none; ``foxglove``: the live
    Foxglove server's (`foxglove_address`), or None; ``realtime`` None: real time exactly with a
    console or Foxglove. Everything checked before anything opens."""
    from hsi.nodes.run import LiveOperator, RunOptions

    net = net.model_copy(update={"kind": Transport(transport).value})
    agents = Agents(agents)
    scripted = source == "scripted"
    check_agents(agents, net, live=not scripted)
    live, label, the_eyes, onboard = None, source, None, None
    if cfg.perception.mode == "onboard":
        if not scripted or agents is not Agents.COROUTINE:
            raise ConfigError("--perception onboard gives every simulated robot its own camera: it needs the scripted operator and "
                              "--agents coroutine (a real robot: hsi robot --perception onboard --source camera:0)")
        if choice.recognizer is Recognizer.LANDMARKS:
            raise ConfigError("--perception onboard in hsi run simulates the robots' cameras (silhouettes): --recognizer landmarks "
                              "is for a real camera (hsi robot --perception onboard --source camera:0)")
        check_folder(choice.frames)
        from hsi.nodes.onboard import onboard_options

        try:
            onboard = onboard_options(cfg, frames=None if choice.frames is None else str(choice.frames),
                                      weights=None if choice.weights is None else str(choice.weights), faulty=faulty, seed=seed)
        except (ValueError, OSError) as e:
            raise one_line(e) from None
        label = onboard.label
        if faulty and 3 * faulty >= cfg.swarm.count:
            on_warning(f"{faulty} faulty robots of {cfg.swarm.count}: the agreement guarantees nothing from N/3 on "
                       f"(at most {(cfg.swarm.count - 1) // 3} here)")
    elif faulty:
        raise ConfigError("--faulty injects faulty robots into the swarm's agreement: it needs --perception onboard")
    elif not scripted:
        frames = open_frames(source)
        live = LiveOperator(frames, camera_eyes(frames, choice))
    else:
        the_eyes = scripted_eyes(choice, cfg.operator.fps, seed)
        label = f"scripted, {choice.seen_as}"
    components = ()
    live_foxglove = foxglove_component(foxglove, net, insecure=foxglove_insecure) if foxglove is not None else None
    if console is not None:
        from hsi.console.server import console_component

        components = (console_component(console_options(console), announce=announce, grammar=cfg.grammar),)
    if live_foxglove is not None:
        components += (live_foxglove,)
    watched = console is not None or foxglove is not None
    return RunOptions(
        world=cfg, transport=net, realtime=watched if realtime is None else realtime, seed=seed,
        eyes=lambda: the_eyes, operator_label=label, live=live, video=video, out=out, components=components,
        agents=agents.value, onboard=onboard,
    )


def foxglove_component(address: str, net: TransportConfig, *, insecure: bool = False):
    """The live Foxglove server's component (`hsi.foxglove.live`) on ``address`` (``HOST:PORT`` or
    ``PORT``: 127.0.0.1). Its WebSocket has no authentication: with ``--secure`` it is refused
    unless ``insecure`` (``--foxglove-insecure``) says to serve it anyway."""
    if net.secure is not None and not insecure:
        raise ConfigError("--foxglove serves the whole swarm to anyone who reaches its port, without authentication: with "
                          "--secure it starts only with --foxglove-insecure")
    from hsi.foxglove.live import foxglove_component as component, foxglove_options

    return component(foxglove_options(address), announce=lambda line: print(line, flush=True))


def operator_main(cfg: WorldConfig, net: TransportConfig, *, source: str, choice: EyesChoice):
    """The operator node's coroutine: the scripted operator (seen as ``choice`` says; only showing
    its hand with onboard perception) or the live one on a camera or a recording."""
    from hsi.nodes.operator import grammar_of, live_operator_node, operator_node

    if cfg.perception.mode == "onboard":
        if source != "scripted":
            raise ConfigError("with --perception onboard the robots see the hand: a camera belongs on each robot "
                              "(hsi robot --perception onboard --source camera:0)")
        return operator_node(cfg, net, label_eyes(cfg.operator.fps))
    if source == "scripted":
        return operator_node(cfg, net, scripted_eyes(choice, cfg.operator.fps))
    frames = open_frames(source)
    return live_operator_node(frames, camera_eyes(frames, choice), net, grammar=grammar_of(cfg))


def world_onboard(cfg: WorldConfig, frames: Path | None, seed: int):
    """``hsi world``'s onboard options (the hand it shows the robots' simulated cameras), or None
    without onboard perception."""
    if cfg.perception.mode != "onboard":
        return None
    check_folder(frames)
    from hsi.nodes.onboard import onboard_options

    return onboard_options(cfg, frames=None if frames is None else str(frames), seed=seed)
