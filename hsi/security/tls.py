"""The zenoh configuration of each role in the secure profile: mutual TLS on every link.

The hub listens on ``tls/`` endpoints only (a plain ``tcp/`` listener would let anyone skip
TLS), presents the hub certificate and requires every client to present one signed by the
testbed's authority; its access control (`hsi.security.acl`) grants by the client
certificate's common name. Every other process is a zenoh *client*: a peer would learn of the
other peers through the hub and link to them directly, around the hub's access control (trap 2
of the platform notes). Multicast scouting is off, as everywhere; gossip is off too, so the hub
tells nobody where anybody else is.
"""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from hsi.security.keys import KeyFileError, check

DEFAULT_SECURE_ENDPOINT = "tls/127.0.0.1:7447"


def tls_endpoints(endpoints: list[str] | None, what: str) -> list[str]:
    """``endpoints`` when every one is ``tls/...``; `KeyFileError` otherwise (one line)."""
    for e in endpoints or []:
        if not e.startswith("tls/"):
            raise KeyFileError(f"--secure needs tls/ endpoints; {what} {e!r} is not (e.g. tls/192.168.1.10:7447)")
    return list(endpoints or [])


def _base(mode: str) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("scouting/delay", "0")
    return conf


def client_config(folder: str | Path, role: str, connect: list[str]) -> zenoh.Config:
    """A client session of ``role`` that connects to the hub over mutual TLS (the role's key and
    certificate from ``folder``, checked first: `hsi.security.keys.check`)."""
    f = check(folder, role)
    conf = _base("client")
    conf.insert_json5("connect/endpoints", json.dumps(tls_endpoints(connect, "--connect")))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("transport/link/tls", json.dumps({
        "root_ca_certificate": str(f.ca.resolve()),
        "connect_private_key": str(f.key.resolve()),
        "connect_certificate": str(f.cert.resolve()),
        "enable_mtls": True,
    }))
    return conf


def hub_config(folder: str | Path, listen: list[str], acl: dict) -> dict:
    """The hub's router config as a JSON-able dict (the router runs in a child process,
    `hsi.security.hub`): TLS listeners only, client certificates required, ``acl`` enforced."""
    f = check(folder, "hub")
    return {
        "mode": "router",
        "listen": {"endpoints": tls_endpoints(listen, "--listen")},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}, "delay": 0},
        "transport": {"link": {"tls": {
            "root_ca_certificate": str(f.ca.resolve()),
            "listen_private_key": str(f.key.resolve()),
            "listen_certificate": str(f.cert.resolve()),
            "enable_mtls": True,
        }}},
        "access_control": acl,
    }
