"""``hsi keys``: make a testbed's certificate authority and its roles' keys (`hsi.security.keys`).

Parses arguments and calls `hsi.security.keys`; prints file names and roles, never a key.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

app = typer.Typer(help="Make a testbed's certificate authority and one key per role (for --secure).",
                  no_args_is_help=True, pretty_exceptions_enable=False, add_completion=False)

HUB_ADDRESS = typer.Option(None, "--hub-address", help="an IP address or DNS name the hub is reached at (repeatable; 127.0.0.1 always)")
DAYS = typer.Option(730, "--days", help="days a role's certificate stays valid")


@app.command("init")
def init_cmd(
    folder: Path = typer.Argument(..., help="the testbed's key folder (created, mode 0700)"),
    robots: int = typer.Option(3, "--robots", help="make robot-0 .. robot-<N-1>"),
    hub_address: Optional[list[str]] = HUB_ADDRESS,
    days: int = DAYS,
    force: bool = typer.Option(False, "--force", help="replace an existing authority and every key"),
) -> None:
    """A new certificate authority and a key and certificate for every role: hub, operator,
    world, tracker, console, status and robot-0 .. robot-<N-1>."""
    from hsi.security import keys

    roles = keys.init(folder, robots=robots, hub_addresses=hub_address or [], days=days, force=force)
    print(f"keys: made an authority and {len(roles)} roles in {folder}: {', '.join(roles)}")
    print(f"  each machine needs {folder}/ca.crt and its own <role>.crt and <role>.key; keep {folder}/ca.key here")


@app.command("add")
def add_cmd(
    folder: Path = typer.Argument(..., help="a key folder made by hsi keys init"),
    role: str = typer.Argument(..., help="hub, operator, world, tracker, console, status or robot-<id>"),
    replace: bool = typer.Option(False, "--replace", help="replace the role's key (a rotation)"),
    hub_address: Optional[list[str]] = HUB_ADDRESS,
    days: int = DAYS,
) -> None:
    """A key and certificate for one more role (robot-7), or a new one for a role (--replace)."""
    from hsi.security import keys

    f = keys.add(folder, role, hub_addresses=hub_address or [], days=days, replace=replace)
    print(f"keys: {'replaced' if replace else 'made'} {f.cert} and {f.key} (mode 0600)")
    if keys.robot_of_role(role) is not None:
        print("  restart the hub so that its access control admits it")


@app.command("list")
def list_cmd(folder: Path = typer.Argument(..., help="a key folder")) -> None:
    """The roles in a key folder, each certificate's validity, and the robots the hub would admit."""
    from hsi.security import keys

    ca = keys.load_cert(folder / f"{keys.CA}.crt")
    for path in sorted(folder.glob("*.crt")):
        if path.stem == keys.CA:
            continue
        cert = keys.load_cert(path)
        ok = "signed by this authority" if keys.signed_by(cert, ca) else "NOT signed by this authority"
        print(f"{path.stem}: CN {keys.common_name(cert)}, valid to {cert.not_valid_after_utc:%Y-%m-%d}, {ok}")
    print(f"robots the hub admits: {', '.join(map(str, keys.robots_in(folder))) or 'none'}")
