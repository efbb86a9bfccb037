"""Shared fixtures of the vision tests: the dataset folder and the shipped classifier."""

from __future__ import annotations

import pytest

from hsi.vision.dataset import DatasetError, find_data_dir


@pytest.fixture(scope="session")
def data_dir():
    """The real silhouettes ($HSI_DATA or ../shared/datasets/silhouettes); tests that need them
    are skipped only where the dataset is not on disk at all."""
    try:
        return find_data_dir()
    except DatasetError as e:
        pytest.skip(str(e))


@pytest.fixture(scope="session")
def classifier():
    import torch

    from hsi.vision import GestureClassifier

    torch.set_num_threads(1)
    return GestureClassifier.load()
