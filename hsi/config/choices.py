"""The command line's choices, as str enums that typer checks. Here, not in the packages that act on
them, so that the command line can offer a choice without importing its package (the vision side
for ``--recognizer``). The models keep their ``Literal`` fields, which these values equal
(``Perception.ONBOARD == "onboard"``)."""

from __future__ import annotations

from enum import Enum


class Recognizer(str, Enum):
    """What reads a camera's frames (``--recognizer``; `hsi.vision.recognizer`): the paper's CNN on
    black-and-white silhouettes, or hand landmarks on colour frames of an ordinary room. Here, not
    in the vision package, so that the command line can offer the choice without importing it."""

    SILHOUETTE = "silhouette"
    LANDMARKS = "landmarks"


class Transport(str, Enum):
    """``hsi run --transport``: in-process and deterministic, or zenoh sessions on loopback."""

    MEMORY = "memory"
    ZENOH = "zenoh"


class ScriptedEyes(str, Enum):
    """``--eyes``: how the scripted operator's hand is seen: rendered frames through the
    classifier, or its labels as they are (no vision)."""

    RENDER = "render"
    LABEL = "label"


class Silhouette(str, Enum):
    """``--silhouette``: for a camera, the paper's threshold (black background) or the subtraction
    of the empty scene (learnt from the first 30 frames)."""

    THRESHOLD = "threshold"
    BACKGROUND = "background"


class Perception(str, Enum):
    """``--perception``: the operator's one camera decides (``central``, the paper's) or every robot
    sees the hand and the swarm agrees (``onboard``); `PerceptionConfig.mode`."""

    CENTRAL = "central"
    ONBOARD = "onboard"


class OnOff(str, Enum):
    """``--safety on|off``."""

    ON = "on"
    OFF = "off"


class Trigger(str, Enum):
    """``--trigger``: plan steps fire on the swarm's mean progress or the last robot's; `Operator.trigger`."""

    MEAN = "mean"
    LAST = "last"


class Agents(str, Enum):
    """``--agents``: one coroutine per robot (as deployed) or every robot in one vectorised kernel."""

    COROUTINE = "coroutine"
    VECTOR = "vector"
