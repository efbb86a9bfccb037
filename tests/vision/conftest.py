"""Shared fixtures of the vision tests: the dataset folder and the shipped classifier."""

from __future__ import annotations

import pytest

from hsi.vision.dataset import DatasetError, find_data_dir


@pytest.fixture(scope="session")
def data_dir():
    """The real silhouettes ($HSI_DATA or ../shared/datasets/silhouettes). Missing data fails the
    tests that need it (a skip would hide a broken set-up); point HSI_DATA at the folder."""
    try:
        return find_data_dir()
    except DatasetError as e:
        pytest.fail(str(e), pytrace=False)


@pytest.fixture(scope="session")
def classifier():
    import torch

    from hsi.vision import GestureClassifier

    torch.set_num_threads(1)
    return GestureClassifier.load()
