"""The key space, under a configurable prefix (default ``hsi``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Keys:
    prefix: str = "hsi"

    @property
    def gesture(self) -> str:
        return f"{self.prefix}/gesture"

    @property
    def gesture_log(self) -> str:
        return f"{self.prefix}/gesture/log"

    def alive(self, role: str, robot: int | str | None = None) -> str:
        return f"{self.prefix}/alive/{role}" + ("" if robot is None else f"/{robot}")

    def odom(self, robot: int | str) -> str:
        return f"{self.prefix}/robot/{robot}/odom"

    def cmd_vel(self, robot: int | str) -> str:
        return f"{self.prefix}/robot/{robot}/cmd_vel"

    def state(self, robot: int | str) -> str:
        return f"{self.prefix}/robot/{robot}/state"

    def robot_of_token(self, key: str) -> int | None:
        """The robot id in a robot's liveliness token ``<prefix>/alive/robot/<id>``, or None."""
        return self.robot_of(key.replace(f"{self.prefix}/alive/", f"{self.prefix}/", 1))

    def robot_of(self, key: str) -> int | None:
        """The robot id in ``<prefix>/robot/<id>/...``, or None when the key has none."""
        parts = key[len(self.prefix) + 1 :].split("/") if key.startswith(self.prefix + "/") else []
        if len(parts) >= 2 and parts[0] == "robot" and parts[1].isdigit():
            return int(parts[1])
        return None
