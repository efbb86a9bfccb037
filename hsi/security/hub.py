"""The secure hub: a zenoh router enforcing the testbed's access control, whose denials are counted.

zenoh 1.10 denies silently: a denied ``put`` returns normally and nothing is delivered. Its only
report is a TRACE line per decision from ``zenoh::net::routing::interceptor::access_control``,
written by the Rust side to stdout. So `SecureHub` runs the router in a child process
(`hsi.security.router`) that reads that stream itself: `DenialCounter` parses it, counts
denials by role (the certificate common name of the offending session), and logs them at a
bounded rate; the child reports the counts to its parent a few times a second (`DenialTotals`),
so a flood of denials costs the router's process, not the hub's owner. The process that owns
the hub serves the count on ``Keys.hub_denied`` for ``hsi status`` (`serve_denials`).

The lines it reads, zenoh 1.10.2 (ANSI colours stripped)::

    ... ThreadId(09) ...access_control: ACL (ingress): caching permissions for `hsi/robot/0/cmd_vel` ...
    ... ThreadId(09) ...access_control: <zid> on Interface(lo)+CertCommonName(robot-1)+Transport(Tls)+<zid> is unauthorized to Put (ingress) on hsi/robot/0/cmd_vel
    ... (8 more lines of that permission table, one per message type)
    ... ThreadId(09) ...access_control: Using cached result: <zid> is unauthorized to Put (ingress) on hsi/robot/0/cmd_vel
    ... ThreadId(08) ...access_control: <zid> on ...CertCommonName(world)... is authorized to Declare Subscriber (ingress) on hsi/robot/*/cmd_vel

A permission table (printed when a key expression is first seen on a session) is a
description, not a decision: it is skipped. Every other "unauthorized" line is one message
denied: a message the session sent (ingress), or one the hub withheld from it (egress, e.g. the
news of a subscriber that a role which may not publish there asked about).

What never reaches the hub cannot be counted: a zenoh publisher sends only while it knows of a
matching subscriber, and the hub tells a role only of the subscribers it may publish to, so a
forbidden publication is often dropped in the offender's own session. The count is of attempts
that reached the hub; in normal operation it is zero (tested). Each decision costs the hub a formatted line on a pipe; `scripts/bench_security.py`
measures what that costs under a flood. A zenoh version that words these lines differently
fails `tests/security/test_secure_bus.py`, which counts real denials.
"""

from __future__ import annotations

import asyncio
import json
import logging
import re
import subprocess
import sys
import threading
import time
from collections import Counter, OrderedDict
from dataclasses import dataclass
from pathlib import Path

from hsi.security.acl import zenoh_acl
from hsi.security.keys import robots_in
from hsi.security.tls import hub_config
from hsi.transport.keys import Keys
from hsi.transport.ros2 import Ros2Profile

log = logging.getLogger("hsi.hub")

_ANSI = re.compile(rb"\x1b\[[0-9;]*m")
_DECISION = re.compile(
    r"ThreadId\((?P<thread>\d+)\).*?access_control: (?P<cached>Using cached result: )?(?P<zid>[0-9a-f]+)"
    r"(?: on (?P<subject>\S+))? is (?P<verdict>authorized|unauthorized) to (?P<what>.+?) "
    r"\((?P<flow>ingress|egress)\) on (?P<key>\S+)\s*$"
)
_TABLE = re.compile(r"ThreadId\((?P<thread>\d+)\).*?access_control: ACL \((?:ingress|egress)\): caching permissions for")
_CN = re.compile(r"CertCommonName\(([^)]*)\)")
_NO_SUBJECT = re.compile(r"access_control: (?P<zid>[0-9a-f]+) did not match any configured ACL subject")
TABLE_LINES = 9
"""Lines in one permission table: one per ACL message type of zenoh 1.10 (put, delete, query,
reply, declare_subscriber, declare_queryable, liveliness_token, liveliness_query,
declare_liveliness_subscriber)."""


@dataclass(frozen=True)
class Denial:
    role: str  # the offending session's certificate common name ("?" if it matched no subject)
    message: str  # zenoh's name for it: "Put", "Declare Subscriber", "Query", ...
    flow: str  # "ingress": the session sent it; "egress": the hub withheld it from the session
    key: str


