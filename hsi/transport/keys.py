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

    @property
    def world_status(self) -> str:
        return f"{self.prefix}/world/status"

    @property
    def world_config(self) -> str:
        """Queryable: the world's config (arena, walls, goal, robot radius) as JSON."""
        return f"{self.prefix}/world/config"

    @property
    def operator_eyes(self) -> str:
        return f"{self.prefix}/operator/eyes"

    @property
    def operator_frame(self) -> str:
        """JPEG bytes (frame | silhouette side by side), only while a console is up."""
        return f"{self.prefix}/operator/frame"

    @property
    def estop(self) -> str:
        """An emergency stop: any valid message here acts as ``Palm`` on every robot (the
        console's only publication in the secure profile: this key can mean nothing but stop)."""
        return f"{self.prefix}/estop"

    @property
    def hub_denied(self) -> str:
        """The secure hub's count of access-control denials (a queryable, for ``hsi status``)."""
        return f"{self.prefix}/hub/denied"

    @property
    def odom_batch(self) -> str:
        """`OdomBatch`: every robot's odometry at one tick (the vectorised agent kernel's wire)."""
        return f"{self.prefix}/swarm/odom"

    @property
    def cmd_vel_batch(self) -> str:
        """`CmdVelBatch`: the vectorised agent kernel's commands for every robot it runs."""
        return f"{self.prefix}/swarm/cmd_vel"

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
        # ASCII digits only ("²".isdigit() is true) and at most 6 of them: any key is UTF-8 on the wire
        if len(parts) >= 2 and parts[0] == "robot" and parts[1].isascii() and parts[1].isdigit() and len(parts[1]) <= 6:
            return int(parts[1])
        return None
