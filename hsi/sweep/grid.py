"""A sweep's grid: the seeds, the varied parameters (``--vary NAME=V1,V2,...``) and what one run
of it is (`RunSpec`), made on the client so that a worker needs nothing but the hsi package.

| name         | values                       | what it changes                                         |
|--------------|------------------------------|---------------------------------------------------------|
| `world`      | a world name or .toml path   | the world (its own robots, plan, goal)                  |
| `robots`     | integers >= 1                | the swarm size                                          |
| `safety`     | on, off                      | every robot's safety filter                             |
| `grammar`    | a grammar name or .toml path | the gesture grammar every robot runs                    |
| `delay`      | s >= 0                       | delay added to every message received (fault injection) |
| `loss`       | fraction in [0, 1)           | messages dropped on receipt (fault injection)           |
| `perception` | central, onboard             | who sees the hand                                       |
| `faulty`     | integers >= 0                | onboard: robots with a stuck camera or a lie            |
| `trigger`    | mean, last                   | when the scripted plan's steps fire                     |
| `radio_range`| m > 0                        | onboard: how far a robot hears the others               |

A grid point is one value of every varied parameter (their Cartesian product, in the order
given); every point runs every seed. A value keeps the spelling it was given: it is the run's
column in ``runs.csv`` and the key a resumed sweep looks its rows up by.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from typing import Callable

from hsi.config import Agents, ConfigError, OnOff, Perception, TransportConfig, Trigger, WorldConfig


def parse_seeds(text: str) -> list[int]:
    """``0..99`` (inclusive), ``7``, ``1,2,5`` or a mix (``0..9,20``); raises ConfigError (one line)."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)\s*\.\.\s*(\d+)|(\d+)", part)
        if m is None:
            raise ConfigError(f"--seeds: cannot read {part!r}; use e.g. 0..99, 7 or 1,2,5")
        lo, hi = (int(m[1]), int(m[2])) if m[3] is None else (int(m[3]), int(m[3]))
        if hi < lo:
            raise ConfigError(f"--seeds: {part!r} is an empty range")
        seeds.extend(range(lo, hi + 1))
    if len(set(seeds)) != len(seeds):
        raise ConfigError("--seeds: a seed is listed twice")
    return seeds


