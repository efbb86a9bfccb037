"""Whether a server of ours can listen where it was told, asked before the run starts, so that a
port in use is a one-line `ConfigError` and not a traceback from inside the run (the console,
the Foxglove server)."""

from __future__ import annotations

import socket

from hsi.config.files import ConfigError


def check_can_listen(host: str, port: int, what: str, shown: str | None = None) -> None:
    """Bind ``(host, port)`` for a moment; ``"{what}: cannot listen on {shown}: why"`` when it
    cannot (``shown``: the address as the user wrote it, default ``host:port``)."""
    try:
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((host, port))
    except OSError as e:
        raise ConfigError(f"{what}: cannot listen on {shown or f'{host}:{port}'}: {e.strerror or e}") from None
