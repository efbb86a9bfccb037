"""Shared by the secure tests: one testbed's keys (hsi keys init, three robots), made once."""

import pytest

from tests.processes import hsi


@pytest.fixture(scope="session")
def testbed(tmp_path_factory):
    """A testbed folder of keys for three robots, as `hsi keys init` makes it."""
    folder = tmp_path_factory.mktemp("keys") / "testbed"
    p = hsi("keys", "init", str(folder), "--robots", "3", timeout=60)
    assert p.returncode == 0, p.stderr
    return folder