class DenialCounter:
    """Counts the denials in the router's access-control trace, by role; bounded memory."""

    MAX_KINDS = 256  # distinct (role, message, flow, key) counted one by one; the rest by role only
    MAX_SESSIONS = 4096

    def __init__(self, log_every_s: float = 2.0, clock=time.monotonic) -> None:
        self.total = 0
        self.by_role: Counter[str] = Counter()
        self.kinds: Counter[Denial] = Counter()
        self.last: Denial | None = None
        self._roles: OrderedDict[str, str] = OrderedDict()  # zid -> role
        self._table_left: dict[str, int] = {}  # thread -> lines of a permission table still to skip
        self._log_every_s, self._clock = log_every_s, clock
        self._logged_at = -float("inf")
        self._unlogged = 0
        self._lock = threading.Lock()

    def feed(self, raw: bytes) -> Denial | None:
        """One line of the router's stdout; returns the denial it reports, if any."""
        if b"access_control" not in raw:
            return None
        if (i := raw.find(b"Using cached result: ")) >= 0:  # the bulk: one line per message routed
            zid, _, tail = raw[i + 21:].rstrip().partition(b" is ")
            if not tail.startswith(b"unauthorized to "):
                return None
            what_flow, _, key = tail[16:].rpartition(b" on ")
            what, _, flow = what_flow.rpartition(b" (")
            denial = Denial(self._roles.get(zid.decode("ascii", "replace"), "?"), what.decode("utf-8", "replace"),
                            flow.rstrip(b")").decode("ascii", "replace"), key.decode("utf-8", "replace")[:200])
            self._count(denial)
            return denial
        line = _ANSI.sub(b"", raw).decode("utf-8", "replace")
        if m := _TABLE.search(line):
            self._table_left[m["thread"]] = TABLE_LINES
            return None
        if m := _NO_SUBJECT.search(line):
            self._remember(m["zid"], "?")
            return None
        m = _DECISION.search(line)
        if m is None:
            return None
        if m["subject"] and (cn := _CN.search(m["subject"])):
            self._remember(m["zid"], cn.group(1))
        if not m["cached"] and self._table_left.get(m["thread"], 0) > 0:
            self._table_left[m["thread"]] -= 1
            return None
        if m["verdict"] != "unauthorized":
            return None
        denial = Denial(self._roles.get(m["zid"], "?"), m["what"], m["flow"], m["key"][:200])
        self._count(denial)
        return denial

    def _remember(self, zid: str, role: str) -> None:
        self._roles[zid] = role
        self._roles.move_to_end(zid)
        while len(self._roles) > self.MAX_SESSIONS:
            self._roles.popitem(last=False)

    def _count(self, d: Denial) -> None:
        with self._lock:
            self.total += 1
            self.by_role[d.role] += 1
            if d in self.kinds or len(self.kinds) < self.MAX_KINDS:
                self.kinds[d] += 1
            self.last = d
        now = self._clock()
        if now - self._logged_at >= self._log_every_s:
            more = f" ({self._unlogged} more since the last report)" if self._unlogged else ""
            log.warning("hub denied %s: %s (%s) on %s; %d denied so far%s", d.role, d.message, d.flow, d.key, self.total, more)
            self._logged_at, self._unlogged = now, 0
        else:
            self._unlogged += 1

    def snapshot(self) -> dict:
        """What ``hsi status`` shows: the total, per role, the most frequent kinds, the latest."""
        with self._lock:
            top = self.kinds.most_common(10)
            return {
                "total": self.total,
                "by_role": dict(self.by_role),
                "top": [{"role": d.role, "message": d.message, "flow": d.flow, "key": d.key, "count": n} for d, n in top],
                "last": None if self.last is None else self.last.__dict__.copy(),
            }


