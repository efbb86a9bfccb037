"""Fixtures shared by every test folder: the buses of one network, the secure profile's keys,
whole runs that several tests judge (made once)."""

import asyncio
import contextlib
import copy
from pathlib import Path

import pytest

from hsi.config import TransportConfig, load_world, with_safety
from hsi.nodes.run import RunOptions, run
from hsi.transport import local_network
from tests.processes import hsi


@pytest.fixture(params=["memory", "zenoh"])
def network(request):
    """A factory of buses on one network: a memory hub, or a zenoh router on 127.0.0.1."""

    @contextlib.asynccontextmanager
    async def make():
        async with local_network(TransportConfig(kind=request.param)) as open_bus:
            yield open_bus

    make.kind = request.param
    return make


@pytest.fixture(scope="session")
def key_folders(tmp_path_factory) -> tuple[Path, Path]:
    """The secure tests' keys, made once (once per xdist worker) as a user makes them
    (``hsi keys init``, three robots): a testbed's, and a second authority's (an outsider with
    valid-looking keys). Tests read them and never change them."""
    base = tmp_path_factory.mktemp("keys")
    for name in ("testbed", "outsider"):
        p = hsi("keys", "init", str(base / name), "--robots", "3", timeout=60)
        assert p.returncode == 0, p.stderr
    return base / "testbed", base / "outsider"


@pytest.fixture(scope="session")
def testbed(key_folders) -> Path:
    """The testbed's keys folder (`key_folders`' first)."""
    return key_folders[0]


@pytest.fixture(scope="session")
def memory_run():
    """``memory_run(world, plan=..., ...)``: the summary of a whole run in this process on the
    memory transport (label eyes, no output folder), made once per session (per xdist worker)
    and shared by every test that asks for the same one; each caller gets its own copy. Tests
    that share a big run carry one ``xdist_group`` so that one worker makes it."""
    made: dict[tuple, dict] = {}

    def get(world: str, plan: str | None = None, *, safety: bool = True, seed: int = 0, robots: int | None = None,
            robot: str | None = None, agents: str = "coroutine", delay_s: float = 0.0) -> dict:
        key = (world, plan, safety, seed, robots, robot, agents, delay_s)
        if key not in made:
            cfg = with_safety(load_world(world, robots=robots, plan=plan, robot=robot), safety)
            net = TransportConfig(kind="memory", delay_s=delay_s)
            made[key] = asyncio.run(run(RunOptions(world=cfg, transport=net, seed=seed, agents=agents)))
        return copy.deepcopy(made[key])

    return get
