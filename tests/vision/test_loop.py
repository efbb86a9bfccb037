"""The classifier in the loop: `hsi run --world testbed3` driven by vision eyes instead of labels."""

import asyncio

import pytest

from hsi.app import RunOptions, run
from hsi.cli import load_world
from hsi.operator.eyes import LabelEyes
from hsi.vision import make_eyes


def _run(eyes):
    return asyncio.run(run(RunOptions(world=load_world("testbed3", robots=None, plan=None), eyes=eyes)))


@pytest.mark.parametrize("kind", ["render", "frames"])
def test_testbed3_succeeds_with_the_classifier_in_the_loop(kind, data_dir):
    frames = data_dir if kind == "frames" else None
    vision = _run(lambda: make_eyes("render", frames_dir=frames, seed=1))
    labels = _run(LabelEyes)
    assert vision["success"] is True
    assert vision["gestures"] == labels["gestures"]  # the filter emitted exactly the planned gestures
