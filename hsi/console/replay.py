"""``hsi replay FILE``: a recording played back into the console, with pause, speed and seek.

`Player` is the pure core: a position in a list of `Recorded` messages, advanced by wall time
times the speed; `replay_into` is the coroutine that feeds what comes due into a `Console`.
"""

from __future__ import annotations

import asyncio
import bisect
import time

from hsi.console.recording import Recorded, decode
from hsi.console.server import Console
from hsi.console.state import SwarmView
from hsi.messages import CameraFrame


class Player:
    """Where a replay is: recording time ``t`` (s, the run's clock), ``speed``, ``paused``."""

    def __init__(self, records: list[Recorded], *, speed: float = 1.0) -> None:
        if speed <= 0:
            raise ValueError(f"speed must be positive, got {speed}")
        self.records = records
        self._times = [r.t for r in records]
        self.start = records[0].t if records else 0.0
        self.end = records[-1].t if records else 0.0
        self.t = self.start
        self.speed = speed
        self.paused = False
        self._i = 0  # records before this index have been played

    @property
    def done(self) -> bool:
        return self._i >= len(self.records)

    def advance(self, wall_s: float) -> list[Recorded]:
        """Play ``wall_s`` seconds of wall time: the records that came due, in order."""
        if self.paused or self.done:
            return []
        self.t = min(self.end, self.t + wall_s * self.speed)
        j = bisect.bisect_right(self._times, self.t, lo=self._i)
        out, self._i = self.records[self._i:j], j
        return out

    def seek(self, t: float) -> list[Recorded]:
        """Jump to recording time ``t`` (clamped): returns every record up to it, to rebuild the picture from."""
        self.t = min(self.end, max(self.start, t))
        self._i = bisect.bisect_right(self._times, self.t)
        return self.records[:self._i]

    def control(self, cmd: dict) -> bool:
        """A command from the page: pause, play, speed (value > 0) or seek (t). True when it seeks."""
        kind = cmd.get("type")
        if kind == "pause":
            self.paused = True
        elif kind == "play":
            self.paused = False
        elif kind == "speed":
            try:
                speed = float(cmd.get("value"))
            except (TypeError, ValueError):
                return False
            if 0 < speed <= 1000:
                self.speed = speed
        elif kind == "seek":
            try:
                float(cmd.get("t"))
            except (TypeError, ValueError):
                return False
            return True
        return False

    def position(self) -> dict:
        return {"t": round(self.t, 3), "start": round(self.start, 3), "end": round(self.end, 3), "speed": self.speed,
                "paused": self.paused, "done": self.done}


def _is_frame(console: Console, r: Recorded) -> str | None:
    """``"frame"`` (the operator's), ``"camera"`` (a robot's) or None."""
    kind = console.keys.kind(r.topic.removeprefix("/"))
    return kind.name if kind is not None and kind.name in ("frame", "camera") else None


def feed(console: Console, records: list[Recorded], *, frames: bool = True) -> None:
    """Records into the console's view (frames, the operator's and the robots' cameras, only when
    ``frames``: a seek keeps just the last of each)."""
    for r in records:
        if not frames and _is_frame(console, r) is not None:
            continue  # (not even decoded)
        item = decode(r, console.keys)
        if item is None:
            continue
        key, msg = item
        if key == "frame":
            console.set_frame(msg)
        elif key == "map":
            console.view.map = msg
        elif isinstance(msg, CameraFrame):
            if console.keys.robot_of(key) == msg.robot:
                console.set_camera(msg.robot, msg)
        else:
            console.view.feed(key, msg)


async def replay_into(console: Console, player: Player, *, tick_s: float = 0.05) -> None:
    """Plays ``player`` into ``console`` until cancelled (at the end it waits for a seek)."""
    seek_to: list[float] = []

    def control(cmd: dict) -> None:
        if player.control(cmd):
            seek_to.append(float(cmd["t"]))

    console.on_control = control
    console.extra = player.position
    last = time.monotonic()
    while True:
        await asyncio.sleep(tick_s)
        now = time.monotonic()
        elapsed, last = now - last, now
        if seek_to:
            t = seek_to.pop()
            seek_to.clear()
            before = console.view.map
            console.view = SwarmView(console.keys)
            console.view.map = before
            console.cameras.clear()  # (frames of the time left behind)
            played = player.seek(t)
            feed(console, played, frames=False)
            last: dict[str, Recorded] = {}  # the newest operator frame, and each robot camera's
            for r in played:
                if _is_frame(console, r) is not None:
                    last[r.topic] = r
            feed(console, sorted(last.values(), key=lambda r: r.t))
            continue
        feed(console, player.advance(elapsed))
