"""In-process transport: deterministic delivery through one hub shared by every component.

Each component opens its own `MemoryBus` on the hub (as it would open its own zenoh session),
so statistics stay per component. A message put as an object reaches a subscriber that decodes
it with its own class as that very object (frozen, so sharing is safe): no JSON on the way, the
same message as decoding its JSON would give. Anything else (bytes, other decoders) goes as JSON. Delivery is synchronous and in subscription order, which,
on a single event loop, makes a run with a fixed seed repeat exactly. Key expressions are
matched with zenoh's own ``KeyExpr.intersects`` so both transports agree on wildcards.
"""

from __future__ import annotations

import itertools
from collections import Counter, defaultdict
from functools import lru_cache

import zenoh

from hsi.messages import Message
from hsi.transport.base import Bus, Encoder


def _matches(key_expr: str, key: str) -> bool:
    """zenoh's ``KeyExpr.intersects``, asked only when ``key`` (no wildcards) begins with the
    chunks of ``key_expr`` before its first wildcard, as every key it matches does: most pairs
    differ there (a hundred thousand robots' keys against a few subscriptions)."""
    literal = _literal_prefix(key_expr)
    if literal and not _is_wild(key) and not (key == literal[:-1] or key.startswith(literal)):
        return False
    return _intersects(key_expr, key)


@lru_cache(maxsize=4096)
def _literal_prefix(key_expr: str) -> str:
    """The chunks of ``key_expr`` before its first chunk with a wildcard, each with its ``/``
    ('' when the first has one)."""
    chunks = key_expr.split("/")
    n = next((i for i, c in enumerate(chunks) if _is_wild(c)), len(chunks))
    return "".join(c + "/" for c in chunks[:n])


@lru_cache(maxsize=65536)
def _intersects(key_expr: str, key: str) -> bool:
    return zenoh.KeyExpr(key_expr).intersects(zenoh.KeyExpr(key))


def _is_wild(key_expr: str) -> bool:
    return "*" in key_expr or "$" in key_expr


def _as_json(deliver):
    """A subscriber that takes only bytes, given a message."""
    return lambda key, msg: deliver(key, msg.encode())


class MemoryHub:
    """Routes every put to the subscriptions whose key expression matches."""

    def __init__(self) -> None:
        self._exact: dict[str, list] = defaultdict(list)
        self._wild: list[tuple[str, object, str]] = []
        self._routes: dict[str, tuple[list, list]] = {}  # key -> its receivers (see _receivers)
        self._tokens: Counter[str] = Counter()
        self._watchers: list[tuple[str, object]] = []
        self._queryables: dict[str, list] = defaultdict(list)
        self._tails: dict[str, set[str]] = defaultdict(set)  # last chunk -> the served keys that end in it
        self._wild_queryables: list = []
        self._served = itertools.count()

    def bus(self) -> "MemoryBus":
        return MemoryBus(self)

    def _receivers(self, key: str) -> tuple[list, list]:
        """Who gets a put on ``key``, in subscription order (exact, then wildcards): as byte
        receivers and as message receivers. Cached per key until a subscription changes."""
        found = self._routes.get(key)
        if found is None:
            wild = _is_wild(key)
            delivers = [*self._exact.get(key, ()), *(d for key_expr, d, pre in self._wild
                                                    if (wild or key.startswith(pre) or key == pre[:-1]) and _intersects(key_expr, key))]
            found = self._routes[key] = (delivers, [getattr(d, "message", None) or _as_json(d) for d in delivers])
        return found

    def route(self, key: str, payload: bytes) -> None:
        for deliver in self._receivers(key)[0]:
            deliver(key, payload)

    def route_message(self, key: str, msg: Message) -> None:
        """`route` for a validated message: each subscriber gets the object, or its JSON."""
        for deliver in self._receivers(key)[1]:
            deliver(key, msg)

    def add(self, key_expr: str, deliver) -> callable:
        zenoh.KeyExpr(key_expr)  # raises on a malformed expression, as zenoh would
        entry = (key_expr, deliver)
        self._routes.clear()
        if _is_wild(key_expr):
            wild = (key_expr, deliver, _literal_prefix(key_expr))  # (the prefix: `_matches`' first test, inline)
            self._wild.append(wild)
            return lambda: (self._wild.remove(wild), self._routes.clear())
        self._exact[key_expr].append(deliver)
        return lambda: (self._exact[key_expr].remove(deliver), self._routes.clear())


    def declare_token(self, key: str) -> callable:
        self._tokens[key] += 1
        if self._tokens[key] == 1:
            self._notify(key, True)
        done = [False]

        def undeclare() -> None:
            if done[0]:
                return
            done[0] = True
            self._tokens[key] -= 1
            if self._tokens[key] == 0:
                del self._tokens[key]
                self._notify(key, False)

        return undeclare

    def _notify(self, key: str, alive: bool) -> None:
        for key_expr, deliver in list(self._watchers):
            if _matches(key_expr, key):
                deliver(key, alive)

    def watch_tokens(self, key_expr: str, deliver) -> callable:
        entry = (key_expr, deliver)
        self._watchers.append(entry)
        for key in list(self._tokens):
            if _matches(key_expr, key):
                deliver(key, True)
        return lambda: self._watchers.remove(entry) if entry in self._watchers else None

    def serve(self, key: str, reply) -> callable:
        entry = (next(self._served), key, reply)  # numbered: replies come in the order served
        where = self._wild_queryables if _is_wild(key) else self._queryables[key]
        where.append(entry)
        if not _is_wild(key):
            self._tails[key.rsplit("/", 1)[-1]].add(key)
        return lambda: where.remove(entry) if entry in where else None

    def query(self, key_expr: str) -> list[bytes]:
        """The replies of every queryable on a key that ``key_expr`` matches, in the order served
        (a reply function that answers None says nothing)."""
        if _is_wild(key_expr):
            tail = key_expr.rsplit("/", 1)[-1]  # (a thousand robots each serve three keys: a query
            keys = self._queryables if _is_wild(tail) else self._tails.get(tail, ())  # for one kind looks at that kind's)
            exact = [e for key in keys for e in self._queryables[key] if _matches(key_expr, key)]
        else:  # (a thousand robots each serve their state: no scan of them all per query)
            exact = list(self._queryables.get(key_expr, ()))
        found = exact + [e for e in self._wild_queryables if _matches(key_expr, e[1])]
        return [p for p in (reply() for _, _, reply in sorted(found, key=lambda e: e[0])) if p is not None]


class MemoryBus(Bus):
    def __init__(self, hub: MemoryHub | None = None) -> None:
        super().__init__()
        self.hub = hub or MemoryHub()

    def put_bytes(self, key: str, payload: bytes) -> None:
        self.stats.published += 1
        self.hub.route(key, payload)

    def put(self, key: str, msg: Message, encode: Encoder | None = None) -> None:
        if encode is not None:  # another wire's encoding (CDR): the subscribers decode it
            self.put_bytes(key, encode(msg))
            return
        self.stats.published += 1
        self.hub.route_message(key, msg)

    def _subscribe(self, key_expr: str, deliver) -> callable:
        return self.hub.add(key_expr, deliver)

    def _declare_token(self, key: str) -> callable:
        return self.hub.declare_token(key)

    def _watch_tokens(self, key_expr: str, deliver) -> callable:
        return self.hub.watch_tokens(key_expr, deliver)

    def _serve(self, key: str, reply) -> callable:
        return self.hub.serve(key, reply)

    async def _query(self, key_expr: str, timeout_s: float) -> list[bytes]:
        return self.hub.query(key_expr)
