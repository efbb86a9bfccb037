"""Typed configuration, loaded from TOML with clear errors.

| module     | holds                                                                              |
|------------|------------------------------------------------------------------------------------|
| `models`   | one frozen pydantic model per component (world, robot, swarm, perception, transport, a robot's own parameters), units in every field |
| `files`    | where config files live, the one resolver of "a name in configs/<kind>/ or a path", reading TOML, the one validate-then-check |
| `grammars` | gesture grammars by name or path                                                   |
| `loaders`  | worlds, robot profiles and a robot's parameters from their files; a world's overrides (``with_*``) |
| `geometry` | the geometry the models share (rows ahead of the back row, the widest spacing)     |
| `choices`  | the command line's choices as str enums                                            |

Worlds live in ``configs/worlds/<name>.toml`` and robot profiles in ``configs/robots/<name>.toml``
(the paper's "parameter files"). `load_world` is the one entry point of a run; it raises
`ConfigError` with a one-line message for anything wrong. Every name below is importable from
``hsi.config`` itself.
"""

from hsi.config.choices import Agents, OnOff, Perception, Recognizer, ScriptedEyes, Silhouette, Transport, Trigger
from hsi.config.files import CONFIG_DIR, REPO_ROOT, ConfigError, bad_number, config_file, config_names, read_toml, validated
from hsi.config.geometry import max_spacing
from hsi.config.grammars import grammar_path, load_grammar
from hsi.config.loaders import (load_agent_params, load_robot, load_world, with_grammar, with_perception, with_safety, world_names,
                                world_path)
from hsi.config.models import (AgentParams, Arena, Block, Box, Frozen, GoalRegion, LidarConfig, Operator, OperatorPlace,
                               PerceptionConfig, RobotConfig, Ros2Config, SafetyConfig, Swarm, TransportConfig, Wall, WorldConfig)

__all__ = [
    "AgentParams", "Agents", "Arena", "Block", "Box", "CONFIG_DIR", "ConfigError", "Frozen", "GoalRegion", "LidarConfig", "OnOff",
    "Operator", "OperatorPlace", "Perception", "PerceptionConfig", "REPO_ROOT", "Recognizer", "RobotConfig", "Ros2Config", "SafetyConfig",
    "ScriptedEyes", "Silhouette", "Swarm", "Transport", "TransportConfig", "Trigger", "Wall", "WorldConfig", "bad_number",
    "config_file", "config_names", "grammar_path", "load_agent_params", "load_grammar", "load_robot", "load_world", "max_spacing",
    "read_toml", "validated", "with_grammar", "with_perception", "with_safety", "world_names", "world_path",
]