def _number(kind: type, lo: float, hi: float | None = None, *, open_hi: bool = False, open_lo: bool = False) -> Callable[[str], object]:
    def check(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise ValueError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if value != value or value < lo or (open_lo and value == lo) or (hi is not None and (value > hi or (open_hi and value == hi))):
            bound = f"{'>' if open_lo else '>='} {lo:g}" + ("" if hi is None else f" and {'<' if open_hi else '<='} {hi:g}")
            raise ValueError(f"{text!r} must be {bound}")
        return value
    return check


def _choice(enum) -> Callable[[str], str]:
    def check(text: str) -> str:
        if text not in {e.value for e in enum}:
            raise ValueError(f"{text!r} is none of {', '.join(e.value for e in enum)}")
        return text
    return check


PARAMETERS: dict[str, Callable[[str], object]] = {
    "world": str, "robots": _number(int, 1), "safety": _choice(OnOff), "grammar": str,
    "delay": _number(float, 0.0), "loss": _number(float, 0.0, 1.0, open_hi=True), "perception": _choice(Perception),
    "faulty": _number(int, 0), "trigger": _choice(Trigger), "radio_range": _number(float, 0.0, open_lo=True),
}
"""Every parameter a sweep can vary, with the check (and conversion) of one value."""


def parse_vary(texts: list[str]) -> dict[str, tuple[str, ...]]:
    """``["robots=3,6", "safety=on,off"]`` -> ``{"robots": ("3", "6"), "safety": ("on", "off")}``,
    every value checked; `ConfigError` (one line) on an unknown name, a bad or repeated value."""
    vary: dict[str, tuple[str, ...]] = {}
    for text in texts:
        name, sep, values = text.partition("=")
        name = name.strip().replace("-", "_")
        if not sep or not name:
            raise ConfigError(f"--vary: cannot read {text!r}; use NAME=V1,V2,... (e.g. robots=3,6,12)")
        if name not in PARAMETERS:
            raise ConfigError(f"--vary: no parameter {name!r}; use one of {', '.join(PARAMETERS)}")
        if name in vary:
            raise ConfigError(f"--vary: {name} is varied twice")
        items = tuple(v.strip() for v in values.split(","))
        if not all(items):
            raise ConfigError(f"--vary {name}: an empty value in {values!r}")
        if len(set(items)) != len(items):
            raise ConfigError(f"--vary {name}: a value is listed twice")
        for v in items:
            try:
                PARAMETERS[name](v)
            except ValueError as e:
                raise ConfigError(f"--vary {name}: {e}") from None
        vary[name] = items
    return vary


def grid(vary: dict[str, tuple[str, ...]]) -> list[dict[str, str]]:
    """Every grid point (one value per varied parameter), in the order the values were given; one
    empty point when nothing varies."""
    names = list(vary)
    return [dict(zip(names, values)) for values in itertools.product(*(vary[n] for n in names))]


@dataclass(frozen=True)
class Base:
    """What every run of a sweep shares, unless a varied parameter says otherwise (the values as
    the command line gives them; None: the world's own)."""

    world: str = "testbed3"
    robots: str | None = None
    plan: str | None = None
    safety: str | None = None
    grammar: str | None = None
    delay: str = "0"
    loss: str = "0"
    perception: str | None = None
    faulty: str = "0"
    trigger: str | None = None
    radio_range: str | None = None
    agents: str = Agents.COROUTINE.value

    def at(self, point: dict[str, str]) -> dict[str, str | None]:
        """This base with ``point``'s values in place (every parameter's value as text)."""
        return {name: point.get(name, getattr(self, name)) for name in PARAMETERS}

    def as_dict(self) -> dict[str, str | None]:
        return {"plan": self.plan, "agents": self.agents, **{n: getattr(self, n) for n in PARAMETERS}}


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep, everything resolved: what a worker needs to run it (`hsi.sweep.worker`)."""

    world: WorldConfig
    seed: int
    point: tuple[tuple[str, str], ...] = ()  # the varied parameters' values, in the --vary order
    agents: str = Agents.COROUTINE.value
    delay_s: float = 0.0
    loss: float = 0.0
    faulty: int = 0

    @property
    def key(self) -> tuple[str, ...]:
        """How the run is known in ``runs.csv``: its varied values and its seed, as text."""
        return (*(v for _, v in self.point), str(self.seed))


def point_runs(base: Base, point: dict[str, str], seeds: list[int]) -> list[RunSpec]:
    """The runs of one grid point, every seed; the world loaded and every option checked once
    (`ConfigError`, one line, naming the point when something is varied)."""
    from hsi.nodes.scenario import WorldOverrides, check_agents, world_config

    v = base.at(point)
    where = "" if not point else " (at " + ", ".join(f"{k}={x}" for k, x in point.items()) + ")"
    try:
        for name, text in v.items():
            if text is not None:
                PARAMETERS[name](text)
        overrides = WorldOverrides(
            robots=None if v["robots"] is None else int(v["robots"]), plan=base.plan,
            safety=None if v["safety"] is None else OnOff(v["safety"]), grammar=v["grammar"],
            trigger=None if v["trigger"] is None else Trigger(v["trigger"]),
            perception=None if v["perception"] is None else Perception(v["perception"]),
            radio_range=None if v["radio_range"] is None else float(v["radio_range"]))
        cfg = world_config(v["world"], overrides, check_plan=True)
        delay, loss, faulty = float(v["delay"]), float(v["loss"]), int(v["faulty"])
        check_agents(Agents(base.agents), TransportConfig(kind="memory", delay_s=delay, loss=loss))
        if cfg.perception.mode == "onboard" and base.agents != Agents.COROUTINE.value:
            raise ConfigError("--perception onboard needs --agents coroutine")
        if faulty and cfg.perception.mode != "onboard":
            raise ConfigError("faulty robots need --perception onboard")
    except (ConfigError, ValueError) as e:
        raise ConfigError(f"{str(e).splitlines()[0]}{where}") from None
    items = tuple(point.items())
    return [RunSpec(world=cfg, seed=s, point=items, agents=base.agents, delay_s=delay, loss=loss, faulty=faulty) for s in seeds]
