"""The swarm's robots as `foxglove.SceneUpdate` bytes, encoded with numpy: the same message as
`hsi.foxglove.scene.robot_entities` built with the SDK's objects (`tests/test_foxglove.py`
decodes both and finds them equal), 20-30x faster for big swarms, where building ten Python
objects per robot per scene would cost a 10 000-robot recording 46 ms a tick.

Protobuf's wire format (https://protobuf.dev/programming-guides/encoding/): a field is a tag
``field << 3 | wire type`` (a varint), then a double as 8 little-endian bytes (type 1) or a
message as a varint length and its bytes (type 2). Writing every double, zeros too (a decoder
reads an explicit zero as the default; only the zeros that never change are left out), makes
every robot's entity the same length but for its id: one template row per id length, tiled, and the poses, headings and colours written into it
column by column. Field numbers are Foxglove's schemas' (``foxglove/SceneEntity.proto`` and the
primitives'; the SDK's `get_schema()` carries them).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

from hsi.foxglove import scene as fx


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b, n = n & 0x7F, n >> 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


@dataclass
class Blob:
    """Bytes with named 8-byte slots (doubles) or runs (an id's digits) at known offsets."""

    data: bytes = b""
    slots: dict[str, int] = field(default_factory=dict)

    def __add__(self, other: "Blob") -> "Blob":
        shift = len(self.data)
        return Blob(self.data + other.data, self.slots | {k: v + shift for k, v in other.slots.items()})

    def nest(self, number: int) -> "Blob":
        """This blob as field ``number`` (a message) of an outer one."""
        head = _varint(number << 3 | 2) + _varint(len(self.data))
        return Blob(head + self.data, {k: v + len(head) for k, v in self.slots.items()})


def f64(number: int, value: float = 0.0, slot: str | None = None) -> Blob:
    head = _varint(number << 3 | 1)
    return Blob(head + struct.pack("<d", value), {} if slot is None else {slot: len(head)})


def text(number: int, s: str) -> Blob:
    return Blob(s.encode()).nest(number)


def vec3(prefix: str, x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Blob:
    return f64(1, x, prefix + "x") + f64(2, y, prefix + "y") + f64(3, z, prefix + "z")


def quat(prefix: str, *, turned: bool) -> Blob:
    """A rotation about z: its z and w slots when ``turned``, else the identity (w alone; x and y
    are always 0, left out as the SDK leaves them out)."""
    return (f64(3, 0.0, prefix + "z") if turned else Blob()) + f64(4, 1.0, prefix + "w")


def color(prefix: str, rgba: tuple[float, float, float, float]) -> Blob:
    return f64(1, rgba[0], prefix + "r") + f64(2, rgba[1], prefix + "g") + f64(3, rgba[2], prefix + "b") + f64(4, rgba[3], prefix + "a")


def pose(prefix: str, z: float, *, turned: bool = False) -> Blob:
    return vec3(prefix + "p", z=z).nest(1) + quat(prefix + "q", turned=turned).nest(2)


def _timestamp(t: float) -> Blob:
    ns = max(0, int(round(t * 1e9)))
    body = b""
    if ns // 1_000_000_000:
        body += _varint(1 << 3) + _varint(ns // 1_000_000_000)
    if ns % 1_000_000_000:
        body += _varint(2 << 3) + _varint(ns % 1_000_000_000)
    return Blob(body).nest(1)


BODY_RGBA, DONE_RGBA, HEADING_RGBA, PLACE_RGBA = (fx.RGBA[k] for k in ("body", "done", "heading", "place"))


def _robot_template(t: float, digits: int, r: float) -> Blob:
    """One robot's entity (`scene.robot_entities`, without its text), as field 2 of a SceneUpdate."""
    arrow = (pose("a", 0.11, turned=True).nest(1) + f64(2, 1.2 * r) + f64(3, 0.25 * r) + f64(4, 0.5 * r) + f64(5, 0.6 * r)
             + color("ac", HEADING_RGBA).nest(6))
    cylinder = (pose("c", 0.05).nest(1) + vec3("cs", 2 * r, 2 * r, 0.1).nest(2) + f64(3, 1.0) + f64(4, 1.0)
                + color("cc", BODY_RGBA).nest(5))
    head = _varint(3 << 3 | 2) + _varint(len("robot/") + digits) + b"robot/"
    ident = Blob(head + b"0" * digits, {"id": len(head)})
    entity = _timestamp(t) + text(2, fx.WORLD) + ident + arrow.nest(7) + cylinder.nest(10)
    return entity.nest(2)


def _put(rows: np.ndarray, offset: int, values: np.ndarray) -> None:
    rows[:, offset:offset + 8] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8).reshape(-1, 8)


def robots(t: float, ids: np.ndarray, xy: np.ndarray, theta: np.ndarray, radius: float, done: np.ndarray) -> bytes:
    """The SceneUpdate entities (field 2 each, concatenated) of robots ``ids`` at ``xy`` (N, 2) with
    headings ``theta`` (rad), ``done`` ones green: `scene.robot_entities` without text."""
    r = max(radius, 0.01)
    out = []
    digits = np.where(ids > 0, np.floor(np.log10(np.maximum(ids, 1))).astype(int) + 1, 1)
    for d in np.unique(digits):
        pick = digits == d
        tpl = _robot_template(t, int(d), r)
        rows = np.tile(np.frombuffer(tpl.data, np.uint8), (int(pick.sum()), 1))
        x, y, th = xy[pick, 0], xy[pick, 1], theta[pick]
        for p in ("cp", "ap"):
            _put(rows, tpl.slots[p + "x"], x)
            _put(rows, tpl.slots[p + "y"], y)
        _put(rows, tpl.slots["aqz"], np.sin(0.5 * th))
        _put(rows, tpl.slots["aqw"], np.cos(0.5 * th))
        green = done[pick]
        for k, name in enumerate("rgba"):
            _put(rows, tpl.slots["cc" + name], np.where(green, DONE_RGBA[k], BODY_RGBA[k]))
        n = ids[pick]
        for k in range(int(d)):
            rows[:, tpl.slots["id"] + k] = (n // 10 ** (int(d) - 1 - k)) % 10 + 48
        out.append(rows.tobytes())
    return b"".join(out)


def places(t: float, xy: np.ndarray, radius: float) -> bytes:
    """The ``places`` entity (one small sphere per planned place), as field 2 of a SceneUpdate."""
    r = max(radius, 0.01)
    sphere = (pose("s", 0.02).nest(1) + vec3("ss", 0.5 * r, 0.5 * r, 0.5 * r).nest(2) + color("sc", PLACE_RGBA).nest(3)).nest(9)
    rows = np.tile(np.frombuffer(sphere.data, np.uint8), (len(xy), 1))
    _put(rows, sphere.slots["spx"], xy[:, 0])
    _put(rows, sphere.slots["spy"], xy[:, 1])
    body = (_timestamp(t) + text(2, fx.WORLD) + text(3, "places")).data + rows.tobytes()
    return Blob(body).nest(2).data


def entity(message) -> bytes:
    """An SDK `SceneEntity` as field 2 of a SceneUpdate."""
    return Blob(message.encode()).nest(2).data


@dataclass(frozen=True)
class Encoded:
    """A message already encoded, with its schema's class (what `log` and the recorder need)."""

    kind: type
    data: bytes

    def encode(self) -> bytes:
        return self.data

    def get_schema(self):
        return self.kind.get_schema()


def scene_update(t: float, ids: np.ndarray, arr: np.ndarray, radius: float, *, reached: list[bool] | None,
                 places_xy: dict[int, tuple[float, float]], world: list | None = None, labels: int = fx.LABELS) -> Encoded:
    """The whole scene: ``world`` (SDK entities, the arena's), robots ``ids`` at ``arr`` (rows of
    x, y, theta): the first ``labels`` with their ids as text (SDK objects), the rest encoded here;
    and the planned places."""
    from foxglove.messages import SceneUpdate

    parts = [entity(e) for e in world or []]
    if len(ids):
        done = np.zeros(len(ids), bool)
        if reached:
            known = ids < len(reached)
            done[known] = np.asarray(reached, bool)[ids[known]]
        small = ids < labels
        if small.any():
            labelled = {int(i): tuple(map(float, p)) for i, p in zip(ids[small], arr[small])}
            parts += [entity(e) for e in fx.robot_entities(t, labelled, radius, reached=reached, labels=labels)]
        if (~small).any():
            parts.append(robots(t, ids[~small], arr[~small, :2], arr[~small, 2], radius, done[~small]))
    if places_xy:
        parts.append(places(t, np.array(list(places_xy.values()), dtype=float).reshape(-1, 2), radius))
    return Encoded(SceneUpdate, b"".join(parts))

