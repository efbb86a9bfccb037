"""Opening the secure profile's sessions: what `hsi.nodes.common` opens instead of
`hsi.transport.session`'s plain buses when ``--secure``.

A process that is the hub (``hsi hub``, ``hsi world``) starts `SecureHub` (the router, in a child
process) and, on the hub role's own session, serves the denial count; the process's own
component then connects to it like any other client, with its own role's certificate (the
world's odometry is access-controlled like the tracker's). A client that cannot connect learns
why from a quick TLS handshake of its own (`diagnose`): a hub that is not up yet is waited for,
a hub that refuses this certificate (another testbed's authority) is a one-line error at once.
"""

from __future__ import annotations

import asyncio
import logging
import socket
import ssl
import time
from pathlib import Path

from hsi.security.hub import SecureHub, serve_denials
from hsi.security.keys import check
from hsi.security.tls import DEFAULT_SECURE_ENDPOINT, client_config
from hsi.transport.base import Bus
from hsi.transport.keys import Keys
from hsi.transport.zenoh_bus import ZenohBus, free_port

log = logging.getLogger("hsi.security")


class HubOwningBus(ZenohBus):
    """A role's session in the process that runs the hub: closing it stops the hub too."""

    def __init__(self, conf, hub: SecureHub, hub_bus: Bus) -> None:
        super().__init__(conf)
        self.hub, self._hub_bus = hub, hub_bus

    async def _close(self) -> None:
        try:
            await super()._close()
        finally:
            await self._hub_bus.close()
            await self.hub.close()


def _host_port(endpoint: str) -> tuple[str, int]:
    address = endpoint.split("/", 1)[1].split("#")[0]
    host, _, port = address.rpartition(":")
    return host.strip("[]"), int(port)


def local_endpoints(listen: list[str]) -> list[str]:
    """Where this machine's own sessions reach a hub that listens on ``listen`` (an unspecified
    address, ``0.0.0.0`` or ``[::]``, is reached on 127.0.0.1, which the hub's certificate names)."""
    out = []
    for e in listen:
        host, port = _host_port(e)
        out.append(f"tls/127.0.0.1:{port}" if host in ("0.0.0.0", "::") else e)
    return out


async def start_hub(folder: Path, listen: list[str], keys: Keys, *, robots: list[int] | None = None) -> tuple[SecureHub, ZenohBus]:
    """The hub and its own session (serving the denial count, holding the hub's token)."""
    hub = await SecureHub(folder, listen, keys=keys, robots=robots).start()
    try:
        hub_bus = ZenohBus(client_config(folder, "hub", local_endpoints(listen)))
    except BaseException:
        await hub.close()
        raise
    serve_denials(hub_bus, keys, hub)
    return hub, hub_bus


def diagnose(folder: Path, role: str, endpoint: str, timeout_s: float = 2.0) -> str | None:
    """Why a TLS connection of ``role`` to ``endpoint`` fails, when the hub is there to say so;
    None when nothing listens (yet) or the handshake succeeds."""
    f = check(folder, role)
    try:
        host, port = _host_port(endpoint)
        ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
        ctx.load_verify_locations(f.ca)
        ctx.load_cert_chain(f.cert, f.key)
        with socket.create_connection((host, port), timeout=timeout_s) as raw:
            with ctx.wrap_socket(raw, server_hostname=host) as tls:
                tls.settimeout(timeout_s / 2)
                try:
                    if tls.recv(1) == b"":
                        return "the hub closed the TLS connection: it does not accept this certificate"
                except (socket.timeout, TimeoutError):
                    return None  # accepted: the hub waits for zenoh to speak
    except ssl.SSLCertVerificationError as e:
        return f"the hub's certificate does not verify against {f.ca} ({e.verify_message}): another testbed's hub, or --hub-address missing"
    except ssl.SSLError as e:
        return f"the hub refused this certificate ({e.reason or e}): is {f.cert} signed by the hub's authority?"
    except (OSError, ValueError):
        return None  # nothing listens there (yet), or no address to probe
    return None


async def open_client(folder: Path, role: str, connect: list[str], *, wait_s: float) -> ZenohBus:
    """``role``'s client session to the hub at ``connect``, waiting at most ``wait_s`` for a hub
    that is not up yet; a hub that refuses this certificate is a `ConnectionError` at once."""
    conf = client_config(folder, role, connect)  # checks the files first: a one-line KeyFileError
    deadline = time.monotonic() + wait_s
    while True:
        try:
            return ZenohBus(conf)
        except ConnectionError as e:
            for endpoint in connect:
                if (reason := await asyncio.to_thread(diagnose, folder, role, endpoint)) is not None:
                    raise ConnectionError(f"{endpoint}: {reason}") from None
            if time.monotonic() >= deadline:
                raise ConnectionError(f"{e} (gave up after {wait_s:g} s; is the secure hub running?)") from None
            await asyncio.sleep(0.5)


async def open_secure_node_bus(folder: Path, keys: Keys, *, role: str, hub: bool, listen: list[str] | None,
                               connect: list[str] | None, wait_s: float) -> Bus:
    """This process's session in the secure profile (see the module's docstring). A hub process
    given ``connect`` and no ``listen`` (``hsi world --connect tls/HUB``) is a client of that hub."""
    if not hub or (connect and not listen):
        return await open_client(folder, role, connect or [DEFAULT_SECURE_ENDPOINT], wait_s=wait_s)
    listen = listen or [DEFAULT_SECURE_ENDPOINT]
    the_hub, hub_bus = await start_hub(folder, listen, keys)
    try:
        if role == "hub":
            return hub_bus
        hub_bus.declare_presence(keys.alive("hub"))
        return HubOwningBus(client_config(folder, role, local_endpoints(listen)), the_hub, hub_bus)
    except BaseException:
        await hub_bus.close()
        await the_hub.close()
        raise


class SecureNetwork:
    """``hsi run --secure``: the hub on an ephemeral loopback port, every component on its own
    session with its own role's certificate. ``network(role)`` opens one; closing the network
    closes them all, the hub last."""

    def __init__(self, folder: Path, keys: Keys) -> None:
        self.folder, self.keys = Path(folder), keys
        self.endpoint = f"tls/127.0.0.1:{free_port()}"
        self.hub: SecureHub | None = None
        self._hub_bus: Bus | None = None
        self._buses: list[Bus] = []

    async def __aenter__(self) -> "SecureNetwork":
        self.hub, self._hub_bus = await start_hub(self.folder, [self.endpoint], self.keys)
        self._hub_bus.declare_presence(self.keys.alive("hub"))
        return self

    def __call__(self, role: str | None = None) -> Bus:
        if role is None:
            raise ValueError("a secure network opens a session for a role")
        self._buses.append(ZenohBus(client_config(self.folder, role, [self.endpoint])))
        return self._buses[-1]

    async def __aexit__(self, *exc) -> None:
        for bus in reversed(self._buses):
            await bus.close()
        if self._hub_bus is not None:
            await self._hub_bus.close()
        if self.hub is not None:
            await self.hub.close()
