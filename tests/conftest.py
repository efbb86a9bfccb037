import contextlib

import pytest

from hsi.config import TransportConfig
from hsi.transport import local_network


@pytest.fixture(params=["memory", "zenoh"])
def network(request):
    """A factory of buses on one network: a memory hub, or a zenoh router on 127.0.0.1."""

    @contextlib.asynccontextmanager
    async def make():
        async with local_network(TransportConfig(kind=request.param)) as open_bus:
            yield open_bus

    make.kind = request.param
    return make