class DenialTotals:
    """The counts the router process last reported (`DenialCounter.snapshot`), in the hub's owner."""

    def __init__(self) -> None:
        self._snapshot = DenialCounter().snapshot()

    def update(self, snapshot: dict) -> None:
        self._snapshot = snapshot

    @property
    def total(self) -> int:
        return self._snapshot["total"]

    @property
    def by_role(self) -> Counter[str]:
        return Counter(self._snapshot["by_role"])

    def snapshot(self) -> dict:
        return dict(self._snapshot)


class HubError(ConnectionError):
    """The secure hub's router did not start (one-line message)."""


class SecureHub:
    """The router of a secure testbed in a child process, with its denials counted.

    ``async with SecureHub(folder, ["tls/127.0.0.1:7447"]) as hub:`` the router listens until
    the block ends. Its access control admits every fixed role and each robot whose certificate
    lies in ``folder`` (``robots`` overrides that list)."""

    def __init__(self, folder: str | Path, listen: list[str], *, keys: Keys = Keys(),
                 ros2: Ros2Profile | None = Ros2Profile(), robots: list[int] | None = None,
                 start_timeout_s: float = 20.0) -> None:
        self.folder, self.listen = Path(folder), list(listen)
        self.robots = robots_in(self.folder) if robots is None else sorted(robots)
        self.config = hub_config(self.folder, self.listen, zenoh_acl(self.robots, keys, ros2))
        self.denials = DenialTotals()
        self.zid: str | None = None
        self._start_timeout_s = start_timeout_s
        self._proc: subprocess.Popen | None = None
        self._reader: threading.Thread | None = None
        self._ready = threading.Event()
        self._failure: str | None = None

    async def start(self) -> "SecureHub":
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "hsi.security.router"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0,
        )
        self._proc.stdin.write((json.dumps(self.config) + "\n").encode())
        self._proc.stdin.flush()
        self._reader = threading.Thread(target=self._read, name="hub-acl-log", daemon=True)
        self._reader.start()
        deadline = time.monotonic() + self._start_timeout_s
        while not self._ready.is_set():
            if time.monotonic() > deadline or self._proc.poll() is not None and not self._ready.is_set():
                await asyncio.sleep(0.05)  # a FAILED line may still be on its way
                reason = self._failure or ("it exited" if self._proc.poll() is not None else f"no answer in {self._start_timeout_s:g} s")
                await self.close()
                raise HubError(f"the secure hub did not start on {', '.join(self.listen)}: {reason}")
            await asyncio.sleep(0.02)
        if self._failure is not None:
            reason = self._failure
            await self.close()
            raise HubError(f"the secure hub did not start on {', '.join(self.listen)}: {reason}")
        return self

    def _read(self) -> None:  # on the reader thread, until the child's stdout closes
        out = self._proc.stdout
        for raw in iter(out.readline, b""):
            if raw.startswith(b"READY "):
                self.zid = raw[6:].decode().strip()
                self._ready.set()
            elif raw.startswith(b"FAILED "):
                self._failure = raw[7:].decode("utf-8", "replace").strip()
                self._ready.set()
            elif raw.startswith(b"DENIALS "):
                try:
                    self.denials.update(json.loads(raw[8:]))
                except ValueError:
                    log.debug("unreadable denial report: %r", raw[:200])

    async def close(self) -> None:
        """Idempotent: stops the router (closing its stdin), at most ~5 s."""
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            proc.stdin.close()
        except OSError:
            pass
        try:
            await asyncio.to_thread(proc.wait, 5)
        except subprocess.TimeoutExpired:
            proc.kill()
            await asyncio.to_thread(proc.wait, 5)
        if self._reader is not None:
            await asyncio.to_thread(self._reader.join, 5)

    async def __aenter__(self) -> "SecureHub":
        return await self.start()

    async def __aexit__(self, *exc) -> None:
        await self.close()


def serve_denials(bus, keys: Keys, hub: SecureHub) -> None:
    """Declare the hub's presence and serve its denial count on ``keys.hub_denied`` (JSON of
    `DenialCounter.snapshot`), on the hub role's own session ``bus``."""
    bus.declare_presence(keys.alive("hub"))
    bus.serve(keys.hub_denied, lambda: json.dumps(hub.denials.snapshot()).encode())
