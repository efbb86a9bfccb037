"""Loading worlds, robot profiles and a robot's own parameters from their files, and the command
line's changes to a loaded world (``with_*``). `load_world` is the one entry point of a run; every
mistake is a `ConfigError` with a one-line message."""

from __future__ import annotations

from pathlib import Path

from hsi.config.files import ConfigError, config_file, config_names, read_toml, validated
from hsi.config.models import AgentParams, RobotConfig, WorldConfig
from hsi.grammar_file import Grammar


def world_names() -> list[str]:
    return config_names("worlds")


def load_robot(name_or_path: str | Path, **overrides: object) -> RobotConfig:
    """A robot profile by name (``configs/robots/<name>.toml``) or path, with field overrides."""
    path = config_file("robots", name_or_path, "robot profile")
    return validated(RobotConfig, read_toml(path) | overrides, str(path))


def world_path(name_or_path: str | Path) -> Path:
    """The file of a world given by name (``configs/worlds/<name>.toml``) or by path."""
    return config_file("worlds", name_or_path, "world")


def load_world(
    name_or_path: str | Path, *, robots: int | None = None, plan: str | None = None, robot: str | Path | None = None
) -> WorldConfig:
    """Load a world by name (``configs/worlds/<name>.toml``) or by path.

    ``robots`` overrides the swarm size, ``plan`` the scripted operator's plan, ``robot`` the
    robot profile (a name in ``configs/robots`` or a path; the world's own overrides still apply).
    """
    path = world_path(name_or_path)
    data = read_toml(path)
    robot_table = data.pop("robot", {})
    if not isinstance(robot_table, dict):
        raise ConfigError(f"{path}: robot: expected a table")
    robot_table = dict(robot_table)
    profile = robot_table.pop("profile", "burger")
    if not isinstance(profile, str):
        raise ConfigError(f"{path}: robot.profile: expected a profile name or a .toml path, got {profile!r}")
    try:
        base = load_robot(robot if robot is not None else profile)
    except ConfigError as e:
        if robot is not None or str(e).startswith(str(Path(profile))):
            raise  # a --robot of the command line, or the profile file's own error: as it is
        raise ConfigError(f"{path}: robot.profile: {e}") from None
    data["robot"] = validated(RobotConfig, base.model_dump() | robot_table, str(path), "robot.")  # (the world's own overrides: their errors are this file's)
    if robots is not None:
        if not isinstance(data.setdefault("swarm", {}), dict):
            raise ConfigError(f"{path}: swarm: expected a table")
        data["swarm"]["count"] = robots
    if plan is not None:
        data["plan"] = plan
    return validated(WorldConfig, data, str(path))


def load_agent_params(world: WorldConfig, robot: int, params_file: str | Path | None = None) -> AgentParams:
    """A robot's parameters from its world, overridden by a per-robot TOML file (any
    `AgentParams` field at the top level; a ``[controller]`` table overrides the robot profile)."""
    params = AgentParams.from_world(world, robot)
    if params_file is None:
        return params
    path = Path(params_file)
    data = read_toml(path)
    controller = data.pop("controller", {})
    if not isinstance(controller, dict):
        raise ConfigError(f"{path}: controller: expected a table")
    merged = params.model_dump() | data
    merged["controller"] = params.controller.model_dump() | controller
    merged["robot"] = robot
    return validated(AgentParams, merged, str(path))


def with_perception(cfg: WorldConfig, mode: str, **fields: object) -> WorldConfig:
    """``cfg`` with ``--perception`` ``mode`` (and any `PerceptionConfig` field overridden)."""
    return cfg.model_copy(update={"perception": cfg.perception.model_copy(update={"mode": mode, **fields})})


def with_grammar(cfg: WorldConfig, grammar: Grammar) -> WorldConfig:
    """``cfg`` with every robot running ``grammar`` (``--grammar``)."""
    return cfg.model_copy(update={"grammar": grammar})


def with_safety(cfg: WorldConfig, on: bool) -> WorldConfig:
    """``cfg`` with its robots' safety filter on or off (``--safety``)."""
    robot = cfg.robot.model_copy(update={"safety": cfg.robot.safety.model_copy(update={"enabled": on})})
    return cfg.model_copy(update={"robot": robot})
