"""Training on a tiny rendered stand-in dataset: it runs, writes a manifest, and is reproducible."""

import json

import cv2
import numpy as np
import pytest

from hsi.vision.config import ModelConfig, TrainConfig
from hsi.vision.render import render
from hsi.vision.training.train import train
from hsi.vision.weights import sha256

PREFIX = {"C": "C", "Fist": "fist", "L": "L", "Ok": "okay", "Palm": "palm", "Peace": "peace"}


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("sil")
    rng = np.random.default_rng(0)
    for g, p in PREFIX.items():
        for i in range(1, 9):
            frame = np.zeros((576, 640), np.uint8)
            frame[3:573, 35:605] = cv2.resize(render(g, rng), (570, 570), interpolation=cv2.INTER_NEAREST)
            cv2.imwrite(str(root / f"{p}_{i:03d}.jpg"), frame)
    return root


def _tiny(**kw):
    base = dict(model=ModelConfig(input_size=48, width=0.25), epochs=1, samples_per_epoch=48, batch_size=16,
                block_frames=2, guard_frames=0, val_fraction=0.25, test_fraction=0.25)
    return TrainConfig(**(base | kw))


def test_training_is_reproducible_and_writes_a_manifest(tiny_dataset, tmp_path):
    a = train(_tiny(), data_dir=tiny_dataset, out=tmp_path / "a", progress=False, log=lambda *_: None)
    b = train(_tiny(), data_dir=tiny_dataset, out=tmp_path / "b", progress=False, log=lambda *_: None)
    wa, wb = tmp_path / "a" / "gesture_squeezenet.pt", tmp_path / "b" / "gesture_squeezenet.pt"
    assert a["history"] == b["history"]
    m = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert m["weights"]["sha256"] == sha256(wa)
    assert m["input_size"] == 48 and m["data"]["split"].startswith("contiguous blocks")
    assert m["data"]["val_frames"] > 0 and m["data"]["test_frames"] > 0
    from hsi.vision import GestureClassifier

    clf_a, clf_b = GestureClassifier.load(wa), GestureClassifier.load(wb)
    x = [render("Palm", np.random.default_rng(1))]
    assert np.array_equal(clf_a.probabilities(x), clf_b.probabilities(x))


def test_the_papers_augmentation_is_the_eight_fold_symmetry_of_the_square():
    from hsi.vision.training.augment import paper_variants

    img = np.zeros((6, 6), np.uint8)
    img[0, 1] = img[1, 1] = img[4, 2] = 255  # no symmetry of its own: its 8 images all differ
    group = {np.ascontiguousarray(np.rot90(m, k)).tobytes() for m in (img, img[:, ::-1]) for k in range(4)}
    made = [img, *paper_variants(img)]
    assert len(made) == 8 and {m.tobytes() for m in made} == group


def test_paper_preset_passes_over_every_frame_in_its_eight_variants_each_epoch(tiny_dataset):
    from hsi.vision.training.train import Data, Sampler

    cfg = TrainConfig.paper().model_copy(update={"model": ModelConfig.squeezenet11(input_size=48)})
    frames = [cv2.resize(render(g, np.random.default_rng(i)), (120, 120)) for i, g in enumerate(["C", "Fist", "Palm"])]
    x, y = Sampler(cfg, Data(frames=frames, labels=np.array([0, 1, 4])), np.random.default_rng(0)).epoch()
    none = int(8 * len(frames) * cfg.none_fraction)
    assert x.shape == (8 * len(frames) + none, 1, 48, 48)
    assert np.bincount(y.argmax(1), minlength=7).tolist() == [8, 8, 0, 0, 8, 0, none]
    small = cfg.model_copy(update={"epochs": 2, "batch_size": 16, "block_frames": 2, "guard_frames": 0, "val_fraction": 0.25})
    r = train(small, data_dir=tiny_dataset, out=None, progress=False, log=lambda *_: None)
    assert [h["epoch"] for h in r["history"]] == [1, 2]
